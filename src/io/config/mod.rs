//! Scenario configuration: a typed, sectioned TOML document, one file per section with its
//! own `validate`.
//!
//! Sections: `[scenario]` (here), [`mesh`], [`electro`], [`diffusion`], [`time`] (with
//! `[solver]`), [`probes`] (`[[probe]]`, `[analysis]`, `[tips]`, and the checks of
//! `[[stimulus]]`), [`output`] (with `[checkpoint]`), [`mechanics`], [`coupling`]. Every
//! struct denies unknown keys, with a "did you mean" suggestion for near misses;
//! [`Scenario::validate`] checks every range and names the key, its unit and valid range, and
//! [`Scenario::parse`] adds the key's file line from the TOML parser's spans ([`locate`]). Paper
//! defaults (Table 1) live in the `Default` impls and in [`crate::physics::ionic`];
//! [`DEFAULT_SCENARIO`] (`default-scenario.toml`) is the commented scenario printed by
//! `mefsim config --default`, and a test keeps it equal to `Scenario::default()`.
//!
//! `--set section.key=value` overrides ([`overrides`]) are applied to the parsed document
//! before it is typed.

mod checks;
pub mod coupling;
pub mod diffusion;
pub mod electro;
pub mod fibres;
mod locate;
pub mod maps;
pub mod mechanics;
pub mod mesh;
pub mod output;
pub mod overrides;
pub mod probes;
pub mod regions;
pub mod sac;
pub mod time;

pub use coupling::{CouplingConfig, CouplingMode, DiffusionBetweenUpdates, EllipticityPolicy};
pub use diffusion::DiffusionConfig;
pub use electro::ElectroConfig;
pub use fibres::{Axis, FibreSource, FibresConfig};
pub use maps::MapsConfig;
pub use mechanics::MechanicsConfig;
pub use mesh::{MeshConfig, MeshKind};
pub use output::{CheckpointConfig, OutputConfig};
pub use overrides::apply_override;
pub use probes::{AnalysisConfig, ProbeConfig, TipMethod, TipsConfig};
pub use regions::{PhysicalSurface, RegionConfig, RegionKind};
pub use sac::SacConfig;
pub use time::{SolverConfig, TimeConfig};

use crate::physics::stimulus::Stimulus;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// An invalid scenario: what, where, and (when known) the line of the offending key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{message}", location_prefix(file, *line))]
pub struct ConfigError {
    /// Scenario file (or `--set`).
    pub file: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// Dotted key, when known (e.g. `time.dt`).
    pub key: Option<String>,
    /// The message.
    pub message: String,
}

fn location_prefix(file: &str, line: Option<usize>) -> String {
    match line {
        Some(l) => format!("{file}:{l}: "),
        None if file.is_empty() => String::new(),
        None => format!("{file}: "),
    }
}

/// `[scenario]`: name and description.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ScenarioInfo {
    /// Name of the output folder `out/<name>/`; default: the file stem.
    pub name: Option<String>,
    /// What is simulated.
    pub model: ModelKind,
    /// What the scenario shows.
    pub description: String,
}

/// What a scenario simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    /// The excitable medium on the fixed reference body (`[electro]`, `[diffusion]`).
    #[default]
    Electrophysiology,
    /// Quasi-static finite-strain mechanics alone (`[mechanics]`), uniform Tₐ.
    Mechanics,
    /// The coupled problem: the excitable medium on the deforming body with stress-assisted
    /// diffusion (eq. 2.5), `[mechanics]` on its own (possibly coarser) mesh, `[coupling]`.
    Electromechanics,
}

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// `[scenario]`.
    pub scenario: ScenarioInfo,
    /// `[mesh]`.
    pub mesh: MeshConfig,
    /// `[electro]`.
    pub electro: ElectroConfig,
    /// `[diffusion]`.
    pub diffusion: DiffusionConfig,
    /// `[fibres]` (none: isotropic tissue).
    #[serde(skip_serializing_if = "FibresConfig::is_none")]
    pub fibres: FibresConfig,
    /// `[[region]]` (none: one homogeneous tissue).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub region: Vec<RegionConfig>,
    /// `[time]`.
    pub time: TimeConfig,
    /// `[solver]`.
    pub solver: SolverConfig,
    /// `[[stimulus]]`.
    pub stimulus: Vec<Stimulus>,
    /// `[[probe]]`.
    pub probe: Vec<ProbeConfig>,
    /// `[analysis]`.
    pub analysis: AnalysisConfig,
    /// `[tips]`.
    pub tips: TipsConfig,
    /// `[maps]` (per-beat maps; off by default).
    #[serde(skip_serializing_if = "MapsConfig::is_default")]
    pub maps: MapsConfig,
    /// `[output]`.
    pub output: OutputConfig,
    /// `[checkpoint]`.
    pub checkpoint: CheckpointConfig,
    /// `[mechanics]` (used when `scenario.model` is `"mechanics"` or `"electromechanics"`).
    pub mechanics: MechanicsConfig,
    /// `[coupling]` (used when `scenario.model = "electromechanics"`).
    pub coupling: CouplingConfig,
    /// `[sac]` (the stretch-activated current of an electromechanics run; off by default).
    #[serde(skip_serializing_if = "SacConfig::is_default")]
    pub sac: SacConfig,
}

/// The longest output folder name (bytes): the usual file-system limit of a name.
pub const MAX_NAME_BYTES: usize = 255;

/// The commented default scenario (`mefsim config --default`): every key, unit, valid range and
/// paper default.
pub const DEFAULT_SCENARIO: &str = include_str!("default-scenario.toml");

impl Scenario {
    /// Reads, overrides, types and validates a scenario file.
    ///
    /// # Errors
    /// [`ConfigError`] for unreadable files, TOML syntax, unknown keys (with a suggestion), wrong
    /// types and out-of-range values, each with the file line where it can be found.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: path.display().to_string(),
            line: None,
            key: None,
            message: format!("cannot read scenario: {e}"),
        })?;
        Self::parse_at(&text, path, overrides)
    }

    /// [`Self::load`] of `text` read from `path` already: the output folder name from the file
    /// name where `scenario.name` is not set, and the mesh and fibre files relative to the
    /// file's folder.
    ///
    /// # Errors
    /// As [`Self::load`].
    pub fn parse_at(text: &str, path: &Path, overrides: &[String]) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let mut s = Self::parse(text, &file, overrides)?;
        if s.scenario.name.is_none() {
            // The folder name from the file name, without leading dots (`.hidden.toml` runs
            // into out/hidden/).
            let stem = path
                .file_stem()
                .map(|n| n.to_string_lossy().trim_start_matches('.').to_string())
                .unwrap_or_default();
            if stem.is_empty() || stem.len() > MAX_NAME_BYTES {
                return Err(ConfigError {
                    file: file.clone(),
                    line: None,
                    key: Some("scenario.name".into()),
                    message: format!(
                        "the file name gives no usable output folder name ({} bytes; 1..={MAX_NAME_BYTES}): set scenario.name",
                        stem.len()
                    ),
                });
            }
            s.scenario.name = Some(stem);
            s.validate(&file)?;
        }
        let relative_to_scenario = |f: &Path| path.parent().unwrap_or(Path::new(".")).join(f);
        if let Some(f) = &s.mesh.file {
            if f.is_relative() {
                s.mesh.file = Some(relative_to_scenario(f));
            }
        }
        if let Some(f) = &s.fibres.file {
            if f.is_relative() {
                s.fibres.file = Some(relative_to_scenario(f));
            }
        }
        Ok(s)
    }

    /// Parses scenario text (`file` is used in messages only).
    ///
    /// # Errors
    /// As [`Self::load`].
    pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Self, ConfigError> {
        // Typed parse of the file alone first: its errors carry exact spans.
        let typed: Result<Self, toml::de::Error> = toml::from_str(text);
        let mut s = match typed {
            Err(e) => {
                return Err(ConfigError {
                    file: file.to_string(),
                    line: e.span().map(|s| locate::line_of_offset(text, s.start)),
                    key: None,
                    message: locate::improve_message(e.message()),
                })
            }
            Ok(s) => s,
        };
        if !overrides.is_empty() {
            let mut doc: toml::Table = toml::from_str(text).map_err(|e| ConfigError {
                file: file.to_string(),
                line: None,
                key: None,
                message: e.message().to_string(),
            })?;
            for o in overrides {
                overrides::apply_override(&mut doc, o)?;
            }
            s = Self::deserialize(toml::Value::Table(doc)).map_err(|e| ConfigError {
                file: "--set".into(),
                line: None,
                key: None,
                message: format!(
                    "{} (after applying {})",
                    locate::improve_message(e.message()),
                    overrides.join(" ")
                ),
            })?;
        }
        s.validate(file).map_err(|mut e| {
            let from_set = e.key.as_ref().is_some_and(|k| {
                overrides.iter().any(|o| {
                    o.split('=').next().is_some_and(|p| {
                        let p = p.trim();
                        p == k || k.starts_with(&format!("{p}.")) || p.starts_with(&format!("{k}."))
                    })
                })
            });
            if from_set {
                e.file = "--set".into();
            } else if let Some(key) = &e.key {
                e.line = locate::key_line(text, key);
            }
            e
        })?;
        Ok(s)
    }

    /// Checks every value's range, section by section (the first invalid value is reported).
    ///
    /// # Errors
    /// The first invalid value, naming its key, unit and valid range.
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        self.validate_sections().map_err(|mut e| {
            e.file = file.to_string();
            e
        })
    }

    fn validate_sections(&self) -> Result<(), ConfigError> {
        let dt = self.time.dt;
        self.mesh.validate()?;
        self.electro.validate()?;
        self.fibres.validate(self.mesh.file.is_some())?;
        self.validate_fibre_use()?;
        self.diffusion.validate(self)?;
        self.time.validate(self)?;
        regions::validate_regions(self)?;
        self.solver.validate()?;
        probes::validate_stimuli(&self.stimulus, self)?;
        let names = probes::validate_probes(&self.probe)?;
        self.analysis.validate(&names)?;
        self.tips.validate(dt)?;
        self.maps.validate(self.scenario.model)?;
        self.output.validate_cadences(dt)?;
        self.checkpoint.validate(dt)?;
        self.output.validate_pictures()?;
        self.output.validate_quadratic(
            self.scenario.model,
            self.mechanics.formulation == mechanics::Formulation::TaylorHood,
        )?;
        self.mechanics.validate(self.mesh.file.is_some())?;
        self.sac.validate(self.scenario.model)?;
        if self.scenario.model == ModelKind::Electromechanics {
            self.coupling.validate(self)?;
        }
        if self.scenario.model == ModelKind::Mechanics
            && self.mechanics.is_time_dependent()
            && self.time.t_end / dt > 1.0e6
        {
            return Err(checks::invalid(
                "time.dt",
                format!(
                    "a mechanics run with a time-dependent law solves one Newton problem per step: time.t_end / time.dt = {:.2e} steps is more than 1e6",
                    self.time.t_end / dt
                ),
            ));
        }
        if let Some(name) = &self.scenario.name {
            if name.len() > MAX_NAME_BYTES {
                return Err(checks::invalid(
                    "scenario.name",
                    format!(
                        "scenario.name is {} bytes long: an output folder name may have at most {MAX_NAME_BYTES}",
                        name.len()
                    ),
                ));
            }
            if name.is_empty() || name.contains(['/', '\\', '\0']) || name.starts_with('.') {
                return Err(checks::invalid(
                    "scenario.name",
                    format!(
                        "scenario.name `{name}` must be a plain folder name (no path separators, not starting with `.`)"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Whether the mechanics reads fibres: the fibre reinforcement (`mechanics.a_f`) or the
    /// fibre active stress, in a run that has mechanics.
    pub fn mechanics_uses_fibres(&self) -> bool {
        let m = &self.mechanics;
        let fibred_region = self
            .region
            .iter()
            .any(|r| r.mechanics.a_f.is_some_and(|a| a > 0.0));
        self.scenario.model != ModelKind::Electrophysiology
            && (m.fibre_reinforcement().is_some()
                || fibred_region
                || m.active_stress == mechanics::ActiveStressKind::Fibre)
    }

    /// A fibre field must act on something: the diffusion of the excitable tissue, or the
    /// mechanics (reinforcement, fibre active stress). Where it acts on the mechanics, it
    /// replaces the constant `mechanics.fibre`, so a non-default `mechanics.fibre` beside it
    /// is a contradiction.
    fn validate_fibre_use(&self) -> Result<(), ConfigError> {
        if self.fibres.source == FibreSource::None {
            return Ok(());
        }
        if self.scenario.model == ModelKind::Mechanics && !self.mechanics_uses_fibres() {
            return Err(checks::invalid("fibres.source", "[fibres] would be ignored: a scenario.model = \"mechanics\" run reads fibres for the fibre reinforcement (mechanics.a_f) or the fibre active stress (mechanics.active_stress = \"fibre\"), and sets neither".into()));
        }
        if self.mechanics_uses_fibres() && self.mechanics.fibre != MechanicsConfig::default().fibre
        {
            return Err(checks::invalid("mechanics.fibre", format!("mechanics.fibre = {:?} is the constant fibre of tissue without [fibres]; with a [fibres] field the mechanics follows the field: remove mechanics.fibre, or [fibres]", self.mechanics.fibre)));
        }
        Ok(())
    }

    /// Output folder name.
    pub fn name(&self) -> &str {
        self.scenario.name.as_deref().unwrap_or("scenario")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solvers::TimeScheme;

    #[test]
    fn the_commented_default_is_the_default() {
        let s: Scenario = toml::from_str(DEFAULT_SCENARIO).unwrap();
        assert_eq!(s, Scenario::default());
        assert!(s.validate("default").is_ok());
        // Every key of the typed default appears in the commented text.
        let doc = toml::Table::try_from(Scenario::default()).unwrap();
        for (section, v) in doc {
            if let toml::Value::Table(t) = v {
                for key in t.keys() {
                    assert!(
                        locate::key_line(DEFAULT_SCENARIO, &format!("{section}.{key}"))
                            .is_some_and(|l| DEFAULT_SCENARIO
                                .lines()
                                .nth(l - 1)
                                .is_some_and(|t| t.trim_start().starts_with(key.as_str())))
                            || DEFAULT_SCENARIO.contains(&format!("# {key} =")),
                        "{section}.{key} missing from DEFAULT_SCENARIO"
                    );
                }
            }
        }
    }

    #[test]
    fn unknown_keys_get_a_suggestion_and_a_line() {
        let e = Scenario::parse("[time]\ndt = 0.1\nt_edn = 3.0\n", "s.toml", &[]).unwrap_err();
        assert_eq!(e.line, Some(3));
        assert!(e.message.contains("did you mean `t_end`"), "{}", e.message);
        assert!(e.to_string().starts_with("s.toml:3: "));
    }

    #[test]
    fn ranges_are_checked_with_key_and_line() {
        let e = Scenario::parse("[diffusion]\n\nd0 = -1.0\n", "s.toml", &[]).unwrap_err();
        assert_eq!((e.line, e.key.as_deref()), (Some(3), Some("diffusion.d0")));
        assert!(e.message.contains("must be > 0"));
        let e = Scenario::parse("[time]\ndt = 0.0\n", "s.toml", &[]).unwrap_err();
        assert_eq!(e.key.as_deref(), Some("time.dt"));
        let e = Scenario::parse("[solver]\nlinear = \"lu\"\n", "s.toml", &[]).unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.message.contains("lu"), "{}", e.message);
    }

    #[test]
    fn overrides_replace_values_and_reach_list_entries() {
        let text = "[[stimulus]]\nkind = \"initial\"\nregion = { shape = \"disc\", center = [1.0, 1.0], radius = 2.0 }\n";
        let s = Scenario::parse(
            text,
            "s",
            &[
                "diffusion.d0=2".into(),
                "stimulus.0.value=0.7".into(),
                "time.scheme=explicit".into(),
            ],
        )
        .unwrap();
        assert_eq!(s.diffusion.d0, 2.0);
        assert_eq!(s.stimulus[0].value, 0.7);
        assert_eq!(s.time.scheme, TimeScheme::Explicit);
        let e = Scenario::parse(text, "s", &["diffusion.dd0=2".into()]).unwrap_err();
        assert!(e.message.contains("did you mean `d0`"), "{}", e.message);
        assert!(Scenario::parse(text, "s", &["stimulus.3.value=1".into()]).is_err());
        assert!(Scenario::parse(text, "s", &["nonsense".into()]).is_err());
    }

    /// Goal: values a user would call nonsense are refused with the rule, not rounded into
    /// something else: a run shorter than one step, output and checkpoint intervals shorter
    /// than one step (they became "every step"), a CV pair of one probe (it gave null), an
    /// active tension the coupled run ignores, diffusivities that overflow the operator, an
    /// initial tension beyond 1e3 with the fibre active stress, a generated mesh of more than
    /// 2e7 triangles, an extrapolation between updates that the fixed point does not have.
    #[test]
    fn nonsense_is_refused_with_the_rule() {
        let probes = "[[probe]]\nname = \"A\"\nposition = [1.0, 1.0]\n[[probe]]\nname = \"B\"\nposition = [2.0, 1.0]\n";
        let em = "[scenario]\nmodel = \"electromechanics\"\n[[mechanics.boundary]]\nside = \"left\"\ntype = \"clamped\"\n";
        let em_fibre = "[scenario]\nmodel = \"electromechanics\"\n[mechanics]\nactive_stress = \"fibre\"\n[[mechanics.boundary]]\nside = \"left\"\ntype = \"clamped\"\n";
        for (text, set, key, words) in [
            (
                "",
                "time.t_end=1e-12",
                "time.t_end",
                "shorter than one step",
            ),
            (
                "",
                "output.vtu_every=1e-9",
                "output.vtu_every",
                "shorter than one step",
            ),
            (
                "",
                "output.png_every=0.001",
                "output.png_every",
                "shorter than one step",
            ),
            (
                "",
                "output.probe_every=1e-9",
                "output.probe_every",
                "shorter than one step",
            ),
            (
                em,
                "output.vtu_quadratic=true",
                "output.vtu_quadratic",
                "P2 displacement of a scenario.model = \"mechanics\" run",
            ),
            (
                "",
                "checkpoint.every=1e-9",
                "checkpoint.every",
                "shorter than one step",
            ),
            ("", "tips.every=1e-9", "tips.every", "shorter than one step"),
            (
                probes,
                "analysis.cv_x=[\"A\", \"A\"]",
                "analysis.cv_x",
                "one probe twice",
            ),
            ("", "diffusion.d0=1e308", "diffusion.d0", "outside"),
            (
                "",
                "diffusion.anisotropy=[1e200, 1.0, 0.0]",
                "diffusion.anisotropy",
                "outside",
            ),
            ("", "diffusion.d2=-1e7", "diffusion.d2", "outside"),
            (
                em,
                "coupling.mechanics_every=1e-9",
                "coupling.mechanics_every",
                "at least one step",
            ),
            (
                &format!("{em}[coupling]\nmode = \"fixed-point\"\n"),
                "coupling.diffusion_between_updates=\"extrapolated\"",
                "coupling.diffusion_between_updates",
                "needs coupling.mode = \"staggered\"",
            ),
            (
                em,
                "mechanics.active_tension=5",
                "mechanics.active_tension",
                "takes Ta from the excitable medium",
            ),
            // With the fibre active stress the load ramp's Ta deforms the body: 1e6 is no
            // tissue's tension, and the ramp would fail on it instead of the input check.
            (
                em_fibre,
                "electro.ta_init=1e6",
                "electro.ta_init",
                "is outside |electro.ta_init| <= 1e3",
            ),
            // The default 250 x 250 slab at h = 0.086, with the generator's measured area of
            // 0.276 h^2 per triangle: 62500 / (0.276 * 0.086^2) = 3.06e7 > 2e7.
            (
                "",
                "mesh.h=0.086",
                "mesh.h",
                "about 3.06e7 triangles on [250.0, 250.0]; the limit is 2e7",
            ),
        ] {
            let e = Scenario::parse(text, "s.toml", &[set.to_string()]).unwrap_err();
            assert_eq!(e.key.as_deref(), Some(key), "{set}: {e}");
            assert!(e.message.contains(words), "{set}: {e}");
        }
        // Zero keeps its documented meaning.
        assert!(Scenario::parse("", "s.toml", &["output.vtu_every=0".into()]).is_ok());
    }

    /// Goal: the messages of three confusing cases name what is wrong: a `--set` into a list
    /// the scenario does not have ("invalid type: map, expected a sequence" before), a name too
    /// long for a folder (the run failed with "File name too long" after `check` said ok), and
    /// a file named `.hidden.toml` (its name became `.hidden`, refused as a `scenario.name` the
    /// user never set; it now runs into `hidden`).
    #[test]
    fn confusing_cases_get_clear_messages() {
        let e =
            Scenario::parse("", "s.toml", &["mechanics.boundary.0.value=1".into()]).unwrap_err();
        assert!(
            e.message.contains("no `[[mechanics.boundary]]` entries"),
            "{e}"
        );
        let e = Scenario::parse("", "s.toml", &["probe.0.name=A".into()]).unwrap_err();
        assert!(e.message.contains("no `[[probe]]` entries"), "{e}");
        let long = format!("scenario.name={}", "a".repeat(300));
        let e = Scenario::parse("", "s.toml", &[long]).unwrap_err();
        assert!(e.message.contains("at most 255"), "{e}");
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join(".hidden.toml");
        std::fs::write(&p, "").unwrap();
        assert_eq!(Scenario::load(&p, &[]).unwrap().name(), "hidden");
        let p = tmp.path().join(format!("{}.toml", "b".repeat(250)));
        std::fs::write(&p, "[scenario]\nname = \"short\"\n").unwrap();
        assert_eq!(Scenario::load(&p, &[]).unwrap().name(), "short");
    }
}
