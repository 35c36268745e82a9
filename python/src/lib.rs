//! The native half of the `mefsim` Python package (`mefsim._native`): scenarios with the CLI's
//! validation and messages, runs with the interpreter released and Ctrl-C turned into a clean,
//! resumable stop, the VTU reader, the ellipticity of d(σ) (paper eq. 2.5), sweeps and fits.
//! python/mefsim/__init__.py builds the Pythonic API (numpy arrays, results) on top of it.

mod errors;
mod scenario;
mod values;

use errors::{register_exceptions, to_py_err};
use mefsim::sim::observers::progress::Progress;
use mefsim::sim::scenario::RunOptions;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyList};
use scenario::PyScenario;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

/// How often a run waiting on another thread looks for Ctrl-C.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// `progress=True`: a bar on a terminal, log lines otherwise (as the CLI).
fn progress_of(show: bool) -> Progress {
    match (show, std::io::stderr().is_terminal()) {
        (false, _) => Progress::Hidden,
        (true, true) => Progress::Bar,
        (true, false) => Progress::Log,
    }
}

/// Runs `work` on its own thread with the interpreter released, looking for Ctrl-C every
/// [`SIGNAL_POLL`]: on Ctrl-C `stop` is set, the work ends at its next safe point, and the
/// KeyboardInterrupt is raised with the work's own message (where it stopped, which checkpoint
/// continues it).
fn run_interruptibly<T: Send + 'static>(
    py: Python<'_>,
    stop: Arc<AtomicBool>,
    work: impl FnOnce() -> Result<T, mefsim::sim::SimError> + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    // A receiver is not Sync; the mutex lets the released interpreter's closure borrow it.
    let rx = std::sync::Mutex::new(rx);
    let handle = std::thread::spawn(move || {
        let _ = tx.send(work());
    });
    let mut interrupt: Option<PyErr> = None;
    let result = loop {
        let received = py.detach(|| match rx.lock() {
            Ok(r) => r.recv_timeout(SIGNAL_POLL),
            Err(_) => Err(mpsc::RecvTimeoutError::Disconnected),
        });
        match received {
            Ok(r) => break r,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if interrupt.is_none() {
                    if let Err(e) = py.check_signals() {
                        stop.store(true, Ordering::Relaxed);
                        interrupt = Some(e);
                    }
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                let _ = handle.join();
                return Err(pyo3::exceptions::PyRuntimeError::new_err(
                    "mefsim: the run's thread ended without a result (a panic; see the message above)",
                ));
            }
        }
    };
    let _ = handle.join();
    match (result, interrupt) {
        // Only this function's stop request interrupts a run: a KeyboardInterrupt with the
        // run's message (where it stopped, how to resume), another exception a signal handler
        // raised (SystemExit, ...) as it is.
        (Err(e @ mefsim::sim::SimError::Interrupted { .. }), Some(raised)) => {
            match raised.is_instance_of::<PyKeyboardInterrupt>(py) {
                true => Err(to_py_err(py, &e)),
                false => Err(raised),
            }
        }
        // Ctrl-C after the last step: the run is complete, and the interrupt still stands.
        (Ok(_), Some(interrupt)) => Err(interrupt),
        (Ok(v), None) => Ok(v),
        (Err(e), _) => Err(to_py_err(py, &e)),
    }
}

/// Runs `scenario` into `out` (see `mefsim.run`); returns summary.json's text.
#[pyfunction]
#[pyo3(signature = (scenario, out, resume = false, progress = true, force = false))]
fn run(
    py: Python<'_>,
    scenario: &PyScenario,
    out: PathBuf,
    resume: bool,
    progress: bool,
    force: bool,
) -> PyResult<String> {
    let config = scenario.config().clone();
    let stop = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        out_dir: out,
        progress: progress_of(progress),
        resume,
        refuse_previous_run: !force,
        stop: Some(stop.clone()),
    };
    let summary = run_interruptibly(py, stop, move || mefsim::sim::scenario::run(&config, &opts))?;
    Ok(summary.to_json())
}

/// The little-endian bytes of `values`.
fn f64_bytes<'py>(py: Python<'py>, values: impl Iterator<Item = f64>) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = values.flat_map(f64::to_le_bytes).collect();
    PyBytes::new(py, &bytes)
}

/// The arrays of a VTU file: `points` (float64 bytes, 3 per point), `connectivity`,
/// `offsets`, `types` (lists), `point_data` and `cell_data` (name → (components, float64
/// bytes)).
#[pyfunction]
fn read_vtu<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let data = mefsim::io::vtu_read::read_point_data(&path)
        .map_err(|e| errors::input_error(py, e.to_string()))?;
    let d = PyDict::new(py);
    d.set_item("n_points", data.points.len())?;
    d.set_item(
        "points",
        f64_bytes(py, data.points.iter().flat_map(|p| p.iter().copied())),
    )?;
    d.set_item("connectivity", PyList::new(py, &data.cells.connectivity)?)?;
    d.set_item("offsets", PyList::new(py, &data.cells.offsets)?)?;
    d.set_item("types", PyList::new(py, &data.cells.types)?)?;
    for (key, arrays) in [
        ("point_data", &data.arrays),
        ("cell_data", &data.cell_arrays),
    ] {
        let a = PyDict::new(py);
        for array in arrays {
            a.set_item(
                &array.name,
                (
                    array.components,
                    f64_bytes(py, array.values.iter().copied()),
                ),
            )?;
        }
        d.set_item(key, a)?;
    }
    Ok(d)
}

/// The eigenvalues of d(σ) = D0 (I + D1 σ + D2 σσ) for principal stresses `stress`, whether
/// d is positive definite, and the planar-front CV ratio along s1 / s2 it predicts.
#[pyfunction]
#[pyo3(signature = (d1, d2, stress, d0 = 1.0))]
fn ellipticity<'py>(
    py: Python<'py>,
    d1: f64,
    d2: f64,
    stress: [f64; 2],
    d0: f64,
) -> PyResult<Bound<'py, PyDict>> {
    use mefsim::analysis::ellipticity::{diffusion_eigenvalues, predicted_cv_ratio};
    if ![d0, d1, d2, stress[0], stress[1]]
        .iter()
        .all(|v| v.is_finite())
        || d0 <= 0.0
    {
        return Err(errors::input_error(
            py,
            "ellipticity: D0 must be > 0 and every value finite".into(),
        ));
    }
    let [e1, e2] = diffusion_eigenvalues(d0, d1, d2, stress);
    let d = PyDict::new(py);
    d.set_item("eigenvalues", (e1, e2))?;
    d.set_item("elliptic", e1 > 0.0 && e2 > 0.0)?;
    d.set_item("cv_ratio", predicted_cv_ratio(d1, d2, stress))?;
    Ok(d)
}

/// Runs the sweep file `file` into `out` (`mefsim sweep FILE --out OUT [--jobs N]`); returns
/// the lines the CLI prints.
#[pyfunction]
#[pyo3(signature = (file, out, jobs = None, progress = true))]
fn sweep(
    py: Python<'_>,
    file: PathBuf,
    out: PathBuf,
    jobs: Option<usize>,
    progress: bool,
) -> PyResult<Vec<String>> {
    use mefsim::studies::sweep as sweeps;
    let opts = sweeps::SweepOptions {
        out,
        selection: sweeps::Selection::Shard(0, 1),
        jobs: jobs.unwrap_or_else(rayon_threads),
        progress: progress_of(progress),
    };
    py.detach(|| sweeps::sweep(&file, &opts))
        .map_err(|e| errors::study_error(py, &e))
}

/// Fits the fit file `file` into `out` (`mefsim fit FILE --out OUT [--quick] [--jobs N]`);
/// returns the lines the CLI prints.
#[pyfunction]
#[pyo3(signature = (file, out, quick = false, jobs = None, progress = true))]
fn fit(
    py: Python<'_>,
    file: PathBuf,
    out: PathBuf,
    quick: bool,
    jobs: Option<usize>,
    progress: bool,
) -> PyResult<Vec<String>> {
    let opts = mefsim::studies::fit::FitOptions {
        out,
        quick,
        jobs: jobs.unwrap_or_else(rayon_threads),
        shard: (0, 1),
        progress: progress_of(progress),
        log: progress,
    };
    py.detach(|| mefsim::studies::fit::fit(&file, &opts))
        .map_err(|e| errors::study_error(py, &e))
}

fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(read_vtu, m)?)?;
    m.add_function(wrap_pyfunction!(ellipticity, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(fit, m)?)?;
    m.add("DEFAULT_SCENARIO", mefsim::io::config::DEFAULT_SCENARIO)?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    register_exceptions(m)
}
