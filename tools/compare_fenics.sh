#!/usr/bin/env bash
# mefsim vs FEniCS (dolfin 2019, PETSc LU) for the same semi-implicit EP step, run back to back in
# one command so that the ratio is measured on the same machine state.
# Usage: tools/compare_fenics.sh [steps=200] [fenics_cells=250] [mefsim_nodes=62500]
#   250 cells per side: 63,001 vertices, the size of mefsim's 62,500-node mesh (same-size ratio).
#   500 cells (251,001 vertices) against mefsim's 62,500 nodes is the equal-accuracy ratio:
#   tools/compare_fenics_accuracy.sh measured FEniCS's CV error there (+1.37 %) still above
#   mefsim's on 62,781 nodes (-0.60 %, -0.77 %); see docs/performance.md.
# Needs Debian's python3-dolfin (apt-get install python3-dolfin).
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-200}
cells=${2:-250}
nodes=${3:-62500}
cargo build --release -q
fen=$(/usr/bin/python3 tools/fenics_monodomain.py "$cells" "$steps" 0.01)
mef=$(./target/release/mefsim bench --nodes "$nodes" --steps "$steps" --json /dev/stdout | sed -n '/^\[/,$p')
python3 - "$fen" "$mef" <<'PY'
import json, sys
fen = json.loads(sys.argv[1]); mef = json.loads(sys.argv[2])
print(f"FEniCS  {fen['vertices']} vertices: {fen['ms_per_step']:.3f} ms/step (solve {fen['solve_ms']:.3f}, reaction {fen['reaction_ms']:.3f})")
for r in mef:
    label = r['solver'] + ('' if r.get('precision') is None else '-' + {'single': 'f32', 'double': 'f64'}[r['precision']])
    print(f"mefsim  {r['nodes']} nodes, {label:8s} {r['mass']}: {r['ms_per_step']:.3f} ms/step "
          f"-> FEniCS / mefsim = {fen['ms_per_step'] / r['ms_per_step']:.2f}")
PY
