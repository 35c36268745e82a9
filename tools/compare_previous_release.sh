#!/usr/bin/env bash
# The speed of this build against a previous one, measured back to back in one command (the
# machine's speed varies during the day, so only ratios of interleaved runs mean anything):
#   * the README's quick-start run (scenarios/target-pattern-rest.toml, 114k nodes, 15,000
#     steps), wall seconds from summary.json;
#   * `mefsim bench --coupled` (each stage of a coupled update of the stretched target
#     pattern), the EP step and the whole update in ms.
# Each binary runs `rounds` times, alternating; the minimum of each is compared.
# Usage: tools/compare_previous_release.sh [base_rev=a40aac8] [rounds=3]
#   base_rev: the git revision to compare against (default: the last commit before the
#   simulation driver redesign). It is built in a worktree under $MEFSIM_COMPARE_DIR (default
#   ${TMPDIR:-/tmp}/mefsim-compare; minutes), outside the repository: inside it, cargo would
#   take the base for a stray member of this workspace.
set -euo pipefail
cd "$(dirname "$0")/.."
base=${1:-a40aac8}
rounds=${2:-3}
root=$(pwd)
work=${MEFSIM_COMPARE_DIR:-${TMPDIR:-/tmp}/mefsim-compare}
mkdir -p "$work"
if [ ! -x "$work/base-$base/target/release/mefsim" ]; then
  rm -rf "$work/base-$base"
  git worktree prune
  git worktree add --detach "$work/base-$base" "$base" >/dev/null
  (cd "$work/base-$base" && cargo build --release -q --bin mefsim)
fi
cargo build --release -q --bin mefsim
new=$root/target/release/mefsim
old=$work/base-$base/target/release/mefsim
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# Both binaries do the same work, the paper's scheme at dt = 0.01 on the isotropic mesh with a
# factorisation per Newton iteration (a base revision may not know SBDF2, CNAB or the keys below),
# so that the ratio is the build's speed: the quick start from a copy with that [time], the
# coupled bench of the new build with the overrides that give its bundled scenario that work.
quick_start=$out/quick-start.toml
sed -e '/^scheme = "\(sbdf2\|cnab\)"$/d' -e 's/^dt = 0.0\(25\|2\)$/dt = 0.01/' scenarios/target-pattern-rest.toml >"$quick_start"
grep -q '^dt = 0.01$' "$quick_start" || { echo "the quick start's [time] is not as expected" >&2; exit 1; }
paper=(--set 'time.scheme="semi-implicit"' --set time.dt=0.01)
run_quick_start() { # binary label round
  "$1" run "$quick_start" --out "$out/$2-$3" -q --force >/dev/null 2>&1
  python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['wall_seconds'])" "$out/$2-$3/summary.json"
}
run_coupled() { # binary [overrides of the new build's bundled scenario]
  local binary=$1
  shift
  "$binary" bench --coupled --json "$out/coupled.json" "$@" >/dev/null 2>&1
  python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(r['ep_step_ms'], r['update_ms'])" "$out/coupled.json"
}
declare -a qs_new qs_old ep_new ep_old up_new up_old
for k in $(seq 1 "$rounds"); do
  qs_old+=("$(run_quick_start "$old" old "$k")")
  qs_new+=("$(run_quick_start "$new" new "$k")")
  read -r e u < <(run_coupled "$old"); ep_old+=("$e"); up_old+=("$u")
  read -r e u < <(run_coupled "$new" "${paper[@]}" --set mesh.align_to_diffusion=false \
    --set mechanics.reuse_factorization=false); ep_new+=("$e"); up_new+=("$u")
  echo "round $k: quick start ${qs_old[-1]} s (base) / ${qs_new[-1]} s (this); coupled EP step ${ep_old[-1]} / ${ep_new[-1]} ms, update ${up_old[-1]} / ${up_new[-1]} ms"
done
python3 - "$base" "${qs_old[*]}" "${qs_new[*]}" "${ep_old[*]}" "${ep_new[*]}" "${up_old[*]}" "${up_new[*]}" <<'PY'
import sys
base = sys.argv[1]
vals = [list(map(float, a.split())) for a in sys.argv[2:]]
names = ["quick-start wall (s)", "bench --coupled EP step (ms)", "bench --coupled update (ms)"]
for name, old, new in zip(names, vals[0::2], vals[1::2]):
    print(f"{name:32s} base {base}: {min(old):9.3f}   this: {min(new):9.3f}   this / base = {min(new) / min(old):.3f}")
PY
