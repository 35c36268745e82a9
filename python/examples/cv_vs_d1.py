"""Conduction-velocity ratio against D1 on the 20 % stretched slab, from Python.

A small scan of the stress-assisted diffusion law d(sigma) = D0 (I + D1 sigma + D2 sigma sigma)
(paper eq. 2.5) on scenarios/target-pattern-stretched.toml, coarsened so that the whole scan
takes seconds: for each (D1, D2) the target pattern's CV along the stretch (x) over the CV
across it (y), measured between the scenario's probe pairs, against the planar-front ratio
sqrt(d_xx / d_yy) that `mefsim.ellipticity` predicts from the mean Cauchy stress of the run.
The second panel is V at t = 60 on the deformed body (displacement from the same run).

    python python/examples/cv_vs_d1.py [--out DIR]      # writes DIR/cv_vs_d1.png and .csv

The coarse mesh (h = 5, mechanics h = 25, dt = 0.05) makes the measured ratios a few per cent
off the converged ones (docs/coupling.md has the refinement study); the trend is the point.
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import mefsim  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
COARSE = {
    "mesh.h": 5.0,
    "mechanics.mesh_h": 25.0,
    "time.dt": 0.05,
    # Long enough for the slowest front (D1 = 0, D2 < 0: CV 0.72 along x) to pass the outer
    # probes, and a stimulus of two coarse elements' radius, which every front survives.
    "time.t_end": 220.0,
    "stimulus.0.region.radius": 10.0,
    # The isotropic mesh: at h = 5 the aligned one stretches elements to 8 along y for
    # D2 < 0, and the stimulus disc then holds too few nodes to start a wave.
    "mesh.align_to_diffusion": False,
    "coupling.mechanics_every": 25.0,
    "output.vtu_every": 60.0,
    "output.png_every": 0.0,
    "checkpoint.every": 0.0,
}
D1_VALUES = [0.0, 0.05, 0.1, 0.15]
D2_VALUES = [0.0, -0.005]


def scan(out: Path):
    """Runs every (D1, D2) and returns the rows (d1, d2, measured, predicted) and the
    result of the last run."""
    rows, last = [], None
    for d2 in D2_VALUES:
        for d1 in D1_VALUES:
            s = mefsim.Scenario.from_file(REPO / "scenarios" / "target-pattern-stretched.toml")
            for k, v in {**COARSE, "diffusion.d1": d1, "diffusion.d2": d2}.items():
                s.set(k, v)
            r = mefsim.run(s, out=out / f"d1_{d1}_d2_{d2}", progress=False, force=True)
            sigma = r.cell_fields["cauchy_stress"].mean(axis=0)
            predicted = mefsim.ellipticity(d1, d2, (sigma[0, 0], sigma[1, 1]))["cv_ratio"]
            rows.append((d1, d2, r.summary["conduction_velocity"]["ratio"], predicted))
            last = r
    return rows, last


def snapshot_at(result, t):
    """The mesh, V and displacement of the snapshot at time t."""
    path = next(p for time, p in result.snapshots if time == t)
    mesh, fields, _ = mefsim.read_snapshot(path)
    return mesh, fields["V"], fields["displacement"]


def draw(rows, last, out: Path):
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
    for d2, marker in zip(D2_VALUES, "os"):
        sel = [r for r in rows if r[1] == d2]
        d1 = [r[0] for r in sel]
        ax.plot(d1, [r[2] for r in sel], marker, label=f"measured, D2 = {d2:g}")
        ax.plot(d1, [r[3] for r in sel], "--", color=ax.lines[-1].get_color(),
                label=f"planar prediction, D2 = {d2:g}")
    ax.set_xlabel("D1")
    ax.set_ylabel("CV along / across the stretch")
    ax.legend(frameon=False, fontsize=8)
    ax.set_title("stress-assisted diffusion on the stretched slab")
    mesh, v, u = snapshot_at(last, 60.0)
    deformed = mesh.points + u[:, :2]
    tpc = bx.tripcolor(deformed[:, 0], deformed[:, 1], mesh.triangles, v,
                       shading="gouraud", cmap="viridis", vmin=0.0, vmax=1.0)
    bx.set_aspect("equal")
    bx.set_xlabel("x (deformed)")
    bx.set_ylabel("y (deformed)")
    bx.set_title(f"V at t = 60, D1 = {rows[-1][0]:g}, D2 = {rows[-1][1]:g}")
    fig.colorbar(tpc, ax=bx, label="V")
    fig.savefig(out / "cv_vs_d1.png", dpi=150)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("out/cv_vs_d1"))
    out = p.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    rows, last = scan(out)
    with open(out / "cv_vs_d1.csv", "w") as f:
        f.write("d1,d2,cv_ratio_measured,cv_ratio_predicted\n")
        for r in rows:
            f.write(",".join(repr(x) for x in r) + "\n")
    draw(rows, last, out)
    for r in rows:
        print(f"D1 = {r[0]:5.2f}  D2 = {r[1]:7.3f}  CV ratio {r[2]:.4f} (planar prediction {r[3]:.4f})")
    print(f"figure: {out / 'cv_vs_d1.png'}")


if __name__ == "__main__":
    main()
