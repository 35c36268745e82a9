#!/usr/bin/env python3
"""Cross-check mefsim's ParaView output with an independent reader.

Usage: check_vtu.py [--reader auto|vtk|meshio|both] FILE [FILE ...]

Each FILE is a .vtu (VTK XML UnstructuredGrid) or a .pvd (ParaView
collection). A .vtu is read with VTK's vtkXMLUnstructuredGridReader and/or
with meshio, and the number of points and cells and, for each point-data and
cell-data array, its number of components and min/max are printed. For a .pvd
the XML is parsed, every DataSet's timestep is checked to be a number and
every referenced file is checked to exist and is read as above.

--reader auto (the default) uses vtk when installed, else meshio. --reader
both reads every file with both and requires the two to agree exactly: the
same points, cells and cell types, the same array names and every value
bit for bit.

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
    # Triangles (VTK type 5) or quadratic triangles (22), one kind per file.
    types = {grid.GetCellType(c) for c in range(grid.GetNumberOfCells())}
    if not (types <= {5} or types <= {22}):
        raise CheckError(f"{path}: VTK cell types {sorted(types)}, expected only 5 or only 22")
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


def compare_readers(path, vtk, meshio):
    """Reads `path` with both readers and requires identical content."""
    import numpy as np
    from vtk.util.numpy_support import vtk_to_numpy

    reader = vtk.vtkXMLUnstructuredGridReader()
    reader.SetFileName(path)
    reader.Update()
    grid = reader.GetOutput()
    try:
        mesh = meshio.read(path)
    except Exception as exc:  # meshio raises many kinds of errors
        raise CheckError(f"{path}: meshio failed: {exc}") from exc
    if not np.array_equal(vtk_to_numpy(grid.GetPoints().GetData()), mesh.points):
        raise CheckError(f"{path}: vtk and meshio read different points")
    # Linear (VTK type 5) or quadratic (type 22, six nodes) triangles, one kind per file.
    kinds = {b.type for b in mesh.cells}
    if not kinds <= {"triangle", "triangle6"} or len(kinds) > 1:
        raise CheckError(f"{path}: meshio found cells other than one kind of triangle: {kinds}")
    nodes = 6 if kinds == {"triangle6"} else 3
    triangles = [b.data for b in mesh.cells]
    vtk_types = {grid.GetCellType(c) for c in range(grid.GetNumberOfCells())}
    if not vtk_types <= {5 if nodes == 3 else 22}:
        raise CheckError(f"{path}: vtk cell types {vtk_types} differ from meshio's {kinds}")
    conn = vtk_to_numpy(grid.GetCells().GetConnectivityArray()).reshape(-1, nodes)
    if not np.array_equal(conn, np.concatenate(triangles) if triangles else conn[:0]):
        raise CheckError(f"{path}: vtk and meshio read different connectivity")
    pairs = (
        ("point", grid.GetPointData(), mesh.point_data),
        ("cell", grid.GetCellData(), {k: v[0] for k, v in mesh.cell_data.items()}),
    )
    for kind, vtk_data, meshio_data in pairs:
        names = [vtk_data.GetArrayName(i) for i in range(vtk_data.GetNumberOfArrays())]
        if sorted(names) != sorted(meshio_data):
            raise CheckError(f"{path}: {kind} arrays differ: vtk {names}, meshio {list(meshio_data)}")
        for name in names:
            a = vtk_to_numpy(vtk_data.GetArray(name))
            b = np.asarray(meshio_data[name])
            if a.size != b.size or not np.array_equal(
                a.reshape(-1), b.reshape(-1), equal_nan=True
            ):
                raise CheckError(f"{path}: {kind} array {name!r} differs between vtk and meshio")


def _readers(choice):
    """The (name, read) pairs to use and, for `both`, the cross-check."""
    modules = {}
    for name in ("vtk", "meshio"):
        try:
            modules[name] = __import__(name)
        except ImportError:
            pass
    wanted = {"auto": ["vtk"] if "vtk" in modules else ["meshio"], "both": ["vtk", "meshio"]}
    names = wanted.get(choice, [choice])
    missing = [n for n in names if n not in modules]
    if missing:
        raise CheckError(f"the {' and '.join(missing)} python module is not installed")
    readers = {
        "vtk": lambda p: read_with_vtk(p, modules["vtk"]),
        "meshio": lambda p: read_with_meshio(p, modules["meshio"]),
    }
    chosen = [(n, readers[n]) for n in names]
    if len(chosen) == 2:
        first = chosen[0][1]

        def read_both(p):
            compare_readers(p, modules["vtk"], modules["meshio"])
            return first(p)

        return "vtk and meshio (compared)", read_both
    return chosen[0]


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
    args = argv[1:]
    choice = "auto"
    if args[:1] == ["--reader"] and len(args) >= 2:
        choice, args = args[1], args[2:]
    if not args or choice not in ("auto", "vtk", "meshio", "both"):
        print(__doc__, file=sys.stderr)
        return 2
    try:
        name, read = _readers(choice)
        print(f"reader: {name}")
        for path in args:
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
