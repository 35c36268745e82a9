//! The exception classes of the `mefsim` package, one per failure category of the library
//! ([`ErrorCategory`]), each carrying the CLI's message and its exit code (`exit_code`) and
//! category name (`category`) as attributes.

use mefsim::sim::{ErrorCategory, SimError};
use mefsim::studies::StudyError;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    mefsim,
    MefsimError,
    PyException,
    "A failure of mefsim: `exit_code` is the CLI's exit code, `category` its category."
);
create_exception!(
    mefsim,
    InputError,
    MefsimError,
    "Invalid input: a scenario key or value, a mesh file, probes, stimuli, dt, boundary conditions, a resume without a usable checkpoint (CLI exit 2)."
);
create_exception!(
    mefsim,
    OutputError,
    MefsimError,
    "Writing outputs failed; the outputs written so far stay valid (CLI exit 1)."
);
create_exception!(
    mefsim,
    NumericalError,
    MefsimError,
    "NaN or Inf in the state, with the time, node and value (CLI exit 3)."
);
create_exception!(
    mefsim,
    LinearSolverError,
    MefsimError,
    "A linear solver failed (CLI exit 4)."
);
create_exception!(
    mefsim,
    NonlinearError,
    MefsimError,
    "The mechanics Newton or the coupled fixed point did not converge, with the residual history (CLI exit 5)."
);
create_exception!(
    mefsim,
    InversionError,
    MefsimError,
    "An element inverted, J <= 0, with the element, position and J (CLI exit 6)."
);
create_exception!(
    mefsim,
    EllipticityError,
    MefsimError,
    "d(sigma) lost positive definiteness during a coupled run, with the time, element, position, stress and eigenvalues (CLI exit 7)."
);

/// The CLI's exit code and the category's name (src/cli/exit.rs; python/tests checks that
/// both agree on every class).
fn code_and_name(category: ErrorCategory) -> (u8, &'static str) {
    match category {
        ErrorCategory::Output => (1, "output"),
        ErrorCategory::Input => (2, "input"),
        ErrorCategory::Numerical => (3, "numerical"),
        ErrorCategory::LinearSolver => (4, "linear-solver"),
        ErrorCategory::Nonlinear => (5, "nonlinear"),
        ErrorCategory::Inverted => (6, "inverted"),
        ErrorCategory::Ellipticity => (7, "ellipticity"),
        ErrorCategory::Interrupted => (130, "interrupted"),
    }
}

/// The exception of `category` with `message`.
pub fn category_error(py: Python<'_>, category: ErrorCategory, message: String) -> PyErr {
    let e = match category {
        ErrorCategory::Output => OutputError::new_err(message),
        ErrorCategory::Input => InputError::new_err(message),
        ErrorCategory::Numerical => NumericalError::new_err(message),
        ErrorCategory::LinearSolver => LinearSolverError::new_err(message),
        ErrorCategory::Nonlinear => NonlinearError::new_err(message),
        ErrorCategory::Inverted => InversionError::new_err(message),
        ErrorCategory::Ellipticity => EllipticityError::new_err(message),
        ErrorCategory::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err(message),
    };
    let (code, name) = code_and_name(category);
    let value = e.value(py);
    // Setting an attribute on a fresh exception instance cannot fail.
    let _ = value.setattr("exit_code", code);
    let _ = value.setattr("category", name);
    e
}

/// An [`InputError`] with `message`.
pub fn input_error(py: Python<'_>, message: String) -> PyErr {
    category_error(py, ErrorCategory::Input, message)
}

/// The exception of a run's failure.
pub fn to_py_err(py: Python<'_>, e: &SimError) -> PyErr {
    category_error(py, e.category(), e.to_string())
}

/// The exception of a study's failure.
pub fn study_error(py: Python<'_>, e: &StudyError) -> PyErr {
    category_error(py, e.category(), e.to_string())
}

/// Adds the exception classes to the module.
pub fn register_exceptions(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("MefsimError", py.get_type::<MefsimError>())?;
    m.add("InputError", py.get_type::<InputError>())?;
    m.add("OutputError", py.get_type::<OutputError>())?;
    m.add("NumericalError", py.get_type::<NumericalError>())?;
    m.add("LinearSolverError", py.get_type::<LinearSolverError>())?;
    m.add("NonlinearError", py.get_type::<NonlinearError>())?;
    m.add("InversionError", py.get_type::<InversionError>())?;
    m.add("EllipticityError", py.get_type::<EllipticityError>())?;
    Ok(())
}
