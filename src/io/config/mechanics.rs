//! The `[mechanics]` section of a scenario: material, incompressibility, active stress, Newton
//! settings, boundary conditions (`[[mechanics.boundary]]`) and pinned points
//! (`[[mechanics.pin]]`). Typed with serde, checked by [`MechanicsConfig::validate`], and turned
//! into the solver's types by [`MechanicsConfig::model`] and [`MechanicsConfig::bcs`].

use super::ConfigError;
use crate::mesh::side;
use crate::physics::fibre_reinforcement::FibreReinforcement;
use crate::physics::hyperelastic::{ActiveStress, MooneyRivlin};
use crate::solvers::mechanics::{
    Component, DisplacementLaw, EdgeCondition, Incompressibility, MechanicsBcs, MechanicsModel,
};
use crate::solvers::newton::NewtonParams;
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Discretisation of the mechanics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Formulation {
    /// P2 displacement / P1 pressure.
    TaylorHood,
    /// Row-wise RT0 stress, stabilised BDM1 displacement, P0 pressure (the paper's).
    MixedPrimal,
}

/// How incompressibility is imposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IncompressibilityKind {
    /// J = 1 exactly (the paper's model).
    Exact,
    /// Nearly incompressible, bulk modulus `mechanics.bulk_modulus`.
    Penalty,
}

/// How Tₐ enters the stress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActiveStressKind {
    /// + Tₐ I in σ (paper eq. 2.4): absorbed by the pressure when J = 1.
    Isotropic,
    /// Tₐ f₀⊗f₀ in S along `mechanics.fibre`.
    Fibre,
}

/// Direct solver of the saddle-point Newton systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MechanicsLinearSolver {
    /// Supernodal LDLᵀ with sign-regularised pivots and iterative refinement.
    Ldlt,
    /// Sparse LU with partial pivoting (robust fallback).
    Lu,
}

/// A side of the generated rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SideName {
    /// y = 0.
    Bottom,
    /// x = Lx.
    Right,
    /// y = Ly.
    Top,
    /// x = 0.
    Left,
}

impl SideName {
    /// Boundary tag of the side (see [`crate::mesh::side`]).
    pub fn tag(self) -> i32 {
        match self {
            Self::Bottom => side::BOTTOM,
            Self::Right => side::RIGHT,
            Self::Top => side::TOP,
            Self::Left => side::LEFT,
        }
    }
}

/// Kind of boundary condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BoundaryKind {
    /// u = 0.
    Clamped,
    /// Normal displacement 0 (axis-aligned straight side).
    Roller,
    /// Zero traction (the default for sides without a condition).
    TractionFree,
    /// Prescribed displacement component(s) following `law`.
    Displacement,
}

/// Displacement component(s).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ComponentName {
    /// u_x.
    X,
    /// u_y.
    Y,
    /// Both.
    Both,
}

impl From<ComponentName> for Component {
    fn from(c: ComponentName) -> Self {
        match c {
            ComponentName::X => Component::X,
            ComponentName::Y => Component::Y,
            ComponentName::Both => Component::Both,
        }
    }
}

/// Time law of a prescribed displacement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    /// `value` reached over the load steps, then held.
    Ramp,
    /// The paper's pacing law u = amplitude·sin²(π(t − start)/period) for t ≥ start.
    Sin2Pulse,
}

/// `[[mechanics.boundary]]`: one condition on one side (or Gmsh tag).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundaryConfig {
    /// Side of the generated rectangle …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side: Option<SideName>,
    /// … or a Gmsh physical tag …
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tag: Option<i32>,
    /// … or a Gmsh physical curve by its name in `$PhysicalNames` (exactly one of `side`,
    /// `tag`, `physical`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub physical: Option<String>,
    /// Condition.
    #[serde(rename = "type")]
    pub kind: BoundaryKind,
    /// `displacement` only: the component(s) prescribed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub component: Option<ComponentName>,
    /// `displacement` only: time law (default ramp).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub law: Option<LawKind>,
    /// `ramp`: final displacement (length units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub value: Option<f64>,
    /// `sin2-pulse`: amplitude A (length units).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplitude: Option<f64>,
    /// `sin2-pulse`: period T (time units, > 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    /// `sin2-pulse`: start time t* (time units, ≥ 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
}

/// `[[mechanics.pin]]`: a mesh vertex whose displacement component(s) are held at zero.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinConfig {
    /// Reference position (must be a mesh vertex).
    pub position: [f64; 2],
    /// Components held (default both).
    #[serde(default = "both")]
    pub component: ComponentName,
}

fn both() -> ComponentName {
    ComponentName::Both
}

/// `[mechanics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MechanicsConfig {
    /// Discretisation.
    pub formulation: Formulation,
    /// Mooney–Rivlin c₁ (stress units, > 0; Table 1: 6).
    pub c1: f64,
    /// Mooney–Rivlin c₂ (stress units, ≥ 0; Table 1: 2).
    pub c2: f64,
    /// Exact or penalised incompressibility.
    pub incompressibility: IncompressibilityKind,
    /// Bulk modulus κ of the penalty variant (stress units, > 0).
    pub bulk_modulus: f64,
    /// Fibre reinforcement a_f of the exponential fibre energy W_f = a_f/(2b_f)(e^{b_f(I₄f−1)²}
    /// − 1), tension only (stress units, ≥ 0); `None`: no fibre term.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a_f: Option<f64>,
    /// Fibre reinforcement b_f (dimensionless, ≥ 0; 0 is the quadratic limit a_f(I₄f−1)²/2).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub b_f: Option<f64>,
    /// How Tₐ enters the stress.
    pub active_stress: ActiveStressKind,
    /// Reference fibre direction of the fibre active stress and the fibre reinforcement where
    /// the scenario has no `[fibres]` field (normalised on use).
    pub fibre: [f64; 2],
    /// Uniform active tension of a `model = "mechanics"` run (stress units).
    pub active_tension: f64,
    /// Electromechanics: target element size of the mechanics mesh (a generated rectangle of
    /// `mesh.size`); `None`: the EP mesh itself.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mesh_h: Option<f64>,
    /// Load increments of the ramped boundary data (≥ 1).
    pub load_steps: usize,
    /// Newton relative tolerance on the scaled residual.
    pub newton_rel_tol: f64,
    /// Newton absolute tolerance on the scaled residual.
    pub newton_abs_tol: f64,
    /// Newton iterations per increment.
    pub newton_max_iter: usize,
    /// Halvings of a failing increment before the run stops.
    pub max_step_cuts: usize,
    /// Saddle-point direct solver (Taylor–Hood; the mixed-primal Jacobian is not symmetric and
    /// always uses LU).
    pub linear: MechanicsLinearSolver,
    /// Taylor–Hood: solve each Newton step with the last factorisation, refined against the
    /// new Jacobian to the inexact-Newton forcing term, and factorise only when the refinement
    /// does not converge or would take more than 6 steps (mixed-primal always reuses, whatever
    /// this says). Off by default: every iteration factorises and solves to 10⁻¹⁰; the bundled
    /// electromechanics scenarios set it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub reuse_factorization: bool,
    /// Mixed-primal: interior-penalty constant η of the BDM1 tangential jumps (> 0).
    pub interior_penalty: f64,
    /// Boundary conditions (sides without one are traction free).
    pub boundary: Vec<BoundaryConfig>,
    /// Pinned vertices.
    pub pin: Vec<PinConfig>,
}

impl Default for MechanicsConfig {
    fn default() -> Self {
        let m = MooneyRivlin::default();
        let n = NewtonParams::default();
        Self {
            formulation: Formulation::TaylorHood,
            c1: m.c1,
            c2: m.c2,
            incompressibility: IncompressibilityKind::Exact,
            bulk_modulus: 1000.0,
            a_f: None,
            b_f: None,
            active_stress: ActiveStressKind::Isotropic,
            fibre: [1.0, 0.0],
            active_tension: 0.0,
            mesh_h: None,
            load_steps: 1,
            newton_rel_tol: n.rel_tol,
            newton_abs_tol: n.abs_tol,
            newton_max_iter: n.max_iter,
            max_step_cuts: n.max_step_cuts,
            linear: MechanicsLinearSolver::Ldlt,
            reuse_factorization: false,
            interior_penalty: crate::solvers::mechanics::mixed_primal::MixedPrimalParams::default()
                .penalty,
            boundary: Vec::new(),
            pin: Vec::new(),
        }
    }
}

fn bad(key: &str, message: String) -> ConfigError {
    ConfigError {
        file: String::new(),
        line: None,
        key: Some(key.to_string()),
        message,
    }
}

impl BoundaryConfig {
    /// Where the entry applies (exactly one of `side`, `tag`, `physical`, each where it can
    /// apply), then its keys against its `type` and `law`.
    ///
    /// # Errors
    /// What is wrong, without the entry's name (the caller prefixes it).
    fn validate(&self, mesh_from_file: bool) -> Result<(), String> {
        self.validate_place(mesh_from_file)?;
        self.validate_law()
    }

    fn validate_place(&self, mesh_from_file: bool) -> Result<(), String> {
        let b = self;
        let given = [b.side.is_some(), b.tag.is_some(), b.physical.is_some()];
        match given.iter().filter(|g| **g).count() {
            0 => {
                return Err(
                    "needs `side` (\"left\", \"right\", \"top\", \"bottom\"), a Gmsh `tag` or a Gmsh `physical` name"
                        .into(),
                )
            }
            1 => {}
            _ => return Err("give one of `side`, `tag` and `physical`".into()),
        }
        if b.side.is_some() && mesh_from_file {
            return Err("`side` names a side of the generated rectangle; with mesh.file use the Gmsh physical curve: `physical = \"name\"` or `tag = N`".into());
        }
        if b.physical.is_some() && !mesh_from_file {
            return Err(
                "`physical` names a curve of the Gmsh mesh file: set mesh.file, or use `side`"
                    .into(),
            );
        }
        Ok(())
    }

    fn validate_law(&self) -> Result<(), String> {
        let b = self;
        let law_keys = [
            ("law", b.law.is_some()),
            ("component", b.component.is_some()),
            ("value", b.value.is_some()),
            ("amplitude", b.amplitude.is_some()),
            ("period", b.period.is_some()),
            ("start", b.start.is_some()),
        ];
        if b.kind != BoundaryKind::Displacement {
            if let Some((k, _)) = law_keys.iter().find(|(_, given)| *given) {
                let kind = match b.kind {
                    BoundaryKind::Clamped => "clamped",
                    BoundaryKind::Roller => "roller",
                    BoundaryKind::TractionFree => "traction-free",
                    BoundaryKind::Displacement => "displacement",
                };
                return Err(format!(
                    "`{k}` applies only to type = \"displacement\", not to \"{kind}\""
                ));
            }
            return Ok(());
        }
        if b.component.is_none() {
            return Err(
                "type = \"displacement\" needs `component` (\"x\", \"y\" or \"both\")".into(),
            );
        }
        match b.law.unwrap_or(LawKind::Ramp) {
            LawKind::Ramp => {
                for (k, given) in [
                    ("amplitude", b.amplitude),
                    ("period", b.period),
                    ("start", b.start),
                ] {
                    if given.is_some() {
                        return Err(format!(
                            "`{k}` applies only to law = \"sin2-pulse\"; a ramp takes `value`"
                        ));
                    }
                }
                match b.value {
                    Some(v) if v.is_finite() => {}
                    Some(v) => return Err(format!("value = {v} is not finite")),
                    None => {
                        return Err(
                            "law = \"ramp\" needs `value` (final displacement, length units)"
                                .into(),
                        )
                    }
                }
            }
            LawKind::Sin2Pulse => {
                if b.value.is_some() {
                    return Err("`value` applies only to law = \"ramp\"; a sin2-pulse takes `amplitude`, `period`, `start`".into());
                }
                match (b.amplitude, b.period, b.start) {
                    (Some(a), Some(p), Some(s)) => {
                        if !a.is_finite() {
                            return Err(format!("amplitude = {a} is not finite"));
                        }
                        if !(p > 0.0 && p.is_finite()) {
                            return Err(format!("period = {p} must be > 0 (time units)"));
                        }
                        if !(s >= 0.0 && s.is_finite()) {
                            return Err(format!("start = {s} must be >= 0 (time units)"));
                        }
                    }
                    _ => return Err("law = \"sin2-pulse\" needs `amplitude`, `period` and `start` (paper: 50, 50, 100)".into()),
                }
            }
        }
        Ok(())
    }
}

impl MechanicsConfig {
    /// The passive material's ranges: c₁ > 0, c₂ ≥ 0, a_f ≥ 0, b_f ≥ 0 (b_f only with a_f).
    ///
    /// # Errors
    /// The first value out of its range, keyed `mechanics.<key>`.
    pub fn validate_material(&self) -> Result<(), ConfigError> {
        if !(self.c1 > 0.0 && self.c1.is_finite()) {
            return Err(bad(
                "mechanics.c1",
                format!(
                    "mechanics.c1 = {} must be > 0 (stress units; Table 1: 6)",
                    self.c1
                ),
            ));
        }
        if !(self.c2 >= 0.0 && self.c2.is_finite()) {
            return Err(bad(
                "mechanics.c2",
                format!(
                    "mechanics.c2 = {} must be >= 0 (stress units; Table 1: 2)",
                    self.c2
                ),
            ));
        }
        if let Some(a) = self.a_f {
            if !(a >= 0.0 && a.is_finite()) {
                return Err(bad(
                    "mechanics.a_f",
                    format!("mechanics.a_f = {a} must be >= 0 (stress units, the fibre stiffness of W_f = a_f/(2 b_f) (exp(b_f (I4f - 1)^2) - 1))"),
                ));
            }
        }
        if let Some(b) = self.b_f {
            if !(b >= 0.0 && b.is_finite()) {
                return Err(bad(
                    "mechanics.b_f",
                    format!("mechanics.b_f = {b} must be >= 0 (dimensionless; 0 is the quadratic fibre energy)"),
                ));
            }
            if self.a_f.is_none() {
                return Err(bad(
                    "mechanics.b_f",
                    "mechanics.b_f has no effect without mechanics.a_f (the fibre stiffness): set both, or neither".into(),
                ));
            }
        }
        Ok(())
    }

    /// The fibre reinforcement, if `a_f` is given and positive.
    pub fn fibre_reinforcement(&self) -> Option<FibreReinforcement> {
        self.a_f.filter(|&a| a > 0.0).map(|a_f| FibreReinforcement {
            a_f,
            b_f: self.b_f.unwrap_or(0.0),
        })
    }

    /// The unit constant fibre `mechanics.fibre`.
    pub fn constant_fibre(&self) -> Vector2<f64> {
        let n = (self.fibre[0].powi(2) + self.fibre[1].powi(2)).sqrt();
        Vector2::new(self.fibre[0] / n, self.fibre[1] / n)
    }

    /// Checks ranges and the consistency of every boundary entry (keys that do not apply to an
    /// entry's `type` or `law` are errors, not silently ignored).
    ///
    /// # Errors
    /// The first problem, keyed `mechanics.<key>` or `mechanics.boundary.<i>`.
    pub fn validate(&self, mesh_from_file: bool) -> Result<(), ConfigError> {
        self.validate_material()?;
        if !(self.interior_penalty > 0.0 && self.interior_penalty.is_finite()) {
            return Err(bad(
                "mechanics.interior_penalty",
                format!(
                    "mechanics.interior_penalty = {} must be > 0 (dimensionless; 10 is the default, values below ~2 can lose stability)",
                    self.interior_penalty
                ),
            ));
        }
        if !(self.bulk_modulus > 0.0 && self.bulk_modulus.is_finite()) {
            return Err(bad(
                "mechanics.bulk_modulus",
                format!(
                    "mechanics.bulk_modulus = {} must be > 0 (stress units)",
                    self.bulk_modulus
                ),
            ));
        }
        let fnorm = (self.fibre[0].powi(2) + self.fibre[1].powi(2)).sqrt();
        if !(fnorm > 1e-12 && fnorm.is_finite()) {
            return Err(bad(
                "mechanics.fibre",
                format!(
                    "mechanics.fibre = {:?} must be a non-zero finite direction",
                    self.fibre
                ),
            ));
        }
        if !self.active_tension.is_finite() {
            return Err(bad(
                "mechanics.active_tension",
                format!(
                    "mechanics.active_tension = {} is not finite",
                    self.active_tension
                ),
            ));
        }
        if let Some(h) = self.mesh_h {
            if !(h > 0.0 && h.is_finite()) {
                return Err(bad(
                    "mechanics.mesh_h",
                    format!("mechanics.mesh_h = {h} must be > 0 (length units)"),
                ));
            }
        }
        if !(1..=100_000).contains(&self.load_steps) {
            return Err(bad(
                "mechanics.load_steps",
                format!(
                    "mechanics.load_steps = {} must lie in 1..=100000",
                    self.load_steps
                ),
            ));
        }
        for (key, v) in [
            ("mechanics.newton_rel_tol", self.newton_rel_tol),
            ("mechanics.newton_abs_tol", self.newton_abs_tol),
        ] {
            if !(v > 0.0 && v < 1.0) {
                return Err(bad(key, format!("{key} = {v} must lie in (0, 1)")));
            }
        }
        if !(1..=1000).contains(&self.newton_max_iter) {
            return Err(bad(
                "mechanics.newton_max_iter",
                format!(
                    "mechanics.newton_max_iter = {} must lie in 1..=1000",
                    self.newton_max_iter
                ),
            ));
        }
        if self.max_step_cuts > 20 {
            return Err(bad(
                "mechanics.max_step_cuts",
                format!(
                    "mechanics.max_step_cuts = {} must be <= 20",
                    self.max_step_cuts
                ),
            ));
        }
        for (i, b) in self.boundary.iter().enumerate() {
            b.validate(mesh_from_file).map_err(|m| {
                bad(
                    &format!("mechanics.boundary.{i}"),
                    format!("[[mechanics.boundary]] #{}: {m}", i + 1),
                )
            })?;
        }
        for (i, p) in self.pin.iter().enumerate() {
            if !(p.position[0].is_finite() && p.position[1].is_finite()) {
                return Err(bad(
                    &format!("mechanics.pin.{i}"),
                    format!(
                        "[[mechanics.pin]] #{}: position {:?} is not finite",
                        i + 1,
                        p.position
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Whether a boundary law depends on time (the run is then time-stepped).
    pub fn is_time_dependent(&self) -> bool {
        self.boundary
            .iter()
            .any(|b| b.kind == BoundaryKind::Displacement && b.law == Some(LawKind::Sin2Pulse))
    }

    /// The constitutive model.
    pub fn model(&self) -> MechanicsModel {
        MechanicsModel {
            material: MooneyRivlin {
                c1: self.c1,
                c2: self.c2,
            },
            active: match self.active_stress {
                ActiveStressKind::Isotropic => ActiveStress::Isotropic,
                ActiveStressKind::Fibre => ActiveStress::Fibre(self.constant_fibre()),
            },
            incompressibility: match self.incompressibility {
                IncompressibilityKind::Exact => Incompressibility::Exact,
                IncompressibilityKind::Penalty => Incompressibility::Penalty {
                    bulk_modulus: self.bulk_modulus,
                },
            },
        }
    }

    /// Newton settings.
    pub fn newton(&self) -> NewtonParams {
        NewtonParams {
            rel_tol: self.newton_rel_tol,
            abs_tol: self.newton_abs_tol,
            max_iter: self.newton_max_iter,
            max_step_cuts: self.max_step_cuts,
            ..NewtonParams::default()
        }
    }

    /// The boundary conditions (call after [`Self::validate`]) with `physical` names resolved
    /// among `names`, the `$PhysicalNames` (dimension, tag, name) of the mesh file.
    ///
    /// # Errors
    /// A name that is no physical curve of the file, with the curve names it has.
    pub fn bcs_on(&self, names: &[(i32, i32, String)]) -> Result<MechanicsBcs, ConfigError> {
        let curve = |i: usize, name: &str| {
            names
                .iter()
                .find(|(d, _, n)| *d == 1 && n == name)
                .map(|(_, tag, _)| *tag)
                .ok_or_else(|| {
                    let known: Vec<String> = names
                        .iter()
                        .filter(|(d, _, _)| *d == 1)
                        .map(|(_, t, n)| format!("\"{n}\" ({t})"))
                        .collect();
                    bad(
                        &format!("mechanics.boundary.{i}.physical"),
                        format!(
                            "[[mechanics.boundary]] #{}: the mesh file has no physical curve named \"{name}\" (its physical curves: {})",
                            i + 1,
                            if known.is_empty() { "none".to_string() } else { known.join(", ") }
                        ),
                    )
                })
        };
        let mut edges = Vec::with_capacity(self.boundary.len());
        for (i, b) in self.boundary.iter().enumerate() {
            let named = b.physical.as_deref().map(|n| curve(i, n)).transpose()?;
            edges.push((b, named));
        }
        let edges = edges
            .into_iter()
            .map(|(b, named)| {
                let tag = b.side.map(SideName::tag).or(b.tag).or(named).unwrap_or(0);
                let cond = match b.kind {
                    BoundaryKind::Clamped => EdgeCondition::Clamped,
                    BoundaryKind::Roller => EdgeCondition::Roller,
                    BoundaryKind::TractionFree => EdgeCondition::TractionFree,
                    BoundaryKind::Displacement => EdgeCondition::Displacement {
                        component: b.component.unwrap_or(ComponentName::Both).into(),
                        law: match b.law.unwrap_or(LawKind::Ramp) {
                            LawKind::Ramp => DisplacementLaw::Ramp {
                                value: b.value.unwrap_or(0.0),
                            },
                            LawKind::Sin2Pulse => DisplacementLaw::Sin2Pulse {
                                amplitude: b.amplitude.unwrap_or(0.0),
                                period: b.period.unwrap_or(1.0),
                                start: b.start.unwrap_or(0.0),
                            },
                        },
                    },
                };
                (tag, cond)
            })
            .collect();
        let pinned = self
            .pin
            .iter()
            .map(|p| (p.position, p.component.into()))
            .collect();
        Ok(MechanicsBcs { edges, pinned })
    }
}
