//! `[[probe]]` (named points), `[analysis]` (activation threshold, conduction-velocity pairs),
//! `[tips]` (spiral-tip tracking) and the checks of `[[stimulus]]` (the stimulus type itself is
//! [`crate::physics::Stimulus`]).

use super::checks::{finite, in_unit_interval, interval, invalid, positive};
use super::{ConfigError, Scenario};
use crate::physics::stimulus::{Stimulus, StimulusKind, Variable};
use crate::physics::IonicModelKind;
use serde::{Deserialize, Serialize};

/// `[[probe]]`: a named point of the reference configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeConfig {
    /// Name (e.g. `X0`).
    pub name: String,
    /// Reference position [x, y].
    pub position: [f64; 2],
}

/// `[analysis]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnalysisConfig {
    /// Threshold V* of activation times.
    pub activation_threshold: f64,
    /// Probe pair [from, to] for the x conduction velocity.
    pub cv_x: Option<[String; 2]>,
    /// Probe pair [from, to] for the y conduction velocity.
    pub cv_y: Option<[String; 2]>,
    /// End the run at the step in which the last probe activates (before `time.t_end`).
    pub stop_when_probes_activated: bool,
}

impl Default for AnalysisConfig {
    fn default() -> Self {
        Self {
            activation_threshold: 0.5,
            cv_x: None,
            cv_y: None,
            stop_when_probes_activated: false,
        }
    }
}

/// How spiral tips are located (`tips.method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TipMethod {
    /// The paper's: centroid of the element of largest |∇r|.
    GradientMax,
    /// Crossings of the V = V* and ∂V/∂t = 0 isolines inside elements (sub-element, several tips).
    Isolines,
    /// Both, side by side in tips.csv.
    Both,
}

/// `[tips]`: spiral-tip tracking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TipsConfig {
    /// Time between tip samples (time units); 0 disables tracking.
    pub every: f64,
    /// First sample time (time units), e.g. 400 for the paper's Figure 6 window.
    pub from: f64,
    /// Method(s).
    pub method: TipMethod,
    /// V* of the isoline method.
    pub v_star: f64,
    /// Largest tip displacement between two samples of one trajectory (length units).
    pub link_distance: f64,
}

impl Default for TipsConfig {
    fn default() -> Self {
        Self {
            every: 0.0,
            from: 0.0,
            method: TipMethod::Both,
            v_star: 0.5,
            link_distance: 10.0,
        }
    }
}

/// An initial stimulus's variable must be V, Ta or one of the model's state variables.
fn check_initial_variable(i: usize, st: &Stimulus, s: &Scenario) -> Result<(), ConfigError> {
    let model = s.electro.model;
    let known = model
        .parameter_set(None)
        .map(|k| k.settable_variables())
        .unwrap_or_default();
    let name = st.variable.name();
    if known.contains(&name) {
        return Ok(());
    }
    Err(invalid(
        &format!("stimulus.{i}.variable"),
        format!(
            "stimulus {i}: variable = \"{name}\" is not a state variable of electro.model = \"{}\" (its variables: {})",
            model.name(),
            known.join(", ")
        ),
    ))
}

/// Each stimulus: a valid region; an initial value of a variable the model has (Aliev–Panfilov's
/// V > −μ2, r ≥ 0; a gate in [0, 1]); a current with finite amplitude and start, a duration of
/// at least one step (the current acts at the steps t_n in [start, start + duration)), and a
/// window that overlaps the run.
///
/// # Errors
/// The first invalid value, keyed `stimulus.<i>.…`.
pub fn validate_stimuli(list: &[Stimulus], s: &Scenario) -> Result<(), ConfigError> {
    let (dt, t_end, mu2) = (s.time.dt, s.time.t_end, s.electro.mu2);
    for (i, st) in list.iter().enumerate() {
        let key = format!("stimulus.{i}");
        st.region
            .check()
            .map_err(|m| invalid(&format!("{key}.region"), format!("stimulus {i}: {m}")))?;
        match st.kind {
            StimulusKind::Initial => {
                finite(&format!("{key}.value"), st.value)?;
                check_initial_variable(i, st, s)?;
                let ap = s.electro.model == IonicModelKind::AlievPanfilov;
                let bad = match st.variable {
                    Variable::V => ap && st.value <= -mu2,
                    Variable::R => st.value < 0.0,
                    Variable::Ta => false,
                    _ => !(0.0..=1.0).contains(&st.value),
                };
                if bad {
                    return Err(invalid(&format!("{key}.value"), format!(
                        "stimulus {i}: value {} is invalid for {} (Aliev-Panfilov's V must be > -mu2 = {}, r >= 0; a gate lies in [0, 1])", st.value, st.variable.name(), -mu2)));
                }
            }
            StimulusKind::Current => {
                finite(&format!("{key}.amplitude"), st.amplitude)?;
                finite(&format!("{key}.start"), st.start)?;
                positive(&format!("{key}.duration"), st.duration, "time units")?;
                if st.duration < dt * (1.0 - 1e-9) {
                    return Err(invalid(&format!("{key}.duration"), format!(
                        "stimulus {i}: duration {} is shorter than time.dt = {}: the current is applied at the steps t_n in [start, start + duration) and could miss every step", st.duration, dt)));
                }
                if st.start >= t_end || st.start + st.duration <= 0.0 {
                    return Err(invalid(
                        &format!("{key}.start"),
                        format!(
                            "stimulus {i}: the window [{}, {}) lies outside the run [0, {})",
                            st.start,
                            st.start + st.duration,
                            t_end
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// Probe names: non-empty, unique, of letters, digits, `_`, `-` and `.` (each becomes CSV
/// columns); positions finite. Returns the names.
///
/// # Errors
/// The first invalid probe, keyed `probe.<i>`.
pub fn validate_probes(probes: &[ProbeConfig]) -> Result<Vec<&str>, ConfigError> {
    let mut names: Vec<&str> = Vec::new();
    for (i, p) in probes.iter().enumerate() {
        if !p
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            return Err(invalid(&format!("probe.{i}"), format!("probe {i}: name `{}` may use only letters, digits, `_`, `-` and `.` (it becomes a CSV column)", p.name.escape_debug())));
        }
        if p.name.is_empty() || names.contains(&p.name.as_str()) {
            return Err(invalid(
                &format!("probe.{i}"),
                format!("probe {i}: name `{}` is empty or used twice", p.name),
            ));
        }
        if !(p.position[0].is_finite() && p.position[1].is_finite()) {
            return Err(invalid(
                &format!("probe.{i}"),
                format!(
                    "probe `{}`: position {:?} is not finite",
                    p.name, p.position
                ),
            ));
        }
        names.push(&p.name);
    }
    Ok(names)
}

impl AnalysisConfig {
    /// The threshold in (0, 1), CV pairs of two different defined probes (`names`), and
    /// probes to wait for when the run stops at their activation.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self, names: &[&str]) -> Result<(), ConfigError> {
        in_unit_interval("analysis.activation_threshold", self.activation_threshold)?;
        if self.stop_when_probes_activated && names.is_empty() {
            return Err(invalid(
                "analysis.stop_when_probes_activated",
                "analysis.stop_when_probes_activated = true needs at least one [[probe]]: the run ends when every probe has activated".into(),
            ));
        }
        for (key, pair) in [("analysis.cv_x", &self.cv_x), ("analysis.cv_y", &self.cv_y)] {
            if let Some([a, b]) = pair {
                if a == b {
                    return Err(invalid(
                        key,
                        format!("{key} = [\"{a}\", \"{b}\"] names one probe twice: a conduction velocity needs two probes apart"),
                    ));
                }
            }
            for n in pair.iter().flatten() {
                if !names.contains(&n.as_str()) {
                    return Err(invalid(
                        key,
                        format!(
                            "{key} names probe `{n}`, which is not defined (probes: {})",
                            names.join(", ")
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

impl TipsConfig {
    /// every ≥ 0, at least one and a whole number of steps of `dt`; from ≥ 0; V* in (0, 1); the
    /// linking distance > 0.
    ///
    /// # Errors
    /// The first invalid value.
    pub fn validate(&self, dt: f64) -> Result<(), ConfigError> {
        interval("tips.every", self.every, dt, "no tip tracking")?;
        if !(self.from >= 0.0 && self.from.is_finite()) {
            return Err(invalid(
                "tips.from",
                format!("tips.from = {} must be >= 0 (time units)", self.from),
            ));
        }
        in_unit_interval("tips.v_star", self.v_star)?;
        if !(self.link_distance > 0.0 && self.link_distance.is_finite()) {
            return Err(invalid(
                "tips.link_distance",
                format!(
                    "tips.link_distance = {} must be > 0 (length units)",
                    self.link_distance
                ),
            ));
        }
        Ok(())
    }
}
