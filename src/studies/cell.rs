//! `mefsim cell`: the action potential of one cell of a scenario's kinetics, without
//! diffusion. From the model's resting state (Aliev–Panfilov: `electro.v_init`, `r_init`), a
//! stimulus current of `amplitude` during [start, start + duration) is added to dV/dt, and the
//! node update of the tissue ([`react_cell`], [`react_cell_two_step`]: the same arithmetic)
//! advances V, the state variables and Tₐ with the scenario's Δt, time scheme (the paper's:
//! forward Euler; SBDF2: y^{n+1} = (4yⁿ − yⁿ⁻¹)/3 + (2Δt/3)(2gⁿ − gⁿ⁻¹); CNAB:
//! y^{n+1} = yⁿ + Δt (3/2 gⁿ − ½ gⁿ⁻¹), both after a forward-Euler start) and gate scheme. Writes `cell.csv` (t, V, every
//! state variable by name, Ta) and `cell.json` (the model, the protocol and the action
//! potential's rest, peak, APD50 and APD90, [`crate::analysis::action_potential`]).

use super::StudyError;
use crate::analysis::action_potential::{measure, ActionPotential};
use crate::io::atomic_write;
use crate::io::config::Scenario;
use crate::sim::scenario::{initial_ionic_state, monodomain_params};
use crate::solvers::monodomain::two_step_stride;
use crate::solvers::reaction::{react_cell, react_cell_two_step};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// The stimulus and the length of a single-cell run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CellProtocol {
    /// The stimulus current (per unit of the model's time).
    pub amplitude: f64,
    /// Its start.
    pub start: f64,
    /// Its duration.
    pub duration: f64,
    /// The end of the run.
    pub t_end: f64,
}

/// `cell.json`.
#[derive(Debug, Clone, Serialize)]
pub struct CellSummary {
    /// The model's name.
    pub model: &'static str,
    /// Its parameters by name.
    pub parameters: serde_json::Map<String, serde_json::Value>,
    /// The time step.
    pub dt: f64,
    /// The scenario's `time.scheme`: `semi-implicit` and `explicit` advance a cell by the
    /// explicit step (forward Euler, gates as `electro.gate_scheme`), `sbdf2` and `cnab` by
    /// their second-order explicit parts (extrapolated BDF2, Adams–Bashforth 2).
    pub scheme: &'static str,
    /// The stimulus and the run's end.
    pub protocol: CellProtocol,
    /// The action potential's measures.
    pub action_potential: ActionPotential,
}

/// Runs the cell of `s` under `protocol` into `out`; returns the summary.
///
/// # Errors
/// An invalid scenario or protocol ([`StudyError::Parameter`] naming the flag), a Δt above
/// the reaction's stability bound, a non-finite state (naming the time), output failures.
pub fn run_cell(
    s: &Scenario,
    protocol: CellProtocol,
    out: &Path,
) -> Result<CellSummary, StudyError> {
    let p = monodomain_params(s)?;
    let CellProtocol {
        amplitude,
        start,
        duration,
        t_end,
    } = protocol;
    for (what, v, ok) in [
        ("--amplitude", amplitude, amplitude.is_finite()),
        ("--start", start, start.is_finite() && start >= 0.0),
        (
            "--duration",
            duration,
            duration.is_finite() && duration > 0.0,
        ),
        (
            "--t-end",
            t_end,
            t_end.is_finite() && t_end > start + duration,
        ),
    ] {
        if !ok {
            return Err(StudyError::Parameter {
                what,
                message: format!("{v} is out of range (a finite amplitude; 0 <= start; duration > 0; t_end after the stimulus)"),
            });
        }
    }
    // SBDF2 or CNAB with Rush–Larsen gates is refused when the scenario is read
    // (config::time).
    let two_step = p.scheme.two_step();
    let names = p.kinetics.variables();
    let (factor, printed) = p.scheme.explicit_stability();
    let bound = factor / p.kinetics.reaction_rate_bound(p.gates);
    if p.dt > bound {
        return Err(StudyError::Parameter {
            what: "time.dt",
            message: format!("time.dt = {} exceeds the stability bound {bound:.4e} ({printed} over the largest rate) of the explicit reaction of {}", p.dt, p.kinetics.name()),
        });
    }
    let mut header = String::from("t,V");
    for n in names {
        write!(header, ",{}", n.name).ok();
    }
    let mut csv = header + ",Ta\n";
    let mut y = initial_ionic_state(s, &p.kinetics);
    let (mut v, mut ta) = (s.electro.v_init, s.electro.ta_init);
    let steps = (t_end / p.dt).round() as u64;
    let mut history = vec![0.0; two_step_stride(names.len())];
    let (mut ts, mut vs) = (Vec::new(), Vec::new());
    for n in 0..=steps {
        let t = n as f64 * p.dt;
        ts.push(t);
        vs.push(v);
        write!(csv, "{t},{v}").ok();
        for x in &y {
            write!(csv, ",{x}").ok();
        }
        writeln!(csv, ",{ta}").ok();
        if n == steps {
            break;
        }
        let stim = if t >= start && t < start + duration {
            amplitude
        } else {
            0.0
        };
        v = if let Some(kind) = two_step {
            let started = n > 0;
            let h = &mut history;
            react_cell_two_step(
                &p.kinetics,
                &p.tension,
                kind,
                p.dt,
                started,
                v,
                &mut y,
                &mut ta,
                stim,
                h,
            )
        } else {
            react_cell(
                &p.kinetics,
                &p.tension,
                p.gates,
                p.dt,
                v,
                &mut y,
                &mut ta,
                stim,
            )
        };
        if !(v.is_finite() && ta.is_finite() && y.iter().all(|x| x.is_finite())) {
            return Err(StudyError::Parameter {
                what: "[electro]",
                message: format!("the cell's state is not finite at t = {}: reduce time.dt or check the parameters", t + p.dt),
            });
        }
    }
    std::fs::create_dir_all(out).map_err(|e| StudyError::output(out, e))?;
    let path = out.join("cell.csv");
    atomic_write(&path, csv.as_bytes()).map_err(|e| StudyError::output(&path, e))?;
    let summary = CellSummary {
        model: p.kinetics.name(),
        parameters: p.kinetics.parameters(),
        dt: p.dt,
        scheme: p.scheme.name(),
        protocol,
        action_potential: measure(&ts, &vs).ok_or_else(|| StudyError::Parameter {
            what: "--t-end",
            message: "the run has fewer than two samples".into(),
        })?,
    };
    let path = out.join("cell.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|e| StudyError::output(&path, e))?;
    atomic_write(&path, text.as_bytes()).map_err(|e| StudyError::output(&path, e))?;
    Ok(summary)
}
