//! The mechanics of a coupled run on its own mesh, next to the EP stepper: the solver and its
//! state (u, p, …), the active tension at its vertices, the diffusion law, the reference
//! diffusion tensor D at the EP quadrature points, the displacement at the EP nodes, and the
//! counters of summary.json.
//!
//! [`CoupledMechanics::new`] solves the load ramp at t = 0 with a uniform Tₐ (or starts from
//! a [`RampState`] solved before) and fills D by the stress → diffusion transfer. [`CoupledMechanics::update`] is one mechanics update at
//! time t: potential → tension, Newton solve from the last update's time, stress → diffusion,
//! displacement at the EP nodes, and (with the stretch-activated current) the fibre stretch at
//! the EP nodes, which [`CoupledMechanics::apply_stretch`] hands to the EP stepper. [`MechanicsSnapshot`] keeps what an update changes, so that a
//! failed update can be undone.
//!
//! Between two updates the EP steps with [`CoupledMechanics::ep_field`]: the last update's D
//! (first order in the update interval Δ), or with [`MidpointExtrapolation`] the tensor of the
//! middle of the coming interval, extrapolated linearly from the last two updates,
//!
//! $$ D^{k+1/2} = D^k + \tfrac12 (D^k - D^{k-1}), $$
//!
//! whose error in ∫D dt over the interval is O(Δ³) where D is smooth in time, so that the
//! coupling error is second order in Δ (docs/coupling.md). The extrapolation is a numerical
//! device, not a state: where it would leave the tensor with less than half the smallest
//! eigenvalue of Dᵏ (a fast change, such as a wave front's tension), Dᵏ itself is used; the
//! outputs (tensors, glyphs, ellipticity) are those of Dᵏ.

use super::transfers::{MechanicsState, RegionalLaws, Transfers};
use super::{CouplingError, CouplingSummary, ElementTensors, EllipticityRecord, NewtonWork};
use crate::fem::{FibreField, QuadratureRule, TensorField};
use crate::mesh::Mesh;
use crate::physics::diffusion::symmetric_eigenvalues;
use crate::physics::DiffusionLaw;
use crate::physics::StretchActivatedCurrent;
use crate::solvers::mechanics::Mechanics;
use crate::solvers::{MonodomainStepper, StepError};
use nalgebra::{Matrix2, Vector2};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;

/// The mechanics of a coupled run (see the module documentation).
pub struct CoupledMechanics {
    /// The mechanics Newton solver (problem, model, factorisation).
    pub solver: Mechanics,
    /// Mechanics mesh.
    pub mesh: Mesh,
    /// Current mechanics state.
    pub state: Vec<f64>,
    /// Active tension at the mechanics vertices.
    pub tension: Vec<f64>,
    /// The diffusion law d(σ).
    pub law: Arc<dyn DiffusionLaw>,
    /// The reference fibre of every EP element, if the tissue has a fibre field.
    pub fibres: Option<Arc<FibreField>>,
    /// The laws of the tissue's regions, if it has regions.
    pub regional: Option<RegionalLaws>,
    /// Point locations between the two meshes.
    pub transfers: Transfers,
    /// Reference-configuration diffusion tensor at the EP quadrature points.
    pub field: TensorField,
    /// Displacement at the EP nodes.
    pub displacement: (Vec<f64>, Vec<f64>),
    /// Bookkeeping for summary.json.
    pub summary: CouplingSummary,
    /// Time of the last mechanics solve.
    pub last_time: f64,
    /// The least elliptic point after the last solve.
    pub last_record: EllipticityRecord,
    /// The stretch-activated current and the fibre stretch at the EP nodes, if any.
    pub stretch: Option<NodeStretch>,
    /// The extrapolated tensor between updates, if the run uses it.
    pub extrapolation: Option<MidpointExtrapolation>,
    scratch: Vec<f64>,
}

/// The midpoint extrapolation of D between two staggered updates (module documentation).
#[derive(Debug, Clone)]
pub struct MidpointExtrapolation {
    /// D of the update before the last, D^{k−1} (at t = 0 the initial D).
    pub previous: Vec<Matrix2<f64>>,
    /// What the EP steps with: D^{k+1/2}, or Dᵏ where that is limited.
    pub applied: TensorField,
}

impl MidpointExtrapolation {
    /// No extrapolation yet: D^{k−1} = Dᵏ = `field`.
    fn new(field: &TensorField) -> Self {
        Self {
            previous: field.values.clone(),
            applied: field.clone(),
        }
    }

    /// Forms [`Self::applied`] from `field` (Dᵏ) and [`Self::previous`]; returns the number of
    /// points where the extrapolation is limited to Dᵏ. Dᵏ + ½ (Dᵏ − D^{k−1}) is Dᵏ bit for
    /// bit where the two updates agree.
    pub fn refresh(&mut self, field: &TensorField) -> usize {
        self.applied
            .values
            .par_iter_mut()
            .zip(field.values.par_iter())
            .zip(self.previous.par_iter())
            .map(|((applied, &d_k), &d_k_minus_1)| {
                let extrapolated = d_k + 0.5 * (d_k - d_k_minus_1);
                let floor = 0.5 * symmetric_eigenvalues(&d_k)[0];
                let keep = symmetric_eigenvalues(&extrapolated)[0] >= floor;
                *applied = if keep { extrapolated } else { d_k };
                usize::from(!keep)
            })
            .sum()
    }
}

/// The fibre stretch λ at the EP nodes for the stretch-activated current, recomputed from the
/// mechanics state at every update, with its scratch.
#[derive(Debug, Clone)]
pub struct NodeStretch {
    /// G_s, E_s.
    pub current: StretchActivatedCurrent,
    /// The fibre of elements without a fibre field.
    pub constant_fibre: Vector2<f64>,
    /// λ at every EP node.
    pub values: Vec<f64>,
    area: Vec<f64>,
    per_element: Vec<f64>,
    weight: Vec<f64>,
}

impl NodeStretch {
    fn new(current: StretchActivatedCurrent, constant_fibre: Vector2<f64>, ep_mesh: &Mesh) -> Self {
        let area = (0..ep_mesh.n_triangles())
            .map(|t| {
                let [a, b, c] = ep_mesh.triangle_points(t);
                crate::mesh::signed_area(a, b, c).abs()
            })
            .collect();
        Self {
            current,
            constant_fibre,
            values: vec![1.0; ep_mesh.n_nodes()],
            area,
            per_element: vec![0.0; ep_mesh.n_triangles()],
            weight: vec![0.0; ep_mesh.n_nodes()],
        }
    }
}

impl std::fmt::Debug for CoupledMechanics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CoupledMechanics")
            .field("mechanics_vertices", &self.mesh.n_nodes())
            .field("law", &self.law)
            .finish()
    }
}

/// What a mechanics update changes: kept before an update so that a failed one can be undone
/// (and a failure checkpoint written from the last converged state).
#[derive(Debug, Clone, Default)]
pub struct MechanicsSnapshot {
    /// Mechanics state.
    pub state: Vec<f64>,
    /// Active tension.
    pub tension: Vec<f64>,
    /// The EP diffusion field (a failing transfer stops part-way).
    pub field: Vec<Matrix2<f64>>,
    /// D^{k−1} of the midpoint extrapolation (empty without it).
    pub previous_field: Vec<Matrix2<f64>>,
    /// The fibre stretch at the EP nodes (stretch-activated current).
    pub stretch: Vec<f64>,
    /// The time of the last solve.
    pub last_time: f64,
    /// The counters (a failing update may have counted its Newton iterations).
    pub summary: Option<CouplingSummary>,
}

/// A load ramp at t = 0 already solved on the mechanics mesh (by the mesh alignment, which
/// needs the loaded tensor before the EP mesh exists): the state, and the ramp's counters for
/// summary.json. [`CoupledMechanics::new`] then starts from it instead of solving again, with
/// the solver that solved it (its kept factorisation included).
#[derive(Debug, Clone)]
pub struct RampState {
    /// The converged state at t = 0.
    pub state: Vec<f64>,
    /// Newton iterations of the ramp.
    pub newton_iterations: usize,
    /// What the ramp's solves spent their time on.
    pub newton_work: NewtonWork,
    /// Seconds of the ramp.
    pub seconds: f64,
}

/// The parts of the coupled mechanics.
pub struct MechanicsParts {
    /// The solver, boundary conditions resolved and the symbolic factorisation done.
    pub solver: Mechanics,
    /// Its mesh.
    pub mesh: Mesh,
    /// The diffusion law.
    pub law: Arc<dyn DiffusionLaw>,
    /// The reference fibre of every EP element, if the tissue has a fibre field.
    pub fibres: Option<Arc<FibreField>>,
    /// The laws of the tissue's regions, if it has regions.
    pub regional: Option<RegionalLaws>,
    /// Increments of the load ramp at t = 0 (≥ 1).
    pub load_steps: usize,
    /// Uniform Tₐ of the ramp.
    pub initial_tension: f64,
    /// The time between mechanics updates, as summary.json reports it.
    pub mechanics_every: f64,
    /// Whether the mechanics body extends beyond the excitable tissue (non-conducting
    /// regions): its vertices there have Tₐ = 0.
    pub beyond_excitable_tissue: bool,
    /// The stretch-activated current and the fibre of elements without a fibre field, if the
    /// run has one.
    pub stretch_activated: Option<(StretchActivatedCurrent, Vector2<f64>)>,
    /// The load ramp, if `solver` has already solved it (same mesh, laws and tension).
    pub solved_ramp: Option<RampState>,
    /// Whether the EP steps with the midpoint extrapolation of D between updates (staggered
    /// strategies: a fixed point reassembles with [`CoupledMechanics::field`] itself, and the
    /// configuration refuses the pair).
    pub extrapolate_between_updates: bool,
}

/// The load ramp at t = 0 in `load_steps` increments of the load factor, with the uniform
/// tension `tension` (`initial_tension` names it in the error).
fn solve_ramp(
    solver: &mut Mechanics,
    tension: &[f64],
    load_steps: usize,
    initial_tension: f64,
) -> Result<RampState, CouplingError> {
    let mut state = solver.reference_state();
    let start = Instant::now();
    let mut newton_iterations = 0;
    let mut newton_work = NewtonWork::default();
    for k in 1..=load_steps {
        let (s0, s1) = (
            (k - 1) as f64 / load_steps as f64,
            k as f64 / load_steps as f64,
        );
        let infos = solver
            .solve_increment(&mut state, tension, (0.0, s0), (0.0, s1))
            .map_err(|source| CouplingError::Ramp {
                load_steps,
                initial_tension,
                source,
            })?;
        newton_iterations += infos.iter().map(|i| i.iterations).sum::<usize>();
        newton_work.add(&infos);
    }
    Ok(RampState {
        state,
        newton_iterations,
        newton_work,
        seconds: start.elapsed().as_secs_f64(),
    })
}

impl CoupledMechanics {
    /// Solves the load ramp of `parts` at t = 0 (unless it is given solved) and the initial D
    /// on `ep_mesh` (one-point quadrature, as the EP assembly), for a coupling by the strategy
    /// named `strategy`. The caller checks the returned state's [`Self::last_record`] for
    /// ellipticity.
    ///
    /// # Errors
    /// [`CouplingError::Ramp`] for a failing ramp; [`CouplingError::Outside`] for meshes that do not
    /// cover the same body; [`CouplingError::Inverted`] for J ≤ 0 at an EP point.
    pub fn new(
        parts: MechanicsParts,
        ep_mesh: &Mesh,
        strategy: &str,
    ) -> Result<Self, CouplingError> {
        let MechanicsParts {
            mut solver,
            mesh,
            law,
            fibres,
            regional,
            load_steps,
            initial_tension,
            mechanics_every,
            beyond_excitable_tissue,
            stretch_activated,
            solved_ramp,
            extrapolate_between_updates,
        } = parts;
        let rule = QuadratureRule::triangle(1);
        let transfers = Transfers::new(ep_mesh, &mesh, rule.clone(), beyond_excitable_tissue)?;
        let mut tension = vec![0.0; mesh.n_nodes()];
        transfers.uniform_tension(initial_tension, &mut tension);
        let ramp = match solved_ramp {
            Some(ramp) => ramp,
            None => solve_ramp(&mut solver, &tension, load_steps, initial_tension)?,
        };
        let RampState {
            state,
            newton_iterations: its,
            newton_work,
            seconds: mechanics_seconds,
        } = ramp;
        let mut field = TensorField::constant(ep_mesh, rule, Matrix2::zeros());
        let start = Instant::now();
        let view = MechanicsState {
            solver: &solver,
            mesh: &mesh,
            state: &state,
            tension: &tension,
            law: &*law,
            fibres: fibres.as_deref().map(FibreField::directions),
            regional: regional.as_ref(),
        };
        let record = transfers.stress_to_diffusion(&view, &mut field)?;
        let n = ep_mesh.n_nodes();
        let mut displacement = (vec![0.0; n], vec![0.0; n]);
        transfers.displacement_at_ep_nodes_into(
            &solver,
            &state,
            &mut displacement.0,
            &mut displacement.1,
        );
        let summary = CouplingSummary {
            strategy: strategy.into(),
            mechanics_every,
            mechanics_vertices: mesh.n_nodes(),
            mechanics_dofs: solver.n_dofs(),
            mechanics_updates: 1,
            newton_iterations: its,
            initial_newton_iterations: its,
            initial_ellipticity: record,
            min_ellipticity: record,
            mechanics_seconds,
            transfer_seconds: start.elapsed().as_secs_f64(),
            newton_work,
            timings: Default::default(),
            fixed_point_iterations: 0,
            fixed_point_max_iterations: 0,
            fixed_point_max_final_increment: 0.0,
            extrapolation_limited_points: extrapolate_between_updates.then_some(0),
        };
        let mut this = Self {
            extrapolation: extrapolate_between_updates.then(|| MidpointExtrapolation::new(&field)),
            scratch: vec![0.0; mesh.n_nodes()],
            solver,
            mesh,
            state,
            tension,
            law,
            fibres,
            regional,
            transfers,
            field,
            displacement,
            summary,
            last_time: 0.0,
            last_record: record,
            stretch: stretch_activated.map(|(c, f)| NodeStretch::new(c, f, ep_mesh)),
        };
        this.refresh_stretch(ep_mesh)?;
        Ok(this)
    }

    /// The solver and the load ramp it solved, for a [`MechanicsParts::solved_ramp`] (the
    /// counters are those of the ramp: call before any update).
    pub fn into_ramp(self) -> (Mechanics, RampState) {
        let ramp = RampState {
            state: self.state,
            newton_iterations: self.summary.initial_newton_iterations,
            newton_work: self.summary.newton_work,
            seconds: self.summary.mechanics_seconds,
        };
        (self.solver, ramp)
    }

    /// Recomputes the fibre stretch at the EP nodes from the mechanics state (a no-op
    /// without the stretch-activated current).
    ///
    /// # Errors
    /// [`CouplingError::Inverted`] if J ≤ 0 at an EP point.
    pub fn refresh_stretch(&mut self, ep_mesh: &Mesh) -> Result<(), CouplingError> {
        let Some(mut st) = self.stretch.take() else {
            return Ok(());
        };
        let result = self.transfers.fibre_stretch_at_nodes(
            &self.view(),
            ep_mesh,
            st.constant_fibre,
            &st.area,
            &mut st.per_element,
            &mut st.weight,
            &mut st.values,
        );
        self.stretch = Some(st);
        result
    }

    /// Gives `stepper` the stretch-activated current at the current node stretches (a no-op
    /// without it).
    ///
    /// # Errors
    /// [`StepError::Unstable`] if the current makes Δt unstable.
    pub fn apply_stretch(&self, stepper: &mut MonodomainStepper) -> Result<(), StepError> {
        match &self.stretch {
            Some(s) => stepper.set_stretch_activated_current(s.current, &s.values),
            None => Ok(()),
        }
    }

    fn view(&self) -> MechanicsState<'_> {
        MechanicsState {
            solver: &self.solver,
            mesh: &self.mesh,
            state: &self.state,
            tension: &self.tension,
            law: &*self.law,
            fibres: self.fibres.as_deref().map(FibreField::directions),
            regional: self.regional.as_ref(),
        }
    }

    /// The displacement at the EP nodes as slices (u_x, u_y).
    pub fn displacement(&self) -> (&[f64], &[f64]) {
        (&self.displacement.0, &self.displacement.1)
    }

    /// One mechanics update at time `t`: potential → tension (from the EP Tₐ), Newton solve
    /// from the last update's time, stress → diffusion into [`Self::field`], displacement at
    /// the EP nodes. Returns the least elliptic point; the caller applies the ellipticity
    /// policy and reassembles the EP operator.
    ///
    /// # Errors
    /// [`CouplingError::Update`] naming the update's time; [`CouplingError::InvertedAt`] for
    /// J ≤ 0 at an EP point.
    pub fn update(
        &mut self,
        ep_mesh: &Mesh,
        ta_ep: &[f64],
        t: f64,
    ) -> Result<EllipticityRecord, CouplingError> {
        let start = Instant::now();
        self.scratch.copy_from_slice(&self.tension);
        self.transfers
            .potential_to_tension(ep_mesh, ta_ep, &mut self.tension);
        if t == self.last_time && self.scratch == self.tension {
            // Same time, same tension (a fixed-point iteration after the first: with the
            // explicit tension update Tₐⁿ⁺¹ does not depend on the new D): the mechanics state,
            // and so D, cannot change.
            self.summary.transfer_seconds += start.elapsed().as_secs_f64();
            return Ok(self.last_record);
        }
        let from = self.last_time;
        let infos = self
            .solver
            .solve_increment(&mut self.state, &self.tension, (from, 1.0), (t, 1.0))
            .map_err(|source| CouplingError::Update { t, from, source })?;
        self.last_time = t;
        let mid = Instant::now();
        self.summary.mechanics_seconds += (mid - start).as_secs_f64();
        self.summary.mechanics_updates += 1;
        self.summary.newton_iterations += infos.iter().map(|i| i.iterations).sum::<usize>();
        self.summary.newton_work.add(&infos);
        let view = MechanicsState {
            solver: &self.solver,
            mesh: &self.mesh,
            state: &self.state,
            tension: &self.tension,
            law: &*self.law,
            fibres: self.fibres.as_deref().map(FibreField::directions),
            regional: self.regional.as_ref(),
        };
        if let Some(extrapolation) = &mut self.extrapolation {
            extrapolation.previous.clone_from(&self.field.values);
        }
        let record = self
            .transfers
            .stress_to_diffusion(&view, &mut self.field)
            .map_err(|e| match e {
                CouplingError::Inverted { element, j } => {
                    let c = ep_mesh.triangle_points(element);
                    CouplingError::InvertedAt {
                        t,
                        element,
                        j,
                        centroid: [
                            (c[0][0] + c[1][0] + c[2][0]) / 3.0,
                            (c[0][1] + c[1][1] + c[2][1]) / 3.0,
                        ],
                    }
                }
                other => other,
            })?;
        self.last_record = record;
        if let Some(extrapolation) = &mut self.extrapolation {
            let limited = extrapolation.refresh(&self.field);
            if let Some(n) = &mut self.summary.extrapolation_limited_points {
                *n += limited;
            }
        }
        if record.min_eigenvalue < self.summary.min_ellipticity.min_eigenvalue {
            self.summary.min_ellipticity = record;
        }
        let (ux, uy) = &mut self.displacement;
        self.transfers
            .displacement_at_ep_nodes_into(&self.solver, &self.state, ux, uy);
        self.refresh_stretch(ep_mesh)?;
        self.summary.transfer_seconds += mid.elapsed().as_secs_f64();
        Ok(record)
    }

    /// The tensor the EP steps with until the next update: [`Self::field`], or its midpoint
    /// extrapolation.
    pub fn ep_field(&self) -> &TensorField {
        self.extrapolation
            .as_ref()
            .map_or(&self.field, |extrapolation| &extrapolation.applied)
    }

    /// Forms the extrapolated tensor again from [`Self::field`] and the kept D^{k−1} (after a
    /// restore or a resume; the count of limited points is not added again).
    pub fn refresh_extrapolation(&mut self) {
        if let Some(extrapolation) = &mut self.extrapolation {
            extrapolation.refresh(&self.field);
        }
    }

    /// Keeps what [`Self::update`] changes in `snap` (reusing its buffers).
    pub fn save_to(&self, snap: &mut MechanicsSnapshot) {
        snap.state.clone_from(&self.state);
        snap.tension.clone_from(&self.tension);
        snap.field.clone_from(&self.field.values);
        if let Some(extrapolation) = &self.extrapolation {
            snap.previous_field.clone_from(&extrapolation.previous);
        }
        if let Some(st) = &self.stretch {
            snap.stretch.clone_from(&st.values);
        }
        snap.last_time = self.last_time;
        match &mut snap.summary {
            Some(s) => s.clone_from(&self.summary),
            None => snap.summary = Some(self.summary.clone()),
        }
    }

    /// Undoes an update: the state, tension, field (with D^{k−1} of the extrapolation, which
    /// forms the applied tensor again) and time of `snap`; the counters stay those of the
    /// attempt (summary.json reports the work done).
    pub fn restore_from(&mut self, snap: &MechanicsSnapshot) {
        self.state.clone_from(&snap.state);
        self.tension.clone_from(&snap.tension);
        self.field.values.clone_from(&snap.field);
        if let Some(extrapolation) = &mut self.extrapolation {
            extrapolation.previous.clone_from(&snap.previous_field);
        }
        self.refresh_extrapolation();
        if let Some(st) = &mut self.stretch {
            st.values.clone_from(&snap.stretch);
        }
        self.last_time = snap.last_time;
    }

    /// The tensors of every EP element at the current state (NaN where J ≤ 0).
    pub fn element_tensors(&self, ep_mesh: &Mesh) -> Vec<ElementTensors> {
        let view = self.view();
        (0..ep_mesh.n_triangles())
            .into_par_iter()
            .map(|t| {
                self.transfers
                    .element_tensors(&view, t)
                    .unwrap_or_else(|_| ElementTensors::undefined())
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate::structured_rectangle;

    /// The extrapolation is Dᵏ + ½(Dᵏ − D^{k−1}); equal updates give Dᵏ bit for bit (a body
    /// at rest stays at rest); a point whose extrapolation would fall below half of Dᵏ's
    /// smallest eigenvalue keeps Dᵏ and is counted.
    #[test]
    fn midpoint_extrapolation_is_exact_for_equal_updates_and_limited_where_it_would_collapse() {
        let mesh = structured_rectangle(2.0, 2.0, 2, 2).unwrap();
        let rule = QuadratureRule::triangle(1);
        let d0 = Matrix2::new(0.1, 0.02, 0.02, 0.3);
        let mut field = TensorField::constant(&mesh, rule, d0);
        let mut extrapolation = MidpointExtrapolation::new(&field);
        assert_eq!(extrapolation.refresh(&field), 0);
        assert_eq!(extrapolation.applied.values, field.values);
        let d1 = Matrix2::new(0.2, 0.0, 0.0, 0.3);
        field.values[0] = d1;
        // Point 1: the smallest eigenvalue falls from 1.0 to 0.4, and extrapolates to 0.1.
        field.values[1] = Matrix2::new(0.4, 0.0, 0.0, 2.0);
        extrapolation.previous[1] = Matrix2::new(1.0, 0.0, 0.0, 2.0);
        assert_eq!(extrapolation.refresh(&field), 1);
        assert_eq!(extrapolation.applied.values[0], d1 + 0.5 * (d1 - d0));
        assert_eq!(extrapolation.applied.values[1], field.values[1]);
        assert_eq!(extrapolation.applied.values[2], d0);
    }
}
