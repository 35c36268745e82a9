//! Stimuli on the mesh: initial-condition regions applied to the state at t = 0, and the
//! current stimuli's node sets with the stimulus current I_stim of each step (rebuilt only
//! when the set of active stimuli changes).

use super::error::InputError;
use crate::mesh::Mesh;
use crate::physics::stimulus::{Stimulus, StimulusKind, Variable};
use crate::physics::IonicKinetics;
use crate::solvers::EpState;

/// The current stimuli and the current of the present step.
#[derive(Debug, Clone, Default)]
pub struct StimulusCurrents {
    stimuli: Vec<(Stimulus, Vec<usize>)>,
    active: Vec<bool>,
    current: Vec<f64>,
}

/// The field of `variable` in `state` (stimulus `index`).
fn variable_field<'s>(
    index: usize,
    variable: Variable,
    kinetics: &IonicKinetics,
    state: &'s mut EpState,
) -> Result<&'s mut Vec<f64>, InputError> {
    let names = kinetics.variables();
    match variable {
        Variable::V => Ok(&mut state.v),
        Variable::Ta => Ok(&mut state.ta),
        other => match names.iter().position(|n| n.name == other.name()) {
            Some(k) => Ok(&mut state.ionic[k]),
            None => Err(InputError::StimulusVariable {
                index,
                variable: other.name(),
                model: kinetics.name(),
                known: kinetics.settable_variables().join(", "),
            }),
        },
    }
}

/// The nodes of `mesh` inside the region of stimulus `index`.
///
/// # Errors
/// [`InputError::EmptyStimulus`] if there are none.
fn nodes_of(mesh: &Mesh, index: usize, st: &Stimulus) -> Result<Vec<usize>, InputError> {
    let nodes: Vec<usize> = (0..mesh.n_nodes())
        .filter(|&n| st.region.contains(mesh.points[n]))
        .collect();
    if nodes.is_empty() {
        return Err(InputError::EmptyStimulus {
            index,
            region: st.region,
            bbox: mesh.bounding_box(),
        });
    }
    Ok(nodes)
}

impl StimulusCurrents {
    /// Applies the initial stimuli of `list` to `state` of the `kinetics` (in order) and
    /// collects the current ones with their nodes.
    ///
    /// # Errors
    /// [`InputError::EmptyStimulus`] for a stimulus whose region holds no mesh node;
    /// [`InputError::StimulusVariable`] for a variable the kinetics do not have.
    pub fn apply(
        mesh: &Mesh,
        list: &[Stimulus],
        kinetics: &IonicKinetics,
        state: &mut EpState,
    ) -> Result<Self, InputError> {
        let mut stimuli = Vec::new();
        for (i, st) in list.iter().enumerate() {
            let nodes = nodes_of(mesh, i, st)?;
            match st.kind {
                StimulusKind::Initial => {
                    let field = variable_field(i, st.variable, kinetics, state)?;
                    for &n in &nodes {
                        field[n] = st.value;
                    }
                }
                StimulusKind::Current => stimuli.push((*st, nodes)),
            }
        }
        Ok(Self {
            active: vec![false; stimuli.len()],
            stimuli,
            current: vec![0.0; mesh.n_nodes()],
        })
    }

    /// Sets the current for a step starting at time `t`.
    pub fn update(&mut self, t: f64) {
        let mut changed = false;
        for ((st, _), on) in self.stimuli.iter().zip(self.active.iter_mut()) {
            let now = st.is_on(t);
            changed |= now != *on;
            *on = now;
        }
        if changed {
            self.current.fill(0.0);
            for ((st, nodes), on) in self.stimuli.iter().zip(&self.active) {
                if *on {
                    for &k in nodes {
                        self.current[k] += st.amplitude;
                    }
                }
            }
        }
    }

    /// The first step after `from` at which a current stimulus is on, among the `span` steps
    /// of length `dt` from `from` on (`from + 1` when one is on at `from`: a step with a
    /// stimulus is one Δt long; `u64::MAX` when none is on).
    pub fn next_on_after(&self, from: u64, span: u64, dt: f64) -> u64 {
        for k in 0..span {
            let t = (from + k) as f64 * dt;
            if self.stimuli.iter().any(|(st, _)| st.is_on(t)) {
                return from + k.max(1);
            }
        }
        u64::MAX
    }

    /// I_stim at the nodes for the present step.
    pub fn current(&self) -> &[f64] {
        &self.current
    }
}
