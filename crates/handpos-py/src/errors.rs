//! One exception hierarchy for the package, rooted at `HandposError(ValueError)`.
//!
//! The orphan rule forbids `impl From<handpos_core::Error> for PyErr` here, hence `to_pyerr`.

use handpos_core::Error;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(_handpos, HandposError, PyValueError, "Root of every error handpos raises on bad input or a failed run.");
create_exception!(_handpos, ModelError, HandposError, "The vessel matrices are unusable.");
create_exception!(_handpos, ConfigError, HandposError, "A controller, line, simulation or scenario parameter is out of its domain.");
create_exception!(_handpos, DivergenceError, HandposError, "A run left the sane envelope or became non-finite.");

/// The Python exception for a core error, its message the core's.
pub fn to_pyerr(e: Error) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::NonFiniteEntry { .. }
        | Error::MassNotSymmetric { .. }
        | Error::MassNotPositiveDefinite { .. }
        | Error::NotPortStarboardSymmetric { .. }
        | Error::NoThrust { .. }
        | Error::NoPivotPoint { .. }
        | Error::PivotTooFar { .. }
        | Error::NotAtPivot { .. }
        | Error::NegativeDamping { .. } => ModelError::new_err(msg),
        Error::Diverged { .. } => DivergenceError::new_err(msg),
        _ => ConfigError::new_err(msg),
    }
}

/// A `ConfigError` with a message.
pub fn config_error(msg: String) -> PyErr {
    ConfigError::new_err(msg)
}
