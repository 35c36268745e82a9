//! The commands other than `bench`: each loads its input, calls the library and prints the
//! report a user reads.

use super::exit::CommandError;
use super::{FigureArg, ShardArg};
use mefsim::analysis::ellipticity::{diffusion_eigenvalues, predicted_cv_ratio};
use mefsim::io::config::{ModelKind, Scenario, DEFAULT_SCENARIO};
use mefsim::sim::driver::{MeshSummary, TimeSummary};
use mefsim::sim::observers::progress::Progress;
use mefsim::sim::observers::CvSummary;
use mefsim::sim::quasi_static::{DofsEntry, IncrementEntry};
use mefsim::sim::scenario::{self, build_quasi_static, build_simulation, RunOptions};
use mefsim::sim::Summary;
use mefsim::studies::{reproduce, sweep as sweeps};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A progress bar on a terminal, log lines otherwise (Slurm, nohup, CI).
fn terminal_progress() -> Progress {
    if std::io::stderr().is_terminal() {
        Progress::Bar
    } else {
        Progress::Log
    }
}

/// `out/<stem of file>` (`fallback` for a file without a stem).
fn default_out(file: &Path, fallback: &str) -> PathBuf {
    PathBuf::from("out").join(
        file.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| fallback.into()),
    )
}

/// `--jobs`, or the number of cores.
fn jobs_or_cores(jobs: Option<u64>) -> usize {
    jobs.map_or_else(rayon::current_num_threads, |j| j as usize)
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or("n/a".into(), |v| format!("{v:.4}"))
}

/// A flag that the first Ctrl-C (SIGINT, or SIGTERM) sets, so that the run stops after its
/// current step with a checkpoint of it (exit 130; `--resume` continues). A signal more than a
/// second after the first exits at once, as an uncaught signal would; one sooner is taken for
/// the same request delivered twice (`timeout` signals the process and then its group).
fn stop_on_ctrl_c() -> Arc<AtomicBool> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    let mut first: Option<Instant> = None;
    let installed = ctrlc::set_handler(move || match first {
        Some(t) if t.elapsed() > Duration::from_secs(1) => std::process::exit(130),
        Some(_) => {}
        None => {
            first = Some(Instant::now());
            flag.store(true, Ordering::Relaxed);
            eprintln!("\nmefsim: stopping after this step with a checkpoint (Ctrl-C again to stop at once)");
        }
    });
    if let Err(e) = installed {
        eprintln!("mefsim: Ctrl-C will stop the run without a checkpoint ({e})");
    }
    stop
}

/// `mefsim run`.
pub fn run(
    file: &Path,
    out: Option<PathBuf>,
    set: &[String],
    quiet: bool,
    resume: bool,
    force: bool,
) -> Result<(), CommandError> {
    let s = Scenario::load(file, set)?;
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(s.name()));
    eprintln!(
        "mefsim: running {} -> {}",
        file.display(),
        out_dir.display()
    );
    let opts = RunOptions {
        out_dir: out_dir.clone(),
        progress: match (quiet, std::io::stderr().is_terminal()) {
            (true, _) => Progress::Hidden,
            (false, true) => Progress::Bar,
            (false, false) => Progress::Log,
        },
        resume,
        refuse_previous_run: !force,
        stop: Some(stop_on_ctrl_c()),
    };
    let summary = scenario::run(&s, &opts)?;
    if s.scenario.model == ModelKind::Mechanics {
        report_mechanics(&summary);
    } else {
        report_electrophysiology(&summary);
    }
    eprintln!("outputs in {}", out_dir.display());
    Ok(())
}

fn nodes_and_wall(summary: &Summary) -> (usize, f64) {
    (
        summary
            .get::<MeshSummary>("mesh")
            .map_or(0, |m| m.quality.nodes),
        summary.get::<f64>("wall_seconds").copied().unwrap_or(0.0),
    )
}

fn report_mechanics(summary: &Summary) {
    let (nodes, wall) = nodes_and_wall(summary);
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
}

fn report_electrophysiology(summary: &Summary) {
    let (nodes, wall) = nodes_and_wall(summary);
    let cv = summary
        .get::<CvSummary>("conduction_velocity")
        .cloned()
        .unwrap_or_default();
    let time = summary.get::<TimeSummary>("time");
    // Adaptive runs count steps of Δt and name the steps taken.
    let taken = time
        .and_then(|t| t.adaptive.as_ref())
        .map_or(String::new(), |a| format!(" ({} taken)", a.steps_taken));
    eprintln!(
        "done: {} nodes, {} steps{taken} to t = {}, {:.1} s wall; CV x = {}, y = {}, ratio = {}",
        nodes,
        time.map_or(0, |t| t.steps),
        time.map_or(0.0, |t| (t.t_end * 1e9).round() / 1e9),
        wall,
        fmt_opt(cv.x),
        fmt_opt(cv.y),
        fmt_opt(cv.ratio)
    );
}

/// `mefsim check`.
pub fn check(file: &Path, set: &[String]) -> Result<(), CommandError> {
    let s = Scenario::load(file, set)?;
    if s.scenario.model == ModelKind::Mechanics {
        let p = build_quasi_static(&s)?;
        let q = p.mesh().quality();
        let c = p.solver().dof_counts();
        println!(
            "{}: ok (mechanics, {}: {} vertices, {} triangles, min angle {:.1}°, {} dofs, {} constrained, {} increments, {} probes)",
            file.display(),
            c.formulation,
            q.nodes,
            q.triangles,
            q.min_angle_deg,
            p.solver().n_dofs(),
            c.constrained,
            p.schedule().len(),
            p.probes().len()
        );
        return Ok(());
    }
    let p = build_simulation(&s)?;
    let q = p.mesh().quality();
    println!(
        "{}: ok ({} nodes, {} triangles, min angle {:.1}°, {} steps of dt = {}, {} probes)",
        file.display(),
        q.nodes,
        q.triangles,
        q.min_angle_deg,
        p.steps_to(s.time.t_end),
        s.time.dt,
        p.probes().len()
    );
    Ok(())
}

/// `mefsim config`.
pub fn config(default: bool) -> Result<(), CommandError> {
    if default {
        print!("{DEFAULT_SCENARIO}");
    } else {
        println!("use `mefsim config --default` to print the commented default scenario");
    }
    Ok(())
}

/// `mefsim cell`: `stimulus` is (amplitude, start, duration).
pub fn cell(
    scenario: &Path,
    out: Option<PathBuf>,
    set: &[String],
    stimulus: [f64; 3],
    t_end: Option<f64>,
) -> Result<(), CommandError> {
    let s = Scenario::load(scenario, set)?;
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}-cell", s.name())));
    let [amplitude, start, duration] = stimulus;
    let protocol = mefsim::studies::cell::CellProtocol {
        amplitude,
        start,
        duration,
        t_end: t_end.unwrap_or(s.time.t_end),
    };
    let c = mefsim::studies::cell::run_cell(&s, protocol, &out)?;
    let ap = c.action_potential;
    println!(
        "{}: rest {:.6}, peak {:.6} at t = {:.4}, APD50 {:.4}, APD90 {:.4} (dt = {}, {}) -> {}/cell.csv, cell.json",
        c.model,
        ap.rest,
        ap.peak,
        ap.t_peak,
        ap.apd50,
        ap.apd90,
        c.dt,
        c.scheme,
        out.display()
    );
    Ok(())
}

/// `mefsim reproduce all`.
fn reproduce_all(out: Option<PathBuf>, quick: bool, set: &[String]) -> Result<(), CommandError> {
    let out = out.unwrap_or_else(|| PathBuf::from("out").join("all"));
    let lines =
        mefsim::studies::reproduce_all::reproduce_all(&out, quick, set, terminal_progress())?;
    for l in lines {
        println!("{l}");
    }
    Ok(())
}

/// `mefsim reproduce`.
pub fn reproduce(
    figure: FigureArg,
    out: Option<PathBuf>,
    quick: bool,
    set: &[String],
) -> Result<(), CommandError> {
    use reproduce::Figure;
    let (fig, name) = match figure {
        FigureArg::All => return reproduce_all(out, quick, set),
        FigureArg::Fig2a => (Figure::Fig2a, "fig2a"),
        FigureArg::Fig2b => (Figure::Fig2b, "fig2b"),
        FigureArg::Fig2c => (Figure::Fig2c, "fig2c"),
        FigureArg::Fig3 => (Figure::Fig3, "fig3"),
        FigureArg::Fig4 => (Figure::Fig4, "fig4"),
        FigureArg::Fig5 => (Figure::Fig5, "fig5"),
        FigureArg::Fig6 => (Figure::Fig6, "fig6"),
        FigureArg::MefCompetition => (Figure::MefCompetition, "mef-competition"),
    };
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(name));
    for l in reproduce::reproduce(fig, &out, quick, set, terminal_progress())? {
        println!("{l}");
    }
    Ok(())
}

/// What `mefsim sweep` does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SweepMode {
    /// Run the selected points (a shard, then a merge, or one point).
    Run(sweeps::Selection),
    /// Print the points.
    List,
    /// Merge the results found.
    Merge,
}

impl SweepMode {
    /// The mode of the flags (clap refuses the conflicting ones).
    ///
    /// # Errors
    /// `--merge` with `--shard` or `--point`; `--shard slurm` outside a Slurm array task.
    pub fn of(
        shard: Option<ShardArg>,
        point: Option<usize>,
        list: bool,
        merge: bool,
    ) -> Result<Self, CommandError> {
        if merge && (shard.is_some() || point.is_some()) {
            return Err(CommandError::Usage(
                "--merge joins the results found: it takes no --shard or --point".into(),
            ));
        }
        Ok(match (shard, point) {
            _ if list => Self::List,
            _ if merge => Self::Merge,
            (_, Some(k)) => Self::Run(sweeps::Selection::Point(k)),
            (Some(s), None) => {
                let (i, n) = resolve_shard(s)?;
                Self::Run(sweeps::Selection::Shard(i, n))
            }
            (None, None) => Self::Run(sweeps::Selection::Shard(0, 1)),
        })
    }
}

/// `(i, n)` of a `--shard`: as given, or this task's place in its Slurm job array.
///
/// # Errors
/// [`CommandError::Usage`] naming the variable that is missing or inconsistent.
pub fn resolve_shard(shard: ShardArg) -> Result<(usize, usize), CommandError> {
    let var = |name: &str| -> Result<Option<usize>, CommandError> {
        match std::env::var(name) {
            Err(_) => Ok(None),
            Ok(v) => v.trim().parse().map(Some).map_err(|_| {
                CommandError::Usage(format!("--shard slurm: {name} = `{v}` is not a count"))
            }),
        }
    };
    let ShardArg::Fixed(i, n) = shard else {
        let need = |name: &str| {
            var(name)?.ok_or_else(|| {
                CommandError::Usage(format!(
                    "--shard slurm: {name} is not set (run inside a Slurm job array, sbatch --array=...)"
                ))
            })
        };
        let (id, min, count) = (
            need("SLURM_ARRAY_TASK_ID")?,
            need("SLURM_ARRAY_TASK_MIN")?,
            need("SLURM_ARRAY_TASK_COUNT")?,
        );
        let step = var("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
        let offset = id.checked_sub(min).filter(|o| o % step == 0);
        return match offset.map(|o| o / step) {
            Some(i) if i < count => Ok((i, count)),
            _ => Err(CommandError::Usage(format!(
                "--shard slurm: task {id} is not one of the {count} tasks from {min} in steps of {step}: an array of shards needs evenly spaced task ids (sbatch --array=0-{}).",
                count.saturating_sub(1)
            ))),
        };
    };
    Ok((i, n))
}

/// `mefsim sweep`.
pub fn sweep(
    file: &Path,
    out: Option<PathBuf>,
    mode: SweepMode,
    jobs: Option<u64>,
) -> Result<(), CommandError> {
    let out = out.unwrap_or_else(|| default_out(file, "sweep"));
    let selection = match mode {
        SweepMode::List => {
            for l in sweeps::list(file)? {
                println!("{l}");
            }
            return Ok(());
        }
        SweepMode::Merge => {
            for l in sweeps::merge(file, &out)? {
                println!("{l}");
            }
            return Ok(());
        }
        SweepMode::Run(selection) => selection,
    };
    let lines = sweeps::sweep(
        file,
        &sweeps::SweepOptions {
            out: out.clone(),
            selection,
            jobs: jobs_or_cores(jobs),
            progress: terminal_progress(),
        },
    )?;
    for l in lines {
        println!("{l}");
    }
    Ok(())
}

/// `mefsim fit`.
///
/// # Errors
/// The fit's failure.
pub fn fit(
    file: &Path,
    out: Option<PathBuf>,
    quick: bool,
    jobs: Option<u64>,
    shard: Option<ShardArg>,
) -> Result<(), CommandError> {
    let shard = shard.map(resolve_shard).transpose()?;
    let out = out.unwrap_or_else(|| default_out(file, "fit"));
    let lines = mefsim::studies::fit::fit(
        file,
        &mefsim::studies::fit::FitOptions {
            out,
            quick,
            jobs: jobs_or_cores(jobs),
            shard: shard.unwrap_or((0, 1)),
            progress: terminal_progress(),
            log: true,
        },
    )?;
    for l in lines {
        println!("{l}");
    }
    Ok(())
}

/// The fibred-tissue options of `mefsim ellipticity` (all `None`: the paper's law).
#[derive(Debug, Clone, Copy, Default)]
pub struct FibredTissue {
    /// σ_l.
    pub sigma_l: Option<f64>,
    /// σ_t.
    pub sigma_t: Option<f64>,
    /// Fibre angle from s1, degrees.
    pub fibre_angle: Option<f64>,
    /// How the stress acts on D_t.
    pub combination: Option<mefsim::physics::Combination>,
}

impl FibredTissue {
    fn is_given(&self) -> bool {
        self.sigma_l.is_some()
            || self.sigma_t.is_some()
            || self.fibre_angle.is_some()
            || self.combination.is_some()
    }
}

/// `mefsim ellipticity`.
pub fn ellipticity(
    d1: f64,
    d2: f64,
    d0: f64,
    stress: Option<&[f64]>,
    tissue: &FibredTissue,
) -> Result<(), CommandError> {
    let s = match stress {
        Some([a, b]) => [*a, *b],
        Some(other) => {
            return Err(CommandError::Usage(format!(
                "--stress takes two principal stresses s1,s2, got {} values",
                other.len()
            )))
        }
        None => [
            mefsim::physics::hyperelastic::MooneyRivlin::default().uniaxial_cauchy_stress(1.2),
            0.0,
        ],
    };
    if ![d0, d1, d2, s[0], s[1]].iter().all(|v| v.is_finite()) || d0 <= 0.0 {
        return Err(CommandError::Usage(
            "ellipticity: D0 must be > 0 and every value finite".into(),
        ));
    }
    if tissue.is_given() {
        return fibred_ellipticity(d1, d2, d0, s, tissue);
    }
    let [e1, e2] = diffusion_eigenvalues(d0, d1, d2, s);
    println!(
        "stress (s1, s2) = ({}, {}), D0 = {d0}, D1 = {d1}, D2 = {d2}",
        s[0], s[1]
    );
    println!("eigenvalues of d: {e1:.6} (along s1), {e2:.6} (along s2)");
    match predicted_cv_ratio(d1, d2, s) {
        Some(r) => println!(
            "elliptic (d positive definite); planar-front CV ratio along s1 / s2 = sqrt({e1:.6} / {e2:.6}) = {r:.4}"
        ),
        None => println!(
            "NOT elliptic: d has a non-positive eigenvalue; the monodomain problem is ill-posed (mefsim refuses such runs or marks them as propagation faults)"
        ),
    }
    Ok(())
}

/// The fibred-tissue law at principal stresses `s` (s1 along x): d, its eigenvalues and
/// directions, the verdict, the planar-front speeds along s1 and s2 relative to each other.
fn fibred_ellipticity(
    d1: f64,
    d2: f64,
    d0: f64,
    s: [f64; 2],
    tissue: &FibredTissue,
) -> Result<(), CommandError> {
    use mefsim::physics::diffusion::{DiffusionLaw, TissueDiffusion};
    use mefsim::physics::Combination;
    let (sigma_l, sigma_t) = (tissue.sigma_l.unwrap_or(d0), tissue.sigma_t.unwrap_or(d0));
    let angle = tissue.fibre_angle.unwrap_or(0.0);
    if ![sigma_l, sigma_t].iter().all(|v| v.is_finite() && *v > 0.0) || !angle.is_finite() {
        return Err(CommandError::Usage(
            "ellipticity: --sigma-l and --sigma-t must be > 0 and --fibre-angle finite".into(),
        ));
    }
    let law = TissueDiffusion {
        sigma_l,
        sigma_t,
        d0,
        d1,
        d2,
        combination: tissue.combination.unwrap_or(Combination::Multiplicative),
    };
    let fibre = nalgebra::Vector2::new(angle.to_radians().cos(), angle.to_radians().sin());
    let d = law.spatial(&nalgebra::Matrix2::new(s[0], 0.0, 0.0, s[1]), &fibre);
    let [lo, hi] = mefsim::physics::diffusion::symmetric_eigenvalues(&d);
    println!(
        "stress (s1, s2) = ({}, {}) with s1 along x, fibre at {angle} degrees from x",
        s[0], s[1]
    );
    println!("{}", law.describe());
    println!(
        "d = [[{:.6}, {:.6}], [{:.6}, {:.6}]], eigenvalues {lo:.6} and {hi:.6}",
        d[(0, 0)],
        d[(0, 1)],
        d[(1, 0)],
        d[(1, 1)]
    );
    if lo > 0.0 {
        println!(
            "elliptic (d positive definite); planar-front CV ratio along s1 / s2 = sqrt({:.6} / {:.6}) = {:.4}",
            d[(0, 0)],
            d[(1, 1)],
            (d[(0, 0)] / d[(1, 1)]).sqrt()
        );
    } else {
        println!(
            "NOT elliptic: d has a non-positive eigenvalue; the monodomain problem is ill-posed (mefsim refuses such runs or marks them as propagation faults)"
        );
    }
    Ok(())
}
