#!/usr/bin/env python3
"""Distance between the spiral-tip trajectories of two runs (their tips.csv files).

Each tip of RUN found by METHOD at a time t in [FROM, TO] is matched to the nearest tip of the
reference found by the same method at the same t (reference coordinates x, y); the script
prints the number of matched tips, the mean and the largest distance, and the samples at which
either run has no tip (those samples are listed, not scored). The matching is one-way, RUN's
tips to REFERENCE's, so swapping the two folders may change the numbers. It also prints the
activation times at the probes of both runs (summary.json) with their relative difference, and
the largest difference of the probes' potentials (probes.csv) over the samples both runs wrote.

    python3 tools/compare_tips.py REFERENCE_DIR RUN_DIR [--from 400] [--to 430] [--method isolines]
"""
import argparse
import csv
import json
import math
import os
from collections import defaultdict


def tips(folder, method, t_from, t_to):
    by_time = defaultdict(list)
    with open(os.path.join(folder, "tips.csv"), newline="") as f:
        for row in csv.DictReader(f):
            t = float(row["t"])
            if row["method"] == method and t_from - 1e-9 <= t <= t_to + 1e-9:
                by_time[round(t, 6)].append((float(row["x"]), float(row["y"])))
    return by_time


def activation(folder):
    with open(os.path.join(folder, "summary.json")) as f:
        probes = json.load(f).get("probes") or {}
    return {name: p.get("activation_time") for name, p in probes.items()}


def potentials(folder):
    """The probes' V series of probes.csv: {time: {probe: V}}."""
    series = {}
    with open(os.path.join(folder, "probes.csv"), newline="") as f:
        for row in csv.DictReader(f):
            series[round(float(row["t"]), 6)] = {
                k[:-2]: float(v) for k, v in row.items() if k.endswith("_V")
            }
    return series


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference")
    ap.add_argument("run")
    ap.add_argument("--from", dest="t_from", type=float, default=400.0)
    ap.add_argument("--to", dest="t_to", type=float, default=430.0)
    ap.add_argument("--method", default="isolines", help="isolines or gradient-max")
    a = ap.parse_args()
    ref = tips(a.reference, a.method, a.t_from, a.t_to)
    run = tips(a.run, a.method, a.t_from, a.t_to)
    distances, unmatched = [], []
    for t in sorted(set(ref) | set(run)):
        if not ref.get(t) or not run.get(t):
            unmatched.append(t)
            continue
        for x, y in run[t]:
            distances.append(min(math.hypot(x - xr, y - yr) for xr, yr in ref[t]))
    if distances:
        mean = sum(distances) / len(distances)
        print(f"{a.method} tips over [{a.t_from:g}, {a.t_to:g}]: {len(distances)} matched, "
              f"mean {mean:.3f}, max {max(distances):.3f}")
    else:
        print(f"{a.method} tips over [{a.t_from:g}, {a.t_to:g}]: none matched")
    if unmatched:
        times = ", ".join(f"{t:g}" for t in unmatched)
        print(f"  samples without a tip in one of the runs: {times}")
    ra, rb = activation(a.reference), activation(a.run)
    for name in ra:
        ta, tb = ra.get(name), rb.get(name)
        if ta is None or tb is None:
            print(f"  activation at {name}: {ta} / {tb}")
        else:
            relative = f" ({100 * (tb - ta) / ta:+.3f} %)" if ta else ""
            print(f"  activation at {name}: {ta:.4f} / {tb:.4f}{relative}")
    va, vb = potentials(a.reference), potentials(a.run)
    pairs = [(abs(va[t][k] - vb[t][k]), t, k) for t in va if t in vb for k in va[t] if k in vb[t]]
    common = {t for _, t, _ in pairs}
    if pairs:
        worst = max(pairs)
        print(f"  probe V: largest difference {worst[0]:.3g} (at t = {worst[1]:g}, {worst[2]}) "
              f"over {len(common)} common samples")


if __name__ == "__main__":
    main()
