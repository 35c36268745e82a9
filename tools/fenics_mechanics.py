#!/usr/bin/env python3
"""Baseline and cross-check for mefsim's mechanics: the 20% uniaxial stretch in FEniCS (dolfin 2019).

Problem (scenarios/uniaxial-stretch.toml): 2D, quasi-static, total Lagrangian, exactly
incompressible Mooney-Rivlin, W = c1 (tr C - 2) + c2 (tr C^-1 - 2), c1 = 6, c2 = 2, on the
reference square (0, 250)^2, Taylor-Hood P2 displacement / P1 pressure. Mixed weak form

    int P : grad v dX - int q (J - 1) dX = 0   for all (v, q),
    P = 2 c1 F + 2 c2 (F / J^2 - |F|^2 cof F / J^3) - p cof F,   cof F = J F^-T

(the 2D form of P = 2 c1 F - 2 c2 F^-T C^-1 - p J F^-T, using tr C^-1 = |F|^2 / J^2 in 2D),
Jacobian by UFL's `derivative`. Cauchy stress sigma = 2 c1 b - 2 c2 b^-1 - p I.
BCs: left edge u_x = 0, right edge u_x = 50 (20% of Lx), top/bottom traction free, the point
(0, 125) pinned in both components (pointwise DirichletBC; N must be even so that y = 125 is a
mesh vertex). Initial guess u = 0, p = 2 (c1 - c2) = 8 (the stress-free reference state).

The full load is applied in one step and solved by one run of dolfin's Newton solver
(NonlinearVariationalSolver, MUMPS, relative tolerance 1e-9, absolute 1e-10). dolfin does not
write the boundary values into the initial guess: the first Newton correction carries the BC gap
(g - u on the constrained dofs), i.e. the first step is the linearised response to the full
boundary data ("linearised lifting"), as in mefsim. An optional second argument splits the load
into that many equal increments (default 1). Quadrature: degree 4 (FIAT's 6-point rule, the
same degree as mefsim's Dunavant rule) on residual and Jacobian; a third argument changes it, 0
means UFL's automatic estimate, which for the rational integrand (J^-2, J^-3) picks 144 points
per cell: the same answer here, with assembly ~7x slower (N = 50) and a longer cold JIT.
Linear solves: Debian's MUMPS 5.5 has neither METIS nor SCOTCH, so PETSc's automatic choice
(ICNTL(7) = 7) orders with PORD; the analysis is done once per solve() and each Newton iteration
refactorises. MUMPS options pass through PETSC_OPTIONS, e.g. "-mat_mumps_icntl_4 2" (MUMPS'
own statistics, written to stdout: they break the one-JSON-object output) or
"-mat_mumps_icntl_7 0" (AMD: 16% more fill than PORD and slower at N = 100).

The exact solution is homogeneous, F = diag(1.2, 1/1.2), u = (0.2 X, (1/1.2 - 1)(Y - 125)),
p = 2 c1 / 1.44 - 2 c2 1.44 = 2.57333..., sigma11 = 2 (c1 + c2)(1.2^2 - 1.2^-2) = 11.928888...,
sigma22 = sigma12 = 0; it is piecewise linear, so Taylor-Hood reproduces it to solver tolerance.

Usage:  /usr/bin/python3 tools/fenics_mechanics.py [N=250] [load_steps=1] [quadrature_degree=4]
        (N cells per side, structured RectangleMesh with 'right' diagonals, 2 N^2 triangles,
        (N+1)^2 vertices, 2 (2N+1)^2 + (N+1)^2 dofs: N = 250 gives 63,001 vertices and 565,003
        dofs; mefsim's benchmark uses 249 cells = 62,500 vertices, which has no vertex at y = 125.)
        For a cold-cache JIT measurement: DIJITSO_CACHE_DIR=$(mktemp -d) /usr/bin/python3 ...
Install: apt-get install python3-dolfin (never a runtime dependency of mefsim). Written against
dolfin 2019.2.0.dev0 (Debian), PETSc with MUMPS.

Prints one JSON object on stdout:
  vertices, cells, dofs      mesh vertices, triangles, total mixed dofs (u and p)
  newton_iterations          Newton iterations summed over the load steps (converged: bool)
  setup_s                    mesh + function space + forms + BCs + solver object (JIT excluded)
  jit_s                      warm-up: the same forms built and solved on a 2 x 2 mesh first, so
                             that FFC/dijitso compilation (or loading from the dijitso disk
                             cache, ~/.cache/dijitso, on any run after the first) lands here
  solve_s                    NonlinearVariationalSolver.solve() over all load steps (assembly,
                             BCs, MUMPS factorisations and solves of every Newton iteration)
  assembly_s, lu_s           parts of solve_s from dolfin's timers: "Assemble system" (residual
                             and Jacobian with BCs, SystemAssembler) and "LU solver" (MUMPS
                             through PETSc KSP preonly/LU: factorisation and solve of every
                             iteration, plus the analysis wherever PETSc redoes it)
  sigma11/22/12_center       Cauchy stress at the reference point (150, 125): grad u is projected
                             cell by cell (LocalSolver, exact: grad of P2 is DG1) onto tensor DG1,
                             evaluated with p at the point, and sigma is formed there in numpy.
                             (150, 125) is a vertex when N is a multiple of 10 (N = 50, 250),
                             so the value comes from one of the adjacent cells; the field is
                             homogeneous, so any of them is exact to solver tolerance.
  p_center                   pressure at (150, 125)
  u_right_mid                [u_x, u_y] at (250, 125); exact [50, 0]
  extras: exact values, max nodal error of u and p against the exact homogeneous solution,
  load_steps, dolfin version.
"""
import json
import sys
import time

import dolfin as df
import numpy as np

C1, C2 = 6.0, 2.0
L = 250.0
STRETCH = 0.2
Y_PIN = 125.0
QDEG = int(sys.argv[3]) if len(sys.argv) > 3 else 4

df.set_log_level(df.LogLevel.WARNING)
df.parameters["form_compiler"]["optimize"] = True
df.parameters["form_compiler"]["cpp_optimize"] = True


def build(n):
    """Mesh, Taylor-Hood space, residual, Jacobian, BCs and the solver for an n x n mesh."""
    mesh = df.RectangleMesh(df.Point(0.0, 0.0), df.Point(L, L), n, n)
    el_u = df.VectorElement("P", mesh.ufl_cell(), 2)
    el_p = df.FiniteElement("P", mesh.ufl_cell(), 1)
    W = df.FunctionSpace(mesh, df.MixedElement([el_u, el_p]))

    w = df.Function(W)
    u, p = df.split(w)
    v, q = df.TestFunctions(W)
    c1, c2 = df.Constant(C1), df.Constant(C2)

    F = df.Identity(2) + df.grad(u)
    J = df.det(F)
    cof = df.as_matrix([[F[1, 1], -F[1, 0]], [-F[0, 1], F[0, 0]]])  # J F^-T in 2D
    P = 2 * c1 * F + 2 * c2 * (F / J**2 - df.inner(F, F) * cof / J**3) - p * cof
    dx = df.dx(metadata={"quadrature_degree": QDEG}) if QDEG > 0 else df.dx
    R = df.inner(P, df.grad(v)) * dx - q * (J - 1) * dx
    Jac = df.derivative(R, w, df.TrialFunction(W))

    ux_right = df.Constant(0.0)
    bcs = [
        df.DirichletBC(W.sub(0).sub(0), df.Constant(0.0), "near(x[0], 0.0, 1e-8)"),
        df.DirichletBC(W.sub(0).sub(0), ux_right, f"near(x[0], {L}, 1e-8)"),
        df.DirichletBC(W.sub(0), df.Constant((0.0, 0.0)),
                       f"near(x[0], 0.0, 1e-8) && near(x[1], {Y_PIN}, 1e-8)",
                       method="pointwise"),
    ]

    # Initial guess: u = 0, p = 2 (c1 - c2) (stress-free reference).
    p_dofs = W.sub(1).dofmap().dofs()
    x0 = w.vector().get_local()
    x0[p_dofs] = 2.0 * (C1 - C2)
    w.vector().set_local(x0)
    w.vector().apply("insert")

    problem = df.NonlinearVariationalProblem(R, w, bcs, Jac)
    solver = df.NonlinearVariationalSolver(problem)
    prm = solver.parameters["newton_solver"]
    prm["linear_solver"] = "mumps"
    prm["relative_tolerance"] = 1e-9
    prm["absolute_tolerance"] = 1e-10
    prm["maximum_iterations"] = 50
    prm["error_on_nonconvergence"] = False
    prm["report"] = False
    return mesh, W, w, ux_right, solver


def solve(ux_right, solver, steps):
    its, ok = 0, True
    for k in range(1, steps + 1):
        ux_right.assign(STRETCH * L * k / steps)
        n_it, conv = solver.solve()
        its += n_it
        ok = ok and bool(conv)
    return its, ok


def stresses(mesh, w, point):
    """Cauchy stress and pressure at `point` (see the header)."""
    u, p = w.split(deepcopy=True)
    T = df.TensorFunctionSpace(mesh, "DG", 1)
    G = df.Function(T)
    df.LocalSolver(df.inner(df.TrialFunction(T), df.TestFunction(T)) * df.dx,
                   df.inner(df.grad(u), df.TestFunction(T)) * df.dx).solve_local_rhs(G)
    pt = df.Point(*point)
    F = np.eye(2) + G(pt).reshape(2, 2)
    pc = p(pt)
    b = F @ F.T
    sigma = 2 * C1 * b - 2 * C2 * np.linalg.inv(b) - pc * np.eye(2)
    return sigma, pc, u, p


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 250
    steps = int(sys.argv[2]) if len(sys.argv) > 2 else 1
    if n % 2:
        sys.exit(f"N = {n}: needs an even number of cells so that (0, {Y_PIN}) is a vertex")

    t = time.perf_counter()
    m2, _, w2, ux2, s2 = build(2)
    solve(ux2, s2, 1)
    stresses(m2, w2, (150.0, 125.0))
    jit_s = time.perf_counter() - t

    t = time.perf_counter()
    mesh, W, w, ux_right, solver = build(n)
    setup_s = time.perf_counter() - t

    df.timings(df.TimingClear.clear, [df.TimingType.wall])
    t = time.perf_counter()
    its, converged = solve(ux_right, solver, steps)
    solve_s = time.perf_counter() - t
    assembly_s = df.timing("Assemble system", df.TimingClear.keep)[1]
    lu_s = df.timing("LU solver", df.TimingClear.keep)[1]

    sigma, pc, u, p = stresses(mesh, w, (150.0, 125.0))
    lam = 1.0 + STRETCH
    s11_exact = 2 * (C1 + C2) * (lam**2 - lam**-2)
    p_exact = 2 * C1 / lam**2 - 2 * C2 * lam**2

    # Nodal errors against the exact homogeneous solution.
    Vu = u.function_space()
    xu = Vu.tabulate_dof_coordinates()
    uu = u.vector().get_local()
    ex = np.empty_like(uu)
    for i in range(2):
        d = np.asarray(Vu.sub(i).dofmap().dofs()) - Vu.dofmap().ownership_range()[0]
        ex[d] = STRETCH * xu[d, 0] if i == 0 else (1.0 / lam - 1.0) * (xu[d, 1] - Y_PIN)
    u_err = float(np.max(np.abs(uu - ex)))
    p_err = float(np.max(np.abs(p.vector().get_local() - p_exact)))
    ur = u(df.Point(L, Y_PIN))

    print(json.dumps({
        "vertices": mesh.num_vertices(),
        "cells": mesh.num_cells(),
        "dofs": W.dim(),
        "newton_iterations": its,
        "converged": converged,
        "load_steps": steps,
        "quadrature_degree": QDEG,
        "setup_s": setup_s,
        "jit_s": jit_s,
        "solve_s": solve_s,
        "assembly_s": assembly_s,
        "lu_s": lu_s,
        "sigma11_center": float(sigma[0, 0]),
        "sigma22_center": float(sigma[1, 1]),
        "sigma12_center": float(sigma[0, 1]),
        "p_center": float(pc),
        "u_right_mid": [float(ur[0]), float(ur[1])],
        "sigma11_exact": s11_exact,
        "p_exact": p_exact,
        "u_max_err": u_err,
        "p_max_err": p_err,
        "dolfin": df.__version__,
    }))


if __name__ == "__main__":
    main()
