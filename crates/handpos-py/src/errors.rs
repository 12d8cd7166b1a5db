//! One exception hierarchy for the package, rooted at `HandposError(ValueError)`.
//!
//! The orphan rule forbids `impl From<handpos_core::Error> for PyErr` here, hence `to_pyerr`.
//!
//! The classes are declared under `handpos._handpos`, the module that holds them, so that
//! pickle finds them by name: an exception raised in a process-pool worker reaches the parent
//! as itself, with its attributes (`BaseException.__reduce__` carries the instance `__dict__`,
//! where `partial`, `step` and `t_s` are set).

use handpos_core::Error;
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(handpos._handpos, HandposError, PyValueError, "Root of every error handpos raises on bad input or a failed run.");
create_exception!(handpos._handpos, ModelError, HandposError, "The vessel matrices are unusable.");
create_exception!(handpos._handpos, ConfigError, HandposError, "A controller, line, simulation or scenario parameter is out of its domain.");
create_exception!(handpos._handpos, DivergenceError, HandposError, "A run left the sane envelope or became non-finite.");
create_exception!(
    handpos._handpos,
    SimulatorBusyError,
    HandposError,
    "The Simulator is in use by a run (Simulator.run in another thread, or a callback inside its run): read or copy it after the run returns."
);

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
