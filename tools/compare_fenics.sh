#!/usr/bin/env bash
# mefsim vs FEniCS (dolfin 2019, PETSc LU) for the same semi-implicit EP step on ~63k vertices,
# run back to back in one command so that the ratio is measured on the same machine state.
# Usage: tools/compare_fenics.sh [steps=200]   (needs Debian's python3-dolfin: apt-get install python3-dolfin)
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-200}
cargo build --release -q
fen=$(/usr/bin/python3 tools/fenics_monodomain.py 250 "$steps" 0.01)
mef=$(./target/release/mefsim bench --nodes 62500 --steps "$steps" --json /dev/stdout | sed -n '/^\[/,$p')
python3 - "$fen" "$mef" <<'PY'
import json, sys
fen = json.loads(sys.argv[1]); mef = json.loads(sys.argv[2])
print(f"FEniCS  {fen['vertices']} vertices: {fen['ms_per_step']:.3f} ms/step (solve {fen['solve_ms']:.3f}, reaction {fen['reaction_ms']:.3f})")
for r in mef:
    label = r['solver'] + ('' if r.get('precision') is None else '-' + {'single': 'f32', 'double': 'f64'}[r['precision']])
    print(f"mefsim  {r['nodes']} nodes, {label:8s} {r['mass']}: {r['ms_per_step']:.3f} ms/step "
          f"-> FEniCS / mefsim = {fen['ms_per_step'] / r['ms_per_step']:.2f}")
PY
