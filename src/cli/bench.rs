//! `mefsim bench`: the three benchmarks and their tables.

use super::exit::CommandError;
use super::{FormulationArg, LinearArg, MassArg, OrderingArg, SchemeArg};
use mefsim::io::config::Scenario;
use mefsim::solvers::mechanics::EliminationOrder;
use mefsim::solvers::{DirectMethod, MassKind, OperatorPrecision, TimeScheme};
use mefsim::studies::bench::{self, BenchRow, CoupledBenchRow, MechanicsBenchRow};
use mefsim::studies::StudyError;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The flags of `mefsim bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    /// Benchmark a coupled mechanics update instead (potential → tension, Newton solve,
    /// stress → diffusion, EP reassembly) against the EP step, on an electromechanics
    /// scenario.
    #[arg(long, conflicts_with = "mechanics")]
    coupled: bool,
    /// Coupled: the scenario [default: the bundled scenarios/target-pattern-stretched.toml].
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Coupled: scenario overrides, as for `mefsim run`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Coupled: updates timed (each after `--steps` / `--updates` EP steps).
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    updates: u64,
    /// Benchmark the mechanics instead: one Newton solve on a structured side × side grid.
    #[arg(long, conflicts_with = "models")]
    mechanics: bool,
    /// Benchmark the reaction sweep of every ionic model instead (node-steps/s, with the ratio
    /// to Aliev–Panfilov's in the same command), on the first `--nodes` mesh with `--steps`
    /// steps of `--dt` in each model's time unit.
    #[arg(long, conflicts_with = "coupled")]
    models: bool,
    /// Mechanics: cells per side of the structured grid (249 → 62,500 vertices, 560,502 dofs).
    #[arg(long, default_value_t = 249, value_parser = clap::value_parser!(u64).range(1..=4000))]
    side: u64,
    /// Mechanics: saddle-point solver (comma-separated to compare).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "ldlt")]
    linear: Vec<LinearArg>,
    /// Mechanics: discretisation (comma-separated to compare in one command; mixed-primal
    /// uses the static-pivot LU in a nested-dissection order, and with `--linear` naming `lu`
    /// also faer's partial-pivoting LU with its column ordering).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "taylor-hood")]
    formulation: Vec<FormulationArg>,
    /// Mechanics: LDLᵀ elimination order (comma-separated to compare).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "nd")]
    ordering: Vec<OrderingArg>,
    /// Approximate node counts of the meshes (at least 100 each).
    #[arg(long, value_delimiter = ',', default_value = "62500,250000",
          value_parser = clap::value_parser!(u64).range(100..=100_000_000))]
    nodes: Vec<u64>,
    /// Steps timed per configuration.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..))]
    steps: u64,
    /// Time step.
    #[arg(long, default_value_t = 0.01, value_parser = super::parse_dt, allow_hyphen_values = true)]
    dt: f64,
    /// Mass matrix.
    #[arg(long, value_enum, default_value = "mixed")]
    mass: MassArg,
    /// Time schemes of the EP step (comma-separated to compare in one command; rows of a
    /// later scheme get their step-time ratio to the first scheme's at the same mesh and
    /// solver).
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "semi-implicit"
    )]
    scheme: Vec<SchemeArg>,
    /// Also write the rows as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Runs the benchmark the flags select.
pub fn bench(a: &BenchArgs) -> Result<(), CommandError> {
    if a.coupled {
        coupled(a)
    } else if a.mechanics {
        mechanics(a)
    } else if a.models {
        models(a)
    } else {
        electrophysiology(a)
    }
}

fn write_json(path: Option<&Path>, value: &impl Serialize) -> Result<(), CommandError> {
    let Some(path) = path else {
        return Ok(());
    };
    let text = serde_json::to_string_pretty(value).unwrap_or_default();
    mefsim::io::atomic_write(path, text.as_bytes()).map_err(|e| StudyError::output(path, e).into())
}

fn coupled(a: &BenchArgs) -> Result<(), CommandError> {
    let s = match &a.scenario {
        Some(p) => Scenario::load(p, &a.set),
        None => Scenario::parse(
            include_str!("../../scenarios/target-pattern-stretched.toml"),
            "scenarios/target-pattern-stretched.toml",
            &a.set,
        ),
    }?;
    if a.steps < a.updates {
        return Err(CommandError::Usage(
            "bench --coupled: --steps must be >= --updates".into(),
        ));
    }
    let between = (a.steps / a.updates) as usize;
    let r: CoupledBenchRow = bench::run_coupled_bench(&s, a.updates as usize, between)?;
    println!(
        "coupled bench ({} threads): EP {} nodes, mechanics {} vertices / {} dofs; {} updates, each after {between} EP steps",
        r.threads, r.ep_nodes, r.mechanics_vertices, r.mechanics_dofs, r.updates
    );
    println!("  EP step (baseline)       {:9.2} ms", r.ep_step_ms);
    println!(
        "  potential -> tension     {:9.2} ms",
        r.potential_to_tension_ms
    );
    println!(
        "  mechanics (Newton)       {:9.2} ms  ({:.1} iterations)",
        r.mechanics_ms, r.newton_iterations
    );
    println!(
        "  stress -> diffusion      {:9.2} ms",
        r.stress_to_diffusion_ms
    );
    println!("  displacement to EP nodes {:9.2} ms", r.displacement_ms);
    println!("  EP operator reassembly   {:9.2} ms", r.reassembly_ms);
    println!(
        "  whole update             {:9.2} ms = {:.1} EP steps; at the scenario's cadence (one update per {} steps) {:.1} % on top of the EP time",
        r.update_ms,
        r.update_to_ep_step,
        r.steps_per_update,
        100.0 * r.overhead_at_cadence
    );
    write_json(a.json.as_deref(), &r)
}

/// The (formulation, linear solver, order) configurations of `--mechanics`: every linear
/// solver × order for Taylor–Hood (LU once: it uses faer's column ordering whatever
/// `--ordering` says); for mixed-primal the static-pivot LU, and faer's LU as well when
/// `--linear` names it.
fn mechanics_configs(a: &BenchArgs) -> Vec<(bool, DirectMethod, EliminationOrder)> {
    let orders: Vec<EliminationOrder> = a
        .ordering
        .iter()
        .map(|o| match o {
            OrderingArg::Nd => EliminationOrder::NestedDissection,
            OrderingArg::Amd => EliminationOrder::Amd,
        })
        .collect();
    let mut configs = Vec::new();
    for f in &a.formulation {
        match f {
            FormulationArg::TaylorHood => {
                for l in &a.linear {
                    for (k, order) in orders.iter().enumerate() {
                        match l {
                            LinearArg::Ldlt => configs.push((false, DirectMethod::Ldlt, *order)),
                            LinearArg::Lu if k == 0 => {
                                configs.push((false, DirectMethod::Lu, *order))
                            }
                            LinearArg::Lu => {}
                        }
                    }
                }
            }
            FormulationArg::MixedPrimal => {
                configs.push((
                    true,
                    DirectMethod::StaticPivotLu,
                    EliminationOrder::NestedDissection,
                ));
                if a.linear.contains(&LinearArg::Lu) {
                    configs.push((true, DirectMethod::Lu, EliminationOrder::NestedDissection))
                }
            }
        }
    }
    configs
}

fn mechanics(a: &BenchArgs) -> Result<(), CommandError> {
    let mut rows: Vec<MechanicsBenchRow> = Vec::new();
    for (mixed, method, order) in mechanics_configs(a) {
        let r = bench::run_mechanics_bench(a.side as usize, method, order, mixed)?;
        println!(
            "mechanics bench ({} threads), {}: {} vertices, {} dofs, {} ({}): {} Newton its, {} factorisations; setup {:.2} s, symbolic {:.2} s, assembly {:.2} s, factorisation {:.2} s (first {:.2} s, refactorisation {:.2} s each), solves {:.2} s ({} refinement steps); Newton {:.2} s, total {:.2} s; factor nnz {:.3e}; sigma11 error {:.2e}",
            r.threads, r.formulation, r.vertices, r.dofs, r.linear, r.ordering, r.newton_iterations,
            r.factorizations, r.setup_s, r.symbolic_s, r.assembly_s, r.factorization_s,
            r.first_factorization_s, r.refactorization_s, r.solve_s, r.refinement_steps, r.newton_s, r.total_s,
            r.factor_nnz as f64, r.sigma11_error
        );
        rows.push(r);
    }
    if let Some((base, others)) = rows.split_first() {
        for r in others {
            println!(
                "  {} {} ({}) / {} {} ({}): Newton time ratio {:.2}, dofs ratio {:.2}",
                r.formulation,
                r.linear,
                r.ordering,
                base.formulation,
                base.linear,
                base.ordering,
                r.newton_s / base.newton_s,
                r.dofs as f64 / base.dofs as f64
            );
        }
    }
    match rows.as_slice() {
        [one] => write_json(a.json.as_deref(), one),
        all => write_json(a.json.as_deref(), &all),
    }
}

fn models(a: &BenchArgs) -> Result<(), CommandError> {
    let nodes = a.nodes.first().copied().unwrap_or(62_500) as usize;
    let rows = bench::run_model_bench(nodes, a.steps, a.dt)?;
    println!(
        "{:>20} {:>24} {:>13} {:>8} {:>16} {:>10} {:>9} {:>8}",
        "model", "set", "gates", "nodes", "react node-st/s", "react ms", "ms/step", "x AP"
    );
    for r in &rows {
        println!(
            "{:>20} {:>24} {:>13} {:>8} {:>16.3e} {:>10.3} {:>9.3} {:>8.3}",
            r.model,
            r.parameter_set,
            r.gates.map_or("-".to_string(), |g| format!("{g:?}")),
            r.nodes,
            r.reaction_node_steps_per_second,
            r.reaction_ms,
            r.step_ms,
            r.ratio_to_aliev_panfilov
        );
    }
    write_json(a.json.as_deref(), &rows)
}

fn electrophysiology(a: &BenchArgs) -> Result<(), CommandError> {
    let mass = match a.mass {
        MassArg::Lumped => MassKind::Lumped,
        MassArg::Consistent => MassKind::Consistent,
        MassArg::Mixed => MassKind::Mixed,
    };
    let nodes: Vec<usize> = a.nodes.iter().map(|&n| n as usize).collect();
    let schemes: Vec<TimeScheme> = a
        .scheme
        .iter()
        .map(|s| match s {
            SchemeArg::SemiImplicit => TimeScheme::SemiImplicit,
            SchemeArg::Sbdf2 => TimeScheme::Sbdf2,
            SchemeArg::Cnab => TimeScheme::Cnab,
        })
        .collect();
    let run = bench::run_bench(&nodes, a.steps, a.dt, mass, &schemes)?;
    for why in &run.skipped {
        eprintln!("mefsim: bench: skipped {why}");
    }
    if run.rows.is_empty() {
        return Err(CommandError::Usage(
            "bench: no configuration could run (the reasons are above)".into(),
        ));
    }
    println!(
        "memory bandwidth (triad, {} threads): {:.1} GB/s",
        rayon::current_num_threads(),
        run.bandwidth / 1e9
    );
    print_rows(&run.rows);
    write_json(a.json.as_deref(), &run.rows)
}

fn print_rows(rows: &[BenchRow]) {
    println!(
        "{:>8} {:>13} {:>9} {:>6} {:>9} {:>12} {:>9} {:>9} {:>9} {:>7} {:>9}",
        "nodes",
        "scheme",
        "solver",
        "mass",
        "ms/step",
        "node-steps/s",
        "react ms",
        "solve ms",
        "setup ms",
        "cg it",
        "x bound"
    );
    for r in rows {
        println!(
            "{:>8} {:>13} {:>9} {:>6} {:>9.3} {:>12.3e} {:>9.3} {:>9.3} {:>9.1} {:>7.2} {:>9.2}",
            r.nodes,
            scheme_label(r.scheme),
            bench::solver_label(r),
            format!("{:?}", r.mass).to_lowercase(),
            r.ms_per_step,
            r.node_steps_per_second,
            r.reaction_ms,
            r.solve_ms,
            r.setup_ms,
            r.cg_iterations,
            r.ratio_to_memory_bound
        );
    }
    // Ratios to the default solver (CG, operator in double precision) of the same mesh and
    // scheme, then of each later scheme to the first at the same mesh and solver.
    for base in rows
        .iter()
        .filter(|r| r.precision == Some(OperatorPrecision::Double))
    {
        for r in rows
            .iter()
            .filter(|r| r.nodes == base.nodes && r.scheme == base.scheme && !std::ptr::eq(*r, base))
        {
            println!(
                "{} nodes: {} step time / {} step time = {:.2}",
                r.nodes,
                bench::solver_label(r),
                bench::solver_label(base),
                r.ms_per_step / base.ms_per_step
            );
        }
    }
    let Some(first) = rows.first().map(|r| r.scheme) else {
        return;
    };
    for r in rows.iter().filter(|r| r.scheme != first) {
        let same = |b: &&BenchRow| {
            b.scheme == first
                && b.nodes == r.nodes
                && b.solver == r.solver
                && b.precision == r.precision
        };
        if let Some(base) = rows.iter().find(same) {
            println!(
                "{} nodes, {}: {} step time / {} step time = {:.2}",
                r.nodes,
                bench::solver_label(r),
                scheme_label(r.scheme),
                scheme_label(first),
                r.ms_per_step / base.ms_per_step
            );
        }
    }
}

fn scheme_label(s: TimeScheme) -> &'static str {
    s.name()
}
