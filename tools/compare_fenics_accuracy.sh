#!/usr/bin/env bash
# mefsim vs FEniCS at equal accuracy: the bundled target pattern (scenarios/target-pattern-rest.toml)
# to t_end, conduction velocities CV_x (X0 -> X1) and CV_y (Y0 -> Y1) from both codes on a
# sequence of meshes, each against mefsim's finest run (same dt, so the time error, the same
# O(dt) splitting error in both codes, cancels and what is left is the spatial error).
#
# Usage: tools/compare_fenics_accuracy.sh [t_end=60] ["fenics cells per side"="250 500"] ["mefsim h"="1.35 1 0.5"]
# The last mefsim h is the reference. Prints one row per run: code, mesh, nodes, ms/step, CV_x,
# CV_y and their relative differences from the reference. Then time per step at equal accuracy
# comes from `mefsim bench` and tools/fenics_monodomain.py on the meshes the table points to.
# Env: MEFSIM=path/to/binary (default ./target/release/mefsim), NO_BUILD=1 skips cargo build.
# Needs Debian's python3-dolfin (apt-get install python3-dolfin); never a mefsim dependency.
set -euo pipefail
cd "$(dirname "$0")/.."
t_end=${1:-60}
cells=${2:-"250 500"}
sizes=${3:-"1.35 1 0.5"}
mefsim=${MEFSIM:-./target/release/mefsim}
[[ -n "${NO_BUILD:-}" ]] || cargo build --release -q
out=$(mktemp -d)
rows=()
for h in $sizes; do
  start=$(date +%s.%N)
  "$mefsim" run scenarios/target-pattern-rest.toml --out "$out/h$h" --set time.t_end="$t_end" \
    --set mesh.h="$h" --set output.vtu_every="$t_end" --set output.png_every="$t_end" \
    --set 'time.scheme="semi-implicit"' --set time.dt=0.01 >/dev/null
  rows+=("$(python3 - "$out/h$h/summary.json" "$h" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
cv = s["conduction_velocity"]
print(json.dumps({"code": "mefsim", "mesh": f"unstructured h = {sys.argv[2]}",
                  "nodes": s["mesh"]["nodes"], "ms_per_step": 1e3 * s["timings"]["solve"] / s["time"]["steps"]
                  + 1e3 * s["timings"]["reaction"] / s["time"]["steps"],
                  "cv_x": cv["x"], "cv_y": cv["y"]}))
PY
)")
done
for n in $cells; do
  rows+=("$(/usr/bin/python3 tools/fenics_target_cv.py "$n" "$t_end" 0.01 | python3 -c '
import json, sys
r = json.loads(sys.stdin.read()); n = sys.argv[1]
print(json.dumps({"code": "FEniCS", "mesh": f"structured {n} x {n}", "nodes": r["vertices"],
                  "ms_per_step": r["ms_per_step"], "cv_x": r["cv_x"], "cv_y": r["cv_y"]}))' "$n")")
done
printf '%s\n' "${rows[@]}" > "$out/rows.jsonl"
python3 - "$out/rows.jsonl" <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1]) if l.strip()]
ref = [r for r in rows if r["code"] == "mefsim"][-1]
print("reference: %s (%d nodes): CV_x %.5f, CV_y %.5f" % (ref["mesh"], ref["nodes"], ref["cv_x"], ref["cv_y"]))
print("%-8s %-26s %8s %8s %8s %8s %8s %8s" % ("code", "mesh", "nodes", "ms/step", "CV_x", "CV_y", "dCV_x %", "dCV_y %"))
for r in rows:
    dx = 100 * (r["cv_x"] / ref["cv_x"] - 1)
    dy = 100 * (r["cv_y"] / ref["cv_y"] - 1)
    print("%-8s %-26s %8d %8.2f %8.5f %8.5f %+8.3f %+8.3f"
          % (r["code"], r["mesh"], r["nodes"], r["ms_per_step"], r["cv_x"], r["cv_y"], dx, dy))
PY
rm -rf "$out"
