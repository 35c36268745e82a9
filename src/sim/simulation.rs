//! The simulation: the EP mesh, the monodomain stepper (paper §3, eq. 2.1 with the kinetics of
//! eq. 2.3), the nodal state, the stimuli, the probes, the time as an integer step count
//! (t = n·Δt), and optionally the coupling to the mechanics (eqs. 2.2, 2.4, 2.5).
//!
//! [`Simulation::step`] advances one step; [`Simulation::run_to_step`] is the time loop with its
//! observers and checkpoints. A simulation is built from typed parts with
//! [`SimulationBuilder`]; `sim::scenario` builds one from a scenario file.

use super::error::{InputError, ResumeError, SimError};
use super::stimuli::StimulusCurrents;
use crate::analysis::Probe;
use crate::coupling::{
    CoupledMechanics, CoupledStep, Coupling, CouplingStrategy, CouplingUpdate, EllipticityLoss,
    EllipticityPolicy, EpStep, MechanicsSnapshot,
};
use crate::fem::{FibreField, QuadratureRule, TensorField};
use crate::io::checkpoint::{CheckpointError, Decoder, Encoder};
use crate::mesh::{Mesh, PointLocator};
use crate::physics::Stimulus;
use crate::solvers::step_control::{StepControl, StepPlan, StepSizes};
use crate::solvers::{EpState, MonodomainParams, MonodomainStepper, RegionalKinetics, StepTimings};
use nalgebra::Matrix2;
use std::sync::Arc;
use std::time::Instant;

pub use crate::coupling::mechanics::MechanicsParts;

/// What a step ended with.
#[derive(Debug, Clone, PartialEq)]
pub enum StepOutcome {
    /// The step completed.
    Completed,
    /// d(σ) lost ellipticity and the policy ends the run as a propagation fault.
    PropagationFault(Box<EllipticityLoss>),
}

/// The state from before a step that may fail in the mechanics after its EP step: a failure
/// checkpoint of the last converged state is written from it.
#[derive(Default)]
struct Rollback {
    enabled: bool,
    valid: bool,
    used: bool,
    step: u64,
    state: Option<EpState>,
    history: [Vec<f64>; 4],
    timings: StepTimings,
    control: Option<StepControl>,
    mechanics: MechanicsSnapshot,
}

/// The coupled mechanics of a simulation: the mechanics, the strategy and the policy.
pub struct CouplingParts {
    /// Solver, mesh, law and load ramp.
    pub mechanics: MechanicsParts,
    /// How the steps interleave EP and mechanics.
    pub strategy: Box<dyn CouplingStrategy>,
    /// What a loss of ellipticity does.
    pub policy: EllipticityPolicy,
}

/// The simulation (see the module documentation).
pub struct Simulation {
    mesh: Mesh,
    mesh_source: String,
    stepper: MonodomainStepper,
    state: EpState,
    stimuli: StimulusCurrents,
    probes: Vec<Probe>,
    step: u64,
    coupling: Option<Coupling>,
    last_update: Option<CouplingUpdate>,
    rollback: Rollback,
    setup_seconds: f64,
    fibres: Option<Arc<FibreField>>,
    regions: Option<TissueRegions>,
}

/// The regions of the tissue as the simulation keeps them: the label of every element, the
/// names (index 0: the background `tissue`), the parameter set of every node.
#[derive(Debug, Clone)]
pub struct TissueRegions {
    /// The label of every EP triangle.
    pub of_element: Vec<u16>,
    /// The label of every EP node (whose kinetics it takes).
    pub of_node: Vec<u16>,
    /// The names, index = label.
    pub names: Vec<String>,
    /// Per label, the elements and area removed from the excitable mesh (non-conducting
    /// regions; empty if nothing was removed).
    pub removed: Vec<(usize, f64)>,
}

/// Builds a [`Simulation`] from typed parts.
pub struct SimulationBuilder {
    mesh: Mesh,
    mesh_source: String,
    params: MonodomainParams,
    diffusion: Matrix2<f64>,
    diffusion_field: Option<TensorField>,
    fibres: Option<Arc<FibreField>>,
    regions: Option<(RegionalKinetics, Vec<u16>, Vec<String>)>,
    removed: Vec<(usize, f64)>,
    initial: Option<(f64, Vec<f64>, f64)>,
    stimuli: Vec<Stimulus>,
    probes: Vec<(String, [f64; 2])>,
    coupling: Option<CouplingParts>,
}

impl SimulationBuilder {
    /// The time step and solver settings of the monodomain stepper (default
    /// [`MonodomainParams::with_dt`]`(0.01)`).
    pub fn params(mut self, params: MonodomainParams) -> Self {
        self.params = params;
        self
    }

    /// The reference diffusion tensor of an uncoupled run (default the identity); a coupled
    /// run takes D from the mechanics.
    pub fn diffusion(mut self, d: Matrix2<f64>) -> Self {
        self.diffusion = d;
        self
    }

    /// The reference diffusion tensor of an uncoupled run per element (one-point rule, one
    /// tensor per triangle), e.g. the tissue tensor of a fibre field; replaces
    /// [`Self::diffusion`].
    pub fn diffusion_field(mut self, d: TensorField) -> Self {
        self.diffusion_field = Some(d);
        self
    }

    /// The tissue's fibre field (written with the outputs; the diffusion takes it from
    /// [`Self::diffusion_field`] or from the coupling).
    pub fn fibres(mut self, f: Arc<FibreField>) -> Self {
        self.fibres = Some(f);
        self
    }

    /// Regions of the tissue: the kinetics of every node, the label of every element and the
    /// region names (without the background, label 0).
    pub fn regions(
        mut self,
        kinetics: RegionalKinetics,
        of_element: Vec<u16>,
        names: Vec<String>,
    ) -> Self {
        self.regions = Some((kinetics, of_element, names));
        self
    }

    /// Per region label, the elements and area that non-conducting regions removed from the
    /// mesh (for summary.json).
    pub fn removed_regions(mut self, removed: Vec<(usize, f64)>) -> Self {
        self.removed = removed;
        self
    }

    /// The uniform initial state before the initial stimuli: V, the kinetics' state variables
    /// besides V (in the order of [`crate::physics::IonicKinetics::variables`]) and Tₐ
    /// (default: the kinetics' resting state and Tₐ = 0).
    pub fn initial_state(mut self, v: f64, ionic: Vec<f64>, ta: f64) -> Self {
        self.initial = Some((v, ionic, ta));
        self
    }

    /// Adds a stimulus (initial stimuli apply in the order given).
    pub fn stimulus(mut self, s: Stimulus) -> Self {
        self.stimuli.push(s);
        self
    }

    /// Adds a named probe at a reference position.
    pub fn probe(mut self, name: &str, position: [f64; 2]) -> Self {
        self.probes.push((name.to_string(), position));
        self
    }

    /// Couples the EP to mechanics.
    pub fn coupling(mut self, parts: CouplingParts) -> Self {
        self.coupling = Some(parts);
        self
    }

    /// How the mesh was made, for summary.json.
    pub fn mesh_source(mut self, source: &str) -> Self {
        self.mesh_source = source.to_string();
        self
    }

    /// Solves the coupled mechanics at t = 0 (if any), assembles the EP operator, applies the
    /// initial stimuli and locates the probes.
    ///
    /// # Errors
    /// The mechanics failures of the load ramp; [`InputError::NotAdmissible`] when d(σ) is
    /// indefinite in the initial loaded state; an unstable Δt or a failing factorisation;
    /// [`InputError::EmptyStimulus`]; [`InputError::ProbeOutside`].
    pub fn build(self) -> Result<Simulation, SimError> {
        let start = Instant::now();
        let mesh = self.mesh;
        let coupling = match self.coupling {
            None => None,
            Some(parts) => {
                let mechanics =
                    CoupledMechanics::new(parts.mechanics, &mesh, parts.strategy.name())?;
                if !mechanics.last_record.is_elliptic() {
                    return Err(InputError::NotAdmissible(Box::new(EllipticityLoss {
                        t: 0.0,
                        record: mechanics.last_record,
                        law: mechanics.law.describe(),
                    }))
                    .into());
                }
                Some(Coupling::new(mechanics, parts.strategy, parts.policy))
            }
        };
        let d = match (&coupling, self.diffusion_field) {
            (Some(c), _) => c.mechanics.ep_field().clone(),
            (None, Some(field)) => field,
            (None, None) => {
                TensorField::constant(&mesh, QuadratureRule::triangle(1), self.diffusion)
            }
        };
        let mut stepper =
            MonodomainStepper::new(&mesh, &d, self.params).map_err(|e| e.at(0.0, &mesh))?;
        if let Some(c) = &coupling {
            c.mechanics
                .apply_stretch(&mut stepper)
                .map_err(|e| e.at(0.0, &mesh))?;
        }
        let regions = match self.regions {
            None => None,
            Some((kinetics, of_element, names)) => {
                let of_node = kinetics.of_node.clone();
                stepper
                    .set_regional_kinetics(kinetics)
                    .map_err(|e| e.at(0.0, &mesh))?;
                let mut all = vec!["tissue".to_string()];
                all.extend(names);
                Some(TissueRegions {
                    of_element,
                    of_node,
                    names: all,
                    removed: self.removed,
                })
            }
        };
        let kinetics = stepper.params().kinetics;
        let (v, ionic, ta) = self.initial.unwrap_or_else(|| {
            let (v, y) = kinetics.resting_state();
            (v, y, 0.0)
        });
        if ionic.len() != kinetics.variables().len() {
            return Err(InputError::InitialState {
                model: kinetics.name(),
                given: ionic.len(),
                expected: kinetics.variables().len(),
            }
            .into());
        }
        let mut state = EpState::uniform(mesh.n_nodes(), v, &ionic, ta);
        let stimuli = StimulusCurrents::apply(&mesh, &self.stimuli, &kinetics, &mut state)?;
        let probes = locate_probes(&mesh, &self.probes)?;
        Ok(Simulation {
            mesh,
            mesh_source: self.mesh_source,
            stepper,
            state,
            stimuli,
            probes,
            step: 0,
            coupling,
            last_update: None,
            rollback: Rollback::default(),
            setup_seconds: start.elapsed().as_secs_f64(),
            fibres: self.fibres,
            regions,
        })
    }
}

/// `probes` located in `mesh`.
///
/// # Errors
/// [`InputError::ProbeOutside`] for a probe outside the mesh.
pub fn locate_probes(mesh: &Mesh, probes: &[(String, [f64; 2])]) -> Result<Vec<Probe>, InputError> {
    let locator = PointLocator::new(mesh);
    probes
        .iter()
        .map(|(name, position)| {
            Probe::new(name, *position, mesh, &locator).ok_or_else(|| InputError::ProbeOutside {
                name: name.clone(),
                position: *position,
                bbox: mesh.bounding_box(),
            })
        })
        .collect()
}

/// Displacement, deformed positions and the element-mean reference diffusion tensor of a
/// coupled state, for output on the deformed body.
#[derive(Debug, Clone)]
pub struct OutputDeformation {
    /// Displacement at the EP nodes.
    pub displacement: Vec<[f64; 2]>,
    /// Deformed node positions.
    pub deformed: Vec<[f64; 2]>,
    /// Element mean of D per EP triangle (row-major 2×2).
    pub diffusion: Vec<[f64; 4]>,
}

impl Simulation {
    /// A builder on `mesh` with the default stepper settings.
    pub fn builder(mesh: Mesh) -> SimulationBuilder {
        SimulationBuilder {
            mesh,
            mesh_source: "mesh given by the caller".into(),
            params: MonodomainParams::with_dt(0.01),
            diffusion: Matrix2::identity(),
            diffusion_field: None,
            fibres: None,
            regions: None,
            removed: Vec::new(),
            initial: None,
            stimuli: Vec::new(),
            probes: Vec::new(),
            coupling: None,
        }
    }

    /// Steps from t = 0 to `t_end`: ⌈t_end / Δt⌉ (at least one; a t_end within 1e-9 steps of a
    /// step boundary ends there).
    pub fn steps_to(&self, t_end: f64) -> u64 {
        (t_end / self.dt() - 1e-9).ceil().max(1.0) as u64
    }

    /// The EP mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// How the mesh was made.
    pub fn mesh_source(&self) -> &str {
        &self.mesh_source
    }

    /// The nodal state.
    pub fn state(&self) -> &EpState {
        &self.state
    }

    /// The stepper (parameters, timings).
    pub fn stepper(&self) -> &MonodomainStepper {
        &self.stepper
    }

    /// The tissue's fibre field, if it has one.
    pub fn fibres(&self) -> Option<&FibreField> {
        self.fibres.as_deref()
    }

    /// The tissue's regions, if it has them.
    pub fn regions(&self) -> Option<&TissueRegions> {
        self.regions.as_ref()
    }

    /// The located probes.
    pub fn probes(&self) -> &[Probe] {
        &self.probes
    }

    /// Δt.
    pub fn dt(&self) -> f64 {
        self.stepper.params().dt
    }

    /// Steps taken.
    pub fn step_count(&self) -> u64 {
        self.step
    }

    /// The time t = n·Δt.
    pub fn time(&self) -> f64 {
        self.step as f64 * self.dt()
    }

    /// The step at which the last step started: n − 1, or n − m after an adaptive step of
    /// m Δt.
    pub fn previous_step(&self) -> u64 {
        self.step
            .saturating_sub(u64::from(self.stepper.last_multiplier()))
    }

    /// The time at the start of the last step, (n − 1)·Δt (adaptive steps: (n − m)·Δt).
    pub fn previous_time(&self) -> f64 {
        self.previous_step() as f64 * self.dt()
    }

    /// Seconds spent building the simulation.
    pub fn setup_seconds(&self) -> f64 {
        self.setup_seconds
    }

    /// The coupled mechanics, if any.
    pub fn coupling(&self) -> Option<&Coupling> {
        self.coupling.as_ref()
    }

    /// What the last step did to the mechanics (a mechanics update or a fixed-point step).
    pub fn coupling_update(&self) -> Option<&CouplingUpdate> {
        self.last_update.as_ref()
    }

    /// Displacement at the EP nodes, if coupled.
    pub fn displacement(&self) -> Option<(&[f64], &[f64])> {
        self.coupling.as_ref().map(|c| c.mechanics.displacement())
    }

    /// Deformed position of probe `k` (its reference position without mechanics).
    pub fn probe_position(&self, k: usize) -> [f64; 2] {
        self.probes[k].deformed(&self.mesh, self.displacement())
    }

    /// Deformed positions of the EP nodes (`None` without mechanics).
    pub fn deformed_positions(&self) -> Option<Vec<[f64; 2]>> {
        let mut out = Vec::new();
        self.deformed_positions_into(&mut out).then_some(out)
    }

    /// Writes the deformed positions of the EP nodes into `out` (reusing its buffer); false
    /// (and `out` untouched) without mechanics.
    pub fn deformed_positions_into(&self, out: &mut Vec<[f64; 2]>) -> bool {
        let Some((ux, uy)) = self.displacement() else {
            return false;
        };
        out.clear();
        out.extend(
            self.mesh
                .points
                .iter()
                .zip(ux.iter().zip(uy))
                .map(|(p, (a, b))| [p[0] + a, p[1] + b]),
        );
        true
    }

    /// The deformation for output (`None` without mechanics).
    pub fn output_deformation(&self) -> Option<OutputDeformation> {
        let c = self.coupling.as_ref()?;
        let (ux, uy) = c.mechanics.displacement();
        let displacement: Vec<[f64; 2]> = ux.iter().zip(uy).map(|(a, b)| [*a, *b]).collect();
        let deformed = self
            .mesh
            .points
            .iter()
            .zip(&displacement)
            .map(|(p, u)| [p[0] + u[0], p[1] + u[1]])
            .collect();
        let diffusion = (0..self.mesh.n_triangles())
            .map(|t| {
                let d = c.mechanics.field.element_mean(t);
                [d[(0, 0)], d[(0, 1)], d[(1, 0)], d[(1, 1)]]
            })
            .collect();
        Some(OutputDeformation {
            displacement,
            deformed,
            diffusion,
        })
    }

    /// The parts a coupled step works on, for benchmarks and tests that drive the stages of a
    /// coupled update by hand: the EP mesh, the stepper, the state and the mechanics (`None`
    /// without mechanics).
    pub fn coupled_parts_mut(
        &mut self,
    ) -> Option<(
        &Mesh,
        &mut MonodomainStepper,
        &mut EpState,
        &mut CoupledMechanics,
    )> {
        let c = self.coupling.as_mut()?;
        Some((
            &self.mesh,
            &mut self.stepper,
            &mut self.state,
            &mut c.mechanics,
        ))
    }

    /// Keeps, before each step that may fail in the mechanics after its EP step, the state
    /// from before it, so that [`Self::encode`] can write the last converged state after a
    /// failure (checkpointed runs turn it on).
    pub fn keep_rollback(&mut self, on: bool) {
        self.rollback.enabled = on;
    }

    /// Whether the last step failed in the mechanics and was undone to the state kept before
    /// it (a failure checkpoint can be written with `from_rollback`).
    pub fn rolled_back(&self) -> bool {
        self.rollback.used
    }

    fn keep_state_before_step(&mut self, step_after: u64) {
        let r = &mut self.rollback;
        r.valid = false;
        r.used = false;
        let Some(c) = self.coupling.as_ref() else {
            return;
        };
        if !(r.enabled && c.may_fail_after_ep_step(step_after)) {
            return;
        }
        match &mut r.state {
            Some(s) => s.clone_from(&self.state),
            None => r.state = Some(self.state.clone()),
        }
        for (dst, src) in r.history.iter_mut().zip(self.stepper.history()) {
            dst.clear();
            dst.extend_from_slice(src);
        }
        r.timings = self.stepper.timings();
        match (&mut r.control, self.stepper.step_control()) {
            (Some(kept), Some(c)) => kept.clone_from(c),
            (kept, c) => *kept = c.cloned(),
        }
        r.step = self.step;
        c.mechanics.save_to(&mut r.mechanics);
        r.valid = true;
    }

    /// Advances one step: the stimulus current, then the EP step (with the coupling strategy
    /// and the ellipticity policy when coupled). The step count advances once the EP step is
    /// done, also when the mechanics then fails. With adaptive steps the step is the one
    /// chosen before (m Δt, the count advances by m) and the step after it stays one Δt.
    ///
    /// # Errors
    /// The EP step ([`SimError::Step`]) or the coupling ([`SimError::Coupling`]).
    pub fn step(&mut self) -> Result<StepOutcome, SimError> {
        self.step_within(0)
    }

    /// [`Self::step`], letting an adaptive step after this one end as late as step `horizon`
    /// (the next output, checkpoint or the end of the run: the driver's events); the
    /// simulation adds its own (stimuli, mechanics updates).
    ///
    /// # Errors
    /// As [`Self::step`].
    pub fn step_within(&mut self, horizon: u64) -> Result<StepOutcome, SimError> {
        let n = self.step;
        let m = u64::from(self.stepper.coming_multiplier());
        let dt = self.dt();
        let (t, t_next) = (n as f64 * dt, (n + m) as f64 * dt);
        self.last_update = None;
        self.keep_state_before_step(n + m);
        self.stimuli.update(t);
        let plan = self.plan(n, m, horizon);
        let Some(c) = self.coupling.as_mut() else {
            self.stepper
                .step_planned(&mut self.state, self.stimuli.current(), plan)
                .map_err(|e| e.at(t, &self.mesh))?;
            self.step += m;
            return Ok(StepOutcome::Completed);
        };
        let mut ep = EpStep {
            stepper: &mut self.stepper,
            mesh: &self.mesh,
            state: &mut self.state,
            stimulus: self.stimuli.current(),
            t,
            plan,
            ep_done: false,
            mechanics_failed: false,
        };
        let result = c.advance(&mut ep, n + m, t_next, &mut self.last_update);
        let (ep_done, mechanics_failed) = (ep.ep_done, ep.mechanics_failed);
        if ep_done {
            self.step += m;
        }
        match result {
            Ok(CoupledStep::Completed) => Ok(StepOutcome::Completed),
            Ok(CoupledStep::PropagationFault(loss)) => Ok(StepOutcome::PropagationFault(loss)),
            Err(e) => {
                if mechanics_failed && self.rollback.valid {
                    c.mechanics.restore_from(&self.rollback.mechanics);
                    self.rollback.used = true;
                }
                Err(e.into())
            }
        }
    }
}

impl Simulation {
    /// The bounds on the step after the coming one (of `m` Δt from step `start`): `horizon`,
    /// the next mechanics update and the next stimulus.
    fn plan(&self, start: u64, m: u64, horizon: u64) -> StepPlan {
        let Some(control) = self.stepper.step_control() else {
            return StepPlan {
                start,
                following_limit: 0,
            };
        };
        let following = start + m;
        let span = u64::from(control.longest_allowed());
        let mut limit = horizon.min(self.stimuli.next_on_after(following, span, self.dt()));
        if let Some(c) = &self.coupling {
            limit = limit.min(c.next_update_after(following));
        }
        StepPlan {
            start,
            following_limit: limit,
        }
    }
}

fn encode_timings(e: &mut Encoder, t: &StepTimings) {
    e.u64(t.steps);
    e.u64(t.cg_iterations);
    for d in [t.reaction, t.assembly, t.solve] {
        e.f64(d.as_secs_f64());
    }
}

fn decode_timings(d: &mut Decoder, t: &mut StepTimings) -> Result<(), CheckpointError> {
    t.steps = d.u64()?;
    t.cg_iterations = d.u64()?;
    for slot in [&mut t.reaction, &mut t.assembly, &mut t.solve] {
        *slot = std::time::Duration::from_secs_f64(d.f64()?.max(0.0));
    }
    Ok(())
}

/// The adaptive controller's sizes and kept potentials.
fn encode_step_control(e: &mut Encoder, c: &StepControl) {
    let s = c.sizes();
    for m in s.taken {
        e.u64(u64::from(m));
    }
    e.u64(u64::from(s.next));
    e.u64(u64::from(s.following));
    e.f64(s.estimate);
    e.u64(s.long_steps);
    e.u64(u64::from(s.longest));
    for v in c.potentials() {
        e.f64s(v);
    }
}

fn decode_step_control(
    d: &mut Decoder,
    n: usize,
) -> Result<(StepSizes, Vec<f64>, Vec<f64>), CheckpointError> {
    // A step is a power of two of Δt (0 for a step not taken yet).
    let multiplier = |x: u64| -> Result<u32, CheckpointError> {
        u32::try_from(x)
            .ok()
            .filter(|&m| m == 0 || m.is_power_of_two())
            .ok_or_else(|| CheckpointError::Payload(format!("adaptive step of {x} dt")))
    };
    let taken = [
        multiplier(d.u64()?)?,
        multiplier(d.u64()?)?,
        multiplier(d.u64()?)?,
    ];
    let (next, following) = (multiplier(d.u64()?)?.max(1), multiplier(d.u64()?)?.max(1));
    let estimate = d.f64()?;
    let long_steps = d.u64()?;
    let longest = multiplier(d.u64()?)?;
    let sizes = StepSizes {
        taken,
        next,
        following,
        estimate,
        long_steps,
        longest,
    };
    let old = d.f64s_len(n, "adaptive V history")?;
    let older = d.f64s_len(n, "adaptive V history")?;
    Ok((sizes, old, older))
}

fn encode_record(e: &mut Encoder, r: &crate::coupling::EllipticityRecord) {
    e.f64(r.min_eigenvalue);
    e.f64(r.max_eigenvalue);
    e.u64(r.element as u64);
    e.f64s(&r.position);
    e.f64s(&r.stress);
}

fn decode_record(d: &mut Decoder) -> Result<crate::coupling::EllipticityRecord, CheckpointError> {
    let min_eigenvalue = d.f64()?;
    let max_eigenvalue = d.f64()?;
    let element = d.u64()? as usize;
    let p = d.f64s_len(2, "record position")?;
    let s = d.f64s_len(3, "record stress")?;
    Ok(crate::coupling::EllipticityRecord {
        min_eigenvalue,
        max_eigenvalue,
        element,
        position: [p[0], p[1]],
        stress: [s[0], s[1], s[2]],
    })
}

/// Appends 2 × 2 tensors, row-major.
fn encode_tensors(e: &mut Encoder, tensors: &[Matrix2<f64>]) {
    for t in tensors {
        for x in [t[(0, 0)], t[(0, 1)], t[(1, 0)], t[(1, 1)]] {
            e.f64(x);
        }
    }
}

/// Reads as many 2 × 2 tensors as `tensors` holds, as [`encode_tensors`] wrote them.
fn decode_tensors(d: &mut Decoder, tensors: &mut [Matrix2<f64>]) -> Result<(), CheckpointError> {
    for t in tensors {
        *t = Matrix2::new(d.f64()?, d.f64()?, d.f64()?, d.f64()?);
    }
    Ok(())
}

fn encode_mechanics(e: &mut Encoder, m: &CoupledMechanics, snap: Option<&MechanicsSnapshot>) {
    let (state, tension, field, last_time, summary) = match snap {
        Some(s) => (
            &s.state,
            &s.tension,
            &s.field,
            s.last_time,
            s.summary.as_ref().unwrap_or(&m.summary),
        ),
        None => (
            &m.state,
            &m.tension,
            &m.field.values,
            m.last_time,
            &m.summary,
        ),
    };
    e.f64s(state);
    e.f64s(tension);
    e.u64(field.len() as u64);
    encode_tensors(e, field);
    e.f64s(&m.displacement.0);
    e.f64s(&m.displacement.1);
    e.f64(last_time);
    encode_record(e, &m.last_record);
    for n in [
        summary.mechanics_updates,
        summary.newton_iterations,
        summary.fixed_point_iterations,
        summary.fixed_point_max_iterations,
    ] {
        e.u64(n as u64);
    }
    encode_record(e, &summary.min_ellipticity);
    e.f64(summary.fixed_point_max_final_increment);
    e.f64(summary.mechanics_seconds);
    e.f64(summary.transfer_seconds);
    let w = &summary.newton_work;
    for n in [
        w.factorizations,
        w.reused_factorizations,
        w.refinement_steps,
    ] {
        e.u64(n as u64);
    }
    for x in [
        w.assembly_seconds,
        w.factorization_seconds,
        w.linear_solve_seconds,
    ] {
        e.f64(x);
    }
    if let Some(extrapolation) = &m.extrapolation {
        let previous = snap.map_or(&extrapolation.previous, |s| &s.previous_field);
        encode_tensors(e, previous);
        e.u64(summary.extrapolation_limited_points.unwrap_or(0) as u64);
    }
}

fn decode_mechanics(d: &mut Decoder, m: &mut CoupledMechanics) -> Result<(), CheckpointError> {
    m.state = d.f64s_len(m.state.len(), "mechanics state")?;
    m.tension = d.f64s_len(m.tension.len(), "mechanics tension")?;
    let n = d.u64()? as usize;
    if n != m.field.values.len() {
        return Err(CheckpointError::Payload(format!(
            "diffusion field has {n} points, the run has {}",
            m.field.values.len()
        )));
    }
    decode_tensors(d, &mut m.field.values)?;
    let n = m.displacement.0.len();
    m.displacement.0 = d.f64s_len(n, "displacement x")?;
    m.displacement.1 = d.f64s_len(n, "displacement y")?;
    m.last_time = d.f64()?;
    m.last_record = decode_record(d)?;
    let s = &mut m.summary;
    for slot in [
        &mut s.mechanics_updates,
        &mut s.newton_iterations,
        &mut s.fixed_point_iterations,
        &mut s.fixed_point_max_iterations,
    ] {
        *slot = d.u64()? as usize;
    }
    s.min_ellipticity = decode_record(d)?;
    s.fixed_point_max_final_increment = d.f64()?;
    s.mechanics_seconds = d.f64()?;
    s.transfer_seconds = d.f64()?;
    let w = &mut s.newton_work;
    for slot in [
        &mut w.factorizations,
        &mut w.reused_factorizations,
        &mut w.refinement_steps,
    ] {
        *slot = d.u64()? as usize;
    }
    for slot in [
        &mut w.assembly_seconds,
        &mut w.factorization_seconds,
        &mut w.linear_solve_seconds,
    ] {
        *slot = d.f64()?;
    }
    if let Some(extrapolation) = &mut m.extrapolation {
        decode_tensors(d, &mut extrapolation.previous)?;
        m.summary.extrapolation_limited_points = Some(d.u64()? as usize);
    }
    m.refresh_extrapolation();
    Ok(())
}

impl Simulation {
    /// Appends the simulation's section to a checkpoint: the step, V, r, Tₐ, the CG history
    /// and step counters, and the coupled mechanics (state, tension, D, displacement, last
    /// solve, counters, and D^{k−1} of the midpoint extrapolation). With `from_rollback`, the
    /// state kept before the failed step ([`Self::rolled_back`]). The mechanics' reusable factorisation is dropped afterwards,
    /// so that the run continues exactly as a run resumed from this checkpoint (which starts
    /// without one).
    pub fn encode(&mut self, e: &mut Encoder, from_rollback: bool) {
        let r = &self.rollback;
        let rollback = from_rollback && r.used;
        e.section("simulation", |e| {
            let (step, state, history, timings) = match (&r.state, rollback) {
                (Some(s), true) => (
                    r.step,
                    s,
                    [
                        &r.history[0][..],
                        &r.history[1],
                        &r.history[2],
                        &r.history[3],
                    ],
                    r.timings,
                ),
                _ => (
                    self.step,
                    &self.state,
                    self.stepper.history(),
                    self.stepper.timings(),
                ),
            };
            e.u64(step);
            e.f64s(&state.v);
            for f in &state.ionic {
                e.f64s(f);
            }
            e.f64s(&state.ta);
            // The SBDF2 or CNAB history (the fourth) only where there is one: the paper's scheme
            // writes the checkpoints it always wrote.
            for h in history.iter().filter(|h| !h.is_empty()) {
                e.f64s(h);
            }
            encode_timings(e, &timings);
            let control = if rollback {
                r.control.as_ref()
            } else {
                self.stepper.step_control()
            };
            if let Some(c) = control {
                encode_step_control(e, c);
            }
            if let Some(c) = &self.coupling {
                encode_mechanics(e, &c.mechanics, rollback.then_some(&r.mechanics));
            }
        });
        if let Some(c) = self.coupling.as_mut() {
            c.mechanics.solver.forget_factorization();
        }
    }

    /// The step of the checkpoint [`Self::encode`] wrote (without reading it).
    pub fn checkpoint_step(&self, from_rollback: bool) -> u64 {
        if from_rollback && self.rollback.used {
            self.rollback.step
        } else {
            self.step
        }
    }

    /// Restores what [`Self::encode`] wrote into a simulation built from the same parts, and
    /// reassembles the EP operator with the restored D.
    ///
    /// # Errors
    /// [`ResumeError::Section`] for a payload that does not fit; a failed reassembly.
    pub fn decode(&mut self, d: &mut Decoder) -> Result<(), SimError> {
        let bad = |source| ResumeError::Section {
            section: "simulation".into(),
            source,
        };
        let mut s = d.section("simulation").map_err(bad)?;
        self.decode_section(&mut s).map_err(bad)?;
        s.finish().map_err(bad)?;
        let t = self.step as f64 * self.stepper.params().dt;
        if self.coupling.is_none() && self.stepper.two_step_history_len() > 0 {
            // SBDF2 or CNAB past its first step: M + ⅔Δt K or M + ½Δt K (a coupled run
            // reassembles below).
            self.stepper
                .form_operator()
                .map_err(|e| e.at(t, &self.mesh))?;
        }
        if let Some(c) = self.coupling.as_mut() {
            self.stepper
                .set_diffusion(&self.mesh, c.mechanics.ep_field())
                .map_err(|e| e.at(t, &self.mesh))?;
            c.mechanics.refresh_stretch(&self.mesh)?;
            c.mechanics
                .apply_stretch(&mut self.stepper)
                .map_err(|e| e.at(t, &self.mesh))?;
        }
        Ok(())
    }

    fn decode_section(&mut self, d: &mut Decoder) -> Result<(), CheckpointError> {
        self.step = d.u64()?;
        let n = self.state.v.len();
        self.state.v = d.f64s_len(n, "V")?;
        let names = self.stepper.params().kinetics.variables();
        for (y, name) in self.state.ionic.iter_mut().zip(names) {
            *y = d.f64s_len(n, name.name)?;
        }
        self.state.ta = d.f64s_len(n, "Ta")?;
        let sbdf2 = self.stepper.two_step_history_len();
        let h = [
            d.f64s_len(n, "CG history")?,
            d.f64s_len(n, "CG history")?,
            d.f64s_len(n, "CG history")?,
            if sbdf2 > 0 {
                d.f64s_len(sbdf2, "SBDF2/CNAB history")?
            } else {
                Vec::new()
            },
        ];
        let mut t = self.stepper.timings();
        decode_timings(d, &mut t)?;
        self.stepper
            .restore_history([&h[0], &h[1], &h[2], &h[3]], t);
        if self.stepper.step_control().is_some() {
            let (sizes, old, older) = decode_step_control(d, n)?;
            self.stepper.restore_step_control(sizes, [&old, &older]);
        }
        if let Some(c) = self.coupling.as_mut() {
            // The factorisation kept from the set-up's solve belongs to another state: the
            // run that wrote the checkpoint had dropped its own there.
            c.mechanics.solver.forget_factorization();
            decode_mechanics(d, &mut c.mechanics)?;
        }
        Ok(())
    }
}
