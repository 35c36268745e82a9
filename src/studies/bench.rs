//! `mefsim bench`: electrophysiology throughput on the paper's domain.
//!
//! For each requested node count, builds the 250 × 250 unstructured mesh, runs a target pattern
//! for a fixed number of steps with each linear solver, and reports node-steps per second with
//! the time split into reaction, assembly (operator + factorisation, once) and solve. It also
//! measures the machine's streaming bandwidth in the same command (a triad over arrays larger
//! than the caches) and reports the step time as a ratio to the memory-traffic bound: the bytes
//! one step must move (matrix once per CG iteration, the work vectors, the state) divided by that
//! bandwidth.
//!
//! `--mechanics` times one Newton solve of the 20 % stretch ([`run_mechanics_bench`]);
//! `--coupled` times each stage of a coupled mechanics update of an electromechanics scenario
//! against the EP step in the same command ([`run_coupled_bench`]).

use super::StudyError;
use crate::fem::{QuadratureRule, TensorField};
use crate::mesh::{unstructured_rectangle, Mesh};
use crate::physics::{GateScheme, IonicKinetics, IonicModelKind};
use crate::solvers::{
    EpState, LinearSolverKind, MassKind, MonodomainParams, MonodomainStepper, OperatorPrecision,
    TimeScheme, TwoStep,
};
use nalgebra::Matrix2;
use serde::Serialize;
use std::time::Instant;

/// Nodes per unit area of `unstructured_rectangle` at h = 1 (measured: 113,958 nodes on 250²).
const NODES_PER_AREA_AT_H1: f64 = 1.823;

/// One benchmark row.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    /// Mesh nodes.
    pub nodes: usize,
    /// Mesh size parameter used.
    pub h: f64,
    /// Linear solver.
    pub solver: LinearSolverKind,
    /// Storage precision of the CG operator (`None` for Cholesky).
    pub precision: Option<OperatorPrecision>,
    /// Mass matrix.
    pub mass: MassKind,
    /// Time scheme.
    pub scheme: TimeScheme,
    /// Steps timed.
    pub steps: u64,
    /// Wall time per step (ms).
    pub ms_per_step: f64,
    /// Node-steps per second.
    pub node_steps_per_second: f64,
    /// Reaction time per step (ms).
    pub reaction_ms: f64,
    /// Solve time per step (ms).
    pub solve_ms: f64,
    /// One-off assembly + factorisation (ms).
    pub setup_ms: f64,
    /// Mean CG iterations per step.
    pub cg_iterations: f64,
    /// Estimated bytes moved per step.
    pub bytes_per_step: f64,
    /// Step time / (bytes per step / measured bandwidth): 1 = at the memory bound.
    pub ratio_to_memory_bound: f64,
}

/// `cg-f32`, `cg-f64` or `cholesky`: the row's solver and, for CG, its operator precision.
pub fn solver_label(r: &BenchRow) -> &'static str {
    match (r.solver, r.precision) {
        (LinearSolverKind::Cholesky, _) => "cholesky",
        (LinearSolverKind::Cg, Some(OperatorPrecision::Single)) => "cg-f32",
        (LinearSolverKind::Cg, _) => "cg-f64",
    }
}

/// Streaming bandwidth (bytes/s) of a triad a = b + s·c over 3 × 32 MiB, best of 5, using the
/// same thread pool as the solvers.
pub fn triad_bandwidth() -> f64 {
    use rayon::prelude::*;
    let n = 4 << 20;
    let (mut a, b, c) = (vec![0.0f64; n], vec![1.0f64; n], vec![2.0f64; n]);
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        a.par_chunks_mut(1 << 14)
            .zip(b.par_chunks(1 << 14))
            .zip(c.par_chunks(1 << 14))
            .for_each(|((a, b), c)| {
                for i in 0..a.len() {
                    a[i] = b[i] + 0.5 * c[i];
                }
            });
        best = best.min(t.elapsed().as_secs_f64());
    }
    std::hint::black_box(&a);
    (3 * n * 8) as f64 / best
}

/// The EP benchmark: the machine's bandwidth, the rows measured, and the configurations that
/// could not run, with the reason.
#[derive(Debug, Clone)]
pub struct BenchRun {
    /// Triad bandwidth (bytes/s) measured in the same command.
    pub bandwidth: f64,
    /// One row per node count and solver.
    pub rows: Vec<BenchRow>,
    /// Configurations that failed (e.g. a direct factorisation out of memory), and why.
    pub skipped: Vec<String>,
}

/// Runs the benchmark for each node count, solver and scheme; `steps` steps of Δt = `dt`.
///
/// # Errors
/// [`StudyError::Parameter`] for a node count the mesh generator cannot make.
pub fn run_bench(
    node_counts: &[usize],
    steps: u64,
    dt: f64,
    mass: MassKind,
    schemes: &[TimeScheme],
) -> Result<BenchRun, StudyError> {
    let bandwidth = triad_bandwidth();
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    for &target in node_counts {
        let h = (NODES_PER_AREA_AT_H1 * 250.0 * 250.0 / target as f64).sqrt();
        let mesh = unstructured_rectangle(250.0, 250.0, h).map_err(|e| StudyError::Parameter {
            what: "--nodes",
            message: format!("{target} nodes (h = {h:.4}): {e}"),
        })?;
        let d = TensorField::constant(&mesh, QuadratureRule::triangle(1), Matrix2::identity());
        let configs = schemes.iter().flat_map(|&scheme| {
            [
                (
                    scheme,
                    LinearSolverKind::Cg,
                    Some(OperatorPrecision::Double),
                ),
                (
                    scheme,
                    LinearSolverKind::Cg,
                    Some(OperatorPrecision::Single),
                ),
                (scheme, LinearSolverKind::Cholesky, None),
            ]
        });
        for (scheme, solver, precision) in configs {
            let params = MonodomainParams {
                mass,
                solver,
                scheme,
                precision: precision.unwrap_or(OperatorPrecision::Double),
                ..MonodomainParams::with_dt(dt)
            };
            let t0 = Instant::now();
            let mut stepper = match MonodomainStepper::new(&mesh, &d, params) {
                Ok(s) => s,
                Err(e) => {
                    skipped.push(format!("{} nodes, {solver:?}: {e}", mesh.n_nodes()));
                    continue;
                }
            };
            let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
            let mut state = excited_disc(&mesh, &IonicKinetics::default());
            let stim = vec![0.0; mesh.n_nodes()];
            let t = Instant::now();
            for _ in 0..steps {
                if let Err(e) = stepper.step(&mut state, &stim) {
                    skipped.push(format!("{} nodes, {solver:?}: {e}", mesh.n_nodes()));
                    break;
                }
            }
            let secs = t.elapsed().as_secs_f64();
            let tm = stepper.timings();
            let k = tm.steps.max(1) as f64;
            let n = mesh.n_nodes() as f64;
            let nnz = stepper.pattern().nnz() as f64;
            let cg_it = tm.cg_iterations as f64 / k;
            // SBDF2 and CNAB also read and write their history: 3 values per node here (one
            // for each of V, Tₐ and r). CNAB with CG writes W* + Vⁿ and gathers it instead of
            // V*; with Cholesky it forms K Vⁿ (index + K per entry, Vⁿ gathered, K Vⁿ
            // written and read back).
            let history = match (scheme.two_step(), solver) {
                (Some(TwoStep::Sbdf2), _) => 2.0 * 8.0 * 3.0 * n,
                (Some(TwoStep::Cnab), LinearSolverKind::Cg) => 2.0 * 8.0 * 3.0 * n + 8.0 * n,
                (Some(TwoStep::Cnab), _) => 2.0 * 8.0 * 3.0 * n + 12.0 * nnz + 24.0 * n,
                (None, _) => 0.0,
            };
            let bytes = history
                + match solver {
                    LinearSolverKind::Cg => {
                        let b = match precision {
                            Some(OperatorPrecision::Single) => 4.0,
                            _ => 8.0,
                        };
                        // Reaction sweep: reads V, r, Ta, I_stim, three increments and M_L, writes
                        // V*, r, Ta and the first iterate (12 vectors). Right-hand side and initial
                        // residual: index + K + A per entry, V* and x gathered, r and p written,
                        // D⁻¹ read. Per iteration: index + A per entry, p gathered, q written; the
                        // update reads x, r, p, q, D⁻¹ and writes x, r; all but the last iteration
                        // form a new direction (read r, D⁻¹, p, write p). Last: V = V* + d with the
                        // finiteness check (3 vectors).
                        96.0 * n
                            + (4.0 + 2.0 * b) * nnz
                            + (32.0 + b) * n
                            + cg_it * ((4.0 + b) * nnz + (64.0 + b) * n)
                            + (cg_it - 1.0).max(0.0) * (24.0 + b) * n
                            + 24.0 * n
                    }
                    // Two triangular sweeps over L (8 B value + 4 B index per entry).
                    LinearSolverKind::Cholesky => {
                        2.0 * 12.0 * stepper_factor_nnz(&stepper, nnz) + 9.0 * 8.0 * n
                    }
                };
            let ms = secs * 1e3 / k;
            rows.push(BenchRow {
                nodes: mesh.n_nodes(),
                h,
                solver,
                precision,
                mass,
                scheme,
                steps: tm.steps,
                ms_per_step: ms,
                node_steps_per_second: n * k / secs,
                reaction_ms: tm.reaction.as_secs_f64() * 1e3 / k,
                solve_ms: tm.solve.as_secs_f64() * 1e3 / k,
                setup_ms,
                cg_iterations: cg_it,
                bytes_per_step: bytes,
                ratio_to_memory_bound: (ms * 1e-3) / (bytes / bandwidth),
            });
        }
    }
    Ok(BenchRun {
        bandwidth,
        rows,
        skipped,
    })
}

fn stepper_factor_nnz(s: &MonodomainStepper, fallback: f64) -> f64 {
    s.factor_nnz().map_or(fallback, |x| x as f64)
}

/// One mechanics benchmark: a full Newton solve of the 20% uniaxial stretch.
#[derive(Debug, Clone, Serialize)]
pub struct MechanicsBenchRow {
    /// Discretisation.
    pub formulation: String,
    /// Mesh vertices (structured (side+1)² grid on 250²).
    pub vertices: usize,
    /// Total dofs.
    pub dofs: usize,
    /// `ldlt` or `lu`.
    pub linear: String,
    /// Elimination order: `nested-dissection` or `amd` (LDLᵀ), `colamd` (LU, faer's own).
    pub ordering: String,
    /// rayon threads.
    pub threads: usize,
    /// Newton iterations.
    pub newton_iterations: usize,
    /// Numeric factorisations (fewer than iterations when an earlier one was reused).
    pub factorizations: usize,
    /// Mesh, P2 numbering, sparsity pattern (s).
    pub setup_s: f64,
    /// Symbolic analysis of the saddle-point pattern (s).
    pub symbolic_s: f64,
    /// Residual + Jacobian assembly, all iterations (s).
    pub assembly_s: f64,
    /// Numeric factorisations, all iterations (s).
    pub factorization_s: f64,
    /// First numeric factorisation (s).
    pub first_factorization_s: f64,
    /// Mean of the later (reused-symbolic) refactorisations (s).
    pub refactorization_s: f64,
    /// Triangular solves with refinement, all iterations (s).
    pub solve_s: f64,
    /// Refinement steps after the first solve of each system, all iterations.
    pub refinement_steps: usize,
    /// Whole Newton solve (s), excluding setup and symbolic analysis.
    pub newton_s: f64,
    /// setup + symbolic + Newton (s).
    pub total_s: f64,
    /// Stored entries of the factor.
    pub factor_nnz: usize,
    /// Jacobian entries.
    pub jacobian_nnz: usize,
    /// σ₁₁ at (150, 125) against the exact 2(c₁ + c₂)(λ² − λ⁻²).
    pub sigma11_error: f64,
    /// Scaled residual history.
    pub residual_history: Vec<f64>,
}

/// Times one Newton solve of the 20% uniaxial stretch (left u_x = 0, right u_x = 50, (0, 0)
/// pinned, top/bottom free) of incompressible Mooney–Rivlin on the structured `side`×`side`
/// grid of the 250 × 250 slab, one load step, with Taylor–Hood P2/P1 (`mixed = false`; LDLᵀ or
/// LU, nested-dissection or AMD order) or mixed-primal RT0/BDM1/P0 (`mixed = true`; the
/// static-pivot LU in a nested-dissection order, or with `method` = LU faer's LU with COLAMD;
/// factorisations reused across Newton iterations when refinement converges).
///
/// # Errors
/// [`StudyError::Parameter`] for a grid the generator cannot make; the run's error if the
/// problem cannot be built or the solve fails.
pub fn run_mechanics_bench(
    side: usize,
    method: crate::solvers::DirectMethod,
    order: crate::solvers::mechanics::EliminationOrder,
    mixed: bool,
) -> Result<MechanicsBenchRow, StudyError> {
    use crate::mesh::structured_rectangle;
    use crate::sim::SimError;
    use crate::solvers::mechanics::mixed_primal::{
        MixedPrimal, MixedPrimalParams, MixedPrimalSolver,
    };
    use crate::solvers::mechanics::Mechanics;
    use crate::solvers::mechanics::{
        newton_linear_params, MechanicsBcs, MechanicsModel, TaylorHood, TaylorHoodSolver,
    };
    use crate::solvers::newton::NewtonParams;
    use crate::solvers::DirectMethod;
    let total = Instant::now();
    let mesh =
        structured_rectangle(250.0, 250.0, side, side).map_err(|e| StudyError::Parameter {
            what: "--side",
            message: e.to_string(),
        })?;
    let model = MechanicsModel::default();
    let bcs = MechanicsBcs::uniaxial_stretch(50.0, [0.0, 0.0]);
    let (th, mp) = if mixed {
        let pb =
            MixedPrimal::new(&mesh, &bcs, MixedPrimalParams::default()).map_err(SimError::from)?;
        (None, Some(pb))
    } else {
        (
            Some(TaylorHood::new(&mesh, &bcs, &model).map_err(SimError::from)?),
            None,
        )
    };
    let setup_s = total.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut solver = match (th, mp) {
        (Some(problem), _) => Mechanics::TaylorHood(
            TaylorHoodSolver::with_elimination_order(
                problem,
                model,
                NewtonParams::default(),
                newton_linear_params(method),
                order,
            )
            .map_err(SimError::Symbolic)?,
        ),
        (_, Some(problem)) => Mechanics::MixedPrimal(
            MixedPrimalSolver::new(
                problem,
                model,
                NewtonParams::default(),
                newton_linear_params(method),
            )
            .map_err(SimError::Symbolic)?,
        ),
        _ => unreachable!("one problem is built"),
    };
    let symbolic_s = t.elapsed().as_secs_f64();
    let mut x = solver.reference_state();
    let ta = vec![0.0; mesh.n_nodes()];
    let t = Instant::now();
    let infos = solver
        .solve_increment(&mut x, &ta, (0.0, 0.0), (0.0, 1.0))
        .map_err(SimError::from)?;
    let newton_s = t.elapsed().as_secs_f64();
    let locator = crate::mesh::PointLocator::new(&mesh);
    let at = locator
        .locate(&mesh, [150.0, 125.0])
        .ok_or_else(|| StudyError::Parameter {
            what: "--side",
            message: "the probe (150, 125) lies outside the mesh".into(),
        })?;
    let ps = solver
        .point_stress(&x, &ta, at.triangle, at.barycentric)
        .map_err(SimError::Recovery)?;
    let each: Vec<f64> = infos
        .iter()
        .flat_map(|i| i.factor_seconds_each.iter().copied())
        .collect();
    let refactor = if each.len() > 1 {
        each[1..].iter().sum::<f64>() / (each.len() - 1) as f64
    } else {
        f64::NAN
    };
    let sum = |f: fn(&crate::solvers::newton::NewtonInfo) -> f64| infos.iter().map(f).sum();
    Ok(MechanicsBenchRow {
        formulation: solver.dof_counts().formulation.into(),
        vertices: mesh.n_nodes(),
        dofs: solver.n_dofs(),
        linear: match method {
            DirectMethod::StaticPivotLu => "static-pivot-lu".into(),
            _ => format!("{method:?}").to_lowercase(),
        },
        ordering: match (mixed, method, order) {
            (_, DirectMethod::Lu, _) => "colamd",
            (true, _, _) => "nested-dissection",
            (_, _, crate::solvers::mechanics::EliminationOrder::NestedDissection) => {
                "nested-dissection"
            }
            (_, _, crate::solvers::mechanics::EliminationOrder::Amd) => "amd",
        }
        .into(),
        threads: rayon::current_num_threads(),
        newton_iterations: infos.iter().map(|i| i.iterations).sum(),
        factorizations: each.len(),
        setup_s,
        symbolic_s,
        assembly_s: sum(|i| i.assembly_seconds),
        factorization_s: sum(|i| i.factor_seconds),
        first_factorization_s: each.first().copied().unwrap_or(f64::NAN),
        refactorization_s: refactor,
        solve_s: sum(|i| i.solve_seconds),
        refinement_steps: infos.iter().map(|i| i.refinement_steps).sum(),
        newton_s,
        total_s: total.elapsed().as_secs_f64(),
        factor_nnz: solver.nnz_factor(),
        jacobian_nnz: solver.dof_counts().jacobian_nnz,
        sigma11_error: ps.cauchy[(0, 0)] - model.material.uniaxial_cauchy_stress(1.2),
        residual_history: infos
            .iter()
            .flat_map(|i| i.residual_history.iter().copied())
            .collect(),
    })
}

/// One coupled-update benchmark: the cost of each stage of a mechanics update of an
/// electromechanics scenario, next to the EP step it is amortised over (the baseline, measured
/// in the same command).
#[derive(Debug, Clone, Serialize)]
pub struct CoupledBenchRow {
    /// EP mesh nodes.
    pub ep_nodes: usize,
    /// Mechanics mesh vertices.
    pub mechanics_vertices: usize,
    /// Mechanics dofs (Taylor–Hood).
    pub mechanics_dofs: usize,
    /// rayon threads.
    pub threads: usize,
    /// Coupled updates timed.
    pub updates: usize,
    /// Mean EP step (reaction + implicit diffusion solve), ms: the baseline.
    pub ep_step_ms: f64,
    /// potential → tension, ms per update.
    pub potential_to_tension_ms: f64,
    /// Mechanics Newton solve, ms per update.
    pub mechanics_ms: f64,
    /// Newton iterations per update.
    pub newton_iterations: f64,
    /// stress → diffusion (F, σ, d(σ), pull-back and eigenvalues at every EP quadrature
    /// point), ms per update.
    pub stress_to_diffusion_ms: f64,
    /// Displacement to the EP nodes, ms per update.
    pub displacement_ms: f64,
    /// Reassembly of the EP operator with the new D (and refactorisation if direct), ms.
    pub reassembly_ms: f64,
    /// Whole update, ms.
    pub update_ms: f64,
    /// Update / EP step.
    pub update_to_ep_step: f64,
    /// EP steps between updates in the scenario (`coupling.mechanics_every` / Δt; 1 for the
    /// fixed point).
    pub steps_per_update: f64,
    /// Coupling overhead on the EP time at the scenario's cadence: update / (steps × EP step).
    pub overhead_at_cadence: f64,
}

/// Times `updates` coupled updates of an electromechanics scenario (prepared as `mefsim run`
/// would, load ramp included), each after `steps_between` EP steps so that Tₐ evolves; every
/// stage of the update is timed separately, and the EP step as the baseline.
///
/// # Errors
/// A scenario that is not electromechanics; set-up, step or mechanics failures.
pub fn run_coupled_bench(
    s: &crate::io::config::Scenario,
    updates: usize,
    steps_between: usize,
) -> Result<CoupledBenchRow, super::StudyError> {
    use super::StudyError;
    use crate::sim::SimError;
    let mut sim = crate::sim::scenario::build_simulation(s)?;
    let Some((mesh, stepper, state, c)) = sim.coupled_parts_mut() else {
        return Err(StudyError::Parameter {
            what: "bench --coupled",
            message: "needs a scenario with scenario.model = \"electromechanics\"".into(),
        });
    };
    let stim = vec![0.0; mesh.n_nodes()];
    let dt = s.time.dt;
    let (mut ep, mut n_ep) = (0.0, 0usize);
    let mut stage = [0.0f64; 5];
    let mut newton = 0usize;
    let mut t = 0.0;
    let (mut ux, mut uy) = (vec![0.0; mesh.n_nodes()], vec![0.0; mesh.n_nodes()]);
    let sim_err = |e: SimError| StudyError::Run(e);
    for _ in 0..updates.max(1) {
        let t0 = Instant::now();
        for _ in 0..steps_between.max(1) {
            stepper
                .step(state, &stim)
                .map_err(|e| sim_err(e.at(t, mesh).into()))?;
            t += dt;
            n_ep += 1;
        }
        ep += t0.elapsed().as_secs_f64();
        let mut clock = Instant::now();
        let mut lap = |k: usize, clock: &mut Instant| {
            stage[k] += clock.elapsed().as_secs_f64();
            *clock = Instant::now();
        };
        c.transfers
            .potential_to_tension(mesh, &state.ta, &mut c.tension);
        lap(0, &mut clock);
        let t_prev = t - dt * steps_between.max(1) as f64;
        let infos = c
            .solver
            .solve_increment(&mut c.state, &c.tension, (t_prev, 1.0), (t, 1.0))
            .map_err(|e| sim_err(e.into()))?;
        newton += infos.iter().map(|i| i.iterations).sum::<usize>();
        lap(1, &mut clock);
        let view = crate::coupling::transfers::MechanicsState {
            solver: &c.solver,
            mesh: &c.mesh,
            state: &c.state,
            tension: &c.tension,
            law: &*c.law,
            fibres: c.fibres.as_deref().map(crate::fem::FibreField::directions),
            regional: c.regional.as_ref(),
        };
        c.transfers
            .stress_to_diffusion(&view, &mut c.field)
            .map_err(|e| sim_err(e.into()))?;
        lap(2, &mut clock);
        c.transfers
            .displacement_at_ep_nodes_into(&c.solver, &c.state, &mut ux, &mut uy);
        lap(3, &mut clock);
        stepper
            .set_diffusion(mesh, &c.field)
            .map_err(|e| sim_err(e.at(t, mesh).into()))?;
        lap(4, &mut clock);
    }
    let u = updates.max(1) as f64;
    let ms = |x: f64| x * 1e3 / u;
    let ep_step_ms = ep * 1e3 / n_ep as f64;
    let update_ms = stage.iter().sum::<f64>() * 1e3 / u;
    let steps_per_update = match s.coupling.mode {
        crate::io::config::CouplingMode::Staggered => (s.coupling.mechanics_every / dt).round(),
        crate::io::config::CouplingMode::FixedPoint => 1.0,
    };
    Ok(CoupledBenchRow {
        ep_nodes: mesh.n_nodes(),
        mechanics_vertices: c.mesh.n_nodes(),
        mechanics_dofs: c.solver.n_dofs(),
        threads: rayon::current_num_threads(),
        updates: updates.max(1),
        ep_step_ms,
        potential_to_tension_ms: ms(stage[0]),
        mechanics_ms: ms(stage[1]),
        newton_iterations: newton as f64 / u,
        stress_to_diffusion_ms: ms(stage[2]),
        displacement_ms: ms(stage[3]),
        reassembly_ms: ms(stage[4]),
        update_ms,
        update_to_ep_step: update_ms / ep_step_ms,
        steps_per_update,
        overhead_at_cadence: update_ms / (steps_per_update * ep_step_ms),
    })
}

/// The benchmarks' initial state on the 250 × 250 mesh: the kinetics at rest, Tₐ = 0, and
/// V = 1 in the disc of radius 10 at the centre.
fn excited_disc(mesh: &Mesh, kinetics: &IonicKinetics) -> EpState {
    let (v0, y0) = kinetics.resting_state();
    let mut state = EpState::uniform(mesh.n_nodes(), v0, &y0, 0.0);
    for (v, p) in state.v.iter_mut().zip(&mesh.points) {
        if (p[0] - 125.0).hypot(p[1] - 125.0) <= 10.0 {
            *v = 1.0;
        }
    }
    state
}

/// One row of the ionic-model benchmark: the reaction sweep of one model.
#[derive(Debug, Clone, Serialize)]
pub struct ModelBenchRow {
    /// The model.
    pub model: &'static str,
    /// Its parameter set.
    pub parameter_set: &'static str,
    /// The gate scheme (none for a model without gates).
    pub gates: Option<GateScheme>,
    /// Mesh nodes.
    pub nodes: usize,
    /// Steps timed.
    pub steps: u64,
    /// Reaction sweep throughput: nodes × steps per second of reaction time.
    pub reaction_node_steps_per_second: f64,
    /// Reaction time per step (ms).
    pub reaction_ms: f64,
    /// Whole step (reaction, CG solve) per step (ms).
    pub step_ms: f64,
    /// Reaction throughput relative to Aliev–Panfilov's in the same command.
    pub ratio_to_aliev_panfilov: f64,
}

/// The reaction sweep of every model's first published set (gated models with both gate
/// schemes) on the benchmark's 250 × 250 mesh of about `nodes` nodes: `steps` steps of Δt =
/// `dt` (in each model's time unit) from rest, with a disc of radius 10 excited at the centre,
/// so that the sweep meets resting, excited and recovering nodes.
///
/// # Errors
/// [`StudyError::Parameter`] for a node count the mesh generator cannot make or a Δt a model's
/// reaction cannot take.
pub fn run_model_bench(
    nodes: usize,
    steps: u64,
    dt: f64,
) -> Result<Vec<ModelBenchRow>, StudyError> {
    let h = (NODES_PER_AREA_AT_H1 * 250.0 * 250.0 / nodes as f64).sqrt();
    let mesh = unstructured_rectangle(250.0, 250.0, h).map_err(|e| StudyError::Parameter {
        what: "--nodes",
        message: format!("{nodes} nodes (h = {h:.4}): {e}"),
    })?;
    let d = TensorField::constant(&mesh, QuadratureRule::triangle(1), Matrix2::identity());
    let mut rows: Vec<ModelBenchRow> = Vec::new();
    for kind in IonicModelKind::ALL {
        let kinetics = kind.parameter_set(None).unwrap_or_default();
        let gated = kinetics.variables().iter().any(|v| v.gate);
        let schemes: &[GateScheme] = if gated {
            &[GateScheme::RushLarsen, GateScheme::ForwardEuler]
        } else {
            &[GateScheme::RushLarsen]
        };
        for &gates in schemes {
            let params = MonodomainParams {
                kinetics,
                gates,
                ..MonodomainParams::with_dt(dt)
            };
            let mut stepper =
                MonodomainStepper::new(&mesh, &d, params).map_err(|e| StudyError::Parameter {
                    what: "--dt",
                    message: format!("{}: {e}", kind.name()),
                })?;
            let mut state = excited_disc(&mesh, &kinetics);
            let stim = vec![0.0; mesh.n_nodes()];
            let t = Instant::now();
            for _ in 0..steps {
                stepper
                    .step(&mut state, &stim)
                    .map_err(|e| StudyError::Parameter {
                        what: "--dt",
                        message: format!("{}: {e}", kind.name()),
                    })?;
            }
            let secs = t.elapsed().as_secs_f64();
            let tm = stepper.timings();
            let k = tm.steps.max(1) as f64;
            let n = mesh.n_nodes() as f64;
            let reaction = tm.reaction.as_secs_f64();
            let throughput = n * k / reaction;
            let base = rows
                .first()
                .map_or(throughput, |r| r.reaction_node_steps_per_second);
            rows.push(ModelBenchRow {
                model: kind.name(),
                parameter_set: kind.parameter_sets()[0],
                gates: gated.then_some(gates),
                nodes: mesh.n_nodes(),
                steps: tm.steps,
                reaction_node_steps_per_second: throughput,
                reaction_ms: reaction * 1e3 / k,
                step_ms: secs * 1e3 / k,
                ratio_to_aliev_panfilov: throughput / base,
            });
        }
    }
    Ok(rows)
}
