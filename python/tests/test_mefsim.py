"""The mefsim Python package against the mefsim CLI: scenarios, runs, numpy outputs, errors,
Ctrl-C and resume.

The CLI binary is $MEFSIM_BIN, else target/release/mefsim of this repository (`cargo build
--release` makes it); the comparisons with it are exact (bit for bit), because both call the
same library with the same typed scenario.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import mefsim

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
# A small EP run: the quick-start scenario on a coarse mesh, long enough for both CV pairs.
SMALL = {"mesh.h": 4.0, "time.dt": 0.05, "time.t_end": 120.0, "output.png_width": 64}


def cli():
    path = Path(os.environ.get("MEFSIM_BIN", REPO / "target" / "release" / "mefsim"))
    assert path.is_file(), f"{path}: build the CLI (cargo build --release) or set MEFSIM_BIN"
    return str(path)


def cli_run(scenario_file, out, sets, *extra):
    args = [cli(), "run", str(scenario_file), "--out", str(out), "-q", "--force", *extra]
    for k, v in sets.items():
        args += ["--set", f"{k}={v}"]
    return subprocess.run(args, capture_output=True, text=True)


def small(name="target-pattern-rest.toml", **more):
    s = mefsim.Scenario.from_file(SCENARIOS / name)
    for k, v in {**SMALL, **more}.items():
        s.set(k, v)
    return s


def files(out):
    """Every output file's bytes except checkpoints/ and summary.json (which holds wall times),
    by relative path."""
    got = {}
    for p in sorted(Path(out).rglob("*")):
        rel = p.relative_to(out)
        if p.is_file() and rel.parts[0] != "checkpoints" and rel.name != "summary.json":
            got[str(rel)] = p.read_bytes()
    return got


# summary.json's wall-clock entries, at any depth (tests/common/mod.rs WALL_CLOCK_KEYS).
WALL_CLOCK_KEYS = (
    "wall_seconds",
    "timings",
    "mechanics_seconds",
    "transfer_seconds",
    "assembly_seconds",
    "factorization_seconds",
    "linear_solve_seconds",
)


def without_wall_clock(summary):
    """summary.json without its wall-clock entries, which vary between runs by nature."""
    if isinstance(summary, dict):
        return {k: without_wall_clock(v) for k, v in summary.items() if k not in WALL_CLOCK_KEYS}
    return summary


def test_scenario_round_trip_and_item_access():
    s = mefsim.Scenario.from_file(SCENARIOS / "target-pattern-rest.toml")
    assert s.name == "target-pattern-rest" and s.model == "electrophysiology"
    s.set("diffusion.d1", -0.01)
    s["stimulus.0.value"] = 0.8
    assert s["diffusion.d1"] == -0.01 and s["stimulus.0.value"] == 0.8
    assert s.overrides == ["diffusion.d1=-0.01", "stimulus.0.value=0.8"]
    assert isinstance(s["time"], dict) and s["time"]["dt"] == 0.02 and s["time"]["scheme"] == "cnab"
    back = mefsim.Scenario.from_toml(s.to_toml())
    assert back == s and back.to_toml() == s.to_toml()
    assert "diffusion.d1" in s and "diffusion.nope" not in s
    d = mefsim.Scenario.default()
    assert d.name == "default" and d["diffusion.d0"] == 1.0


def test_invalid_values_raise_the_cli_message_and_leave_the_scenario_unchanged():
    s = mefsim.Scenario.from_file(SCENARIOS / "target-pattern-rest.toml")
    before = s.to_toml()
    for key, value in [("diffusion.d0", -1.0), ("diffusion.d9", 1.0), ("time.dt", "fast")]:
        with pytest.raises(mefsim.InputError) as e:
            s.set(key, value)
        assert e.value.exit_code == 2 and e.value.category == "input"
        shown = value if not isinstance(value, str) else f'"{value}"'
        o = subprocess.run(
            [cli(), "check", str(SCENARIOS / "target-pattern-rest.toml"), "--set", f"{key}={shown}"],
            capture_output=True,
            text=True,
        )
        assert o.returncode == 2
        assert f"error: {e.value}" in o.stderr, (str(e.value), o.stderr)
    assert s.to_toml() == before
    with pytest.raises(KeyError):
        s["diffusion.nope"]
    with pytest.raises(TypeError):
        s.set("diffusion.d0", object())
    # numpy scalars are numbers: an integer key takes numpy.int64, a float key numpy.float64.
    s.set("checkpoint.keep", np.int64(3))
    s.set("diffusion.d0", np.float64(1.5))
    assert s["checkpoint.keep"] == 3 and s["diffusion.d0"] == 1.5


def test_a_run_gives_the_cli_outputs_bit_for_bit_with_numpy_shapes(tmp_path):
    s = small()
    r = mefsim.run(s, out=tmp_path / "py", progress=False)
    o = cli_run(SCENARIOS / "target-pattern-rest.toml", tmp_path / "cli", SMALL)
    assert o.returncode == 0, o.stderr
    with open(tmp_path / "cli" / "summary.json") as f:
        cli_summary = json.load(f)
    cv, cli_cv = r.summary["conduction_velocity"], cli_summary["conduction_velocity"]
    assert cv["x"] is not None and cv["x"] == cli_cv["x"] and cv["y"] == cli_cv["y"]
    assert without_wall_clock(r.summary) == without_wall_clock(cli_summary)
    py_files, cli_files = files(tmp_path / "py"), files(tmp_path / "cli")
    assert py_files.keys() == cli_files.keys()
    for name in py_files:
        assert py_files[name] == cli_files[name], name

    n = r.summary["mesh"]["nodes"]
    assert r.status == "completed" and r.time == 120.0
    assert r.mesh.points.shape == (n, 2) and r.mesh.points.dtype == np.float64
    assert r.mesh.triangles.shape[1] == 3 and r.mesh.triangles.dtype == np.int64
    assert r.mesh.triangles.min() == 0 and r.mesh.triangles.max() == n - 1
    for name in ("V", "r", "Ta", "activation_time"):
        assert r.fields[name].shape == (n,) and r.fields[name].dtype == np.float64
    probes = r.probes_array
    assert probes.dtype.names[0] == "t" and "X0_V" in probes.dtype.names
    assert probes["t"][0] == 0.0 and probes["t"][-1] == 120.0
    assert all(probes.dtype[k] == np.float64 for k in probes.dtype.names)
    again = mefsim.load(tmp_path / "py")
    assert np.array_equal(again.fields["V"], r.fields["V"]) and again.summary == r.summary


def test_coupled_fields_have_tensor_shapes(tmp_path):
    s = mefsim.Scenario.from_file(SCENARIOS / "target-pattern-stretched.toml")
    for k, v in {"mesh.h": 10.0, "mechanics.mesh_h": 50.0, "time.t_end": 2.0, "output.png_width": 64}.items():
        s.set(k, v)
    r = mefsim.run(s, out=tmp_path / "em", progress=False)
    n, m = len(r.mesh.points), len(r.mesh.triangles)
    assert r.fields["displacement"].shape == (n, 3)
    assert r.cell_fields["cauchy_stress"].shape == (m, 3, 3)
    assert r.cell_fields["cauchy_stress"].dtype == np.float64


# One input per failure category, with the CLI's exit code for the same input.
FAILURES = [
    (mefsim.NumericalError, 3, "target-pattern-rest.toml", {"mesh.h": 5.0, "time.t_end": 1.0, "stimulus.0.value": 1e150}),
    (mefsim.LinearSolverError, 4, "target-pattern-rest.toml", {"mesh.h": 5.0, "time.t_end": 1.0, "solver.linear": "cg", "solver.cg_max_iter": 1}),
    (mefsim.NonlinearError, 5, "spiral-pacing.toml", {"mesh.h": 5.0, "mechanics.mesh_h": 25.0, "mechanics.newton_max_iter": 2, "mechanics.boundary.1.amplitude": 400.0, "mechanics.boundary.1.start": 0.0, "time.t_end": 80.0, "tips.from": 0.0, "output.vtu_every": 0.0, "output.png_every": 0.0, "checkpoint.every": 0.0}),
    (mefsim.InversionError, 6, "spiral-pacing.toml", {"mesh.h": 5.0, "mechanics.mesh_h": 25.0, "time.dt": 0.05, "time.t_end": 150.0, "mechanics.boundary.1.amplitude": -300.0, "output.vtu_every": 0.0, "output.png_every": 0.0}),
    (mefsim.EllipticityError, 7, "spiral-pacing.toml", {"mesh.h": 5.0, "time.dt": 0.05, "time.t_end": 80.0, "mechanics.mesh_h": 25.0, "mechanics.boundary.1.start": 20.0, "diffusion.d1": 0.275, "diffusion.d2": -0.275, "output.vtu_every": 0.0, "output.png_every": 0.0}),
]


@pytest.mark.parametrize("cls,code,name,sets", FAILURES, ids=[f[0].__name__ for f in FAILURES])
def test_each_failure_raises_its_class_with_the_cli_exit_code(tmp_path, cls, code, name, sets):
    s = mefsim.Scenario.from_file(SCENARIOS / name)
    for k, v in sets.items():
        s.set(k, v)
    with pytest.raises(cls) as e:
        mefsim.run(s, out=tmp_path / "py", progress=False)
    assert isinstance(e.value, mefsim.MefsimError) and e.value.exit_code == code
    shown = {k: (f'"{v}"' if isinstance(v, str) else v) for k, v in sets.items()}
    o = cli_run(SCENARIOS / name, tmp_path / "cli", shown)
    assert o.returncode == code, o.stderr
    assert f"error: {e.value}" in o.stderr
    # The outputs up to the failure stay, with a failed summary.
    assert mefsim.load(tmp_path / "py").status == "failed"


def test_output_and_input_folder_errors(tmp_path):
    (tmp_path / "file").write_text("not a folder")
    with pytest.raises(mefsim.OutputError) as e:
        mefsim.run(small(), out=tmp_path / "file" / "out", progress=False)
    assert e.value.exit_code == 1
    mefsim.run(small(**{"time.t_end": 1.0}), out=tmp_path / "done", progress=False)
    with pytest.raises(mefsim.InputError, match="previous run"):
        mefsim.run(small(**{"time.t_end": 1.0}), out=tmp_path / "done", progress=False)
    with pytest.raises(mefsim.InputError) as e:
        mefsim.load(tmp_path / "nothing")
    assert e.value.exit_code == 2


def test_ellipticity_matches_the_closed_form():
    # d = I + D1 s + D2 s^2 along s1 = 2: 1 + 0.2 - 0.04 = 1.16; along s2 = 0: 1.
    e = mefsim.ellipticity(0.1, -0.01, (2.0, 0.0))
    assert e["elliptic"] and e["eigenvalues"] == pytest.approx((1.16, 1.0), rel=1e-15)
    assert e["cv_ratio"] == pytest.approx(1.16**0.5, rel=1e-15)
    assert not mefsim.ellipticity(-1.0, 0.0, (2.0, 0.0))["elliptic"]
    with pytest.raises(mefsim.InputError):
        mefsim.ellipticity(0.1, 0.0, (2.0, 0.0), d0=0.0)


# The child restores Python's Ctrl-C handler: started from a background job (nohup ... &, a CI
# runner) it inherits SIGINT ignored, and Python then installs no KeyboardInterrupt handler.
INTERRUPTED = """
import json, signal, sys, mefsim
signal.signal(signal.SIGINT, signal.default_int_handler)
s = mefsim.Scenario.from_file(sys.argv[1])
for k, v in json.loads(sys.argv[3]).items():
    s.set(k, v)
try:
    mefsim.run(s, out=sys.argv[2], progress=False)
except KeyboardInterrupt as e:
    print(f"exit_code {e.exit_code} category {e.category}", file=sys.stderr)
    raise
"""


def test_ctrl_c_leaves_a_checkpoint_and_the_resume_is_bitwise(tmp_path):
    sets = {"mesh.h": 4.0, "time.dt": 0.05, "time.t_end": 200.0, "checkpoint.every": 5.0, "output.png_width": 64}
    out = tmp_path / "interrupted"
    child = subprocess.Popen(
        [sys.executable, "-c", INTERRUPTED, str(SCENARIOS / "target-pattern-rest.toml"), str(out), json.dumps(sets)],
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 120
    while not list((out / "checkpoints").glob("ckpt_*.bin")) and time.time() < deadline:
        time.sleep(0.05)
    assert child.poll() is None, f"the run ended before it could be interrupted: {child.stderr.read()}"
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=120)
    assert "KeyboardInterrupt: interrupted at t = " in err, err
    assert "exit_code 130 category interrupted" in err, err
    assert mefsim.load(out).status == "interrupted"
    s = mefsim.Scenario.from_file(SCENARIOS / "target-pattern-rest.toml")
    for k, v in sets.items():
        s.set(k, v)
    resumed = mefsim.run(s, out=out, resume=True, progress=False)
    assert resumed.status == "completed"
    whole = mefsim.run(s, out=tmp_path / "whole", progress=False)
    a, b = files(out), files(tmp_path / "whole")
    assert a.keys() == b.keys()
    for name in a:
        assert a[name] == b[name], name
    assert without_wall_clock(resumed.summary) == without_wall_clock(whole.summary)


SWEEP = """
scenario = "{scenario}"
set = ["mesh.h=4", "time.dt=0.05", "time.t_end=120", "output.vtu_every=0", "output.png_every=0",
       "output.png_width=64"]
plot = "cv_x"

[[parameter]]
key = "diffusion.d0"
values = [1.0, 2.0]
"""


def test_sweep_gives_the_cli_table(tmp_path):
    f = tmp_path / "d0.toml"
    f.write_text(SWEEP.format(scenario=SCENARIOS / "target-pattern-rest.toml"))
    table = mefsim.sweep(f, out=tmp_path / "py", jobs=1, progress=False)
    o = subprocess.run([cli(), "sweep", str(f), "--out", str(tmp_path / "cli"), "--jobs", "1"],
                       capture_output=True, text=True)
    assert o.returncode == 0, o.stderr
    def without_wall_clock_column(path):
        rows = [line.split(",") for line in path.read_text().splitlines()]
        k = rows[0].index("wall_seconds")
        return [r[:k] + r[k + 1:] for r in rows]

    assert without_wall_clock_column(tmp_path / "py" / "sweep.csv") == without_wall_clock_column(
        tmp_path / "cli" / "sweep.csv"
    )
    assert list(table["diffusion.d0"]) == [1.0, 2.0]
    # The doubled diffusivity is faster (CV ~ sqrt(D0) holds at resolution, tests/verification;
    # on this h = 4 mesh the ratio is 1.49, not 1.41); here the point is the table's types.
    assert table.dtype["cv_x"] == np.float64 and table["cv_x"][1] > table["cv_x"][0]
    assert list(table["status"]) == ["completed", "completed"]


def test_a_failed_sweep_point_keeps_its_reason(tmp_path):
    f = tmp_path / "nan.toml"
    f.write_text(SWEEP.format(scenario=SCENARIOS / "target-pattern-rest.toml")
                 .replace('key = "diffusion.d0"\nvalues = [1.0, 2.0]',
                          'key = "stimulus.0.value"\nvalues = [1.0, 1e150]')
                 .replace("time.t_end=120", "time.t_end=2"))
    table = mefsim.sweep(f, out=tmp_path / "py", jobs=1, progress=False)
    assert list(table["status"]) == ["completed", "failed"]
    # The reason holds commas (a position) and stays one field, without its CSV quotes.
    assert table["reason"][1].startswith("numerical failure at t = 0: V = -inf at node ")
    assert ", " in table["reason"][1] and table["reason"][0] == ""
    assert table.dtype["index"] == np.float64 and np.isnan(table["cv_x"][1])


FIT = """
scenario = "{scenario}"
data = "{data}"
set = ["mesh.h=5", "time.dt=0.05"]

[[parameter]]
key = "diffusion.d1"
from = -0.15
to = 0.15
grid = 3

[optimiser]
max_iterations = 0
"""


def test_fit_returns_its_summary(tmp_path):
    fits = REPO / "fits"
    f = tmp_path / "fit.toml"
    f.write_text(FIT.format(scenario=fits / "biaxial-target.toml", data=fits / "synthetic-optical-map.csv"))
    summary = mefsim.fit(f, out=tmp_path / "fit", jobs=1, progress=False)
    with open(tmp_path / "fit" / "summary.json") as g:
        assert summary == json.load(g)
    assert "diffusion.d1" in json.dumps(summary)
    with pytest.raises(mefsim.InputError):
        mefsim.fit(tmp_path / "missing.toml", out=tmp_path / "nofit", progress=False)
