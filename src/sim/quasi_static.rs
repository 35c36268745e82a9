//! The quasi-static mechanics run (`scenario.model = "mechanics"`, paper eqs. 2.2 and 2.4
//! with a uniform Tₐ): the load ramp of `mechanics.load_steps` increments at t = 0, then, for
//! time-dependent boundary data, one solve per time step t = n·Δt up to `time.t_end`, each a
//! Newton solve with step cuts. [`QuasiStatic::step`] solves the next increment;
//! [`QuasiStatic::run`] is the loop with its observers ([`crate::sim::observers::mechanics`]).
//! A failed increment leaves the state at the last converged one.

use super::error::SimError;
use super::observer::{Observers, RunEnd};
use super::simulation::locate_probes;
use super::summary::Summary;
use crate::analysis::Probe;
use crate::mesh::Mesh;
use crate::solvers::mechanics::recovery::{recover, Recovered};
use crate::solvers::mechanics::Mechanics;
use serde::Serialize;
use std::cell::{Cell, OnceCell};

/// One solve of the schedule: time and load factor at its end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Increment {
    /// Time t at the end of the increment.
    pub t: f64,
    /// Load factor s ∈ (0, 1] at the end of the increment.
    pub s: f64,
}

/// The increments of a run, generated on demand: `load_steps` ramp increments at t = 0, then
/// `time_steps` steps of `dt` at full load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    /// Ramp increments.
    pub load_steps: usize,
    /// Time steps after the ramp (0 for time-independent data).
    pub time_steps: u64,
    /// Time step.
    pub dt: f64,
}

impl Schedule {
    /// Number of increments.
    pub fn len(&self) -> usize {
        self.load_steps + self.time_steps as usize
    }

    /// Whether there is nothing to solve (never for a validated scenario).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether the run is time-stepped after the ramp.
    pub fn is_time_dependent(&self) -> bool {
        self.time_steps > 0
    }

    /// Increment `k` (0-based).
    pub fn get(&self, k: usize) -> Increment {
        if k < self.load_steps {
            Increment {
                t: 0.0,
                s: (k + 1) as f64 / self.load_steps as f64,
            }
        } else {
            Increment {
                t: (k + 1 - self.load_steps) as f64 * self.dt,
                s: 1.0,
            }
        }
    }
}

/// The quasi-static mechanics simulation.
pub struct QuasiStatic {
    mesh: Mesh,
    mesh_source: String,
    solver: Mechanics,
    x: Vec<f64>,
    ta: Vec<f64>,
    probes: Vec<Probe>,
    schedule: Schedule,
    done: usize,
    increments: Vec<IncrementEntry>,
    timings: MechanicsTimings,
    recovered: OnceCell<Recovered>,
    j_range: Cell<[f64; 2]>,
}

impl QuasiStatic {
    /// The run of `solver` on `mesh` with the uniform active tension `ta`, the `probes` and
    /// the `schedule`; the state starts at the reference configuration with the boundary data
    /// of (t, s) = (0, 0).
    ///
    /// # Errors
    /// [`crate::sim::InputError::ProbeOutside`].
    pub fn new(
        mesh: Mesh,
        mesh_source: &str,
        solver: Mechanics,
        ta: f64,
        probes: &[(String, [f64; 2])],
        schedule: Schedule,
    ) -> Result<Self, SimError> {
        let probes = locate_probes(&mesh, probes)?;
        Ok(Self {
            x: solver.initial_state(0.0, 0.0),
            ta: vec![ta; mesh.n_nodes()],
            mesh_source: mesh_source.to_string(),
            mesh,
            solver,
            probes,
            schedule,
            done: 0,
            increments: Vec::new(),
            timings: MechanicsTimings::default(),
            recovered: OnceCell::new(),
            j_range: Cell::new([f64::INFINITY, f64::NEG_INFINITY]),
        })
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The solver.
    pub fn solver(&self) -> &Mechanics {
        &self.solver
    }

    /// The current (last converged) state.
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// Active tension at the vertices.
    pub fn tension(&self) -> &[f64] {
        &self.ta
    }

    /// The increments to solve.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// Increments converged.
    pub fn done(&self) -> usize {
        self.done
    }

    /// The increments solved, with their Newton records.
    pub fn increments(&self) -> &[IncrementEntry] {
        &self.increments
    }

    /// The located probes.
    pub fn probes(&self) -> &[Probe] {
        &self.probes
    }

    /// Wall-clock split of the Newton solves.
    pub fn timings(&self) -> &MechanicsTimings {
        &self.timings
    }

    /// The recovered fields of the current state (computed once per state).
    ///
    /// # Errors
    /// [`SimError::Recovery`] if an element is inverted.
    pub fn recovered(&self) -> Result<&Recovered, SimError> {
        if let Some(r) = self.recovered.get() {
            return Ok(r);
        }
        let r = recover(&self.solver, &self.x, &self.ta).map_err(SimError::Recovery)?;
        self.j_range.set(
            r.cells
                .iter()
                .fold([f64::INFINITY, f64::NEG_INFINITY], |[a, b], c| {
                    [a.min(c.j), b.max(c.j)]
                }),
        );
        Ok(self.recovered.get_or_init(|| r))
    }

    /// Solves the next increment (with step cuts).
    ///
    /// # Errors
    /// [`SimError::Mechanics`] once the cuts are exhausted (the state stays the last converged
    /// one).
    pub fn step(&mut self) -> Result<(), SimError> {
        let k = self.done;
        let inc = self.schedule.get(k);
        let prev = match k {
            0 => Increment { t: 0.0, s: 0.0 },
            _ => self.schedule.get(k - 1),
        };
        let infos =
            self.solver
                .solve_increment(&mut self.x, &self.ta, (prev.t, prev.s), (inc.t, inc.s))?;
        self.recovered = OnceCell::new();
        for i in &infos {
            self.timings.assembly += i.assembly_seconds;
            self.timings.factorization += i.factor_seconds;
            self.timings.solve += i.solve_seconds;
        }
        self.increments.push(IncrementEntry {
            t: inc.t,
            load: inc.s,
            newton_iterations: infos.iter().map(|i| i.iterations).sum(),
            sub_increments: infos.len(),
            residual_history: infos
                .last()
                .map(|i| i.residual_history.clone())
                .unwrap_or_default(),
        });
        self.done = k + 1;
        Ok(())
    }

    /// Solves every increment of the schedule with `observers` watching (started here).
    pub fn run(&mut self, observers: &mut Observers<QuasiStatic>) -> RunEnd {
        self.run_stopped_by(observers, None)
    }

    /// [`Self::run`] that stops before the next increment once `stop` is true
    /// ([`SimError::Interrupted`], without a checkpoint: these runs have none).
    pub fn run_stopped_by(
        &mut self,
        observers: &mut Observers<QuasiStatic>,
        stop: Option<&std::sync::atomic::AtomicBool>,
    ) -> RunEnd {
        if let Err(e) = observers.start(self) {
            return RunEnd::Failed(e);
        }
        while self.done < self.schedule.len() {
            if stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed)) {
                return RunEnd::Failed(SimError::Interrupted {
                    t: self
                        .done
                        .checked_sub(1)
                        .map_or(0.0, |k| self.schedule.get(k).t),
                    checkpoint: None,
                });
            }
            observers.before_step(self);
            if let Err(e) = self.step() {
                return RunEnd::Failed(e);
            }
            let last = self.done == self.schedule.len();
            if let Err(e) = observers.after_step(self, last) {
                return RunEnd::Failed(e);
            }
        }
        RunEnd::Completed
    }

    /// The simulation's sections of summary.json: `mesh`, `dofs`, `probes` (reference and
    /// deformed position, σ = [σ11, σ22, σ12], p and J at each probe), `increments` and
    /// `jacobian_range` (of the last recovered state).
    pub fn summarize(&self, summary: &mut Summary, linear_solver: &str) {
        summary.insert(
            "mesh",
            super::driver::MeshSummary {
                source: self.mesh_source.clone(),
                quality: self.mesh.quality(),
            },
        );
        let counts = self.solver.dof_counts();
        summary.insert(
            "dofs",
            DofsEntry {
                formulation: counts.formulation.into(),
                stress: counts.stress,
                displacement: counts.displacement,
                pressure: counts.pressure,
                constrained: counts.constrained,
                jacobian_nnz: counts.jacobian_nnz,
                factor_nnz: self.solver.nnz_factor(),
                linear_solver: linear_solver.into(),
            },
        );
        summary.insert("probes", self.probe_entries());
        summary.insert("increments", self.increments.clone());
        summary.insert("jacobian_range", self.j_range.get());
    }

    fn probe_entries(&self) -> serde_json::Map<String, serde_json::Value> {
        let (x, ta) = (&self.x, &self.ta);
        let mut map = serde_json::Map::new();
        for p in &self.probes {
            let loc = p.location;
            let entry = match self
                .solver
                .point_stress(x, ta, loc.triangle, loc.barycentric)
            {
                Ok(ps) => {
                    let u = self
                        .solver
                        .displacement_at(x, loc.triangle, loc.barycentric);
                    serde_json::json!({
                        "reference": p.reference,
                        "deformed": [p.reference[0] + u[0], p.reference[1] + u[1]],
                        "cauchy_stress": [ps.cauchy[(0, 0)], ps.cauchy[(1, 1)], 0.5 * (ps.cauchy[(0, 1)] + ps.cauchy[(1, 0)])],
                        "pressure": ps.p,
                        "J": ps.j,
                    })
                }
                Err(_) => {
                    serde_json::json!({ "reference": p.reference, "deformed": null, "cauchy_stress": null })
                }
            };
            map.insert(p.name.clone(), entry);
        }
        map
    }
}

/// Dofs entry.
#[derive(Debug, Clone, Serialize)]
pub struct DofsEntry {
    /// Discretisation.
    pub formulation: String,
    /// Stress dofs (mixed-primal: 2 per edge; Taylor–Hood: 0).
    pub stress: usize,
    /// Displacement dofs (2 × P2 nodes, or 2 per edge).
    pub displacement: usize,
    /// Pressure dofs (vertices, or triangles).
    pub pressure: usize,
    /// Constrained dofs.
    pub constrained: usize,
    /// Stored entries of the Jacobian.
    pub jacobian_nnz: usize,
    /// Stored entries of the factor.
    pub factor_nnz: usize,
    /// `ldlt` or `lu`.
    pub linear_solver: String,
}

/// One increment's record.
#[derive(Debug, Clone, Serialize)]
pub struct IncrementEntry {
    /// Time at its end.
    pub t: f64,
    /// Load factor at its end.
    pub load: f64,
    /// Newton iterations (summed over sub-increments after cuts).
    pub newton_iterations: usize,
    /// Sub-increments (1 = no cut).
    pub sub_increments: usize,
    /// Scaled residual history of the last sub-increment (the first entry is that of the
    /// lifted system R + K_fc·gap, i.e. of the new boundary data linearised).
    pub residual_history: Vec<f64>,
}

/// Timings entry.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MechanicsTimings {
    /// Mesh, spaces, pattern, symbolic factorisation.
    pub setup: f64,
    /// Residual and Jacobian assembly.
    pub assembly: f64,
    /// Numeric factorisations.
    pub factorization: f64,
    /// Triangular solves with refinement.
    pub solve: f64,
    /// Outputs.
    pub output: f64,
}
