//! `mefsim`: command-line front end. All work is done by the library (`mefsim::app`).

use clap::{Parser, Subcommand};
use mefsim::app::{bench, reproduce, sweep, AppError};
use mefsim::io::config::{ModelKind, Scenario, DEFAULT_SCENARIO};
use mefsim::sim::driver::{MeshSummary, TimeSummary};
use mefsim::sim::observers::CvSummary;
use mefsim::sim::quasi_static::{DofsEntry, IncrementEntry};
use mefsim::sim::scenario::{self as run, build_quasi_static, build_simulation};
use mefsim::solvers::mechanics::EliminationOrder;
use mefsim::solvers::{MassKind, OperatorPrecision, SaddleMethod};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

const EXIT_CODES: &str = "\
Exit codes:
  0  success
  1  I/O failure while writing outputs
  2  invalid input (scenario key or value, mesh file, probe outside the mesh, unstable dt)
  3  numerical failure (NaN/Inf in the state; time, node and value are reported)
  4  linear-solver failure

Examples:
  mefsim run scenarios/target-pattern-rest.toml
  mefsim run scenarios/target-pattern-rest.toml --out /tmp/tp --set diffusion.d0=2 --set time.t_end=50
  mefsim check scenarios/target-pattern-rest.toml
  mefsim config --default > my-scenario.toml";

/// mefsim — mechano-electric feedback simulator: excitable reaction–diffusion (Nash–Panfilov)
/// on 2D unstructured triangle meshes, with the stress-assisted diffusion law of Cherubini et al.
#[derive(Parser)]
#[command(version, about, long_about = None, after_help = EXIT_CODES)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario and write VTU/PVD, PNG, CSV and summary.json: the excitable medium
    /// (`scenario.model = "electrophysiology"`, the default) or the finite-strain mechanics
    /// (`scenario.model = "mechanics"`).
    Run {
        /// Scenario file (TOML); see `mefsim config --default` for every key.
        scenario: PathBuf,
        /// Output folder [default: out/<scenario name>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scenario value, e.g. `--set diffusion.d0=2` or `--set stimulus.0.value=0.8`
        /// (repeatable).
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
        /// Continue an interrupted run in the same --out folder from its newest valid
        /// checkpoint (`[checkpoint] every`, default every 50 time units); the outputs are then
        /// identical to those of an uninterrupted run. The scenario and --set overrides must
        /// be the same (checked).
        #[arg(long, conflicts_with = "force")]
        resume: bool,
        /// Overwrite the outputs of a previous run in the --out folder (without it such a
        /// folder is refused, so a finished or interrupted run is never lost by accident).
        #[arg(long)]
        force: bool,
    },
    /// Validate a scenario (keys, ranges, mesh, probes, stimuli, time step) without solving.
    Check {
        /// Scenario file.
        scenario: PathBuf,
        /// Overrides, as for `run`.
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
    },
    /// Print configuration help.
    Config {
        /// Print the commented default scenario: every key, its unit, valid range and the paper
        /// default.
        #[arg(long)]
        default: bool,
    },
    /// Reproduce a figure of the paper as PNG + CSV: fig2a (ellipticity map for unit stress),
    /// fig2b (stresses at the probes under 20 % stretch and the admissible (D1, D2) region),
    /// fig2c (CV_x / CV_y over a (D1, D2) sweep of target patterns: `mefsim sweep` on the
    /// bundled sweeps/fig2c.toml, resumable), fig3 (target patterns under stretch for three
    /// (D1, D2), CV ratios), fig4 (spirals under stretch: V/r panels, GIF, tips), fig5 (tensor
    /// glyphs of D0 C⁻¹, D, S), fig6 (tip trajectories under mechanical pacing). fig4–fig6 also
    /// write report.md.
    Reproduce {
        /// fig2a, fig2b, fig2c, fig3, fig4, fig5 or fig6.
        figure: String,
        /// Output folder [default: out/<figure>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Coarser grids and meshes (seconds instead of minutes; for CI).
        #[arg(long)]
        quick: bool,
        /// Override a scenario value in every run of the figure, after the figure's own
        /// settings (repeatable), e.g. `--set mechanics.formulation=mixed-primal`.
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a (D1, D2) sweep of a scenario (Figure 2c): points in parallel, one result file each
    /// as it finishes, resumable, shardable; then merge into sweep.csv and fig2c.png.
    Sweep {
        /// Sweep file (TOML): scenario, set = [...], d1 = {from, to, steps}, d2 = {...}.
        sweep: PathBuf,
        /// Output folder [default: out/<sweep file stem>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run only the points with index ≡ i (mod n), e.g. `--shard 3/16` in a job array.
        #[arg(long, value_name = "I/N")]
        shard: Option<String>,
        /// Parallel points [default: number of cores].
        #[arg(long)]
        jobs: Option<usize>,
        /// Only merge the results found (e.g. after all shards finished).
        #[arg(long)]
        merge: bool,
    },
    /// Eigenvalues of d(σ) = D0 (I + D1 σ + D2 σσ) for principal stresses (s1, s2), the
    /// ellipticity verdict and the predicted planar-front ratio CV_x / CV_y = √(d_xx / d_yy).
    Ellipticity {
        /// D1 (1/stress).
        #[arg(long, allow_hyphen_values = true)]
        d1: f64,
        /// D2 (1/stress²).
        #[arg(long, allow_hyphen_values = true)]
        d2: f64,
        /// D0.
        #[arg(long, default_value_t = 1.0)]
        d0: f64,
        /// Principal stresses s1,s2 [default: the 20 % uniaxial stretch of incompressible
        /// Mooney–Rivlin with c1 = 6, c2 = 2: σ11 = 2(c1+c2)(1.2² − 1.2⁻²) = 11.9289, σ22 = 0].
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        stress: Option<Vec<f64>>,
    },
    /// Measure electrophysiology throughput (node-steps/s) on the 250 × 250 domain with CG (the
    /// operator in f64, the default, and in f32) and Cholesky, with ratios to the default, or with
    /// `--mechanics` one full Newton solve of the 20% uniaxial stretch (Taylor–Hood P2/P1),
    /// or with `--coupled` each stage of a coupled mechanics update against the EP step.
    Bench {
        /// Benchmark a coupled mechanics update instead (potential → tension, Newton solve,
        /// stress → diffusion, EP reassembly) against the EP step, on an electromechanics
        /// scenario.
        #[arg(long)]
        coupled: bool,
        /// Coupled: the scenario [default: the bundled scenarios/target-pattern-stretched.toml].
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Coupled: scenario overrides, as for `mefsim run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Coupled: updates timed (each after `--steps` / `--updates` EP steps).
        #[arg(long, default_value_t = 10)]
        updates: usize,
        /// Benchmark the mechanics instead: one Newton solve on a structured side × side grid.
        #[arg(long)]
        mechanics: bool,
        /// Mechanics: cells per side of the structured grid (249 → 62,500 vertices, 560,502 dofs).
        #[arg(long, default_value_t = 249)]
        side: usize,
        /// Mechanics: saddle-point solver, ldlt or lu (comma-separated to compare).
        #[arg(long, value_delimiter = ',', default_value = "ldlt")]
        linear: Vec<String>,
        /// Mechanics: taylor-hood or mixed-primal (comma-separated to compare in one command;
        /// mixed-primal always uses LU with faer's column ordering).
        #[arg(long, value_delimiter = ',', default_value = "taylor-hood")]
        formulation: Vec<String>,
        /// Mechanics: LDLᵀ elimination order, nd (geometric nested dissection) or amd
        /// (comma-separated to compare).
        #[arg(long, value_delimiter = ',', default_value = "nd")]
        ordering: Vec<String>,
        /// Approximate node counts of the meshes.
        #[arg(long, value_delimiter = ',', default_value = "62500,250000")]
        nodes: Vec<usize>,
        /// Steps timed per configuration.
        #[arg(long, default_value_t = 200)]
        steps: u64,
        /// Time step.
        #[arg(long, default_value_t = 0.01)]
        dt: f64,
        /// Mass matrix: lumped, consistent or mixed.
        #[arg(long, default_value = "mixed")]
        mass: String,
        /// Also write the rows as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
    },
}

fn fail(e: &AppError) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(e.exit_code() as u8)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            scenario,
            out,
            set,
            quiet,
            resume,
            force,
        } => {
            let s = match Scenario::load(&scenario, &set) {
                Ok(s) => s,
                Err(e) => return fail(&AppError::Config(e)),
            };
            let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(s.name()));
            let progress = !quiet && std::io::stderr().is_terminal();
            eprintln!(
                "mefsim: running {} -> {}",
                scenario.display(),
                out_dir.display()
            );
            let opts = run::RunOptions {
                out_dir: out_dir.clone(),
                progress,
                resume,
                refuse_previous_run: !force,
            };
            match run::run(&s, &opts) {
                Ok(summary) => {
                    let nodes = summary
                        .get::<MeshSummary>("mesh")
                        .map_or(0, |m| m.quality.nodes);
                    let wall = summary.get::<f64>("wall_seconds").copied().unwrap_or(0.0);
                    if s.scenario.model == ModelKind::Mechanics {
                        let incs = summary
                            .get::<Vec<IncrementEntry>>("increments")
                            .cloned()
                            .unwrap_or_default();
                        let its: usize = incs.iter().map(|i| i.newton_iterations).sum();
                        let dofs = summary.get::<DofsEntry>("dofs");
                        eprintln!(
                            "done: {} vertices, {} displacement + {} pressure dofs, {} increments, {} Newton iterations, {:.1} s wall",
                            nodes,
                            dofs.map_or(0, |d| d.displacement),
                            dofs.map_or(0, |d| d.pressure),
                            incs.len(),
                            its,
                            wall
                        );
                        let probes = summary
                            .get::<serde_json::Map<String, serde_json::Value>>("probes")
                            .cloned()
                            .unwrap_or_default();
                        for (name, p) in &probes {
                            eprintln!(
                                "  probe {name}: cauchy_stress [s11, s22, s12] = {}",
                                p["cauchy_stress"]
                            );
                        }
                    } else {
                        let cv = summary
                            .get::<CvSummary>("conduction_velocity")
                            .cloned()
                            .unwrap_or_default();
                        let time = summary.get::<TimeSummary>("time");
                        eprintln!(
                            "done: {} nodes, {} steps to t = {}, {:.1} s wall; CV x = {}, y = {}, ratio = {}",
                            nodes,
                            time.map_or(0, |t| t.steps),
                            time.map_or(0.0, |t| t.t_end),
                            wall,
                            fmt_opt(cv.x),
                            fmt_opt(cv.y),
                            fmt_opt(cv.ratio)
                        );
                    }
                    eprintln!("outputs in {}", out_dir.display());
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&AppError::from(e)),
            }
        }
        Command::Check { scenario, set } => {
            let s = match Scenario::load(&scenario, &set) {
                Ok(s) => s,
                Err(e) => return fail(&AppError::Config(e)),
            };
            if s.scenario.model == ModelKind::Mechanics {
                return match build_quasi_static(&s) {
                    Ok(p) => {
                        let q = p.mesh().quality();
                        let c = p.solver().dof_counts();
                        println!(
                            "{}: ok (mechanics, {}: {} vertices, {} triangles, min angle {:.1}°, {} dofs, {} constrained, {} increments, {} probes)",
                            scenario.display(),
                            c.formulation,
                            q.nodes,
                            q.triangles,
                            q.min_angle_deg,
                            p.solver().n_dofs(),
                            c.constrained,
                            p.schedule().len(),
                            p.probes().len()
                        );
                        ExitCode::SUCCESS
                    }
                    Err(e) => fail(&AppError::from(e)),
                };
            }
            match build_simulation(&s) {
                Ok(p) => {
                    let q = p.mesh().quality();
                    println!(
                        "{}: ok ({} nodes, {} triangles, min angle {:.1}°, {} steps of dt = {}, {} probes)",
                        scenario.display(),
                        q.nodes,
                        q.triangles,
                        q.min_angle_deg,
                        p.steps_to(s.time.t_end),
                        s.time.dt,
                        p.probes().len()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&AppError::from(e)),
            }
        }
        Command::Sweep {
            sweep: file,
            out,
            shard,
            jobs,
            merge,
        } => {
            let out = out.unwrap_or_else(|| {
                PathBuf::from("out").join(
                    file.file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_else(|| "sweep".into()),
                )
            });
            let shard = match shard.as_deref().map(|s| s.split_once('/')) {
                None => (0, 1),
                Some(Some((i, n))) => {
                    match (i.trim().parse::<usize>(), n.trim().parse::<usize>()) {
                        (Ok(i), Ok(n)) if n >= 1 && i < n => (i, n),
                        _ => {
                            return fail(&AppError::Input(
                                "--shard I/N needs integers with 0 <= I < N".into(),
                            ))
                        }
                    }
                }
                Some(None) => return fail(&AppError::Input("--shard takes I/N, e.g. 0/4".into())),
            };
            let res = if merge {
                sweep::merge(&file, &out)
            } else {
                sweep::sweep(
                    &file,
                    &sweep::SweepOptions {
                        out: out.clone(),
                        shard,
                        jobs: jobs.unwrap_or_else(rayon::current_num_threads),
                    },
                )
            };
            match res {
                Ok(lines) => {
                    for l in lines {
                        println!("{l}");
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&e),
            }
        }
        Command::Reproduce {
            figure,
            out,
            quick,
            set,
        } => {
            let fig: reproduce::Figure = match figure.parse() {
                Ok(f) => f,
                Err(e) => return fail(&AppError::Input(e)),
            };
            let out = out.unwrap_or_else(|| PathBuf::from("out").join(&figure));
            match reproduce::reproduce(fig, &out, quick, &set) {
                Ok(lines) => {
                    for l in lines {
                        println!("{l}");
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&e),
            }
        }
        Command::Ellipticity { d1, d2, d0, stress } => {
            use mefsim::analysis::ellipticity::{diffusion_eigenvalues, predicted_cv_ratio};
            let s = match stress.as_deref() {
                Some([a, b]) => [*a, *b],
                Some(other) => {
                    return fail(&AppError::Input(format!(
                        "--stress takes two principal stresses s1,s2, got {} values",
                        other.len()
                    )))
                }
                None => [
                    mefsim::physics::hyperelastic::MooneyRivlin::default()
                        .uniaxial_cauchy_stress(1.2),
                    0.0,
                ],
            };
            if ![d0, d1, d2, s[0], s[1]].iter().all(|v| v.is_finite()) || d0 <= 0.0 {
                return fail(&AppError::Input(
                    "ellipticity: D0 must be > 0 and every value finite".into(),
                ));
            }
            let [e1, e2] = diffusion_eigenvalues(d0, d1, d2, s);
            println!(
                "stress (s1, s2) = ({}, {}), D0 = {d0}, D1 = {d1}, D2 = {d2}",
                s[0], s[1]
            );
            println!("eigenvalues of d: {e1:.6} (along s1), {e2:.6} (along s2)");
            match predicted_cv_ratio(d1, d2, s) {
                Some(r) => println!(
                    "elliptic (d positive definite); planar-front CV ratio along s1 / s2 = sqrt({:.6} / {:.6}) = {r:.4}",
                    e1, e2
                ),
                None => println!(
                    "NOT elliptic: d has a non-positive eigenvalue; the monodomain problem is ill-posed (mefsim refuses such runs or marks them as propagation faults)"
                ),
            }
            ExitCode::SUCCESS
        }
        Command::Config { default } => {
            if default {
                print!("{DEFAULT_SCENARIO}");
            } else {
                println!("use `mefsim config --default` to print the commented default scenario");
            }
            ExitCode::SUCCESS
        }
        Command::Bench {
            coupled: true,
            scenario,
            set,
            updates,
            steps,
            json,
            ..
        } => {
            let loaded = match &scenario {
                Some(p) => Scenario::load(p, &set),
                None => Scenario::parse(
                    include_str!("../scenarios/target-pattern-stretched.toml"),
                    "scenarios/target-pattern-stretched.toml",
                    &set,
                ),
            };
            let s = match loaded {
                Ok(s) => s,
                Err(e) => return fail(&AppError::Config(e)),
            };
            if updates == 0 || steps < updates as u64 {
                return fail(&AppError::Input(
                    "bench --coupled: --updates must be >= 1 and --steps >= --updates".into(),
                ));
            }
            let between = (steps / updates as u64) as usize;
            match bench::run_coupled_bench(&s, updates, between) {
                Ok(r) => {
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
                    if let Some(path) = json {
                        let text = serde_json::to_string_pretty(&r).unwrap_or_default();
                        if let Err(e) = std::fs::write(&path, text) {
                            return fail(&AppError::Output(format!(
                                "cannot write {}: {e}",
                                path.display()
                            )));
                        }
                    }
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&e),
            }
        }
        Command::Bench {
            mechanics: true,
            side,
            linear,
            ordering,
            formulation,
            json,
            ..
        } => {
            let mut rows = Vec::new();
            let mut configs: Vec<(bool, String, EliminationOrder)> = Vec::new();
            let mut orders = Vec::new();
            for o in &ordering {
                orders.push(match o.as_str() {
                    "nd" => EliminationOrder::NestedDissection,
                    "amd" => EliminationOrder::Amd,
                    other => {
                        return fail(&AppError::Input(format!(
                            "--ordering {other}: expected nd or amd"
                        )))
                    }
                });
            }
            for f in &formulation {
                match f.as_str() {
                    "taylor-hood" => {
                        for (k, (l, order)) in linear
                            .iter()
                            .flat_map(|l| orders.iter().map(move |o| (l, *o)))
                            .enumerate()
                        {
                            // LU uses faer's column ordering whatever --ordering says: once.
                            if l == "lu" && k % orders.len() != 0 {
                                continue;
                            }
                            configs.push((false, l.clone(), order));
                        }
                    }
                    "mixed-primal" => {
                        configs.push((true, "lu".into(), EliminationOrder::NestedDissection))
                    }
                    other => {
                        return fail(&AppError::Input(format!(
                            "--formulation {other}: expected taylor-hood or mixed-primal"
                        )))
                    }
                }
            }
            for (mixed, l, order) in configs {
                let method = match l.as_str() {
                    "ldlt" => SaddleMethod::Ldlt,
                    "lu" => SaddleMethod::Lu,
                    other => {
                        return fail(&AppError::Input(format!(
                            "--linear {other}: expected ldlt or lu"
                        )))
                    }
                };
                match bench::run_mechanics_bench(side, method, order, mixed) {
                    Ok(r) => {
                        println!(
                            "mechanics bench ({} threads), {}: {} vertices, {} dofs, {} ({}): {} Newton its, {} factorisations; setup {:.2} s, symbolic {:.2} s, assembly {:.2} s, factorisation {:.2} s (first {:.2} s, refactorisation {:.2} s each), solves {:.2} s; Newton {:.2} s, total {:.2} s; factor nnz {:.3e}; sigma11 error {:.2e}",
                            r.threads, r.formulation, r.vertices, r.dofs, r.linear, r.ordering, r.newton_iterations,
                            r.factorizations, r.setup_s, r.symbolic_s, r.assembly_s, r.factorization_s,
                            r.first_factorization_s, r.refactorization_s, r.solve_s, r.newton_s, r.total_s,
                            r.factor_nnz as f64, r.sigma11_error
                        );
                        rows.push(r);
                    }
                    Err(e) => return fail(&AppError::Numerical(format!("mechanics bench: {e}"))),
                }
            }
            if rows.len() > 1 {
                let base = &rows[0];
                for r in &rows[1..] {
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
            if let Some(path) = json {
                let text = if rows.len() == 1 {
                    serde_json::to_string_pretty(&rows[0])
                } else {
                    serde_json::to_string_pretty(&rows)
                }
                .unwrap_or_default();
                if let Err(e) = std::fs::write(&path, text) {
                    return fail(&AppError::Output(format!(
                        "cannot write {}: {e}",
                        path.display()
                    )));
                }
            }
            ExitCode::SUCCESS
        }
        Command::Bench {
            nodes,
            steps,
            dt,
            mass,
            json,
            ..
        } => {
            let mass = match mass.as_str() {
                "lumped" => MassKind::Lumped,
                "consistent" => MassKind::Consistent,
                "mixed" => MassKind::Mixed,
                other => {
                    return fail(&AppError::Input(format!(
                        "--mass {other}: expected lumped, consistent or mixed"
                    )))
                }
            };
            if !(dt > 0.0 && dt.is_finite()) || steps == 0 {
                return fail(&AppError::Input("--dt must be > 0 and --steps >= 1".into()));
            }
            let (bw, rows) = bench::run_bench(&nodes, steps, dt, mass);
            if rows.is_empty() {
                return fail(&AppError::Input(
                    "bench: no configuration could run (see the messages above)".into(),
                ));
            }
            println!(
                "memory bandwidth (triad, {} threads): {:.1} GB/s",
                rayon::current_num_threads(),
                bw / 1e9
            );
            println!(
                "{:>8} {:>9} {:>6} {:>9} {:>12} {:>9} {:>9} {:>9} {:>7} {:>9}",
                "nodes",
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
            for r in &rows {
                println!(
                    "{:>8} {:>9} {:>6} {:>9.3} {:>12.3e} {:>9.3} {:>9.3} {:>9.1} {:>7.2} {:>9.2}",
                    r.nodes,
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
            // Ratios to the default solver (CG, operator in double precision) of the same mesh.
            for base in rows
                .iter()
                .filter(|r| r.precision == Some(OperatorPrecision::Double))
            {
                for r in rows
                    .iter()
                    .filter(|r| r.nodes == base.nodes && !std::ptr::eq(*r, base))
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
            if let Some(path) = json {
                let text = serde_json::to_string_pretty(&rows).unwrap_or_default();
                if let Err(e) = std::fs::write(&path, text) {
                    return fail(&AppError::Output(format!(
                        "cannot write {}: {e}",
                        path.display()
                    )));
                }
            }
            ExitCode::SUCCESS
        }
    }
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |v| format!("{v:.4}"))
}
