"""mefsim from Python: mechano-electric feedback in active deformable media.

The excitable medium of Cherubini, Filippi, Gizzi & Ruiz-Baier (Aliev-Panfilov kinetics, paper
eq. 2.3) with stress-assisted diffusion d(sigma) = D0 (I + D1 sigma + D2 sigma sigma) (eq. 2.5),
coupled to incompressible finite elasticity (eqs. 2.2, 2.4). This package wraps the mefsim
library itself (no subprocess): a run from Python writes the same output folder, bit for bit,
as ``mefsim run`` with the same scenario.

    >>> import mefsim
    >>> s = mefsim.Scenario.from_file("scenarios/target-pattern-rest.toml")
    >>> s.set("diffusion.d0", 2.0)            # validated as --set diffusion.d0=2
    >>> r = mefsim.run(s, out="out/tp")       # Ctrl-C stops it with a resumable checkpoint
    >>> r.summary["conduction_velocity"]["x"]
    >>> r.fields["V"].shape                   # (nodes,), float64, the last snapshot
    >>> r.probes                              # a DataFrame with pandas, else a numpy table

Failures raise the exception of their category, with the CLI's message and exit code
(``exc.exit_code``): InputError (2), OutputError (1), NumericalError (3),
LinearSolverError (4), NonlinearError (5), InversionError (6), EllipticityError (7), all
subclasses of MefsimError.
"""

from __future__ import annotations

import csv
import json
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import (
    EllipticityError,
    InputError,
    InversionError,
    LinearSolverError,
    MefsimError,
    NonlinearError,
    NumericalError,
    OutputError,
    Scenario,
)

__version__: str = _native.VERSION

__all__ = [
    "Scenario",
    "Mesh",
    "Result",
    "run",
    "load",
    "read_snapshot",
    "ellipticity",
    "sweep",
    "fit",
    "MefsimError",
    "InputError",
    "OutputError",
    "NumericalError",
    "LinearSolverError",
    "NonlinearError",
    "InversionError",
    "EllipticityError",
]

PathLike = Union[str, "os.PathLike[str]"]


def _input_error(message: str) -> InputError:
    """An InputError raised from Python, with the attributes the native ones carry."""
    e = InputError(message)
    e.exit_code, e.category = 2, "input"
    return e

#: VTK cell type of a linear triangle.
_VTK_TRIANGLE = 5


class Mesh:
    """A triangle mesh in the reference configuration.

    ``points`` is a float64 array of shape (nodes, 2); ``triangles`` an int64 array of shape
    (elements, 3) of point indices, counter-clockwise.
    """

    def __init__(self, points: np.ndarray, triangles: np.ndarray):
        self.points = points
        self.triangles = triangles

    def __repr__(self) -> str:
        return f"Mesh({len(self.points)} nodes, {len(self.triangles)} triangles)"


def _array(components: int, data: bytes, count: int) -> np.ndarray:
    """A VTU array as numpy: (count,) for scalars, (count, 3, 3) for 3x3 tensors, else
    (count, components)."""
    a = np.frombuffer(data, dtype="<f8").astype(np.float64, copy=False)
    if components == 1:
        return a.reshape(count)
    if components == 9:
        return a.reshape(count, 3, 3)
    return a.reshape(count, components)


def _read_snapshot(path: Path):
    """The mesh, point data and cell data of one VTU file."""
    raw = _native.read_vtu(str(path))
    n = raw["n_points"]
    points = np.frombuffer(raw["points"], dtype="<f8").reshape(n, 3)[:, :2].copy()
    offsets = np.asarray(raw["offsets"], dtype=np.int64)
    types = np.asarray(raw["types"], dtype=np.int64)
    conn = np.asarray(raw["connectivity"], dtype=np.int64)
    if len(types) and np.all(types == _VTK_TRIANGLE) and np.all(np.diff(offsets, prepend=0) == 3):
        triangles = conn.reshape(-1, 3)
    else:
        # Quadratic triangles (type 22): their three vertices.
        starts = np.concatenate(([0], offsets[:-1]))
        triangles = np.stack([conn[starts], conn[starts + 1], conn[starts + 2]], axis=1)
    fields = {k: _array(c, b, n) for k, (c, b) in raw["point_data"].items()}
    cells = {k: _array(c, b, len(types)) for k, (c, b) in raw["cell_data"].items()}
    return Mesh(points, triangles), fields, cells


def _series(pvd: Path) -> List[tuple]:
    """The (time, file) entries of a PVD collection, in order."""
    root = ET.parse(pvd).getroot()
    return [
        (float(d.get("timestep", "nan")), pvd.parent / d.get("file", ""))
        for d in root.iter("DataSet")
    ]


class Result:
    """The outputs of a run, read from its output folder.

    Attributes:
        out: the output folder.
        summary: summary.json as a dict (``status``, ``conduction_velocity``, ``time``, ...).
        mesh: the reference mesh (``None`` if the run wrote no snapshot).
        time: the time of the last snapshot.
        fields: the last snapshot's point data, by name: ``V``, ``r``, ``Ta``,
            ``activation_time`` (-1: not activated), ``displacement`` (nodes, 3) in coupled
            runs; float64.
        cell_fields: the last snapshot's cell data, float64: in coupled runs
            ``cauchy_stress``, ``second_piola_kirchhoff``, ``diffusion_tensor_reference`` and
            ``diffusion_pullback_D0_Cinv`` (elements, 3, 3) and ``pressure``; in mechanics runs
            the stresses, ``J`` and ``pressure`` (the point data there hold the recovered
            nodal fields and ``deformation_gradient``).
    """

    def __init__(self, out: PathLike):
        self.out = Path(out)
        summary = self.out / "summary.json"
        if not summary.is_file():
            raise _input_error(f"{self.out}: no summary.json: not the output folder of a mefsim run")
        with open(summary, encoding="utf-8") as f:
            self.summary: Dict[str, Any] = json.load(f)
        self.mesh: Optional[Mesh] = None
        self.time: Optional[float] = None
        self.fields: Dict[str, np.ndarray] = {}
        self.cell_fields: Dict[str, np.ndarray] = {}
        pvd = self.out / "state.pvd"
        if pvd.is_file():
            entries = _series(pvd)
            if entries:
                self.time, last = entries[-1]
                self.mesh, self.fields, self.cell_fields = _read_snapshot(last)

    @property
    def status(self) -> str:
        """``completed``, ``propagation-fault``, ``interrupted`` or ``failed``."""
        return self.summary.get("status", "")

    @property
    def snapshots(self) -> List[tuple]:
        """The (time, VTU path) entries of state.pvd; :func:`read_snapshot` reads one."""
        pvd = self.out / "state.pvd"
        return _series(pvd) if pvd.is_file() else []

    @property
    def probes_array(self) -> Optional[np.ndarray]:
        """probes.csv as a numpy structured array: ``t`` and ``<probe>_<variable>`` columns
        (float64); ``None`` without probes."""
        path = self.out / "probes.csv"
        return _read_csv_table(path) if path.is_file() else None

    @property
    def probes(self):
        """probes.csv as a pandas DataFrame when pandas is installed, else as
        :attr:`probes_array`."""
        table = self.probes_array
        if table is None:
            return None
        try:
            import pandas
        except ImportError:
            return table
        return pandas.DataFrame.from_records(table)

    def __repr__(self) -> str:
        return f"Result({str(self.out)!r}, status={self.status!r}, mesh={self.mesh!r})"


def read_snapshot(path: PathLike):
    """The (mesh, point fields, cell fields) of one VTU file of a run."""
    return _read_snapshot(Path(path))


def _as_scenario(scenario: Union[Scenario, PathLike]) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    return Scenario.from_file(os.fspath(scenario))


def run(
    scenario: Union[Scenario, PathLike],
    out: Optional[PathLike] = None,
    *,
    resume: bool = False,
    progress: bool = True,
    force: bool = False,
) -> Result:
    """Runs a scenario (a :class:`Scenario` or a file) into ``out`` (default ``out/<name>``)
    and returns its :class:`Result`.

    The interpreter is released while the run works. Ctrl-C stops it after the current time
    step with a checkpoint of that step and raises KeyboardInterrupt; ``resume=True`` continues
    it (the outputs are then bit for bit those of an uninterrupted run). ``force=True``
    overwrites a folder holding a previous run, which is refused otherwise (as the CLI without
    ``--force``). Progress is a bar on a terminal and log lines otherwise.

    Raises the :class:`MefsimError` subclass of the failure's category; the outputs written
    up to a failure stay in ``out`` (``load(out)`` reads them).
    """
    s = _as_scenario(scenario)
    out = Path(out) if out is not None else Path("out") / s.name
    _native.run(s, str(out), resume=resume, progress=progress, force=force)
    return Result(out)


def load(out: PathLike) -> Result:
    """The :class:`Result` of an earlier run's output folder."""
    return Result(out)


def ellipticity(
    d1: float, d2: float, stress: Sequence[float], d0: float = 1.0
) -> Dict[str, Any]:
    """The eigenvalues of d(sigma) = D0 (I + D1 sigma + D2 sigma sigma) for the principal
    stresses ``stress = (s1, s2)``, whether d is positive definite (``elliptic``), and the
    planar-front CV ratio along s1 / s2 it predicts (``cv_ratio``, None where not elliptic),
    as ``mefsim ellipticity --d1 D1 --d2 D2 --stress s1,s2``."""
    s = [float(x) for x in stress]
    if len(s) != 2:
        raise _input_error(f"ellipticity: stress takes two principal stresses s1, s2, got {len(s)} values")
    return _native.ellipticity(float(d1), float(d2), (s[0], s[1]), float(d0))


def _read_csv_table(path: Path) -> np.ndarray:
    """A CSV table (quoted fields allowed) as a numpy structured array: a column whose every
    value is a number (or empty: NaN) is float64, any other column str."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]

    def number(text: str) -> float:
        return math.nan if text == "" else float(text)

    columns, dtype = [], []
    for k, name in enumerate(header):
        values = [r[k] if k < len(r) else "" for r in body]
        try:
            columns.append([number(v) for v in values])
            dtype.append((name, np.float64))
        except ValueError:
            columns.append(values)
            dtype.append((name, f"U{max([len(v) for v in values] + [1])}"))
    table = np.empty(len(body), dtype=dtype)
    for (name, _), column in zip(dtype, columns):
        table[name] = column
    return table


def sweep(
    file: PathLike, out: Optional[PathLike] = None, *, jobs: Optional[int] = None, progress: bool = True
) -> np.ndarray:
    """Runs a sweep file (``mefsim sweep FILE --out OUT``; resumable point by point) and
    returns sweep.csv as a numpy structured array: numeric columns float64 (an empty cell is
    NaN), the others (``status``, ``reason``) str."""
    out = Path(out) if out is not None else Path("out") / Path(file).stem
    _native.sweep(os.fspath(file), str(out), jobs=jobs, progress=progress)
    return _read_csv_table(out / "sweep.csv")


def fit(
    file: PathLike,
    out: Optional[PathLike] = None,
    *,
    quick: bool = False,
    jobs: Optional[int] = None,
    progress: bool = True,
) -> Dict[str, Any]:
    """Fits scenario parameters to an observed activation map (``mefsim fit FILE --out OUT
    [--quick]``; resumable) and returns the fit's summary.json as a dict (the estimates, their
    uncertainty, the misfit)."""
    out = Path(out) if out is not None else Path("out") / Path(file).stem
    _native.fit(os.fspath(file), str(out), quick=quick, jobs=jobs, progress=progress)
    with open(out / "summary.json", encoding="utf-8") as f:
        return json.load(f)
