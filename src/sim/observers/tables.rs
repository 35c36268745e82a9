//! The run's CSV tables, written in whole lines ([`crate::io::LineLog`]) and cut back to the
//! checkpoint's length on resume:
//!
//! * `probes.csv` ([`ProbeTable`]): t and V, r, Tₐ at every probe, every `output.probe_every`
//!   (default every step) and at the start and the last step;
//! * `coupling.csv` ([`CouplingTable`]): one row per mechanics update (staggered: t, Newton
//!   iterations, 0, smallest eigenvalue of d) or per step (fixed point: t, iterations, final
//!   increment of D, smallest eigenvalue of d), also for an update that then lost ellipticity.

use crate::coupling::CouplingUpdate;
use crate::io::checkpoint::{Decoder, Encoder};
use crate::io::plot::{render_line_plot, LinePlot, Series};
use crate::io::png::tile;
use crate::io::LineLog;
use crate::sim::error::{ResumeError, SimError};
use crate::sim::observer::{Cadence, Observer, RunEnd};
use crate::sim::summary::Summary;
use crate::sim::Simulation;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A table file and its open log.
struct Table {
    path: PathBuf,
    log: Option<LineLog>,
}

impl Table {
    fn new(path: PathBuf) -> Self {
        Self { path, log: None }
    }

    fn create(&mut self, header: &str) -> Result<(), SimError> {
        let mut log = LineLog::create(&self.path).map_err(|e| SimError::output(&self.path, e))?;
        writeln!(log, "{header}").map_err(|e| SimError::output(&self.path, e))?;
        self.log = Some(log);
        Ok(())
    }

    fn resume(&mut self, section: &str, d: &mut Decoder) -> Result<(), SimError> {
        let len = d.u64().map_err(|source| ResumeError::Section {
            section: section.into(),
            source,
        })?;
        let log = LineLog::resume(&self.path, len).map_err(|source| ResumeError::Table {
            path: self.path.clone(),
            source,
        })?;
        self.log = Some(log);
        Ok(())
    }

    fn row(&mut self, line: std::fmt::Arguments) -> Result<(), SimError> {
        match self.log.as_mut() {
            Some(log) => writeln!(log, "{line}").map_err(|e| SimError::output(&self.path, e)),
            None => Ok(()),
        }
    }

    fn flush(&mut self) -> Result<u64, SimError> {
        match self.log.as_mut() {
            Some(log) => {
                log.flush().map_err(|e| SimError::output(&self.path, e))?;
                Ok(log.len())
            }
            None => Ok(0),
        }
    }
}

/// `probes.csv`.
pub struct ProbeTable {
    table: Table,
    cadence: Cadence,
    traces: Option<(PathBuf, u32)>,
}

impl ProbeTable {
    /// `dir/probes.csv` every `cadence` (and at the start and the last step); with
    /// `traces_width`, the traces in `dir/png/probes.png` at the end.
    pub fn new(dir: &Path, cadence: Cadence, traces_width: Option<u32>) -> Self {
        Self {
            table: Table::new(dir.join("probes.csv")),
            cadence,
            traces: traces_width.map(|w| (dir.join("png/probes.png"), w)),
        }
    }

    fn row(&mut self, sim: &Simulation) -> Result<(), SimError> {
        let state = sim.state();
        let mut line = format!("{}", sim.time());
        for p in sim.probes() {
            let fields = std::iter::once(&state.v)
                .chain(&state.ionic)
                .chain(std::iter::once(&state.ta));
            for f in fields {
                line.push_str(&format!(",{}", p.value(sim.mesh(), f)));
            }
        }
        self.table.row(format_args!("{line}"))
    }
}

impl Observer for ProbeTable {
    fn name(&self) -> &str {
        "probes-csv"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        let mut header = String::from("t");
        let names = sim.stepper().params().kinetics.variables();
        for p in sim.probes() {
            let fields = std::iter::once("V")
                .chain(names.iter().map(|n| n.name))
                .chain(std::iter::once("Ta"));
            for f in fields {
                header.push_str(&format!(",{}_{f}", p.name));
            }
        }
        self.table.create(&header)?;
        self.row(sim)
    }

    fn resume(&mut self, _sim: &Simulation, d: &mut Decoder) -> Result<(), SimError> {
        self.table.resume("probes-csv", d)
    }

    fn next_event_after(&self, step: u64) -> Option<u64> {
        self.cadence.next_after(step)
    }

    fn after_step(&mut self, sim: &Simulation, last: bool) -> Result<(), SimError> {
        if self.cadence.is_due(sim.step_count()) || last {
            self.row(sim)?;
        }
        Ok(())
    }

    fn save(&mut self, e: &mut Encoder) -> Result<(), SimError> {
        e.u64(self.table.flush()?);
        Ok(())
    }

    fn finish(&mut self, sim: &Simulation, end: &RunEnd, _: &mut Summary) -> Result<(), SimError> {
        self.table.flush()?;
        match &self.traces {
            Some((path, width)) if end.has_result() && !sim.probes().is_empty() => {
                draw_traces(&self.table.path, path, *width)
            }
            _ => Ok(()),
        }
    }
}

/// `probes.png`: one panel per variable of probes.csv (columns `<probe>_<variable>`), a line per
/// probe against t, the panels stacked, `width` pixels wide (at least 400).
fn draw_traces(csv: &Path, png: &Path, width: u32) -> Result<(), SimError> {
    let text = std::fs::read_to_string(csv).map_err(|e| SimError::output(csv, e))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    // Variables in the order of the first probe's columns.
    let mut variables: Vec<&str> = Vec::new();
    let mut columns: Vec<(&str, &str, usize)> = Vec::new();
    for (c, name) in header.iter().enumerate().skip(1) {
        let Some((probe, var)) = name.rsplit_once('_') else {
            continue;
        };
        if !variables.contains(&var) {
            variables.push(var);
        }
        columns.push((probe, var, c));
    }
    // A line plot needs room for its ticks and legend: at least 400 × 200 per panel.
    let (width, height) = (width.max(400), (width * 2 / 5).max(200));
    let mut panels = Vec::with_capacity(variables.len());
    for var in &variables {
        let traces: Vec<(&str, Vec<[f64; 2]>)> = columns
            .iter()
            .filter(|(_, v, _)| v == var)
            .map(|&(probe, _, c)| {
                let pts = rows
                    .iter()
                    .filter(|r| r.len() == header.len())
                    .map(|r| [r[0], r[c]])
                    .collect();
                (probe, pts)
            })
            .collect();
        let series: Vec<Series> = traces
            .iter()
            .map(|(label, points)| Series {
                label,
                points,
                colour: None,
                markers: false,
            })
            .collect();
        let title = format!("{var} at the probes");
        let plot = LinePlot {
            title: &title,
            x_label: "t",
            y_label: var,
            series: &series,
            x_range: None,
            y_range: None,
            equal_aspect: false,
            legend: None,
            size: [width, height],
        };
        panels.push(render_line_plot(&plot).map_err(|e| SimError::output(png, e))?);
    }
    tile(&panels, 1)
        .save(png)
        .map_err(|e| SimError::output(png, e))
}

/// `coupling.csv`.
pub struct CouplingTable {
    table: Table,
}

impl CouplingTable {
    /// `dir/coupling.csv`.
    pub fn new(dir: &Path) -> Self {
        Self {
            table: Table::new(dir.join("coupling.csv")),
        }
    }
}

impl Observer for CouplingTable {
    fn name(&self) -> &str {
        "coupling-csv"
    }

    fn start(&mut self, sim: &Simulation) -> Result<(), SimError> {
        let header = match sim.coupling().map(|c| c.strategy_name()) {
            Some("fixed-point") => "t,fixed_point_iterations,final_increment,min_eigenvalue_d",
            _ => "t,newton_iterations,fixed_point_iterations,min_eigenvalue_d",
        };
        self.table.create(header)
    }

    fn resume(&mut self, _sim: &Simulation, d: &mut Decoder) -> Result<(), SimError> {
        self.table.resume("coupling-csv", d)
    }

    fn after_attempt(&mut self, sim: &Simulation) -> Result<(), SimError> {
        match sim.coupling_update() {
            None => Ok(()),
            Some(CouplingUpdate::Staggered {
                t,
                newton_iterations,
                record,
            }) => self.table.row(format_args!(
                "{t},{newton_iterations},0,{:e}",
                record.min_eigenvalue
            )),
            Some(CouplingUpdate::FixedPoint {
                t,
                iterations,
                increment,
                record,
            }) => self.table.row(format_args!(
                "{t},{iterations},{increment:e},{:e}",
                record.min_eigenvalue
            )),
        }
    }

    fn save(&mut self, e: &mut Encoder) -> Result<(), SimError> {
        e.u64(self.table.flush()?);
        Ok(())
    }

    fn finish(&mut self, _: &Simulation, _: &RunEnd, _: &mut Summary) -> Result<(), SimError> {
        self.table.flush().map(|_| ())
    }
}
