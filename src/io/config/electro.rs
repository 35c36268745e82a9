//! `[electro]`: the Aliev–Panfilov kinetics (paper eq. 2.3), the active-tension ODE (eq. 2.2)
//! and the initial state, with the defaults of Table 1.

use super::checks::{bounded, finite, invalid, non_negative, positive};
use super::ConfigError;
use crate::physics::{ActiveTension, AlievPanfilov};
use serde::{Deserialize, Serialize};

/// `[electro]`: kinetics, active tension, initial state (Table 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ElectroConfig {
    /// k.
    pub k: f64,
    /// a.
    pub a: f64,
    /// b.
    pub b: f64,
    /// ε.
    pub epsilon: f64,
    /// μ1.
    pub mu1: f64,
    /// μ2.
    pub mu2: f64,
    /// ε0 of the tension switch.
    pub epsilon0: f64,
    /// k_Ta.
    pub k_ta: f64,
    /// Switch potential of ε(V).
    pub v_switch: f64,
    /// Initial V.
    pub v_init: f64,
    /// Initial r.
    pub r_init: f64,
    /// Initial Ta.
    pub ta_init: f64,
}

impl Default for ElectroConfig {
    fn default() -> Self {
        let k = AlievPanfilov::default();
        let t = ActiveTension::default();
        Self {
            k: k.k,
            a: k.a,
            b: k.b,
            epsilon: k.epsilon,
            mu1: k.mu1,
            mu2: k.mu2,
            epsilon0: t.epsilon0,
            k_ta: t.k_ta,
            v_switch: t.v_switch,
            v_init: 0.0,
            r_init: 0.4,
            ta_init: 0.2,
        }
    }
}

impl ElectroConfig {
    /// The kinetics parameters.
    pub fn kinetics(&self) -> AlievPanfilov {
        AlievPanfilov {
            k: self.k,
            a: self.a,
            b: self.b,
            epsilon: self.epsilon,
            mu1: self.mu1,
            mu2: self.mu2,
        }
    }

    /// The active-tension parameters.
    pub fn tension(&self) -> ActiveTension {
        ActiveTension {
            epsilon0: self.epsilon0,
            k_ta: self.k_ta,
            v_switch: self.v_switch,
        }
    }
}

impl ElectroConfig {
    /// The kinetics' ranges: k, ε, μ2, ε0 > 0; a in (0, 1); b, μ1, k_Ta, r_init ≥ 0;
    /// V_init > −μ2 (the recovery term's denominator μ2 + V stays positive); |Ta_init| ≤ 1e3.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive("electro.k", self.k, "excitation rate")?;
        if !(self.a > 0.0 && self.a < 1.0) {
            return Err(invalid(
                "electro.a",
                format!(
                    "electro.a = {} is invalid: the threshold must lie in (0, 1)",
                    self.a
                ),
            ));
        }
        non_negative("electro.b", self.b)?;
        positive("electro.epsilon", self.epsilon, "recovery rate")?;
        non_negative("electro.mu1", self.mu1)?;
        positive("electro.mu2", self.mu2, "recovery denominator")?;
        positive("electro.epsilon0", self.epsilon0, "tension rate")?;
        non_negative("electro.k_ta", self.k_ta)?;
        finite("electro.v_switch", self.v_switch)?;
        if !(self.v_init > -self.mu2 && self.v_init.is_finite()) {
            return Err(invalid(
                "electro.v_init",
                format!(
                    "electro.v_init = {} is invalid: must be finite and > -mu2 = {}",
                    self.v_init, -self.mu2
                ),
            ));
        }
        non_negative("electro.r_init", self.r_init)?;
        bounded(
            "electro.ta_init",
            self.ta_init,
            1e3,
            "stress units; the tension ODE tends to k_Ta V, 9.58 at V = 1 for Table 1",
        )
    }
}
