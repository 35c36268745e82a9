//! Adaptive steps of SBDF2 for quiescent phases: steps of whole multiples τ = m Δt of the base
//! step, the variable-step coefficients they need, and the local error estimate that chooses
//! them.
//!
//! With ω = τₙ/τₙ₋₁, the variable-step SBDF2 of Wang & Ruuth (J. Comput. Math. 26 (2008) 838)
//! for y' = g(y) + L y (L implicit: the diffusion of paper eq. 2.1) is
//!
//! $$ \tfrac{1+2ω}{1+ω}\,y^{n+1} - (1+ω)\,y^n + \tfrac{ω^2}{1+ω}\,y^{n-1}
//!    = τ_n\big[(1+ω)\,g^n - ω\,g^{n-1}\big] + τ_n L y^{n+1}, $$
//!
//! that is y^{n+1} = A (yⁿ + τₙgⁿ) + qⁿ⁻¹ + c L y^{n+1} with A = (1+ω)²/(1+2ω),
//! c = τₙ(1+ω)/(1+2ω) and qⁿ⁻¹ = −ω²/(1+2ω) yⁿ⁻¹ − ω²(1+ω)/(1+2ω) τₙ₋₁gⁿ⁻¹. At ω = 1 these are
//! the constant-step 4/3, ⅔Δt and −yⁿ⁻¹/3 − ⅔Δt gⁿ⁻¹. The history keeps one combination qⁿ per
//! variable, so the ratio of the *following* step is chosen before a step runs: each step's
//! choice uses the estimate of the step before it, one step of lag.
//!
//! The estimate: P, the quadratic through Vⁿ, Vⁿ⁻¹, Vⁿ⁻² at their times, extrapolated to
//! t_{n+1}, misses Vⁿ⁺¹ by τₙ(τₙ+τₙ₋₁)(τₙ+τₙ₋₁+τₙ₋₂) V'''/6 (Newton's form of the divided
//! difference); scaled by τₙ³ over that product, max over the nodes, it estimates τₙ³ |V'''| / 6,
//! the principal term of the local error of a second-order two-step method up to the method's
//! constant (BDF2's is 2/9 · τ³V''' = (4/3) · τ³V'''/6). A step of m′Δt after one of mΔt with
//! estimate e is predicted at e (m′/m)³.
//!
//! The multipliers are powers of two, never more than twice the step before (ω ≤ 2, inside the
//! zero-stability bound 1 + √2 of variable-step BDF2), never longer than the explicit
//! reaction's stability bound (the one Δt itself is checked against), and aligned (a step of m
//! starts at a multiple of m), so that steps land on every output, update and stimulus time
//! that is a multiple of them, and a run of equal steps keeps one operator.

/// The controller's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveParams {
    /// Bound on the estimate τ³ max|V'''|/6 of a step longer than Δt.
    pub tolerance: f64,
    /// The longest step as a multiple of Δt (a power of two, ≥ 2; `None`: the longest the
    /// explicit reaction's stability bound allows).
    pub max_multiplier: Option<u32>,
}

/// The steps of an adaptive run, in multiples of Δt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSizes {
    /// The last three steps taken, newest first (0: not taken yet).
    pub taken: [u32; 3],
    /// The step to take next (its history is formed for it).
    pub next: u32,
    /// The step after it, chosen when the next one starts.
    pub following: u32,
    /// The estimate of the last step taken (`f64::INFINITY` until there is one).
    pub estimate: f64,
    /// Steps longer than Δt taken.
    pub long_steps: u64,
    /// The longest step taken.
    pub longest: u32,
}

impl Default for StepSizes {
    fn default() -> Self {
        Self {
            taken: [0; 3],
            next: 1,
            following: 1,
            estimate: f64::INFINITY,
            long_steps: 0,
            longest: 0,
        }
    }
}

/// The coefficients of one step of variable-step SBDF2 (module documentation): y^{n+1} =
/// `a` (yⁿ + τgⁿ) + qⁿ⁻¹, and the new history qⁿ = `q_y` yⁿ + `q_inc` τgⁿ for the following
/// step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VariableSbdf2 {
    /// A = (1+ω)²/(1+2ω).
    pub a: f64,
    /// −ω′²/(1+2ω′), ω′ the ratio of the following step to this one.
    pub q_y: f64,
    /// −ω′²(1+ω′)/(1+2ω′).
    pub q_inc: f64,
}

/// Where the following step may end: the simulation's constraints on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepPlan {
    /// The base step at which the coming step starts.
    pub start: u64,
    /// The latest base step at which the step after the coming one may end (an output,
    /// update or stimulus time, the end of the run).
    pub following_limit: u64,
}

/// The controller and the two potentials it keeps.
#[derive(Debug, Clone)]
pub struct StepControl {
    params: AdaptiveParams,
    /// The longest step allowed now (the stability bound and the setting).
    cap: u32,
    sizes: StepSizes,
    /// Vⁿ⁻¹ and Vⁿ⁻² (at the end of the last step: the potentials before it).
    v_old: Vec<f64>,
    v_older: Vec<f64>,
}

impl StepControl {
    /// A controller for `n` nodes.
    pub fn new(n: usize, params: AdaptiveParams) -> Self {
        Self {
            params,
            cap: 1,
            sizes: StepSizes::default(),
            v_old: vec![0.0; n],
            v_older: vec![0.0; n],
        }
    }

    /// Its settings.
    pub fn params(&self) -> AdaptiveParams {
        self.params
    }

    /// Caps the steps at `cap` multiples of Δt (a power of two).
    pub fn cap(&mut self, cap: u32) {
        self.cap = cap;
    }

    /// The longest step allowed now.
    pub fn longest_allowed(&self) -> u32 {
        self.cap
    }

    /// The steps taken and chosen.
    pub fn sizes(&self) -> StepSizes {
        self.sizes
    }

    /// The kept potentials Vⁿ⁻¹, Vⁿ⁻² (for checkpoints).
    pub fn potentials(&self) -> [&[f64]; 2] {
        [&self.v_old, &self.v_older]
    }

    /// The power of two of the coming step.
    pub fn coming(&self) -> u32 {
        self.sizes.next
    }

    /// Restores what [`Self::sizes`] and [`Self::potentials`] gave.
    ///
    /// # Panics
    /// If a length differs from the mesh's.
    pub fn restore(&mut self, sizes: StepSizes, potentials: [&[f64]; 2]) {
        self.sizes = sizes;
        self.v_old.copy_from_slice(potentials[0]);
        self.v_older.copy_from_slice(potentials[1]);
    }

    /// Chooses the step after the coming one (`self.sizes.next`), within `plan`: the largest
    /// power of two m′ ≤ 2m and ≤ the maximum whose predicted estimate stays within the
    /// tolerance, that starts aligned at `plan.start + m` and ends by `plan.following_limit`;
    /// 1 until three steps have been taken.
    pub fn choose_following(&mut self, plan: StepPlan) {
        let m = self.sizes.next;
        let start = plan.start + u64::from(m);
        let last = self.sizes.taken[0];
        let mut candidate = (2 * m).min(self.cap);
        let known = self.sizes.taken[2] > 0 && self.sizes.estimate.is_finite();
        while candidate > 1 {
            let c = u64::from(candidate);
            let ratio = f64::from(candidate) / f64::from(last.max(1));
            let fits = start.is_multiple_of(c) && start + c <= plan.following_limit;
            if known && fits && self.sizes.estimate * ratio.powi(3) <= self.params.tolerance {
                break;
            }
            candidate /= 2;
        }
        self.sizes.following = candidate;
    }

    /// ω = τₙ/τₙ₋₁ of the coming step (1 before the first).
    fn omega(&self) -> f64 {
        f64::from(self.sizes.next) / f64::from(self.sizes.taken[0].max(1))
    }

    /// The coefficients of the coming step (after [`Self::choose_following`]).
    pub fn coefficients(&self) -> VariableSbdf2 {
        let m = f64::from(self.sizes.next);
        let omega = self.omega();
        let following = f64::from(self.sizes.following) / m;
        let w2 = following * following;
        VariableSbdf2 {
            a: (1.0 + omega).powi(2) / (1.0 + 2.0 * omega),
            q_y: -w2 / (1.0 + 2.0 * following),
            q_inc: -w2 * (1.0 + following) / (1.0 + 2.0 * following),
        }
    }

    /// The implicit coefficient c = τ(1+ω)/(1+2ω) of the coming step, τ = m Δt (Δt for the
    /// first step, whose start is forward Euler: `started` false).
    pub fn implicit_dt(&self, dt: f64, started: bool) -> f64 {
        let m = f64::from(self.sizes.next);
        if !started {
            return m * dt;
        }
        let omega = self.omega();
        m * dt * (1.0 + omega) / (1.0 + 2.0 * omega)
    }

    /// The weights of P (module documentation) at the end of the coming step and the scale
    /// τₙ³ / (τₙ(τₙ+τₙ₋₁)(τₙ+τₙ₋₁+τₙ₋₂)), in units of Δt; `None` until two steps are kept.
    fn predictor(&self) -> Option<([f64; 3], f64)> {
        let [h1, h2, _] = self.sizes.taken.map(f64::from);
        if h2 == 0.0 {
            return None;
        }
        let h0 = f64::from(self.sizes.next);
        let w0 = (h0 + h1) * (h0 + h1 + h2) / (h1 * (h1 + h2));
        let w1 = -h0 * (h0 + h1 + h2) / (h1 * h2);
        let w2 = h0 * (h0 + h1) / ((h1 + h2) * h2);
        let scale = h0 * h0 / ((h0 + h1) * (h0 + h1 + h2));
        Some(([w0, w1, w2], scale))
    }

    /// The last pass of the coming step over a chunk of nodes `range`: Vⁿ⁺¹ = V* + d into `v`
    /// (which holds Vⁿ), the kept potentials shifted, and the chunk's largest |Vⁿ⁺¹ − P|;
    /// whether every Vⁿ⁺¹ is finite.
    pub fn finish_chunk(
        v: &mut [f64],
        v_star: &[f64],
        increment: &[f64],
        kept: [&mut [f64]; 2],
        weights: Option<[f64; 3]>,
    ) -> (bool, f64) {
        let [old, older] = kept;
        let (mut ok, mut largest) = (true, 0.0f64);
        let w = weights.unwrap_or([0.0; 3]);
        for ((((v, vs), d), o1), o2) in v.iter_mut().zip(v_star).zip(increment).zip(old).zip(older)
        {
            let now = *v;
            let next = vs + d;
            if weights.is_some() {
                let p = w[0] * now + w[1] * *o1 + w[2] * *o2;
                largest = largest.max((next - p).abs());
            }
            *o2 = *o1;
            *o1 = now;
            *v = next;
            ok &= next.is_finite();
        }
        (ok, largest)
    }

    /// The kept potentials' slices and the predictor's weights for the coming step's last pass.
    pub fn pass(&mut self) -> (&mut [f64], &mut [f64], Option<[f64; 3]>) {
        let weights = self.predictor().map(|p| p.0);
        (&mut self.v_old, &mut self.v_older, weights)
    }

    /// Records the coming step as taken with the largest |Vⁿ⁺¹ − P| of its last pass.
    pub fn taken(&mut self, largest_miss: f64) {
        let estimate = self.predictor().map(|(_, scale)| largest_miss * scale);
        let m = self.sizes.next;
        let s = &mut self.sizes;
        s.estimate = estimate.unwrap_or(f64::INFINITY);
        s.taken = [m, s.taken[0], s.taken[1]];
        if m > 1 {
            s.long_steps += 1;
        }
        s.longest = s.longest.max(m);
        s.next = s.following;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_steps_give_the_constant_step_coefficients() {
        // Goal: at ω = ω′ = 1 the variable-step formulas are SBDF2's 4/3, −1/3, −2/3 and ⅔Δt,
        // and the predictor is the quadratic extrapolation 3, −3, 1 with scale 1/6.
        let mut c = StepControl::new(
            1,
            AdaptiveParams {
                tolerance: 1.0,
                max_multiplier: Some(4),
            },
        );
        c.sizes.taken = [2, 2, 2];
        c.sizes.next = 2;
        c.sizes.following = 2;
        let k = c.coefficients();
        // Tolerance: a few ulps of these O(1) values.
        assert!((k.a - 4.0 / 3.0).abs() < 1e-15);
        assert!((k.q_y + 1.0 / 3.0).abs() < 1e-15);
        assert!((k.q_inc + 2.0 / 3.0).abs() < 1e-15);
        assert!((c.implicit_dt(0.1, true) - 2.0 / 3.0 * 0.2).abs() < 1e-15);
        let (w, scale) = c.predictor().unwrap();
        for (w, e) in w.iter().zip([3.0, -3.0, 1.0]) {
            assert!((w - e).abs() < 1e-14, "{w} against {e}");
        }
        assert!((scale - 1.0 / 6.0).abs() < 1e-15);
    }

    #[test]
    fn the_variable_step_formula_is_exact_for_quadratics() {
        // Goal: for y = t² (g = y' = 2t, no L) the step with A, q reproduces y(t_{n+1}) exactly
        // for unequal steps (the scheme is second order: exact on quadratics), and P does too.
        let (t_old, t_now) = (-0.3f64, 0.0f64);
        let (tau_old, tau) = (0.3f64, 0.6f64);
        let omega = tau / tau_old;
        let a = (1.0 + omega).powi(2) / (1.0 + 2.0 * omega);
        // q formed at the previous step with ω′ = ω: from y(t_old) and τ_old g(t_old).
        let w2 = omega * omega;
        let q = -w2 / (1.0 + 2.0 * omega) * t_old.powi(2)
            - w2 * (1.0 + omega) / (1.0 + 2.0 * omega) * tau_old * 2.0 * t_old;
        let next = a * (t_now.powi(2) + tau * 2.0 * t_now) + q;
        // Tolerance: rounding of O(1) terms.
        assert!((next - (t_now + tau).powi(2)).abs() < 1e-14, "{next}");
        let mut c = StepControl::new(
            1,
            AdaptiveParams {
                tolerance: 1.0,
                max_multiplier: Some(4),
            },
        );
        c.sizes.taken = [1, 2, 1];
        c.sizes.next = 2;
        let (w, _) = c.predictor().unwrap();
        let y = |t: f64| 1.0 + t - 3.0 * t * t;
        let p = w[0] * y(0.0) + w[1] * y(-1.0) + w[2] * y(-3.0);
        assert!((p - y(2.0)).abs() < 1e-13, "{p}");
    }

    #[test]
    fn steps_grow_by_doubling_aligned_and_within_the_limit() {
        // Goal: a quiet estimate doubles the step (to the maximum 4), only at aligned starts
        // (the first step after the one from 8 starts at 9: 1), never past the following
        // limit; a large estimate goes back to 1.
        let mut c = StepControl::new(
            1,
            AdaptiveParams {
                tolerance: 1e-6,
                max_multiplier: Some(4),
            },
        );
        c.cap(4);
        c.sizes.taken = [1, 1, 1];
        c.sizes.estimate = 1e-12;
        let mut start = 8;
        let mut seen = Vec::new();
        for _ in 0..5 {
            c.choose_following(StepPlan {
                start,
                following_limit: 1000,
            });
            seen.push(c.sizes.following);
            start += u64::from(c.sizes.next);
            c.sizes.taken = [c.sizes.next, c.sizes.taken[0], c.sizes.taken[1]];
            c.sizes.next = c.sizes.following;
        }
        assert_eq!(seen, [1, 2, 4, 4, 4]);
        c.choose_following(StepPlan {
            start: 40,
            following_limit: 46,
        });
        assert_eq!(
            c.sizes.following, 2,
            "a step of 4 from 44 would end past 46"
        );
        c.sizes.estimate = 1e-5;
        c.choose_following(StepPlan {
            start: 40,
            following_limit: 1000,
        });
        assert_eq!(c.sizes.following, 1);
    }
}
