#!/usr/bin/env python3
"""Accuracy baseline for the FEniCS comparison: scenarios/target-pattern-rest.toml in FEniCS.

The same problem and scheme as mefsim's bundled target pattern: Table-1 Aliev-Panfilov kinetics,
V = 1 on the disc |x - (125, 125)| <= 5, r = 0.4 at t = 0, D = I, and the paper's semi-implicit
step (M + dt K) V^{n+1} = M (V^n + dt I_ion(V^n, r^n)), r explicit, with P1 and the consistent
mass on a structured (n x n cells, 'right' diagonals) mesh of (0, 250)^2, PETSc LU factorised
once. Records the activation times (first upward crossing of V = 0.5, linear in time) at the
scenario's probes X0 (150, 125), X1 (200, 125), Y0 (125, 150), Y1 (125, 200) and prints one JSON
line: vertices, steps, ms_per_step, activation times, cv_x = 50 / (t_X1 - t_X0), cv_y likewise.

Usage: python3 tools/fenics_target_cv.py [n=250] [t_end=60] [dt=0.01]
Install: apt-get install python3-dolfin  (never a runtime dependency of mefsim).
"""
import json
import sys
import time

import dolfin as df
import numpy as np

from fenics_monodomain import build, reaction

n = int(sys.argv[1]) if len(sys.argv) > 1 else 250
t_end = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
dt = float(sys.argv[3]) if len(sys.argv) > 3 else 0.01
probes = {"X0": (150.0, 125.0), "X1": (200.0, 125.0), "Y0": (125.0, 150.0), "Y1": (125.0, 200.0)}

mesh, space, mass, solver = build(n, dt)
x = space.tabulate_dof_coordinates()
v = df.Function(space)
vv = np.where(np.hypot(x[:, 0] - 125.0, x[:, 1] - 125.0) <= 5.0, 1.0, 0.0)
rr = np.full_like(vv, 0.4)
v.vector().set_local(vv)
rhs = df.Vector(v.vector())
vstar = df.Vector(v.vector())
points = {name: df.Point(*p) for name, p in probes.items()}
previous = {name: v(p) for name, p in points.items()}
activation = {name: None for name in probes}

steps = int(round(t_end / dt))
t0 = time.perf_counter()
for step in range(steps):
    vs, rr = reaction(v.vector().get_local(), rr, dt)
    vstar.set_local(vs)
    mass.mult(vstar, rhs)
    solver.solve(v.vector(), rhs)
    for name, p in points.items():
        now = v(p)
        if activation[name] is None and previous[name] < 0.5 <= now:
            theta = (0.5 - previous[name]) / (now - previous[name])
            activation[name] = (step + theta) * dt
        previous[name] = now
elapsed = time.perf_counter() - t0


def cv(first, second):
    ta, tb = activation[first], activation[second]
    return None if ta is None or tb is None else 50.0 / (tb - ta)


print(json.dumps({
    "vertices": mesh.num_vertices(),
    "steps": steps,
    "ms_per_step": 1e3 * elapsed / steps,
    "activation_time": activation,
    "cv_x": cv("X0", "X1"),
    "cv_y": cv("Y0", "Y1"),
}))
