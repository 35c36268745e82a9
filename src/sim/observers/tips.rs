//! Spiral-tip tracking during a run (`[tips]`): samples the tips every `tips.every` time units
//! from `tips.from` on, by the paper's max-|∇r| element and/or the V = V* / ∂V/∂t = 0 isoline
//! crossing ([`crate::analysis::tips`]), writes them to `tips.csv` as they are found (reference
//! and deformed positions), and at the end links them into trajectories and measures the
//! longest one (rotation period, core centre and radius, drift) for the summary section `tips`
//! and `png/tips.png`. The drift is also given relative to the planar-wave speed when a
//! conduction velocity was measured (section `conduction_velocity`, y first).

use super::conduction::CvSummary;
use crate::analysis::tips::{
    gradient_max_tip, link_tips, sliding_drift, trajectory_stats, Tip, TipFinder, Trajectory,
    TrajectoryStats,
};
use crate::io::checkpoint::{CheckpointError, Decoder, Encoder};
use crate::io::config::{TipMethod, TipsConfig};
use crate::io::plot::{render_trajectories, Corner, Inset, Series, TrajectoryFigure};
use crate::io::LineLog;
use crate::mesh::Mesh;
use crate::sim::error::{ResumeError, SimError};
use crate::sim::observer::{Observer, RunEnd};
use crate::sim::summary::Summary;
use crate::sim::Simulation;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Samples a trajectory may miss (e.g. the max-|∇r| tip jumping to a wave collision for a
/// sample) and still continue.
const MAX_GAP: usize = 3;

/// One method's tips: the frames (t, reference positions, deformed positions).
#[derive(Default)]
struct Frames {
    reference: Vec<(f64, Vec<[f64; 2]>)>,
    deformed: Vec<(f64, Vec<[f64; 2]>)>,
}

/// The tip tracker of a run.
pub struct TipsObserver {
    cfg: TipsConfig,
    every_steps: u64,
    from_step: u64,
    dt: f64,
    dir: PathBuf,
    path: PathBuf,
    csv: Option<LineLog>,
    v_prev: Vec<f64>,
    finder: TipFinder,
    gradient: Frames,
    isolines: Frames,
    png_width: u32,
}

/// Rotation statistics of the longest trajectory of one method.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TipMethodSummary {
    /// Samples with at least one tip.
    pub frames_with_tips: usize,
    /// Trajectories after linking.
    pub trajectories: usize,
    /// Samples in the longest trajectory.
    pub longest_samples: usize,
    /// [t_first, t_last] of the longest trajectory.
    pub longest_span: [f64; 2],
    /// Statistics of the longest trajectory in reference coordinates (null with the reason
    /// in `reason` when it has fewer than 2 rotations).
    pub reference: Option<TipStatsSummary>,
    /// The same in the deformed (physical) configuration.
    pub deformed: Option<TipStatsSummary>,
    /// Deformed drift speed as a percentage of the planar-wave speed (when a CV is measured).
    pub drift_percent_of_planar_speed: Option<f64>,
    /// Why the statistics are missing.
    pub reason: Option<String>,
    /// Time-averaged position of the longest trajectory (reference): for a tip circling a
    /// fixed core, the core centre even when the rotation analysis fails (the max-|∇r| tip on
    /// a coarse mesh jumps between the core's elements).
    pub mean_position: [f64; 2],
    /// RMS distance of the samples from `mean_position` (reference).
    pub position_rms: f64,
    /// Period and drift from the one-period sliding average (deformed configuration), for
    /// tips that drift too fast or too briefly for whole rotations (null with
    /// `sliding_reason`).
    pub sliding: Option<SlidingSummary>,
    /// Why `sliding` is missing.
    pub sliding_reason: Option<String>,
}

/// [`SlidingDrift`] for summary.json (deformed configuration).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SlidingSummary {
    /// Period from the tip's heading.
    pub period: f64,
    /// Heading turns.
    pub turns: f64,
    /// Drift velocity (least-squares slope of the one-period sliding average).
    pub drift_velocity: [f64; 2],
    /// |drift velocity|.
    pub drift_speed: f64,
    /// Drift speed as a percentage of the planar-wave speed (when a CV is measured).
    pub drift_percent_of_planar_speed: Option<f64>,
    /// [t, x, y] of the first and last sliding average.
    pub first_last: [[f64; 3]; 2],
}

/// [`TrajectoryStats`] for summary.json.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TipStatsSummary {
    /// Rotation period.
    pub period: f64,
    /// Whole rotations measured.
    pub rotations: usize,
    /// Centre of the core (mean of the per-rotation centres).
    pub core_centre: [f64; 2],
    /// Mean distance of the tip from the centre.
    pub core_radius: f64,
    /// Drift velocity of the centre.
    pub drift_velocity: [f64; 2],
    /// |drift velocity|.
    pub drift_speed: f64,
}

impl From<&TrajectoryStats> for TipStatsSummary {
    fn from(s: &TrajectoryStats) -> Self {
        Self {
            period: s.period,
            rotations: s.rotations,
            core_centre: s.core_centre,
            core_radius: s.core_radius,
            drift_velocity: s.drift_velocity,
            drift_speed: s.drift_speed,
        }
    }
}

/// `summary.json` `tips`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TipsSummary {
    /// Sampling interval.
    pub every: f64,
    /// First sample time.
    pub from: f64,
    /// The paper's max-|∇r| method.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gradient_max: Option<TipMethodSummary>,
    /// The V = V*, ∂V/∂t = 0 isoline crossings.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub isolines: Option<TipMethodSummary>,
}

/// The longest trajectories of each method, for the trajectory plot.
pub struct TipTracks {
    /// (label, reference trajectory) per method.
    pub longest: Vec<(String, Trajectory)>,
}

/// Sample mean of the positions and the RMS distance from it.
fn mean_and_rms(samples: &Trajectory) -> ([f64; 2], f64) {
    let n = samples.len() as f64;
    let m = samples
        .iter()
        .fold([0.0; 2], |a, s| [a[0] + s.1[0], a[1] + s.1[1]])
        .map(|a| a / n);
    let r2 = samples
        .iter()
        .map(|s| (s.1[0] - m[0]).powi(2) + (s.1[1] - m[1]).powi(2))
        .sum::<f64>()
        / n;
    (m, r2.sqrt())
}

/// Deformed position of a tip: reference position plus the P1 interpolant of the displacement
/// in its triangle.
fn deformed(mesh: &Mesh, tip: &Tip, disp: Option<(&[f64], &[f64])>) -> [f64; 2] {
    let Some((ux, uy)) = disp else {
        return tip.position;
    };
    let [a, b, c] = mesh.triangles[tip.triangle];
    let [pa, pb, pc] = [mesh.points[a], mesh.points[b], mesh.points[c]];
    let det = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pc[0] - pa[0]) * (pb[1] - pa[1]);
    let (dx, dy) = (tip.position[0] - pa[0], tip.position[1] - pa[1]);
    let l1 = (dx * (pc[1] - pa[1]) - (pc[0] - pa[0]) * dy) / det;
    let l2 = ((pb[0] - pa[0]) * dy - dx * (pb[1] - pa[1])) / det;
    let l0 = 1.0 - l1 - l2;
    [
        tip.position[0] + l0 * ux[a] + l1 * ux[b] + l2 * ux[c],
        tip.position[1] + l0 * uy[a] + l1 * uy[b] + l2 * uy[c],
    ]
}

/// The summary of a method none of whose samples had a tip.
fn no_tip_summary(frames_with_tips: usize) -> TipMethodSummary {
    TipMethodSummary {
        frames_with_tips,
        trajectories: 0,
        longest_samples: 0,
        longest_span: [f64::NAN; 2],
        reference: None,
        deformed: None,
        drift_percent_of_planar_speed: None,
        reason: Some("no tip was found".into()),
        mean_position: [f64::NAN; 2],
        position_rms: f64::NAN,
        sliding: None,
        sliding_reason: Some("no tip was found".into()),
    }
}

/// Links one method's frames into trajectories and measures the longest (pushed onto
/// `tracks`); `planar_speed` scales the drift. `None` when the method took no sample.
fn analyse(
    f: &Frames,
    label: &str,
    link: f64,
    planar_speed: Option<f64>,
    tracks: &mut TipTracks,
) -> Option<TipMethodSummary> {
    if f.reference.is_empty() {
        return None;
    }
    let frames_with_tips = f.reference.iter().filter(|(_, p)| !p.is_empty()).count();
    let refs = link_tips(&f.reference, link, MAX_GAP);
    let Some(longest) = refs.iter().max_by_key(|t| t.len()) else {
        return Some(no_tip_summary(frames_with_tips));
    };
    // The deformed positions of the same samples (the linker ran on reference
    // positions; map each sample back by time and reference position).
    let def: Trajectory = longest
        .iter()
        .filter_map(|(t, p)| {
            let i = f.reference.iter().position(|(tt, _)| tt == t)?;
            let j = f.reference[i].1.iter().position(|q| q == p)?;
            Some((*t, f.deformed[i].1[j]))
        })
        .collect();
    tracks.longest.push((label.to_string(), longest.clone()));
    let (rs, ds) = (trajectory_stats(longest), trajectory_stats(&def));
    let reason = rs.as_ref().err().map(|e| e.to_string());
    let deformed = ds.as_ref().ok().map(TipStatsSummary::from);
    let (mean_position, position_rms) = mean_and_rms(longest);
    let sl = sliding_drift(&def);
    let sliding_reason = sl.as_ref().err().map(|e| e.to_string());
    let sliding = sl.ok().map(|s| SlidingSummary {
        period: s.period,
        turns: s.turns,
        drift_velocity: s.drift_velocity,
        drift_speed: s.drift_speed,
        drift_percent_of_planar_speed: planar_speed
            .filter(|&c| c > 0.0)
            .map(|c| 100.0 * s.drift_speed / c),
        first_last: s.first_last,
    });
    Some(TipMethodSummary {
        frames_with_tips,
        trajectories: refs.len(),
        longest_samples: longest.len(),
        longest_span: [longest[0].0, longest[longest.len() - 1].0],
        reference: rs.as_ref().ok().map(TipStatsSummary::from),
        drift_percent_of_planar_speed: match (&deformed, planar_speed) {
            (Some(d), Some(c)) if c > 0.0 => Some(100.0 * d.drift_speed / c),
            _ => None,
        },
        deformed,
        reason,
        mean_position,
        position_rms,
        sliding,
        sliding_reason,
    })
}

impl TipsObserver {
    /// Tracks tips as `cfg` says (`cfg.every > 0`) at step `dt`, writing `dir/tips.csv` and
    /// `dir/png/tips.png` (at least 800 pixels, or `png_width`).
    pub fn new(cfg: &TipsConfig, dt: f64, dir: &Path, png_width: u32) -> Self {
        Self {
            cfg: cfg.clone(),
            every_steps: ((cfg.every / dt).round() as u64).max(1),
            from_step: (cfg.from / dt).round() as u64,
            dt,
            dir: dir.to_path_buf(),
            path: dir.join("tips.csv"),
            csv: None,
            v_prev: Vec::new(),
            finder: TipFinder::new(),
            gradient: Frames::default(),
            isolines: Frames::default(),
            png_width,
        }
    }

    fn is_sample(&self, step: u64) -> bool {
        step >= self.from_step && step.is_multiple_of(self.every_steps)
    }

    fn record(
        &mut self,
        t: f64,
        method: &str,
        mesh: &Mesh,
        tips: &[Tip],
        disp: Option<(&[f64], &[f64])>,
        isolines: bool,
    ) -> Result<(), SimError> {
        let mut refs = Vec::with_capacity(tips.len());
        let mut defs = Vec::with_capacity(tips.len());
        for tip in tips {
            let d = deformed(mesh, tip, disp);
            if let Some(csv) = self.csv.as_mut() {
                writeln!(
                    csv,
                    "{t},{method},{},{},{},{},{:e}",
                    tip.position[0], tip.position[1], d[0], d[1], tip.strength
                )
                .map_err(|e| SimError::output(&self.path, e))?;
            }
            refs.push(tip.position);
            defs.push(d);
        }
        let frames = if isolines {
            &mut self.isolines
        } else {
            &mut self.gradient
        };
        frames.reference.push((t, refs));
        frames.deformed.push((t, defs));
        Ok(())
    }

    fn flush(&mut self) -> Result<u64, SimError> {
        match self.csv.as_mut() {
            Some(csv) => {
                csv.flush().map_err(|e| SimError::output(&self.path, e))?;
                Ok(csv.len())
            }
            None => Ok(0),
        }
    }

    fn decode_frames(&mut self, d: &mut Decoder) -> Result<u64, CheckpointError> {
        let len = d.u64()?;
        for f in [&mut self.gradient, &mut self.isolines] {
            for list in [&mut f.reference, &mut f.deformed] {
                list.clear();
                let n = d.u64()?;
                for _ in 0..n {
                    let t = d.f64()?;
                    list.push((t, d.points()?));
                }
            }
        }
        Ok(len)
    }

    /// `png/tips.png`: the longest tip trajectory of each method (reference configuration).
    fn tip_plot(&self, mesh: &Mesh, tracks: &TipTracks, from: f64) -> Result<(), SimError> {
        let paths: Vec<Vec<[f64; 2]>> = tracks
            .longest
            .iter()
            .map(|(_, t)| t.iter().map(|s| s.1).collect())
            .collect();
        if paths.iter().all(|p| p.len() < 2) {
            return Ok(());
        }
        let series: Vec<Series> = tracks
            .longest
            .iter()
            .zip(&paths)
            .map(|((label, _), pts)| Series {
                label,
                points: pts,
                colour: None,
                markers: false,
            })
            .collect();
        // Zoom on where the tips spent the last third of the time: the core at late times.
        // The zoom follows the isoline tip when there is one (the max-|grad r| tip may sit on
        // a boundary once the spiral has left), and stays inside the domain.
        let (bmin, bmax) = mesh.bounding_box();
        let zoom = paths
            .iter()
            .rev()
            .find(|p| p.len() >= 2)
            .unwrap_or(&paths[0]);
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for q in &zoom[zoom.len() * 2 / 3..] {
            for k in 0..2 {
                lo[k] = lo[k].min(q[k]);
                hi[k] = hi[k].max(q[k]);
            }
        }
        let span = (bmax[0] - bmin[0]).min(bmax[1] - bmin[1]);
        let half = (0.5 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0) * 1.3).min(0.25 * span);
        let mut c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
        for k in 0..2 {
            c[k] = c[k].clamp(bmin[k] + half, bmax[k] - half);
        }
        let title = format!("spiral tips, reference configuration, t >= {from}");
        let fig = TrajectoryFigure {
            title: &title,
            x_label: "X",
            y_label: "Y",
            trajectories: &series,
            domain: [bmin, bmax],
            inset: Some(Inset {
                region: [[c[0] - half, c[1] - half], [c[0] + half, c[1] + half]],
                corner: if c[0] < 0.5 * (bmin[0] + bmax[0]) {
                    Corner::TopRight
                } else {
                    Corner::TopLeft
                },
                fraction: 0.4,
            }),
            legend: Some(if c[0] < 0.5 * (bmin[0] + bmax[0]) {
                Corner::BottomRight
            } else {
                Corner::BottomLeft
            }),
            size: [self.png_width.max(800), self.png_width.max(800)],
        };
        let path = self.dir.join("png/tips.png");
        render_trajectories(&fig)
            .and_then(|c| c.save(&path))
            .map_err(|e| SimError::output(&path, e))
    }
}

impl Observer for TipsObserver {
    fn name(&self) -> &str {
        "tips"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        self.v_prev = vec![0.0; sim.mesh().n_nodes()];
        let mut csv = LineLog::create(&self.path).map_err(|e| SimError::output(&self.path, e))?;
        writeln!(csv, "t,method,x,y,x_deformed,y_deformed,strength")
            .map_err(|e| SimError::output(&self.path, e))?;
        self.csv = Some(csv);
        Ok(())
    }

    fn resume(&mut self, sim: &Simulation, d: &mut Decoder) -> Result<(), SimError> {
        self.v_prev = vec![0.0; sim.mesh().n_nodes()];
        let len = self
            .decode_frames(d)
            .map_err(|source| ResumeError::Section {
                section: "tips".into(),
                source,
            })?;
        let csv = LineLog::resume(&self.path, len).map_err(|source| ResumeError::Table {
            path: self.path.clone(),
            source,
        })?;
        self.csv = Some(csv);
        Ok(())
    }

    /// The step before the next sample (then the sample itself), so that the step into a
    /// sample is one Δt long, the Δt of ∂V/∂t.
    fn next_event_after(&self, step: u64) -> Option<u64> {
        let k = self.every_steps;
        let sample = (step / k + 1) * k;
        let sample = sample.max(self.from_step.div_ceil(k) * k);
        Some(if sample - 1 > step {
            sample - 1
        } else {
            sample
        })
    }

    /// Keeps Vⁿ for ∂V/∂t when the coming step ends at a sample.
    fn before_step(&mut self, sim: &Simulation) {
        let step_after = sim.step_count() + 1;
        if self.cfg.method != TipMethod::GradientMax && self.is_sample(step_after) {
            self.v_prev.copy_from_slice(&sim.state().v);
        }
    }

    fn after_step(&mut self, sim: &Simulation, _last: bool) -> Result<(), SimError> {
        if !self.is_sample(sim.step_count()) {
            return Ok(());
        }
        let (t, mesh, state) = (sim.time(), sim.mesh(), sim.state());
        let disp = sim.displacement();
        if self.cfg.method != TipMethod::Isolines {
            let tips: Vec<Tip> = gradient_max_tip(mesh, state.recovery())
                .into_iter()
                .collect();
            self.record(t, "gradient-max", mesh, &tips, disp, false)?;
        }
        if self.cfg.method != TipMethod::GradientMax {
            let tips = self
                .finder
                .v_dvdt(mesh, &state.v, &self.v_prev, self.dt, self.cfg.v_star)
                .to_vec();
            self.record(t, "isolines", mesh, &tips, disp, true)?;
        }
        Ok(())
    }

    fn save(&mut self, e: &mut Encoder) -> Result<(), SimError> {
        e.u64(self.flush()?);
        for f in [&self.gradient, &self.isolines] {
            for frames in [&f.reference, &f.deformed] {
                e.u64(frames.len() as u64);
                for (t, pts) in frames {
                    e.f64(*t);
                    e.points(pts);
                }
            }
        }
        Ok(())
    }

    fn finish(
        &mut self,
        sim: &Simulation,
        _end: &RunEnd,
        summary: &mut Summary,
    ) -> Result<(), SimError> {
        let flushed = self.flush();
        let planar_speed = summary
            .get::<CvSummary>("conduction_velocity")
            .and_then(|cv| cv.y.or(cv.x));
        let link = self.cfg.link_distance;
        let mut tracks = TipTracks { longest: vec![] };
        // The recovery field of the gradient tip: Aliev–Panfilov's r, another model's first gate.
        let recovery = sim.stepper().params().kinetics.variables()[0].name;
        let gradient_max = analyse(
            &self.gradient,
            &format!("max |grad {recovery}|"),
            link,
            planar_speed,
            &mut tracks,
        );
        let isolines = analyse(
            &self.isolines,
            "V=V*, dV/dt=0",
            link,
            planar_speed,
            &mut tracks,
        );
        summary.insert(
            "tips",
            TipsSummary {
                every: self.cfg.every,
                from: self.cfg.from,
                gradient_max,
                isolines,
            },
        );
        flushed?;
        self.tip_plot(sim.mesh(), &tracks, self.cfg.from)
    }
}
