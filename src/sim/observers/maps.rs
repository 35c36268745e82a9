//! The per-beat maps of a run ([`crate::analysis::maps`]), when `maps.enabled`:
//!
//! * `maps.pvd` and `maps/beat_NNN.vtu`, one file per beat on the reference mesh (the pvd's
//!   "time" is the beat number): point data `activation_time`, `repolarisation_time`,
//!   `apd<x>` (e.g. `apd90`), `diastolic_interval`, `cv_vector`, `cv_speed` and, in a coupled
//!   run, `displacement_at_activation` (the body where the wave met each node; ParaView's Warp
//!   By Vector); cell data `cv_vector` and `cv_speed` (the element gradients). NaN: not
//!   measured.
//! * `maps.csv`: per beat, the statistics of the times, APD, diastolic interval and nodal CV
//!   speed; `cv_histogram.csv`: per beat, the nodal speeds in 40 bins over [0, 2 × median),
//!   the faster ones (collisions, breakthroughs) in a last row up to `inf`.
//! * `png/maps/activation_beat<k>.png` with isochrones every `maps.isochrones`,
//!   `png/maps/cv_beat<k>.png` (the CV vectors over the activation map) and
//!   `png/maps/apd<x>_beat<k>.png`, on the body of the last completed step.
//! * summary.json `maps`: the rules and the statistics per beat.
//!
//! The tracker's state is part of a checkpoint, so a resumed run's maps are those of the run
//! without the interruption.

use crate::analysis::maps::{
    element_cv, isoline_segments, nodal_cv, node_neighbours, BeatLayer, BeatRules, BeatTracker,
    BeatTrackerParts, Histogram, Statistics,
};
use crate::analysis::Probe;
use crate::io::checkpoint::{CheckpointError, Decoder, Encoder};
use crate::io::config::MapsConfig;
use crate::io::png::{render_field_with_overlay, Colormap, FieldImage, Overlay};
use crate::io::vtu::{write_vtu, Field, PvdWriter, VtuCompression};
use crate::mesh::{Mesh, PointLocator};
use crate::sim::error::{ResumeError, SimError};
use crate::sim::observer::{Observer, RunEnd};
use crate::sim::summary::Summary;
use crate::sim::Simulation;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Bins of the CV histogram.
const HISTOGRAM_BINS: usize = 40;

/// The most isochrones in one picture (a finer spacing is coarsened to this many).
const MAX_ISOCHRONES: f64 = 200.0;

/// summary.json `maps`, one beat.
#[derive(Debug, Clone, Serialize)]
pub struct BeatSummary {
    /// Beat number, from 1.
    pub beat: usize,
    /// Nodes with an activation time in this beat.
    pub activated_nodes: usize,
    /// Activation times.
    pub activation_time: Statistics,
    /// Repolarisation times.
    pub repolarisation_time: Statistics,
    /// APD at the stated repolarisation.
    pub apd: Statistics,
    /// Diastolic interval before the beat (none for the first).
    pub diastolic_interval: Statistics,
    /// Nodal CV speed (least squares).
    pub cv_speed: Statistics,
}

/// summary.json `maps.probes`, one probe and beat: the maps interpolated (P1) at the probe.
#[derive(Debug, Clone, Serialize)]
pub struct ProbeBeat {
    /// Beat number, from 1.
    pub beat: usize,
    /// Activation time (null where a node of the probe's element has none).
    pub activation_time: f64,
    /// Repolarisation time.
    pub repolarisation_time: f64,
    /// APD.
    pub apd: f64,
    /// Diastolic interval before the beat.
    pub diastolic_interval: f64,
    /// The nodal CV vector interpolated at the probe.
    pub cv_vector: [f64; 2],
    /// Its length.
    pub cv_speed: f64,
}

/// summary.json `maps`.
#[derive(Debug, Clone, Serialize)]
pub struct MapsSummary {
    /// V* of activation.
    pub activation_threshold: f64,
    /// Repolarisation fraction x of APD_x.
    pub repolarisation: f64,
    /// The name of the APD field (`apd90`).
    pub apd_field: String,
    /// The most beats any node began (also those past `max_beats`).
    pub most_beats: u32,
    /// The recorded beats.
    pub beats: Vec<BeatSummary>,
    /// Per probe, its beats.
    pub probes: BTreeMap<String, Vec<ProbeBeat>>,
}

/// One beat's derived fields.
struct BeatFields {
    apd: Vec<f64>,
    di: Vec<f64>,
    node_cv: Vec<[f64; 2]>,
    node_speed: Vec<f64>,
    cell_cv: Vec<[f64; 2]>,
    cell_speed: Vec<f64>,
}

impl BeatFields {
    fn of(layer: &BeatLayer, previous: Option<&BeatLayer>, mesh: &Mesh, nb: &[Vec<usize>]) -> Self {
        let node_cv = nodal_cv(&layer.position, nb, &layer.activation);
        let cell_cv = element_cv(&layer.position, &mesh.triangles, &layer.activation);
        let speed = |c: &[[f64; 2]]| c.iter().map(|v| v[0].hypot(v[1])).collect::<Vec<f64>>();
        Self {
            apd: layer.apd(),
            di: layer.diastolic_interval(previous),
            node_speed: speed(&node_cv),
            cell_speed: speed(&cell_cv),
            node_cv,
            cell_cv,
        }
    }
}

/// Records the beats and writes the maps at the end.
pub struct MapsObserver {
    config: MapsConfig,
    threshold: f64,
    dir: PathBuf,
    width: u32,
    colormap: Colormap,
    tracker: Option<BeatTracker>,
    /// Node positions after the last completed step (deformed in a coupled run).
    body: Vec<[f64; 2]>,
    compression: VtuCompression,
}

impl MapsObserver {
    /// Maps by `config` at the activation threshold `threshold`, into `dir`, pictures `width`
    /// pixels wide.
    pub fn new(config: &MapsConfig, threshold: f64, dir: &Path, width: u32) -> Self {
        Self {
            config: config.clone(),
            threshold,
            dir: dir.to_path_buf(),
            width,
            colormap: Colormap::default(),
            tracker: None,
            body: Vec::new(),
            compression: VtuCompression::None,
        }
    }

    /// The pictures in `colormap` (default: [`Colormap::default`]).
    #[must_use]
    pub fn coloured(mut self, colormap: Colormap) -> Self {
        self.colormap = colormap;
        self
    }

    /// The same maps with the arrays of their VTU files stored as `compression` says.
    pub fn compressed(self, compression: VtuCompression) -> Self {
        Self {
            compression,
            ..self
        }
    }

    fn rules(&self, sim: &Simulation) -> BeatRules {
        BeatRules {
            threshold: self.threshold,
            repolarisation: self.config.repolarisation,
            rest: sim.stepper().params().kinetics.resting_state().0,
            max_beats: self.config.max_beats,
        }
    }

    fn load_body(&mut self, sim: &Simulation) {
        if !sim.deformed_positions_into(&mut self.body) {
            self.body.clone_from(&sim.mesh().points);
        }
    }

    fn write_beat(
        &self,
        sim: &Simulation,
        k: usize,
        layer: &BeatLayer,
        f: &BeatFields,
    ) -> Result<String, SimError> {
        let name = format!("beat_{:03}.vtu", k + 1);
        let path = self.dir.join("maps").join(&name);
        let mesh = sim.mesh();
        let apd_name = self.config.apd_name();
        let moved: Vec<[f64; 2]> = match sim.coupling() {
            Some(_) => layer
                .position
                .iter()
                .zip(&mesh.points)
                .map(|(x, p)| [x[0] - p[0], x[1] - p[1]])
                .collect(),
            None => Vec::new(),
        };
        let mut points = vec![
            Field::scalar("activation_time", &layer.activation),
            Field::scalar("repolarisation_time", &layer.repolarisation),
            Field::scalar(&apd_name, &f.apd),
            Field::scalar("diastolic_interval", &f.di),
            Field::vector2("cv_vector", &f.node_cv),
            Field::scalar("cv_speed", &f.node_speed),
        ];
        if sim.coupling().is_some() {
            points.push(Field::vector2("displacement_at_activation", &moved));
        }
        let cells = [
            Field::vector2("cv_vector", &f.cell_cv),
            Field::scalar("cv_speed", &f.cell_speed),
        ];
        write_vtu(
            &path,
            &mesh.points,
            &mesh.triangles,
            &points,
            &cells,
            self.compression,
        )
        .map_err(|e| SimError::output(&path, e))?;
        Ok(format!("maps/{name}"))
    }

    /// The beat's pictures; `median` is the median nodal CV speed, `locator` that of the mesh.
    fn pictures(
        &self,
        (mesh, locator): (&Mesh, &PointLocator),
        k: usize,
        layer: &BeatLayer,
        (f, median): (&BeatFields, f64),
    ) -> Result<(), SimError> {
        let beat = k + 1;
        let segments = self.isochrones(mesh, &layer.activation);
        let title = match self.config.isochrones {
            s if s > 0.0 => format!("activation time, beat {beat} (isochrones every {s})"),
            _ => format!("activation time, beat {beat}"),
        };
        let overlay = Overlay {
            segments: &segments,
            arrows: &[],
        };
        self.save(
            &self.image(mesh, &layer.activation, &title),
            &overlay,
            &format!("activation_beat{beat}.png"),
        )?;
        if self.config.cv_arrows > 0 {
            let arrows = self.arrows(mesh, locator, &f.node_cv, median);
            let title =
                format!("CV vectors over activation time, beat {beat} (median speed {median:.4})");
            let overlay = Overlay {
                segments: &segments,
                arrows: &arrows,
            };
            self.save(
                &self.image(mesh, &layer.activation, &title),
                &overlay,
                &format!("cv_beat{beat}.png"),
            )?;
        }
        let apd_name = self.config.apd_name();
        let title = format!("{}, beat {beat}", apd_name.to_uppercase());
        self.save(
            &self.image(mesh, &f.apd, &title),
            &Overlay::default(),
            &format!("{apd_name}_beat{beat}.png"),
        )
    }

    fn image<'a>(&'a self, mesh: &'a Mesh, values: &'a [f64], title: &'a str) -> FieldImage<'a> {
        FieldImage {
            points: &self.body,
            triangles: &mesh.triangles,
            values,
            range: None,
            colormap: self.colormap,
            title,
            width: self.width,
            draw_edges: false,
        }
    }

    fn save(&self, image: &FieldImage, overlay: &Overlay, name: &str) -> Result<(), SimError> {
        let path = self.dir.join("png/maps").join(name);
        render_field_with_overlay(image, overlay)
            .and_then(|c| c.save(&path))
            .map_err(|e| SimError::output(&path, e))
    }

    /// The isochrone segments on the picture's body, every `maps.isochrones` (at most
    /// [`MAX_ISOCHRONES`] of them).
    fn isochrones(&self, mesh: &Mesh, times: &[f64]) -> Vec<[[f64; 2]; 2]> {
        let s = Statistics::of(times);
        let mut spacing = self.config.isochrones;
        if !(spacing > 0.0 && s.count > 0) {
            return Vec::new();
        }
        spacing = spacing.max((s.max - s.min) / MAX_ISOCHRONES);
        // Levels k · spacing strictly inside (min, max), by an integer k: at most
        // MAX_ISOCHRONES + 1 of them, whatever the rounding.
        let first = (s.min / spacing).floor() as i64 + 1;
        let last = (s.max / spacing).ceil() as i64 - 1;
        let mut out = Vec::new();
        for k in first..=last.min(first + MAX_ISOCHRONES as i64) {
            let level = k as f64 * spacing;
            if level > s.min && level < s.max {
                out.extend(isoline_segments(&self.body, &mesh.triangles, times, level));
            }
        }
        out
    }

    /// CV arrows at a grid of the reference body (`maps.cv_arrows` along its longer side),
    /// interpolated from the nodal vectors and drawn where the grid point is on the picture's
    /// body; the `median` speed is drawn 0.8 grid spacings long, none longer than 1.6.
    fn arrows(
        &self,
        mesh: &Mesh,
        locator: &PointLocator,
        cv: &[[f64; 2]],
        median: f64,
    ) -> Vec<([f64; 2], [f64; 2])> {
        let (lo, hi) = mesh.bounding_box();
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        let spacing = w.max(h) / self.config.cv_arrows as f64;
        let n = |len: f64| ((len / spacing).round() as usize).max(1);
        let grid = crate::io::plot::sample_glyph_points([lo, hi], n(w), n(h));
        let mut out = Vec::new();
        for p in grid {
            let Some(loc) = locator.locate(mesh, p) else {
                continue;
            };
            let tri = mesh.triangles[loc.triangle];
            let mut tail = [0.0; 2];
            let mut v = [0.0; 2];
            for (&node, &b) in tri.iter().zip(&loc.barycentric) {
                for d in 0..2 {
                    tail[d] += b * self.body[node][d];
                    v[d] += b * cv[node][d];
                }
            }
            let speed = v[0].hypot(v[1]);
            if !(speed > 0.0 && median > 0.0) {
                continue;
            }
            let length = (0.8 * spacing * speed / median).min(1.6 * spacing);
            out.push((tail, [v[0] / speed * length, v[1] / speed * length]));
        }
        out
    }

    fn tables(&self, beats: &[BeatSummary], speeds: &[Vec<f64>]) -> Result<(), SimError> {
        let mut csv = String::from("beat,activated_nodes");
        for field in [
            "activation_time",
            "repolarisation_time",
            "apd",
            "diastolic_interval",
            "cv_speed",
        ] {
            for stat in ["mean", "std", "min", "p5", "median", "p95", "max"] {
                let _ = write!(csv, ",{field}_{stat}");
            }
        }
        csv.push('\n');
        let mut hist = String::from("beat,speed_from,speed_to,nodes\n");
        for (b, s) in beats.iter().zip(speeds) {
            let _ = write!(csv, "{},{}", b.beat, b.activated_nodes);
            for st in [
                &b.activation_time,
                &b.repolarisation_time,
                &b.apd,
                &b.diastolic_interval,
                &b.cv_speed,
            ] {
                for x in [st.mean, st.std, st.min, st.p5, st.median, st.p95, st.max] {
                    let _ = write!(csv, ",{x}");
                }
            }
            csv.push('\n');
            let h = Histogram::of(s, HISTOGRAM_BINS, 2.0 * b.cv_speed.median);
            for (i, c) in h.counts.iter().enumerate() {
                let _ = writeln!(hist, "{},{},{},{c}", b.beat, h.edges[i], h.edges[i + 1]);
            }
            let _ = writeln!(
                hist,
                "{},{},inf,{}",
                b.beat,
                h.edges[h.counts.len()],
                h.above
            );
        }
        for (name, text) in [("maps.csv", csv), ("cv_histogram.csv", hist)] {
            let path = self.dir.join(name);
            crate::io::atomic_write(&path, text.as_bytes())
                .map_err(|e| SimError::output(&path, e))?;
        }
        Ok(())
    }

    fn write_all(&self, sim: &Simulation, tracker: &BeatTracker) -> Result<MapsSummary, SimError> {
        for sub in ["maps", "png/maps"] {
            let path = self.dir.join(sub);
            std::fs::create_dir_all(&path).map_err(|e| SimError::output(&path, e))?;
        }
        let mesh = sim.mesh();
        let nb = node_neighbours(mesh.n_nodes(), &mesh.triangles);
        let locator = PointLocator::new(mesh);
        let layers = tracker.layers();
        let mut beats = Vec::with_capacity(layers.len());
        let mut speeds = Vec::with_capacity(layers.len());
        let mut entries = Vec::with_capacity(layers.len());
        let mut probes: BTreeMap<String, Vec<ProbeBeat>> = BTreeMap::new();
        for (k, layer) in layers.iter().enumerate() {
            let f = BeatFields::of(layer, k.checked_sub(1).map(|p| &layers[p]), mesh, &nb);
            entries.push(((k + 1) as f64, self.write_beat(sim, k, layer, &f)?));
            let beat = BeatSummary {
                beat: k + 1,
                activated_nodes: layer.activation.iter().filter(|t| !t.is_nan()).count(),
                activation_time: Statistics::of(&layer.activation),
                repolarisation_time: Statistics::of(&layer.repolarisation),
                apd: Statistics::of(&f.apd),
                diastolic_interval: Statistics::of(&f.di),
                cv_speed: Statistics::of(&f.node_speed),
            };
            self.pictures((mesh, &locator), k, layer, (&f, beat.cv_speed.median))?;
            beats.push(beat);
            for p in sim.probes() {
                probes
                    .entry(p.name.clone())
                    .or_default()
                    .push(probe_beat(p, mesh, k, layer, &f));
            }
            speeds.push(f.node_speed);
        }
        let pvd = self.dir.join("maps.pvd");
        PvdWriter::with_entries(&pvd, entries)
            .rewrite()
            .map_err(|e| SimError::output(&pvd, e))?;
        self.tables(&beats, &speeds)?;
        Ok(MapsSummary {
            activation_threshold: self.threshold,
            repolarisation: self.config.repolarisation,
            apd_field: self.config.apd_name(),
            most_beats: tracker.most_beats(),
            beats,
            probes,
        })
    }
}

/// The maps of beat `k` at probe `p`.
fn probe_beat(p: &Probe, mesh: &Mesh, k: usize, layer: &BeatLayer, f: &BeatFields) -> ProbeBeat {
    let at = |values: &[f64]| p.value(mesh, values);
    let tri = mesh.triangles[p.location.triangle];
    let mut cv = [0.0; 2];
    for (&node, &b) in tri.iter().zip(&p.location.barycentric) {
        cv[0] += b * f.node_cv[node][0];
        cv[1] += b * f.node_cv[node][1];
    }
    ProbeBeat {
        beat: k + 1,
        activation_time: at(&layer.activation),
        repolarisation_time: at(&layer.repolarisation),
        apd: at(&f.apd),
        diastolic_interval: at(&f.di),
        cv_vector: cv,
        cv_speed: cv[0].hypot(cv[1]),
    }
}

fn decode(d: &mut Decoder, n: usize) -> Result<BeatTrackerParts, CheckpointError> {
    let layers = d.u64()? as usize;
    let previous = d.f64s_len(n, "maps: previous V")?;
    let peak = d.f64s_len(n, "maps: beat peaks")?;
    let count = d
        .f64s_len(n, "maps: beat counts")?
        .into_iter()
        .map(|c| c as u32)
        .collect();
    let mut parts = BeatTrackerParts {
        previous,
        peak,
        count,
        layers: Vec::with_capacity(layers),
    };
    for _ in 0..layers {
        let activation = d.f64s_len(n, "maps: activation times")?;
        let repolarisation = d.f64s_len(n, "maps: repolarisation times")?;
        let position = d.points()?;
        if position.len() != n {
            return Err(CheckpointError::Payload(format!(
                "maps: {} positions, expected {n}",
                position.len()
            )));
        }
        parts.layers.push(BeatLayer {
            activation,
            repolarisation,
            position,
        });
    }
    Ok(parts)
}

impl Observer for MapsObserver {
    fn name(&self) -> &str {
        "maps"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        self.load_body(sim);
        let rules = self.rules(sim);
        self.tracker = Some(BeatTracker::new(
            rules,
            sim.time(),
            &sim.state().v,
            &self.body,
        ));
        Ok(())
    }

    fn resume(&mut self, sim: &Simulation, d: &mut Decoder) -> Result<(), SimError> {
        self.load_body(sim);
        let parts = decode(d, sim.mesh().n_nodes()).map_err(|source| ResumeError::Section {
            section: "maps".into(),
            source,
        })?;
        self.tracker = Some(BeatTracker::from_parts(self.rules(sim), parts));
        Ok(())
    }

    fn after_step(&mut self, sim: &Simulation, _last: bool) -> Result<(), SimError> {
        if sim.coupling_update().is_some() {
            sim.deformed_positions_into(&mut self.body);
        }
        if let Some(tracker) = self.tracker.as_mut() {
            tracker.update(sim.previous_time(), sim.time(), &sim.state().v, &self.body);
        }
        Ok(())
    }

    fn save(&mut self, e: &mut Encoder) -> Result<(), SimError> {
        let Some(tracker) = &self.tracker else {
            return Ok(());
        };
        e.u64(tracker.layers().len() as u64);
        e.f64s(tracker.previous());
        e.f64s(tracker.peaks());
        let count: Vec<f64> = tracker.counts().iter().map(|&c| f64::from(c)).collect();
        e.f64s(&count);
        for layer in tracker.layers() {
            e.f64s(&layer.activation);
            e.f64s(&layer.repolarisation);
            e.points(&layer.position);
        }
        Ok(())
    }

    fn finish(
        &mut self,
        sim: &Simulation,
        end: &RunEnd,
        summary: &mut Summary,
    ) -> Result<(), SimError> {
        let Some(tracker) = self.tracker.take() else {
            return Ok(());
        };
        if !end.has_result() {
            return Ok(());
        }
        let maps = self.write_all(sim, &tracker)?;
        summary.insert("maps", maps);
        Ok(())
    }
}
