//! An electromechanics simulation built in Rust, with no scenario file, and an observer of its
//! own: `cargo run --release --example custom_observer [-- OUT_DIR]`.
//!
//! What it shows:
//! * the typed parts of a coupled run: the EP mesh (a 100 × 100 slab, h = 2.5), the
//!   Taylor–Hood mechanics on a coarser mesh (h = 10) stretched 20 % along x, the paper's
//!   stress-assisted law d(σ) = D0 (I + D1 σ) with D1 = 0.02, the staggered strategy (a
//!   mechanics update every time unit), a target-pattern stimulus and two probes;
//! * a user observer, `MeanFields`, that writes the mean transmembrane potential and the
//!   area-weighted mean J = det F of the mechanics every time unit to `OUT_DIR/mean_fields.csv`
//!   and adds a section `mean_fields` to the summary;
//! * the library's own observers next to it (activation times and conduction velocity).
//!
//! What to look at: the mean V rises as the wave fills the slab; the mean J stays 1 to
//! rounding (the material is exactly incompressible); CV_x / CV_y is the stress-assisted
//! anisotropy √(1 + D1 σ11) ≈ 1.11 (σ11 = 11.93 under the 20 % stretch), as
//! `mefsim ellipticity --d1 0.02 --d2 0` predicts.
//!
//! What could go wrong: a D1 that makes d(σ) indefinite is refused when the simulation is
//! built (the stretch is solved first), with the eigenvalues and the place.

use mefsim::coupling::{EllipticityPolicy, Staggered};
use mefsim::io::checkpoint::{Decoder, Encoder};
use mefsim::mesh::unstructured_rectangle_with_vertices;
use mefsim::physics::stimulus::{Region, Stimulus, StimulusKind, Variable};
use mefsim::physics::StressAssistedDiffusion;
use mefsim::sim::observers::{ActivationObserver, ConductionObserver, CvSummary};
use mefsim::sim::{
    CouplingParts, MechanicsParts, Observer, Observers, RunEnd, SimError, Simulation, Summary,
};
use mefsim::solvers::mechanics::{
    newton_linear_params, Mechanics, MechanicsBcs, MechanicsModel, TaylorHood, TaylorHoodSolver,
};
use mefsim::solvers::newton::NewtonParams;
use mefsim::solvers::{DirectMethod, MonodomainParams};
use nalgebra::Matrix2;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The mean V over the EP nodes and the area-weighted mean J of the mechanics, every
/// `every_steps` steps, to a CSV file.
struct MeanFields {
    path: PathBuf,
    every_steps: u64,
    rows: Vec<(f64, f64, f64)>,
}

impl MeanFields {
    fn sample(&mut self, sim: &Simulation) {
        let v = &sim.state().v;
        let mean_v = v.iter().sum::<f64>() / v.len() as f64;
        let mean_j = sim.coupling().map_or(1.0, |c| {
            let m = &c.mechanics;
            let cells = m
                .solver
                .element_means(&m.state, &m.tension)
                .unwrap_or_default();
            let areas: Vec<f64> = (0..m.mesh.n_triangles())
                .map(|t| {
                    let [a, b, c] = m.mesh.triangle_points(t);
                    0.5 * ((b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])).abs()
                })
                .collect();
            let area: f64 = areas.iter().sum();
            cells.iter().zip(&areas).map(|(c, a)| c.j * a).sum::<f64>() / area
        });
        self.rows.push((sim.time(), mean_v, mean_j));
    }
}

impl Observer for MeanFields {
    fn name(&self) -> &str {
        "mean-fields"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        self.sample(sim);
        Ok(())
    }

    /// The next sample, so that an adaptive step (`time.adaptive`) ends there.
    fn next_event_after(&self, step: u64) -> Option<u64> {
        Some((step / self.every_steps + 1) * self.every_steps)
    }

    fn after_step(&mut self, sim: &Simulation, last: bool) -> Result<(), SimError> {
        if sim.step_count().is_multiple_of(self.every_steps) || last {
            self.sample(sim);
        }
        Ok(())
    }

    /// The rows so far (a resumed run continues the table).
    fn save(&mut self, e: &mut Encoder) -> Result<(), SimError> {
        let flat: Vec<f64> = self.rows.iter().flat_map(|r| [r.0, r.1, r.2]).collect();
        e.f64s(&flat);
        Ok(())
    }

    fn resume(&mut self, _sim: &Simulation, d: &mut Decoder) -> Result<(), SimError> {
        let flat = d
            .f64s()
            .map_err(|source| mefsim::sim::ResumeError::Section {
                section: "mean-fields".into(),
                source,
            })?;
        self.rows = flat.chunks(3).map(|c| (c[0], c[1], c[2])).collect();
        Ok(())
    }

    fn finish(
        &mut self,
        _: &Simulation,
        _: &RunEnd,
        summary: &mut Summary,
    ) -> Result<(), SimError> {
        let write = || -> std::io::Result<()> {
            let mut f = std::fs::File::create(&self.path)?;
            writeln!(f, "t,mean_v,mean_j")?;
            for (t, v, j) in &self.rows {
                writeln!(f, "{t},{v},{j}")?;
            }
            Ok(())
        };
        write().map_err(|e| SimError::output(&self.path, e))?;
        let last = self.rows.last().copied().unwrap_or_default();
        summary.insert("mean_fields", [last.0, last.1, last.2]);
        Ok(())
    }
}

/// What the example measured.
#[derive(Debug)]
struct Outcome {
    rows: Vec<(f64, f64, f64)>,
    cv: CvSummary,
}

/// Builds the coupled simulation of the module documentation on a slab of side `side`, runs
/// it to `t_end` and returns the mean-field table and the conduction velocities.
fn run(out: &Path, side: f64, t_end: f64) -> Result<Outcome, SimError> {
    let (h_ep, h_mech) = (1.25, 10.0);
    let pin = [0.0, 0.5 * side];
    let ep_mesh = unstructured_rectangle_with_vertices(side, side, h_ep, &[pin]).expect("EP mesh");
    let mech_mesh =
        unstructured_rectangle_with_vertices(side, side, h_mech, &[pin]).expect("mechanics mesh");
    let model = MechanicsModel::default();
    let problem = TaylorHood::new(
        &mech_mesh,
        &MechanicsBcs::uniaxial_stretch(0.2 * side, pin),
        &model,
    )?;
    let solver = TaylorHoodSolver::new(
        problem,
        model,
        NewtonParams::default(),
        newton_linear_params(DirectMethod::Ldlt),
    )
    .map_err(SimError::Symbolic)?;
    let law = StressAssistedDiffusion {
        d0: 1.0,
        d1: 0.02,
        d2: 0.0,
        base: Matrix2::identity(),
    };
    let dt = 0.05;
    let coupling = CouplingParts {
        mechanics: MechanicsParts {
            solver: Mechanics::TaylorHood(solver),
            mesh: mech_mesh,
            law: Arc::new(law),
            fibres: None,
            regional: None,
            load_steps: 1,
            initial_tension: 0.2,
            mechanics_every: 1.0,
            beyond_excitable_tissue: false,
            stretch_activated: None,
            solved_ramp: None,
            extrapolate_between_updates: false,
        },
        strategy: Box::new(Staggered::new((1.0 / dt) as u64)),
        policy: EllipticityPolicy::Stop,
    };
    let c = 0.5 * side;
    let mut sim = Simulation::builder(ep_mesh)
        .params(MonodomainParams::with_dt(dt))
        .initial_state(0.0, vec![0.4], 0.2)
        .stimulus(Stimulus {
            kind: StimulusKind::Initial,
            region: Region::Disc {
                center: [c, c],
                radius: 5.0,
            },
            variable: Variable::V,
            value: 1.0,
            amplitude: 1.0,
            start: 0.0,
            duration: 1.0,
        })
        .probe("X0", [c + 12.5, c])
        .probe("X1", [c + 37.5, c])
        .probe("Y0", [c, c + 15.0])
        .probe("Y1", [c, c + 45.0])
        .coupling(coupling)
        .build()?;
    std::fs::create_dir_all(out).map_err(|e| SimError::output(out, e))?;
    let mut observers = Observers::new();
    observers.push(ActivationObserver::new(0.5, None));
    observers.push(ConductionObserver::new(
        Some(["X0".into(), "X1".into()]),
        Some(["Y0".into(), "Y1".into()]),
    ));
    observers.push(MeanFields {
        path: out.join("mean_fields.csv"),
        every_steps: (1.0 / dt) as u64,
        rows: Vec::new(),
    });
    let end = sim.run_until(t_end, &mut observers);
    let mut summary = Summary::new();
    sim.summarize(&mut summary);
    observers.finish(&sim, &end, &mut summary)?;
    if let RunEnd::Failed(e) = end {
        return Err(e);
    }
    summary.write(&out.join("summary.json"))?;
    let rows = std::fs::read_to_string(out.join("mean_fields.csv"))
        .map_err(|e| SimError::output(out.join("mean_fields.csv"), e))?
        .lines()
        .skip(1)
        .map(|l| {
            let v: Vec<f64> = l
                .split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect();
            (v[0], v[1], v[2])
        })
        .collect();
    let cv = summary
        .get::<CvSummary>("conduction_velocity")
        .cloned()
        .unwrap_or_default();
    Ok(Outcome { rows, cv })
}

/// The printed report, and what it must say.
fn report(o: &Outcome) -> String {
    let mut text = String::from("t       mean V    mean J\n");
    for (t, v, j) in o.rows.iter().step_by(5) {
        text.push_str(&format!("{t:6.1}  {v:8.5}  {j:.12}\n"));
    }
    let f = |v: Option<f64>| v.map_or("n/a".to_string(), |x| format!("{x:.4}"));
    text.push_str(&format!(
        "CV_x = {}, CV_y = {}, CV_x / CV_y = {} (sqrt(1 + D1 sigma11) = {:.4})\n",
        f(o.cv.x),
        f(o.cv.y),
        f(o.cv.ratio),
        (1.0 + 0.02 * 11.928888888888888f64).sqrt()
    ));
    text
}

fn check(o: &Outcome) {
    let first = o.rows.first().expect("rows");
    let last = o.rows.last().expect("rows");
    // The wave fills the slab: the mean V grows well above its start (a 5-radius disc).
    assert!(last.1 > 5.0 * first.1, "mean V {} -> {}", first.1, last.1);
    // Exact incompressibility: J = 1 at every quadrature point to rounding (1e-9 leaves room
    // for the Newton tolerance 1e-9 relative).
    for (t, _, j) in &o.rows {
        assert!((j - 1.0).abs() < 1e-9, "mean J {j} at t = {t}");
    }
    // √(1 + D1 σ11) = 1.1129; the coarse h = 2.5 mesh resolves the CV ratio to about 3 %
    // (docs/coupling.md: −0.2 … +1.5 % at h = 1).
    let ratio = o.cv.ratio.expect("both CVs measured");
    let predicted = (1.0 + 0.02 * 11.928888888888888f64).sqrt();
    assert!(
        (ratio / predicted - 1.0).abs() < 0.03,
        "CV ratio {ratio} vs {predicted}"
    );
}

fn main() {
    let out = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("out/custom_observer"));
    match run(&out, 100.0, 40.0) {
        Ok(o) => {
            print!("{}", report(&o));
            check(&o);
            println!(
                "outputs in {} (mean_fields.csv, summary.json)",
                out.display()
            );
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}

#[cfg(test)]
mod tests {
    /// Goal: the example runs and what it prints holds (the checks of `main`).
    #[test]
    fn example_runs_and_its_report_holds() {
        let tmp = tempfile::tempdir().unwrap();
        let o = super::run(tmp.path(), 100.0, 40.0).expect("the example runs");
        print!("{}", super::report(&o));
        super::check(&o);
        assert!(tmp.path().join("mean_fields.csv").exists());
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(tmp.path().join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["mean_fields"][0].as_f64(), Some(40.0));
    }
}
