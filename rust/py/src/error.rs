//! All Rust-to-Python error mapping (one file, as in polars' `error.rs`).
//!
//! `CommawareError(ValueError)` is the base; each [`CoreError`] variant has a subclass, so
//! `except ValueError` and `except commaware.CommawareError` both keep working.

use commaware_core::CoreError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::{PyErr, create_exception};

create_exception!(commaware, CommawareError, PyValueError, "Base class of every commaware error (a ValueError).");
create_exception!(
    commaware,
    InvalidParameterError,
    CommawareError,
    "An argument is out of range, not finite, or of the wrong shape."
);
create_exception!(
    commaware,
    NotPositiveDefiniteError,
    CommawareError,
    "A covariance that must be positive definite is not."
);
create_exception!(
    commaware,
    OutsideWorkspaceError,
    CommawareError,
    "A position is outside the workspace or inside an obstacle."
);
create_exception!(commaware, InvalidStateError, CommawareError, "The object is not in a state that allows the call.");

/// Newtype so that `?` converts core errors into Python exceptions.
pub struct PyCoreError(pub CoreError);

impl From<CoreError> for PyCoreError {
    fn from(e: CoreError) -> Self {
        Self(e)
    }
}

impl From<PyCoreError> for PyErr {
    fn from(PyCoreError(e): PyCoreError) -> Self {
        let msg = e.to_string();
        match e {
            CoreError::InvalidParameter { .. } => InvalidParameterError::new_err(msg),
            CoreError::NotPositiveDefinite { .. } => NotPositiveDefiniteError::new_err(msg),
            CoreError::OutsideWorkspace { .. } => OutsideWorkspaceError::new_err(msg),
            _ => InvalidStateError::new_err(msg),
        }
    }
}

/// Converts a core result at the boundary.
pub fn core<T>(r: commaware_core::Result<T>) -> PyResult<T> {
    r.map_err(|e| PyErr::from(PyCoreError(e)))
}

/// An [`InvalidParameterError`] naming `name`, for shape checks done in the binding.
pub fn invalid(name: &str, reason: impl std::fmt::Display) -> PyErr {
    InvalidParameterError::new_err(format!("invalid {name}: {reason}"))
}

/// The error of a call on an object another thread is using (its method runs with the GIL
/// released, so a second thread can call in): an [`InvalidStateError`], never a crash.
pub fn busy((noun, class): (&str, &str)) -> PyErr {
    InvalidStateError::new_err(format!(
        "this {noun} ({class}) is in use by another thread (one of its calls is running with the GIL released): \
         one {noun} must not be used from two threads at once; give each thread its own, or use the vector env"
    ))
}

/// The object for a call that reads it; [`busy`] while another thread steps or resets it.
pub fn shared<'py, T: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::False> + Named>(
    slf: &Bound<'py, T>,
) -> PyResult<PyRef<'py, T>> {
    slf.try_borrow().map_err(|_| busy(T::WHAT))
}

/// The object for a call that changes it; [`busy`] while another thread uses it.
pub fn exclusive<'py, T: pyo3::PyClass<Frozen = pyo3::pyclass::boolean_struct::False> + Named>(
    slf: &Bound<'py, T>,
) -> PyResult<PyRefMut<'py, T>> {
    slf.try_borrow_mut().map_err(|_| busy(T::WHAT))
}

/// What the [`busy`] error calls an object.
pub trait Named {
    /// The noun and the class name, e.g. `("environment", "commaware._core.Sim")`.
    const WHAT: (&'static str, &'static str);
}

/// Registers the exception classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("CommawareError", py.get_type::<CommawareError>())?;
    m.add("InvalidParameterError", py.get_type::<InvalidParameterError>())?;
    m.add("NotPositiveDefiniteError", py.get_type::<NotPositiveDefiniteError>())?;
    m.add("OutsideWorkspaceError", py.get_type::<OutsideWorkspaceError>())?;
    m.add("InvalidStateError", py.get_type::<InvalidStateError>())?;
    Ok(())
}
