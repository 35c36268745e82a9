//! The command line: the commands and their flags (clap), each handled by a function that
//! calls the library and prints its report.

mod bench;
mod commands;
pub mod exit;

use clap::{Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

/// mefsim — mechano-electric feedback simulator: excitable reaction–diffusion (Nash–Panfilov)
/// on 2D unstructured triangle meshes, with the stress-assisted diffusion law of Cherubini et al.
#[derive(Parser)]
#[command(version, about, long_about = None, after_help = exit::EXIT_CODES)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// A figure of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FigureArg {
    /// Ellipticity map for unit stress.
    Fig2a,
    /// Stresses at the probes under 20 % stretch and the admissible (D1, D2) region.
    Fig2b,
    /// CV_x / CV_y over a (D1, D2) sweep of target patterns.
    Fig2c,
    /// Target patterns under stretch for three (D1, D2).
    Fig3,
    /// Spirals under stretch: V/r panels, GIF, tips.
    Fig4,
    /// Tensor glyphs of D0 C⁻¹, D and S.
    Fig5,
    /// Tip trajectories under mechanical pacing.
    Fig6,
    /// CV against the stretch with the stretch-activated current (SAC), stress-assisted
    /// diffusion (SAD) and both, and which leave the tissue excitable.
    MefCompetition,
    /// Every figure of the paper, fig2a to fig6, as one resumable job, with one page
    /// (README.md) of their resolutions, accuracies, wall times and pictures; about 40 GB
    /// (--quick: 0.5 GB), refused before it starts on a disk with less free space.
    All,
}

/// The saddle-point solver of the Taylor–Hood Newton systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LinearArg {
    /// Sign-regularised supernodal LDLᵀ with iterative refinement.
    Ldlt,
    /// Sparse LU with partial pivoting.
    Lu,
}

/// A mechanics discretisation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FormulationArg {
    /// P2 displacement, P1 pressure.
    TaylorHood,
    /// Row-wise RT0 stress, stabilised BDM1 displacement, P0 pressure (LU).
    MixedPrimal,
}

/// The elimination order of the LDLᵀ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OrderingArg {
    /// Geometric nested dissection of the P2 nodes.
    Nd,
    /// Approximate minimum degree.
    Amd,
}

/// The mass matrix of the EP step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MassArg {
    /// Row-sum lumped.
    Lumped,
    /// Consistent P1.
    Consistent,
    /// The average of the two (the bundled scenarios' default).
    Mixed,
}

/// The time scheme of the EP step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SchemeArg {
    /// The paper's: diffusion implicit (backward Euler), reaction explicit; first order.
    SemiImplicit,
    /// SBDF2: BDF2 diffusion, reaction extrapolated; second order.
    Sbdf2,
    /// CNAB: Crank–Nicolson diffusion, Adams–Bashforth 2 reaction; second order.
    Cnab,
}

/// `--shard`: `I/N`, or `slurm` for the task's place in a Slurm job array.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShardArg {
    /// Run only the points with index ≡ I (mod N).
    Fixed(usize, usize),
    /// I = (SLURM_ARRAY_TASK_ID − SLURM_ARRAY_TASK_MIN) / SLURM_ARRAY_TASK_STEP,
    /// N = SLURM_ARRAY_TASK_COUNT.
    Slurm,
}

fn parse_shard(s: &str) -> Result<ShardArg, String> {
    if s.trim() == "slurm" {
        return Ok(ShardArg::Slurm);
    }
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("`{s}`: --shard takes I/N, e.g. 0/4, or slurm"))?;
    match (i.trim().parse::<usize>(), n.trim().parse::<usize>()) {
        (Ok(i), Ok(n)) if n >= 1 && i < n => Ok(ShardArg::Fixed(i, n)),
        _ => Err(format!("`{s}`: --shard I/N needs integers with 0 <= I < N")),
    }
}

/// A time step: a finite number > 0.
fn parse_dt(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}`: expected a finite number > 0")),
    }
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario and write VTU/PVD, PNG, CSV and summary.json: the excitable medium
    /// (`scenario.model = "electrophysiology"`, the default), the finite-strain mechanics
    /// (`"mechanics"`) or both coupled (`"electromechanics"`). `--set maps.enabled=true` adds
    /// the per-beat maps (activation, repolarisation, APD, diastolic interval, CV vectors:
    /// maps.pvd, maps.csv, png/maps/; docs/maps.md).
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
    /// The action potential of one cell of a scenario's kinetics (`[electro]`, `time.dt`,
    /// `time.scheme`), without diffusion: from rest, a stimulus current, then cell.csv (t, V,
    /// every state variable, Ta) and cell.json (rest, peak, APD50, APD90, the scheme), e.g.
    /// `mefsim cell scenarios/spiral-fenton-karma.toml --set electro.parameters.tau_d=0.2`.
    Cell {
        /// Scenario file (its `[electro]`, `time.dt` and `time.scheme`).
        scenario: PathBuf,
        /// Output folder [default: out/<scenario name>-cell].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Overrides, as for `run`.
        #[arg(long = "set", value_name = "SECTION.KEY=VALUE")]
        set: Vec<String>,
        /// Stimulus current added to dV/dt (per unit of the model's time).
        #[arg(long, default_value_t = 0.5, allow_hyphen_values = true)]
        amplitude: f64,
        /// Stimulus start.
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        start: f64,
        /// Stimulus duration.
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        duration: f64,
        /// End of the run [default: the scenario's time.t_end].
        #[arg(long, allow_hyphen_values = true)]
        t_end: Option<f64>,
    },
    /// Validate a scenario (keys, ranges, mesh, probes, stimuli, time step; electromechanics:
    /// the boundary conditions and the ellipticity of the initial loaded state) without
    /// time stepping.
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
    /// glyphs of D0 C⁻¹, D, S), fig6 (tip trajectories under mechanical pacing); and beyond the
    /// paper mef-competition (CV along and across the stretch against the stretch for the
    /// stretch-activated current, stress-assisted diffusion and both, with which runs stay
    /// excitable). Each writes FIGURE.png, its data (CSV, run folders) and FIGURE.md, a report
    /// that embeds the picture with what it shows and the measured numbers; `all` makes fig2a
    /// to fig6 into DIR/<figure>/ with one page, DIR/README.md.
    Reproduce {
        /// The figure.
        #[arg(value_enum)]
        figure: FigureArg,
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
    /// Sweep any numeric scenario keys (grid, list, Latin hypercube or Halton design; the
    /// (D1, D2) grid of Figure 2c is sweeps/fig2c.toml): points in parallel, one result file
    /// each as it finishes, resumable, shardable over a job array or GNU parallel; then merge
    /// into sweep.csv (one column per key) and sweep.png (docs/cluster.md).
    Sweep {
        /// Sweep file (TOML): scenario, set = [...], design, [[parameter]] key = "...", from,
        /// to, steps (or values = [...]), record = [...] (docs/cluster.md).
        sweep: PathBuf,
        /// Output folder [default: out/<sweep file stem>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run only the points with index ≡ i (mod n), e.g. `--shard 3/16`; `--shard slurm`
        /// takes i and n from the Slurm job array (SLURM_ARRAY_TASK_ID relative to
        /// SLURM_ARRAY_TASK_MIN, SLURM_ARRAY_TASK_COUNT).
        #[arg(long, value_name = "I/N|slurm", value_parser = parse_shard, conflicts_with_all = ["point", "list"])]
        shard: Option<ShardArg>,
        /// Run point K alone, without merging (one point per job: GNU parallel, a job array
        /// over points); `--list` gives the indices.
        #[arg(long, value_name = "K", conflicts_with = "list")]
        point: Option<usize>,
        /// Print every point's index and values as CSV, and run nothing.
        #[arg(long, conflicts_with = "merge")]
        list: bool,
        /// Parallel points [default: number of cores]; with --point, the threads of that point's
        /// run.
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        jobs: Option<u64>,
        /// Only merge the results found (e.g. after all shards finished).
        #[arg(long)]
        merge: bool,
    },
    /// Fit scenario parameters (any numeric keys, with bounds) to an observed activation map
    /// (CSV x, y, t[, weight]; empty t = missing): a coarse grid (parallel, shardable), then
    /// Nelder–Mead, then a linearised uncertainty. Resumable: evaluations are cached in
    /// OUT/evaluations/. Writes summary.json (estimates, standard errors, 95 % intervals),
    /// landscape.csv/png, comparison.csv, png/comparison.png and the fitted run in OUT/best/
    /// (docs/fitting.md).
    Fit {
        /// Fit file (TOML): scenario, set = [...], data, [[parameter]] key/from/to/grid,
        /// [optimiser], [quick].
        fit: PathBuf,
        /// Output folder [default: out/<fit file stem>].
        #[arg(long)]
        out: Option<PathBuf>,
        /// The CI-sized fit of the file's [quick] section. A fit file without [quick] runs as
        /// written, with a notice on stderr and in summary.json's notes.
        #[arg(long)]
        quick: bool,
        /// Parallel evaluations of the grid and the uncertainty [default: number of cores].
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        jobs: Option<u64>,
        /// Evaluate only the grid points with index ≡ i (mod n), then stop (a job array;
        /// `--shard slurm` as for sweep); a final `mefsim fit` without --shard, on the same
        /// --out, finishes the fit.
        #[arg(long, value_name = "I/N|slurm", value_parser = parse_shard)]
        shard: Option<ShardArg>,
    },
    /// Eigenvalues of d(σ) = D0 (I + D1 σ + D2 σσ) for principal stresses (s1, s2), the
    /// ellipticity verdict and the predicted planar-front ratio CV_x / CV_y = √(d_xx / d_yy).
    /// With --sigma-l/--sigma-t, the law of fibred tissue: the tissue tensor
    /// D_t = σ_t I + (σ_l − σ_t) f⊗f with the fibre at --fibre-angle degrees from s1, and the
    /// stress acting by --combination (docs/tissue.md).
    Ellipticity {
        /// D1 (1/stress).
        #[arg(long, allow_hyphen_values = true)]
        d1: f64,
        /// D2 (1/stress²).
        #[arg(long, allow_hyphen_values = true)]
        d2: f64,
        /// D0 (> 0).
        #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
        d0: f64,
        /// Principal stresses s1,s2 [default: the 20 % uniaxial stretch of incompressible
        /// Mooney–Rivlin with c1 = 6, c2 = 2: σ11 = 2(c1+c2)(1.2² − 1.2⁻²) = 11.9289, σ22 = 0].
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        stress: Option<Vec<f64>>,
        /// Fibred tissue: σ_l, the diffusivity along the fibre [default: D0].
        #[arg(long, allow_hyphen_values = true)]
        sigma_l: Option<f64>,
        /// Fibred tissue: σ_t, the diffusivity across the fibre [default: D0].
        #[arg(long, allow_hyphen_values = true)]
        sigma_t: Option<f64>,
        /// Fibred tissue: the fibre's angle from the s1 direction, degrees, in the current
        /// configuration [default: 0].
        #[arg(long, allow_hyphen_values = true)]
        fibre_angle: Option<f64>,
        /// Fibred tissue: how the stress acts on D_t.
        #[arg(long, value_enum)]
        combination: Option<CombinationArg>,
    },
    /// Measure electrophysiology throughput (node-steps/s) on the 250 × 250 domain with CG (the
    /// operator in f64, the default, and in f32) and Cholesky, with ratios to the default, or with
    /// `--mechanics` one full Newton solve of the 20% uniaxial stretch (Taylor–Hood P2/P1),
    /// or with `--coupled` each stage of a coupled mechanics update against the EP step.
    Bench(bench::BenchArgs),
}

/// Runs the parsed command; returns the process exit code.
pub fn dispatch(cli: Cli) -> std::process::ExitCode {
    let result = match cli.command {
        Command::Run {
            scenario,
            out,
            set,
            quiet,
            resume,
            force,
        } => commands::run(&scenario, out, &set, quiet, resume, force),
        Command::Check { scenario, set } => commands::check(&scenario, &set),
        Command::Cell {
            scenario,
            out,
            set,
            amplitude,
            start,
            duration,
            t_end,
        } => commands::cell(&scenario, out, &set, [amplitude, start, duration], t_end),
        Command::Config { default } => commands::config(default),
        Command::Reproduce {
            figure,
            out,
            quick,
            set,
        } => commands::reproduce(figure, out, quick, &set),
        Command::Sweep {
            sweep,
            out,
            shard,
            point,
            list,
            jobs,
            merge,
        } => commands::SweepMode::of(shard, point, list, merge)
            .and_then(|mode| commands::sweep(&sweep, out, mode, jobs)),
        Command::Fit {
            fit,
            out,
            quick,
            jobs,
            shard,
        } => commands::fit(&fit, out, quick, jobs, shard),
        Command::Ellipticity {
            d1,
            d2,
            d0,
            stress,
            sigma_l,
            sigma_t,
            fibre_angle,
            combination,
        } => {
            let tissue = commands::FibredTissue {
                sigma_l,
                sigma_t,
                fibre_angle,
                combination: combination.map(CombinationArg::law),
            };
            commands::ellipticity(d1, d2, d0, stress.as_deref(), &tissue)
        }
        Command::Bench(args) => bench::bench(&args),
    };
    exit::report(result)
}

/// `--combination` of `mefsim ellipticity`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CombinationArg {
    /// d = D_t^½ (I + D1 σ + D2 σσ) D_t^½: elliptic exactly where the paper's law is.
    Multiplicative,
    /// d = D_t + D0 (D1 σ + D2 σσ).
    Additive,
}

impl CombinationArg {
    fn law(self) -> mefsim::physics::Combination {
        match self {
            Self::Multiplicative => mefsim::physics::Combination::Multiplicative,
            Self::Additive => mefsim::physics::Combination::Additive,
        }
    }
}
