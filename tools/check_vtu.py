#!/usr/bin/env python3
"""Cross-check mefsim's ParaView output with an independent reader.

Usage: check_vtu.py FILE [FILE ...]

Each FILE is a .vtu (VTK XML UnstructuredGrid) or a .pvd (ParaView
collection). A .vtu is read with VTK's vtkXMLUnstructuredGridReader (or with
meshio when the vtk module is not installed) and the number of points and
cells and, for each point-data and cell-data array, its number of components
and min/max are printed. For a .pvd the XML is parsed, every DataSet's
timestep is checked to be a number and every referenced file is checked to
exist and is read as above.

Exits non-zero on any failure.

Files of a run (an EP, a coupled and a mechanics one):
    cargo run --release -- run scenarios/target-pattern-stretched.toml --out /tmp/tp \
        --set mesh.h=5 --set mechanics.mesh_h=25 --set time.t_end=20
    python3 tools/check_vtu.py /tmp/tp/state.pvd
"""

import math
import os
import sys
import xml.etree.ElementTree as ET


class CheckError(Exception):
    """A file that could not be read or is inconsistent."""


def _summary_line(kind, name, ncomp, lo, hi):
    return f"  {kind} {name!r}: {ncomp} component(s), min {lo:.6g}, max {hi:.6g}"


def read_with_vtk(path, vtk):
    """Returns (n_points, n_cells, [(kind, name, ncomp, min, max)])."""
    errors = []
    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.AddObserver("ErrorEvent", lambda obj, ev: errors.append(ev))
    reader.SetFileName(path)
    reader.Update()
    if errors or reader.GetErrorCode() != 0:
        raise CheckError(f"{path}: VTK reader reported an error")
    grid = reader.GetOutput()
    if grid is None:
        raise CheckError(f"{path}: VTK reader produced no output")
    arrays = []
    for kind, data in (("point", grid.GetPointData()), ("cell", grid.GetCellData())):
        for i in range(data.GetNumberOfArrays()):
            arr = data.GetArray(i)
            ncomp = arr.GetNumberOfComponents()
            if arr.GetNumberOfTuples() == 0:
                lo, hi = math.nan, math.nan
            else:
                ranges = [arr.GetRange(c) for c in range(ncomp)]
                lo, hi = min(r[0] for r in ranges), max(r[1] for r in ranges)
            arrays.append((kind, arr.GetName(), ncomp, lo, hi))
    for c in range(grid.GetNumberOfCells()):
        if grid.GetCellType(c) != 5:
            raise CheckError(f"{path}: cell {c} has VTK type {grid.GetCellType(c)}, expected 5")
    return grid.GetNumberOfPoints(), grid.GetNumberOfCells(), arrays


def read_with_meshio(path, meshio):
    """Same as read_with_vtk, using meshio."""
    try:
        mesh = meshio.read(path)
    except Exception as exc:  # meshio raises many kinds of errors
        raise CheckError(f"{path}: meshio failed: {exc}") from exc
    n_cells = sum(len(block.data) for block in mesh.cells)
    arrays = []
    for name, values in mesh.point_data.items():
        ncomp = 1 if values.ndim == 1 else int(math.prod(values.shape[1:]))
        arrays.append(("point", name, ncomp, float(values.min()), float(values.max())))
    for name, blocks in mesh.cell_data.items():
        values = blocks[0]
        ncomp = 1 if values.ndim == 1 else int(math.prod(values.shape[1:]))
        arrays.append(("cell", name, ncomp, float(values.min()), float(values.max())))
    return len(mesh.points), n_cells, arrays


def _backend():
    try:
        import vtk  # noqa: F401

        return "vtk", lambda p: read_with_vtk(p, vtk)
    except ImportError:
        pass
    try:
        import meshio

        return "meshio", lambda p: read_with_meshio(p, meshio)
    except ImportError as exc:
        raise CheckError("neither the vtk nor the meshio python module is installed") from exc


def check_vtu(path, read):
    if not os.path.isfile(path):
        raise CheckError(f"{path}: no such file")
    n_points, n_cells, arrays = read(path)
    print(f"{path}: {n_points} points, {n_cells} cells")
    for kind, name, ncomp, lo, hi in arrays:
        if not (math.isfinite(lo) and math.isfinite(hi)) and n_points > 0:
            print(f"  warning: {kind} array {name!r} has non-finite values")
        print(_summary_line(kind, name, ncomp, lo, hi))


def check_pvd(path, read):
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise CheckError(f"{path}: not readable XML: {exc}") from exc
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise CheckError(f"{path}: root is not <VTKFile type=\"Collection\">")
    datasets = root.findall("./Collection/DataSet")
    print(f"{path}: {len(datasets)} dataset(s)")
    base = os.path.dirname(os.path.abspath(path))
    previous = -math.inf
    for ds in datasets:
        file = ds.get("file")
        step = ds.get("timestep")
        if file is None or step is None:
            raise CheckError(f"{path}: DataSet without file or timestep")
        try:
            time = float(step)
        except ValueError as exc:
            raise CheckError(f"{path}: timestep {step!r} is not a number") from exc
        if time < previous:
            print(f"  warning: timestep {time} decreases")
        previous = time
        print(f"  t = {time:g}: {file}")
        check_vtu(os.path.join(base, file), read)


def main(argv):
    if len(argv) < 2:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        name, read = _backend()
        print(f"reader: {name}")
        for path in argv[1:]:
            if path.endswith(".pvd"):
                check_pvd(path, read)
            else:
                check_vtu(path, read)
    except CheckError as exc:
        print(f"FAILED: {exc}", file=sys.stderr)
        return 1
    print("OK")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
