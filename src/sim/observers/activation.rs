//! Activation times: per node and per probe, the first upward crossing of the threshold V*,
//! linearly interpolated between the two steps that bracket it. Writes
//! `png/activation_time.png` at the end of a run that reached a result (on the body of the
//! last completed step, the one the times reach), and the summary
//! sections `probes` (reference and deformed position, activation time), `activated_fraction`
//! and `last_activation_time`. The nodal times are shared with the VTU writer
//! ([`ActivationObserver::nodal_times`]).

use crate::analysis::ActivationTimes;
use crate::io::checkpoint::{CheckpointError, Decoder, Encoder};
use crate::io::png::{write_field_png, Colormap, FieldImage};
use crate::sim::error::{ResumeError, SimError};
use crate::sim::observer::{Observer, RunEnd};
use crate::sim::summary::Summary;
use crate::sim::Simulation;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};

/// Nodal activation times shared between observers.
pub type SharedActivation = Arc<Mutex<ActivationTimes>>;

/// Reads a shared activation map (a poisoned lock still holds valid times).
pub fn lock(a: &SharedActivation) -> MutexGuard<'_, ActivationTimes> {
    a.lock().unwrap_or_else(|p| p.into_inner())
}

/// `summary.json`, one probe.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProbeEntry {
    /// First upward crossing of the activation threshold; null if never activated.
    pub activation_time: Option<f64>,
    /// Deformed position (the reference position without mechanics).
    pub deformed: [f64; 2],
    /// Reference position.
    pub reference: [f64; 2],
}

/// `summary.json` `probes`: by name.
pub type ProbeEntries = BTreeMap<String, ProbeEntry>;

/// The activation-time tracker of a run.
pub struct ActivationObserver {
    threshold: f64,
    nodes: SharedActivation,
    probes: ActivationTimes,
    probe_values: Vec<f64>,
    picture: Option<(PathBuf, u32)>,
    colormap: Colormap,
    /// Deformed node positions after the last completed step (coupled runs).
    body: Option<Vec<[f64; 2]>>,
    /// Whether the run ends once every probe has activated.
    stop_when_probes_activated: bool,
}

impl ActivationObserver {
    /// Tracks crossings of `threshold`; with `picture = Some((dir, width))` draws
    /// `dir/png/activation_time.png` at the end.
    pub fn new(threshold: f64, picture: Option<(PathBuf, u32)>) -> Self {
        Self {
            threshold,
            nodes: Arc::new(Mutex::new(ActivationTimes::new(threshold, 0.0, &[]))),
            probes: ActivationTimes::new(threshold, 0.0, &[]),
            probe_values: Vec::new(),
            picture,
            colormap: Colormap::default(),
            body: None,
            stop_when_probes_activated: false,
        }
    }

    /// Ends the run at the step in which the last probe activates, when `on`.
    #[must_use]
    pub fn stopping_when_probes_activated(mut self, on: bool) -> Self {
        self.stop_when_probes_activated = on;
        self
    }

    /// The picture in `colormap` (default: [`Colormap::default`]).
    #[must_use]
    pub fn coloured(mut self, colormap: Colormap) -> Self {
        self.colormap = colormap;
        self
    }

    /// The nodal activation times, for other observers.
    pub fn nodal_times(&self) -> SharedActivation {
        Arc::clone(&self.nodes)
    }

    fn sample_probes(&mut self, sim: &Simulation) {
        self.probe_values.clear();
        let v = &sim.state().v;
        self.probe_values
            .extend(sim.probes().iter().map(|p| p.value(sim.mesh(), v)));
    }

    fn picture(&self, sim: &Simulation, dir: &std::path::Path, width: u32) -> Result<(), SimError> {
        let path = dir.join("png/activation_time.png");
        let nodes = lock(&self.nodes);
        let image = FieldImage {
            points: self.body.as_ref().unwrap_or(&sim.mesh().points),
            triangles: &sim.mesh().triangles,
            values: &nodes.times,
            range: None,
            colormap: self.colormap,
            title: "activation time (grey: not activated)",
            width,
            draw_edges: false,
        };
        write_field_png(&path, &image).map_err(|e| SimError::output(&path, e))
    }
}

fn decode(d: &mut Decoder, threshold: f64, len: usize) -> Result<ActivationTimes, CheckpointError> {
    let times = d.f64s_len(len, "activation times")?;
    let previous = d.f64s_len(len, "activation history")?;
    Ok(ActivationTimes::from_parts(threshold, times, previous))
}

impl Observer for ActivationObserver {
    fn name(&self) -> &str {
        "activation"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        self.sample_probes(sim);
        *lock(&self.nodes) = ActivationTimes::new(self.threshold, sim.time(), &sim.state().v);
        self.probes = ActivationTimes::new(self.threshold, sim.time(), &self.probe_values);
        self.body = sim.deformed_positions();
        Ok(())
    }

    fn resume(&mut self, sim: &Simulation, d: &mut Decoder) -> Result<(), SimError> {
        let bad = |source| ResumeError::Section {
            section: "activation".into(),
            source,
        };
        *lock(&self.nodes) = decode(d, self.threshold, sim.mesh().n_nodes()).map_err(bad)?;
        self.probes = decode(d, self.threshold, sim.probes().len()).map_err(bad)?;
        self.body = sim.deformed_positions();
        Ok(())
    }

    /// Every probe has activated, or crosses the threshold in the step just taken (the test
    /// of [`ActivationTimes::update`]).
    fn completes_run(&self, sim: &Simulation) -> bool {
        if !self.stop_when_probes_activated || sim.probes().is_empty() {
            return false;
        }
        let (th, v) = (self.threshold, &sim.state().v);
        sim.probes().iter().enumerate().all(|(k, p)| {
            self.probes.get(k).is_some() || {
                let (before, now) = (self.probes.previous()[k], p.value(sim.mesh(), v));
                before < th && now >= th
            }
        })
    }

    fn after_step(&mut self, sim: &Simulation, _last: bool) -> Result<(), SimError> {
        let (t, t_next) = (sim.previous_time(), sim.time());
        lock(&self.nodes).update(t, t_next, &sim.state().v);
        self.sample_probes(sim);
        self.probes.update(t, t_next, &self.probe_values);
        if sim.coupling_update().is_some() {
            let body = self.body.get_or_insert_with(Vec::new);
            sim.deformed_positions_into(body);
        }
        Ok(())
    }

    fn save(&mut self, e: &mut Encoder) -> Result<(), SimError> {
        for a in [&*lock(&self.nodes), &self.probes] {
            e.f64s(&a.times);
            e.f64s(a.previous());
        }
        Ok(())
    }

    fn finish(
        &mut self,
        sim: &Simulation,
        end: &RunEnd,
        summary: &mut Summary,
    ) -> Result<(), SimError> {
        let drawn = match (&self.picture, end.has_result()) {
            (Some((dir, width)), true) => self.picture(sim, dir, *width),
            _ => Ok(()),
        };
        let probes: ProbeEntries = sim
            .probes()
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let entry = ProbeEntry {
                    activation_time: self.probes.get(k),
                    deformed: sim.probe_position(k),
                    reference: p.reference,
                };
                (p.name.clone(), entry)
            })
            .collect();
        summary.insert("probes", probes);
        let nodes = lock(&self.nodes);
        summary.insert(
            "activated_fraction",
            nodes.activated() as f64 / sim.mesh().n_nodes() as f64,
        );
        let last = nodes
            .times
            .iter()
            .filter(|t| !t.is_nan())
            .cloned()
            .reduce(f64::max);
        summary.insert("last_activation_time", last);
        drawn
    }
}
