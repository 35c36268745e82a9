#!/usr/bin/env bash
# mefsim vs FEniCS (dolfin 2019, PETSc + MUMPS) for the same mechanics solve: the 20% uniaxial
# stretch of scenarios/uniaxial-stretch.toml (incompressible Mooney-Rivlin, Taylor-Hood P2/P1,
# full load in one Newton solve), run back to back in one command so that the ratio is measured
# on the same machine state.
#
# Usage: tools/compare_fenics_mechanics.sh [N=250]
#   N: cells per side of both structured meshes (even, so that FEniCS's pin (0, 125) is a vertex;
#   mefsim's bench pins (0, 0)); 250 -> 63,001 vertices, 565,003 dofs for both.
# Prints both JSON objects, then FEniCS solve_s / mefsim total_s (Newton solve, JIT and setup
# excluded on the FEniCS side) and the same per Newton iteration.
# Env: MEFSIM=path/to/binary (default ./target/release/mefsim), NO_BUILD=1 skips cargo build.
# Needs Debian's python3-dolfin (apt-get install python3-dolfin); never a mefsim dependency.
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-250}
mefsim=${MEFSIM:-./target/release/mefsim}
[[ -n "${NO_BUILD:-}" ]] || cargo build --release -q
fen=$(/usr/bin/python3 tools/fenics_mechanics.py "$n")
mef=$("$mefsim" bench --mechanics --side "$n" --json /dev/stdout)
python3 - "$fen" "$mef" <<'PY'
import json, sys

def last_object(text, key):
    """The last JSON object in `text` holding `key` (mefsim may print a table before it; a JSON
    array of such objects counts too, its last element taken)."""
    dec, found = json.JSONDecoder(), None
    for i, c in enumerate(text):
        if c not in "{[" or (i and text[i - 1] not in "\n"):
            continue
        try:
            obj, _ = dec.raw_decode(text, i)
        except ValueError:
            continue
        if isinstance(obj, list):
            obj = next((o for o in reversed(obj) if isinstance(o, dict) and key in o), None)
        if isinstance(obj, dict) and key in obj:
            found = obj
    if found is None:
        sys.exit(f"no JSON object with key {key!r} in:\n{text}")
    return found

fen = last_object(sys.argv[1], "solve_s")
mef = last_object(sys.argv[2], "total_s")
print("FEniCS:", json.dumps(fen))
print("mefsim:", json.dumps(mef))
g = lambda d, k: d.get(k, float("nan"))
print(f"FEniCS  {fen['vertices']} vertices, {fen['dofs']} dofs: {fen['newton_iterations']} Newton iterations, "
      f"solve {fen['solve_s']:.3f} s (assembly {g(fen, 'assembly_s'):.3f}, LU {g(fen, 'lu_s'):.3f}); "
      f"setup {fen['setup_s']:.3f} s, JIT {fen['jit_s']:.3f} s; sigma11 {fen['sigma11_center']:.9f}")
print(f"mefsim  {mef['vertices']} vertices, {mef['dofs']} dofs: {mef['newton_iterations']} Newton iterations, "
      f"total {mef['total_s']:.3f} s (assembly {g(mef, 'assembly_s'):.3f}, symbolic {g(mef, 'symbolic_s'):.3f}, "
      f"factorization {g(mef, 'factorization_s'):.3f}, refactorization {g(mef, 'refactorization_s'):.3f}, "
      f"solve {g(mef, 'solve_s'):.3f})")
print(f"FEniCS solve_s / mefsim total_s = {fen['solve_s'] / mef['total_s']:.2f}")
fi, mi = fen["newton_iterations"], mef["newton_iterations"]
if fi and mi:
    print(f"per Newton iteration: {fen['solve_s'] / fi:.3f} s / {mef['total_s'] / mi:.3f} s = "
          f"{(fen['solve_s'] / fi) / (mef['total_s'] / mi):.2f}")
PY
