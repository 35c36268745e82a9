#!/usr/bin/env python3
"""Baseline for `mefsim bench`: the same semi-implicit step in FEniCS (dolfin 2019).

(M + dt K) V^{n+1} = M (V^n + dt I_ion(V^n, r^n)),  r^{n+1} = r^n + dt f(V^n, r^n)
with Table-1 Aliev-Panfilov kinetics, P1 on a structured (n x n cells, 'right' diagonals)
mesh of (0, 250)^2, consistent mass, PETSc LU factorised once and reused (PETSc's own LU:
the fastest of petsc, umfpack, mumps and superlu measured here, 22.8 vs 30.1, 38.4, 39.7 ms).

Usage: python3 tools/fenics_monodomain.py [n=250] [steps=200] [dt=0.01]
Prints one JSON line: vertices, ms_per_step, solve_ms, reaction_ms.
`build` and `reaction` are shared with tools/fenics_target_cv.py.
Install: apt-get install python3-dolfin  (never a runtime dependency of mefsim).
"""
import json
import sys
import time

import dolfin as df
import numpy as np

K, A_, B, EPS, MU1, MU2 = 8.0, 0.1, 0.15, 0.001, 0.12, 0.3


def build(n, dt):
    """Mesh, P1 space, consistent mass M and the LU solver of M + dt K on (0, 250)^2."""
    df.set_log_level(df.LogLevel.WARNING)
    mesh = df.RectangleMesh(df.Point(0.0, 0.0), df.Point(250.0, 250.0), n, n)
    space = df.FunctionSpace(mesh, "P", 1)
    u, w = df.TrialFunction(space), df.TestFunction(space)
    system = df.assemble(u * w * df.dx + dt * df.inner(df.grad(u), df.grad(w)) * df.dx)
    mass = df.assemble(u * w * df.dx)
    solver = df.PETScLUSolver(df.as_backend_type(system), "petsc")
    return mesh, space, mass, solver


def reaction(vv, rr, dt):
    """V* = V + dt I_ion(V, r) and r + dt f(V, r) (Table 1, explicit)."""
    vs = vv + dt * (-K * vv * (vv - A_) * (vv - 1.0) - rr * vv)
    rr = rr + dt * (EPS + MU1 * rr / (MU2 + vv)) * (-rr - K * vv * (vv - B - 1.0))
    return vs, rr


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 250
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    dt = float(sys.argv[3]) if len(sys.argv) > 3 else 0.01
    mesh, space, mass, solver = build(n, dt)
    x = space.tabulate_dof_coordinates()
    v = df.Function(space)
    vv = np.where(np.hypot(x[:, 0] - 125.0, x[:, 1] - 125.0) <= 10.0, 1.0, 0.0)
    rr = np.zeros_like(vv)
    v.vector().set_local(vv)
    rhs = df.Vector(v.vector())
    vstar = df.Vector(v.vector())
    t_react = t_solve = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        s = time.perf_counter()
        vs, rr = reaction(v.vector().get_local(), rr, dt)
        vstar.set_local(vs)
        s2 = time.perf_counter()
        mass.mult(vstar, rhs)
        solver.solve(v.vector(), rhs)
        t_solve += time.perf_counter() - s2
        t_react += s2 - s
    elapsed = time.perf_counter() - t0
    print(json.dumps({
        "vertices": mesh.num_vertices(),
        "steps": steps,
        "ms_per_step": 1e3 * elapsed / steps,
        "solve_ms": 1e3 * t_solve / steps,
        "reaction_ms": 1e3 * t_react / steps,
    }))


if __name__ == "__main__":
    main()
