//! The explicit reaction of the monodomain step at the nodes (paper §3): with the kinetics of
//! [`crate::physics::ionic`],
//!
//! $$ V^* = V^n + Δt\,\big(I_{ion}(V^n, \mathbf y^n) + I_{stim}(t_n) - I_{sac}(V^n, λ)\big), $$
//! $$ \mathbf y^{n+1} = \mathbf y^n + Δt\,\mathbf g(V^n, \mathbf y^n) \text{ (gates: Rush–Larsen or
//!    forward Euler)}, \qquad T_a^{n+1} = T_a^n + Δt\,\epsilon(A)(k_{T_a}A - T_a^n), $$
//!
//! with A the model's normalised activation at Vⁿ and I_sac present only in a coupled run with
//! the stretch-activated current. Under SBDF2 ([`super::monodomain`]) every variable takes
//! the extrapolated BDF2 form instead, y^{n+1} = (4yⁿ − yⁿ⁻¹)/3 + (2Δt/3)(2gⁿ − gⁿ⁻¹) (V: W*),
//! and under CNAB the Adams–Bashforth form y^{n+1} = yⁿ + Δt(3/2 gⁿ − ½ gⁿ⁻¹), each after a
//! first step of the form above that fills the history. One sweep over the nodes, in chunks of [`CHUNK`] nodes in
//! parallel, also forms the CG's first iterate and ‖M_L V*‖² (see
//! [`super::MonodomainStepper::step`]); every array is split, not copied, so the sweep does not
//! allocate.

use super::step_control::VariableSbdf2;
use crate::physics::ionic::{with_model, MAX_STATE_VARIABLES};
use crate::physics::{
    ActiveTension, GateScheme, IonicKinetics, IonicModel, StretchActivatedCurrent,
};

/// Kinetics that differ between regions: parameter sets and the set of every node.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionalKinetics {
    /// The parameter sets (the kinetics and the tension ODE), all of one model.
    pub sets: Vec<(IonicKinetics, ActiveTension)>,
    /// The set of every node (an index into `sets`).
    pub of_node: Vec<u16>,
}

/// The stretch-activated current of a coupled run and the fibre stretch λ at every node.
#[derive(Debug, Clone, PartialEq)]
pub struct StretchCoupling {
    /// G_s, E_s.
    pub current: StretchActivatedCurrent,
    /// λ at every node.
    pub stretch: Vec<f64>,
}

/// Nodes per parallel task.
pub const CHUNK: usize = 2048;

/// The explicit two-step formula of a second-order scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TwoStep {
    /// SBDF2's extrapolated BDF2 form.
    Sbdf2,
    /// CNAB's Adams–Bashforth 2.
    Cnab,
}

/// A two-step sweep: the formula, the history's entries per node and whether it holds a
/// previous step.
#[derive(Debug, Clone, Copy)]
pub struct TwoStepSweep {
    /// The formula.
    pub kind: TwoStep,
    /// Entries per node of the history.
    pub stride: usize,
    /// Whether the history holds a previous step (otherwise the step is the forward-Euler
    /// start).
    pub started: bool,
}

/// What the sweep reads: the kinetics, the step and the fields of step n.
pub struct ReactionSweep<'a> {
    /// The kinetics (without regions).
    pub kinetics: &'a IonicKinetics,
    /// The tension ODE (without regions).
    pub tension: &'a ActiveTension,
    /// The gate scheme.
    pub gates: GateScheme,
    /// The kinetics of every node, when regions differ.
    pub regional: Option<&'a RegionalKinetics>,
    /// The stretch-activated current and the node stretches.
    pub sac: Option<&'a StretchCoupling>,
    /// Δt.
    pub dt: f64,
    /// Whether to form the CG's first iterate and ‖M_L V*‖².
    pub cg: bool,
    /// Vⁿ.
    pub v: &'a [f64],
    /// I_stim(tₙ).
    pub stim: &'a [f64],
    /// The last three diffusion increments, newest first.
    pub history: [&'a [f64]; 3],
    /// The lumped mass.
    pub lumped: &'a [f64],
    /// SBDF2 or CNAB (`None`: the paper's scheme).
    pub two_step: Option<TwoStepSweep>,
    /// SBDF2 with adaptive steps: the coefficients of this step (`None`: equal steps).
    pub variable: Option<VariableSbdf2>,
}

/// What the sweep writes, for the nodes from `first` on.
pub struct ReactionSlices<'b> {
    /// The first node.
    pub first: usize,
    /// The CG's first iterate.
    pub guess: &'b mut [f64],
    /// V*.
    pub v_star: &'b mut [f64],
    /// Tₐ.
    pub ta: &'b mut [f64],
    /// The kinetics' state variables (the unused ones empty).
    pub ionic: [&'b mut [f64]; MAX_STATE_VARIABLES],
    /// Per chunk: whether every value stayed finite, and its part of ‖M_L V*‖².
    pub partials: &'b mut [(bool, f64)],
    /// The SBDF2 or CNAB history at the nodes (empty for the paper's scheme), read and
    /// updated.
    pub history: &'b mut [f64],
    /// CNAB with CG past its first step: W* + Vⁿ, written (empty otherwise).
    pub v_sum: &'b mut [f64],
}

impl<'b> ReactionSlices<'b> {
    /// The first `chunks` chunks and the rest.
    fn split(self, chunks: usize) -> (Self, Self) {
        let at = (chunks * CHUNK).min(self.v_star.len());
        // Entries per node of the two-step history (0 without it).
        let stride = self.history.len() / self.v_star.len().max(1);
        let (g0, g1) = self.guess.split_at_mut(at.min(self.guess.len()));
        let (v0, v1) = self.v_star.split_at_mut(at);
        let (t0, t1) = self.ta.split_at_mut(at);
        let (p0, p1) = self.partials.split_at_mut(chunks);
        let (h0, h1) = self
            .history
            .split_at_mut((at * stride).min(self.history.len()));
        let (s0, s1) = self.v_sum.split_at_mut(at.min(self.v_sum.len()));
        let mut y0: [&mut [f64]; MAX_STATE_VARIABLES] = Default::default();
        let mut y1: [&mut [f64]; MAX_STATE_VARIABLES] = Default::default();
        for (k, y) in self.ionic.into_iter().enumerate() {
            let (a, b) = y.split_at_mut(at.min(y.len()));
            y0[k] = a;
            y1[k] = b;
        }
        (
            Self {
                first: self.first,
                guess: g0,
                v_star: v0,
                ta: t0,
                ionic: y0,
                partials: p0,
                history: h0,
                v_sum: s0,
            },
            Self {
                first: self.first + at,
                guess: g1,
                v_star: v1,
                ta: t1,
                ionic: y1,
                partials: p1,
                history: h1,
                v_sum: s1,
            },
        )
    }
}

impl ReactionSweep<'_> {
    /// The sweep over `slices`, halving it onto rayon's workers down to single chunks.
    pub fn run(&self, slices: ReactionSlices<'_>) {
        match slices.partials.len() {
            0 => {}
            1 => {
                let first = slices.first;
                let partial = self.chunk(
                    first,
                    slices.guess,
                    slices.v_star,
                    slices.ta,
                    slices.ionic,
                    slices.history,
                    slices.v_sum,
                );
                slices.partials[0] = partial;
            }
            n => {
                let (a, b) = slices.split(n / 2);
                rayon::join(|| self.run(a), || self.run(b));
            }
        }
    }

    /// One chunk from node `first`: the reaction over runs of nodes with one parameter set,
    /// then the CG's first iterate x = 3dⁿ⁻¹ − 3dⁿ⁻² + dⁿ⁻³ and ‖M_L V*‖² (and for CNAB
    /// W* + Vⁿ into `v_sum`); whether every value stayed finite.
    #[allow(clippy::too_many_arguments)]
    fn chunk(
        &self,
        first: usize,
        guess: &mut [f64],
        vs: &mut [f64],
        ta: &mut [f64],
        mut ionic: [&mut [f64]; MAX_STATE_VARIABLES],
        history: &mut [f64],
        v_sum: &mut [f64],
    ) -> (bool, f64) {
        let span = first..first + vs.len();
        let stride = self.two_step.map_or(0, |s| s.stride);
        let ok = match self.regional {
            None => self.react(
                self.kinetics,
                self.tension,
                span.clone(),
                vs,
                ta,
                &mut ionic,
                history,
            ),
            Some(k) => {
                // Runs of nodes with the same set (the spatial numbering keeps a region's
                // nodes mostly together): the parameters stay in registers.
                let mut ok = true;
                let mut start = 0;
                for run in k.of_node[span.clone()].chunk_by(|a, b| a == b) {
                    let (kin, ten) = &k.sets[usize::from(run[0])];
                    let local = start..start + run.len();
                    let mut part: [&mut [f64]; MAX_STATE_VARIABLES] = Default::default();
                    for (p, y) in part.iter_mut().zip(ionic.iter_mut()) {
                        if !y.is_empty() {
                            *p = &mut y[local.clone()];
                        }
                    }
                    let h = if stride == 0 {
                        &mut history[..0]
                    } else {
                        &mut history[local.start * stride..local.end * stride]
                    };
                    ok &= self.react(
                        kin,
                        ten,
                        first + local.start..first + local.end,
                        &mut vs[local.clone()],
                        &mut ta[local],
                        &mut part,
                        h,
                    );
                    start += run.len();
                }
                ok
            }
        };
        let mut mv2 = 0.0;
        if self.cg {
            let [h0, h1, h2] = self.history.map(|h| &h[span.clone()]);
            let m = &self.lumped[span.clone()];
            for (((((x, vs), h0), h1), h2), m) in
                guess.iter_mut().zip(&*vs).zip(h0).zip(h1).zip(h2).zip(m)
            {
                *x = 3.0 * h0 - 3.0 * h1 + h2;
                let b = m * vs;
                mv2 += b * b;
            }
            if !v_sum.is_empty() {
                for ((z, w), v) in v_sum.iter_mut().zip(&*vs).zip(&self.v[span]) {
                    *z = w + v;
                }
            }
        }
        (ok, mv2)
    }

    /// The nodes `span` with one parameter set, with or without the stretch-activated current,
    /// by the paper's scheme, SBDF2 or CNAB (`history`: the span's two-step history).
    #[allow(clippy::too_many_arguments)]
    fn react(
        &self,
        kinetics: &IonicKinetics,
        tension: &ActiveTension,
        span: std::ops::Range<usize>,
        vs: &mut [f64],
        ta: &mut [f64],
        ionic: &mut [&mut [f64]; MAX_STATE_VARIABLES],
        history: &mut [f64],
    ) -> bool {
        let (v, stim) = (&self.v[span.clone()], &self.stim[span.clone()]);
        let (dt, gates) = (self.dt, self.gates);
        if let Some(two_step) = self.two_step {
            let nodes = TwoStepNodes {
                dt,
                two_step,
                variable: self.variable,
                v,
                stim,
            };
            let off = StretchActivatedCurrent { g_s: 0.0, e_s: 0.0 };
            return match self.sac {
                None => with_model!(kinetics, m => nodes.react::<_, false>(
                    m, tension, &off, &[], vs, ta, ionic, history)),
                Some(s) => {
                    let stretch = &s.stretch[span];
                    with_model!(kinetics, m => nodes.react::<_, true>(
                        m, tension, &s.current, stretch, vs, ta, ionic, history))
                }
            };
        }
        match self.sac {
            None => {
                let off = StretchActivatedCurrent { g_s: 0.0, e_s: 0.0 };
                with_model!(kinetics, m => react_nodes::<_, false>(
                    m, tension, &off, gates, dt, vs, ta, ionic, v, stim, &[]))
            }
            Some(s) => {
                let stretch = &s.stretch[span];
                with_model!(kinetics, m => react_nodes::<_, true>(
                    m, tension, &s.current, gates, dt, vs, ta, ionic, v, stim, stretch))
            }
        }
    }
}

/// The reaction of the nodes of one slice with the model `m` (`stretch` is read only with
/// `SAC`); whether every value stayed finite.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn react_nodes<M: IonicModel, const SAC: bool>(
    m: &M,
    tension: &ActiveTension,
    sac: &StretchActivatedCurrent,
    gates: GateScheme,
    dt: f64,
    vs: &mut [f64],
    ta: &mut [f64],
    ionic: &mut [&mut [f64]; MAX_STATE_VARIABLES],
    v: &[f64],
    stim: &[f64],
    stretch: &[f64],
) -> bool {
    let n = vs.len();
    let count = M::VARIABLES.len();
    for y in &ionic[..count] {
        assert_eq!(y.len(), n, "a state variable does not fit the nodes");
    }
    let mut ok = true;
    for (i, ((vs, ta), (&v, &stim))) in vs
        .iter_mut()
        .zip(ta.iter_mut())
        .zip(v.iter().zip(stim))
        .enumerate()
    {
        let mut y = M::State::default();
        for (k, yk) in y.as_mut().iter_mut().enumerate() {
            *yk = ionic[k][i];
        }
        let current = m.ionic_current(v, &y);
        m.advance_state(dt, v, &mut y, gates);
        *vs = if SAC {
            v + dt * (current + stim - sac.current(v, stretch[i]))
        } else {
            v + dt * (current + stim)
        };
        *ta += dt * tension.tension_rate(m.activation(v), *ta);
        ok &= vs.is_finite() & ta.is_finite();
        for (k, yk) in y.as_ref().iter().enumerate() {
            ionic[k][i] = *yk;
            ok &= yk.is_finite();
        }
    }
    ok
}

/// The SBDF2 or CNAB reaction of the nodes of one slice: what they read besides the model.
struct TwoStepNodes<'a> {
    dt: f64,
    two_step: TwoStepSweep,
    variable: Option<VariableSbdf2>,
    v: &'a [f64],
    stim: &'a [f64],
}

impl TwoStepNodes<'_> {
    /// The nodes' update with the model `m` (`stretch` is read only with `SAC`): per node the
    /// rates gⁿ at step n (the kinetics' by one forward-Euler step, whose increment is Δt gⁿ),
    /// then, once `started` (else the forward-Euler start), SBDF2's
    /// y ← (4yⁿ − yⁿ⁻¹)/3 + ⅔(2Δt gⁿ − Δt gⁿ⁻¹) or CNAB's y ← yⁿ + 3/2 Δt gⁿ − ½Δt gⁿ⁻¹.
    /// The history keeps, per variable, the one combination of step n that step n + 1 needs:
    /// SBDF2 qⁿ = −yⁿ/3 − ⅔Δt gⁿ, so that y ← 4yⁿ/3 + (4/3)Δt gⁿ + qⁿ⁻¹ (with adaptive steps
    /// the variable-step coefficients of [`super::step_control`] instead); CNAB
    /// qⁿ = −½Δt gⁿ, so that y ← yⁿ + 3/2 Δt gⁿ + qⁿ⁻¹. Whether every value stayed finite.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn react<M: IonicModel, const SAC: bool>(
        &self,
        m: &M,
        tension: &ActiveTension,
        sac: &StretchActivatedCurrent,
        stretch: &[f64],
        vs: &mut [f64],
        ta: &mut [f64],
        ionic: &mut [&mut [f64]; MAX_STATE_VARIABLES],
        history: &mut [f64],
    ) -> bool {
        let (n, dt, stride) = (vs.len(), self.dt, self.two_step.stride);
        let count = M::VARIABLES.len();
        assert_eq!(
            stride,
            2 + count,
            "the two-step history does not fit the model"
        );
        assert_eq!(
            history.len(),
            n * stride,
            "the two-step history does not fit the nodes"
        );
        for y in &ionic[..count] {
            assert_eq!(y.len(), n, "a state variable does not fit the nodes");
        }
        // y_new from yⁿ, its increment Δt gⁿ and the history entry qⁿ⁻¹, which becomes qⁿ.
        let (started, variable) = (self.two_step.started, self.variable);
        let cnab = self.two_step.kind == TwoStep::Cnab;
        let two_step = |y: f64, inc: f64, q: &mut f64| -> f64 {
            match variable {
                None if cnab => {
                    let next = if started { y + 1.5 * inc + *q } else { y + inc };
                    *q = -0.5 * inc;
                    next
                }
                None => {
                    let next = if started {
                        4.0 / 3.0 * y + 4.0 / 3.0 * inc + *q
                    } else {
                        y + inc
                    };
                    *q = -y / 3.0 - 2.0 / 3.0 * inc;
                    next
                }
                Some(c) => {
                    let next = if started {
                        c.a * (y + inc) + *q
                    } else {
                        y + inc
                    };
                    *q = c.q_y * y + c.q_inc * inc;
                    next
                }
            }
        };
        let mut ok = true;
        for (i, (h, (vs, ta))) in history
            .chunks_exact_mut(stride)
            .zip(vs.iter_mut().zip(ta.iter_mut()))
            .enumerate()
        {
            let (v, stim) = (self.v[i], self.stim[i]);
            let mut y = M::State::default();
            for (k, yk) in y.as_mut().iter_mut().enumerate() {
                *yk = ionic[k][i];
            }
            let current = m.ionic_current(v, &y);
            let mut euler = y;
            m.advance_state(dt, v, &mut euler, GateScheme::ForwardEuler);
            let rate = if SAC {
                current + stim - sac.current(v, stretch[i])
            } else {
                current + stim
            };
            let (h_v, rest) = h.split_at_mut(1);
            let (h_ta, h_y) = rest.split_at_mut(1);
            *vs = two_step(v, dt * rate, &mut h_v[0]);
            let ta_inc = dt * tension.tension_rate(m.activation(v), *ta);
            *ta = two_step(*ta, ta_inc, &mut h_ta[0]);
            ok &= vs.is_finite() & ta.is_finite();
            for ((k, (yk, ek)), q) in y.as_ref().iter().zip(euler.as_ref()).enumerate().zip(h_y) {
                let next = two_step(*yk, ek - yk, q);
                ionic[k][i] = next;
                ok &= next.is_finite();
            }
        }
        ok
    }
}

/// A cell's state variables as the one-node slices of a sweep's slots.
fn cell_slots(ionic: &mut [f64]) -> [&mut [f64]; MAX_STATE_VARIABLES] {
    let mut slots: [&mut [f64]; MAX_STATE_VARIABLES] = Default::default();
    for (slot, y) in slots.iter_mut().zip(ionic.chunks_mut(1)) {
        *slot = y;
    }
    slots
}

/// One SBDF2 or CNAB reaction step of a single cell: the tissue's two-step node update
/// without diffusion (whose implicit part is then the identity, V^{n+1} = W*): returns V at
/// the end of the step and advances `ionic` and `ta`. `history` is the cell's history
/// ([`super::monodomain::two_step_stride`] entries, any values before the first step), and
/// `started` false for the first step (forward Euler).
///
/// # Panics
/// If `ionic` does not hold the kinetics' variables or `history` does not fit them.
#[allow(clippy::too_many_arguments)]
pub fn react_cell_two_step(
    kinetics: &IonicKinetics,
    tension: &ActiveTension,
    kind: TwoStep,
    dt: f64,
    started: bool,
    v: f64,
    ionic: &mut [f64],
    ta: &mut f64,
    stim: f64,
    history: &mut [f64],
) -> f64 {
    assert_eq!(ionic.len(), kinetics.variables().len());
    let mut vs = [0.0];
    let mut slots = cell_slots(ionic);
    let off = StretchActivatedCurrent { g_s: 0.0, e_s: 0.0 };
    let ta = std::slice::from_mut(ta);
    let nodes = TwoStepNodes {
        dt,
        two_step: TwoStepSweep {
            kind,
            stride: history.len(),
            started,
        },
        variable: None,
        v: &[v],
        stim: &[stim],
    };
    with_model!(kinetics, m => nodes.react::<_, false>(
        m, tension, &off, &[], &mut vs, ta, &mut slots, history));
    vs[0]
}

/// One reaction step of a single cell (the tissue's node update without diffusion): returns
/// V at the end of the step and advances `ionic` (the kinetics' variables, in order) and `ta`.
/// The same arithmetic as a node of [`ReactionSweep`], so a 0D integration verifies the
/// tissue's reaction.
///
/// # Panics
/// If `ionic` does not hold the kinetics' variables.
#[allow(clippy::too_many_arguments)]
pub fn react_cell(
    kinetics: &IonicKinetics,
    tension: &ActiveTension,
    gates: GateScheme,
    dt: f64,
    v: f64,
    ionic: &mut [f64],
    ta: &mut f64,
    stim: f64,
) -> f64 {
    assert_eq!(ionic.len(), kinetics.variables().len());
    let mut vs = [0.0];
    let mut slots = cell_slots(ionic);
    let off = StretchActivatedCurrent { g_s: 0.0, e_s: 0.0 };
    let ta = std::slice::from_mut(ta);
    with_model!(kinetics, m => react_nodes::<_, false>(
        m, tension, &off, gates, dt, &mut vs, ta, &mut slots, &[v], &[stim], &[]));
    vs[0]
}
