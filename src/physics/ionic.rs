//! Nash–Panfilov / Aliev–Panfilov excitable kinetics and the active-tension ODE.
//!
//! Paper eq. (2.3):
//! $$ I_{ion}(V, r) = -kV(V-a)(V-1) - rV, \qquad
//!    f(V, r) = \Big(\varepsilon + \frac{\mu_1 r}{\mu_2 + V}\Big)\big(-r - kV(V-b-1)\big), $$
//! and eq. (2.2): $\dot T_a = \epsilon(V)(k_{T_a}V - T_a)$ with the switch
//! $\epsilon(V) = \epsilon_0$ for $V < 0.05$, $10\epsilon_0$ otherwise (Nash & Panfilov 2004).

use serde::{Deserialize, Serialize};

/// Parameters of the two-variable excitable kinetics (paper Table 1 defaults).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AlievPanfilov {
    /// Excitation rate k (> 0).
    pub k: f64,
    /// Excitation threshold a (0 < a < 1).
    pub a: f64,
    /// Recovery parameter b.
    pub b: f64,
    /// Recovery rate ε (> 0).
    pub epsilon: f64,
    /// μ1 (≥ 0).
    pub mu1: f64,
    /// μ2 (> 0): V must stay above −μ2.
    pub mu2: f64,
}

impl Default for AlievPanfilov {
    /// Table 1: k = 8, a = 0.1, b = 0.15, ε = 0.001, μ1 = 0.12, μ2 = 0.3.
    fn default() -> Self {
        Self {
            k: 8.0,
            a: 0.1,
            b: 0.15,
            epsilon: 0.001,
            mu1: 0.12,
            mu2: 0.3,
        }
    }
}

impl AlievPanfilov {
    /// Ionic current I_ion(V, r) (eq. 2.3a).
    #[inline]
    pub fn ionic_current(&self, v: f64, r: f64) -> f64 {
        -self.k * v * (v - self.a) * (v - 1.0) - r * v
    }

    /// Recovery rate f(V, r) (eq. 2.3b).
    #[inline]
    pub fn recovery_rate(&self, v: f64, r: f64) -> f64 {
        (self.epsilon + self.mu1 * r / (self.mu2 + v)) * (-r - self.k * v * (v - self.b - 1.0))
    }

    /// Planar front speed of the fast subsystem (r ≡ 0, bistable cubic):
    /// c = √(2 k D) (½ − a) (McKean 1970; Keener & Sneyd, Mathematical Physiology, §6.2).
    pub fn bistable_front_speed(&self, d: f64) -> f64 {
        (2.0 * self.k * d).sqrt() * (0.5 - self.a)
    }
}

/// Active-tension dynamics with the ε(V) switch (paper eq. 2.2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActiveTension {
    /// ε0 (> 0): rate below the switch potential.
    pub epsilon0: f64,
    /// k_Ta (≥ 0): tension per unit potential.
    pub k_ta: f64,
    /// Switch potential (paper: 0.05).
    pub v_switch: f64,
}

impl Default for ActiveTension {
    /// Table 1: ε0 = 0.1, k_Ta = 9.58; switch at V = 0.05.
    fn default() -> Self {
        Self {
            epsilon0: 0.1,
            k_ta: 9.58,
            v_switch: 0.05,
        }
    }
}

impl ActiveTension {
    /// ε(V): ε0 if V < v_switch, 10 ε0 otherwise.
    #[inline]
    pub fn rate(&self, v: f64) -> f64 {
        if v < self.v_switch {
            self.epsilon0
        } else {
            10.0 * self.epsilon0
        }
    }

    /// dTa/dt = ε(V) (k_Ta V − Ta).
    #[inline]
    pub fn tension_rate(&self, v: f64, ta: f64) -> f64 {
        self.rate(v) * (self.k_ta * v - ta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinetics_have_the_documented_roots_and_signs() {
        let m = AlievPanfilov::default();
        // Rest, threshold and excited state are the roots of I_ion(·, 0).
        for v in [0.0, 0.1, 1.0] {
            assert!(m.ionic_current(v, 0.0).abs() < 1e-15);
        }
        assert!(m.ionic_current(0.05, 0.0) < 0.0, "sub-threshold decays");
        assert!(m.ionic_current(0.5, 0.0) > 0.0, "supra-threshold grows");
        // f(0, r) = -(ε + μ1 r/μ2) r: recovery decays at rest.
        let r = 0.4;
        assert!((m.recovery_rate(0.0, r) + (0.001 + 0.12 * r / 0.3) * r).abs() < 1e-15);
        assert!((m.bistable_front_speed(1.0) - 1.6).abs() < 1e-12);
        let t = ActiveTension::default();
        assert_eq!(t.rate(0.0), 0.1);
        assert_eq!(t.rate(0.05), 1.0);
        assert!((t.tension_rate(1.0, 0.0) - 9.58).abs() < 1e-12);
    }
}
