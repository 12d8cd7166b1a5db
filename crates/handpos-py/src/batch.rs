//! `run_batch`: many Simulators in parallel (the `handpos-batch` crate), one summary row each.
//!
//! The batch runs on a thread of its own (which runs the rayon pool) with the GIL released;
//! this thread takes the GIL back about every 0.1 s to look for signals and call `progress`.
//! `py.check_signals()` only works on the main thread, hence the cancel flag the workers poll.

use std::num::NonZeroUsize;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

use handpos_batch::{BatchError, Control, Options, Row, FLOAT_COLUMNS};
use handpos_core::verdict::ConvergenceCriterion;
use handpos_core::Simulator;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{self, describe};
use crate::errors::{config_error, HandposError, SimulatorBusyError};
use crate::PySimulator;

/// Wall time between two looks at pending signals and calls of `progress`.
const PROGRESS_EVERY: Duration = Duration::from_millis(100);

/// The columns of `run_batch`'s table, in order.
pub fn columns() -> Vec<&'static str> {
    let mut names = vec!["converged", "failed", "diverged", "steps_run", "samples_judged", "final_leg"];
    names.extend(FLOAT_COLUMNS.iter().map(|(name, _)| *name));
    names.push("error");
    names
}

/// Runs every simulator of ``simulators`` (a sequence of ``Simulator``; each is copied, none
/// is changed) for ``duration_s`` (whole steps of its dt) in parallel on ``workers`` threads
/// (default: the available cores), with the GIL released, and reduces each run to one row.
/// Returns ``{column: 1-D numpy array}``, one row per simulator in their order (the columns
/// of ``BATCH_COLUMNS``):
///
/// - ``converged`` (bool): the convergence criterion of a single run's ``summary.json``
///   (``judge_convergence`` on the last ``window_fraction`` of the planned run, with these
///   tolerances, against the steady-state heading of the leg active at the end: in a
///   drifting current, that of each judged sample's true current); false for a run that
///   diverged or stopped on an error;
/// - ``failed`` (object: str or None): the first test that failed (``"non_finite"``,
///   ``"no_samples_in_window"``, ``"position"``, ``"heading"``, ``"yaw_rate"``), or
///   ``"diverged"`` / ``"error"`` for a run stopped while every sample passed; None when
///   converged;
/// - ``diverged`` (bool): the run left the envelope (``DivergenceError`` in a single run);
/// - ``steps_run``, ``samples_judged`` (samples in the window), ``final_leg`` (int64);
/// - float64: ``t_end_s``, ``settling_time_s`` (as ``summary.json``'s, over every step; NaN
///   if never), ``final_along_m``, ``final_cross_m``, ``final_heading_error_deg`` (wrapped,
///   against the predicted steady-state heading), ``final_yaw_rate_deg_s``,
///   ``worst_position_error_m``, ``rms_position_error_m``, ``worst_heading_error_deg``,
///   ``worst_yaw_rate_deg_s`` (in the window), ``max_abs_thrust_n``, ``max_abs_rudder_rad`` (applied), ``max_abs_tau_u``,
///   ``max_abs_tau_r``, ``saturated_time_s``, ``final_current_estimate_x_m_s``,
///   ``final_current_estimate_y_m_s`` (NaN in path following),
///   ``final_cross_current_estimate_m_s``;
/// - ``error`` (object: str or None): the message of what stopped a run early.
///
/// Each row depends only on its simulator: the table is the same, bit for bit, for any
/// ``workers``. ``progress(done_count)`` is called from this thread about every 0.1 s and once
/// at the end. Ctrl-C (or an exception from ``progress``) stops the workers; the exception
/// propagates with ``partial``: the table of the runs that finished, with an ``index`` (int64)
/// column of their positions.
#[pyfunction]
#[pyo3(signature = (
    simulators, duration_s, *, workers = None, progress = None, window_fraction = 0.1,
    position_tolerance_m = 0.1, heading_tolerance_rad = 1f64.to_radians(),
    yaw_rate_tolerance_rad_s = 0.5f64.to_radians()
))]
#[allow(clippy::too_many_arguments)]
pub fn run_batch<'py>(
    py: Python<'py>,
    simulators: &Bound<'py, PyAny>,
    #[pyo3(from_py_with = convert::duration_s)] duration_s: f64,
    workers: Option<&Bound<'py, PyAny>>,
    progress: Option<Bound<'py, PyAny>>,
    #[pyo3(from_py_with = window_fraction_arg)] window_fraction: f64,
    #[pyo3(from_py_with = position_tolerance_arg)] position_tolerance_m: f64,
    #[pyo3(from_py_with = heading_tolerance_arg)] heading_tolerance_rad: f64,
    #[pyo3(from_py_with = yaw_rate_tolerance_arg)] yaw_rate_tolerance_rad_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(config_error(format!("duration_s must be positive and finite, got {duration_s:?}")));
    }
    let workers = match workers.filter(|w| !w.is_none()) {
        None => None,
        Some(w) => {
            let n = convert::count(w, "workers")?;
            Some(usize::try_from(n).ok().and_then(NonZeroUsize::new).ok_or_else(|| {
                config_error(format!("workers must be a whole number >= 1, got {}", describe(w)))
            })?)
        }
    };
    let progress = progress.filter(|p| !p.is_none());
    if let Some(p) = &progress
        && !p.is_callable()
    {
        return Err(config_error(format!("progress must be a callable or None, got {}", describe(p))));
    }
    let sims = simulator_copies(simulators)?;
    let criterion = ConvergenceCriterion { window_fraction, position_tolerance_m, heading_tolerance_rad, yaw_rate_tolerance_rad_s };
    let options = Options { criterion, workers, ..Options::default() };
    let control = Control::default();

    let (joined, stop) = std::thread::scope(|scope| {
        let (tx, rx) = mpsc::channel::<()>();
        let (sims, options, control) = (&sims, &options, &control);
        let handle = scope.spawn(move || {
            let rows = handpos_batch::run(sims, duration_s, options, control);
            let _ = tx.send(());
            rows
        });
        let mut rx = Some(rx);
        let mut stop: Option<PyErr> = None;
        while let Some(waiting) = rx.take() {
            let (waiting, finished) = py.detach(move || {
                let r = waiting.recv_timeout(PROGRESS_EVERY);
                (waiting, !matches!(r, Err(RecvTimeoutError::Timeout)))
            });
            if finished {
                break;
            }
            rx = Some(waiting);
            if stop.is_some() {
                continue;
            }
            let polled = py.check_signals().and_then(|()| match &progress {
                Some(p) => p.call1((control.done.load(Ordering::Relaxed),)).map(drop),
                None => Ok(()),
            });
            if let Err(e) = polled {
                control.cancel.store(true, Ordering::Relaxed);
                stop = Some(e);
            }
        }
        (py.detach(move || handle.join()), stop)
    });
    let rows = match joined {
        Ok(Ok(rows)) => rows,
        Ok(Err(e)) => return Err(batch_error(e)),
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| (*s).to_owned())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            return Err(HandposError::new_err(format!("internal error: a batch worker panicked: {what}")));
        }
    };
    let stop = match (stop, &progress) {
        (Some(e), _) => Some(e),
        (None, Some(p)) => p.call1((control.done.load(Ordering::Relaxed),)).err(),
        (None, None) => None,
    };
    match stop {
        None => {
            let all: Vec<(usize, &Row)> = rows.iter().enumerate().filter_map(|(i, r)| r.as_ref().map(|r| (i, r))).collect();
            table(py, &all, false)
        }
        Some(e) => {
            let finished: Vec<(usize, &Row)> = rows.iter().enumerate().filter_map(|(i, r)| r.as_ref().map(|r| (i, r))).collect();
            if let Ok(partial) = table(py, &finished, true) {
                let _ = e.value(py).setattr("partial", partial);
            }
            Err(e)
        }
    }
}

/// Copies of the simulators of `obj` (any iterable of `Simulator`), each item checked.
fn simulator_copies(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Simulator<f64>>> {
    let items = obj.try_iter().map_err(|_| {
        config_error(format!("simulators must be a sequence of handpos.Simulator, got {}", describe(obj)))
    })?;
    let mut sims = Vec::new();
    for (i, item) in items.enumerate() {
        let item = item?;
        let Ok(sim) = item.cast::<PySimulator>() else {
            return Err(config_error(format!("simulators[{i}] must be a handpos.Simulator, got {}", describe(&item))));
        };
        let sim = sim.try_borrow().map_err(|_| {
            SimulatorBusyError::new_err(format!("simulators[{i}] is running (Simulator.run in another thread): batch it after the run returns"))
        })?;
        sims.push(sim.0.clone());
    }
    Ok(sims)
}

fn batch_error(e: BatchError) -> PyErr {
    match e {
        BatchError::Run { run, error } => config_error(format!("simulators[{run}]: {error}")),
        BatchError::Criterion(error) => config_error(format!("convergence criterion: {error}")),
        BatchError::Pool(what) => HandposError::new_err(format!("cannot start the batch's worker threads: {what}")),
    }
}

/// The table of `rows` (with their positions as an `index` column when `with_index`).
fn table<'py>(py: Python<'py>, rows: &[(usize, &Row)], with_index: bool) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let bools = |f: fn(&Row) -> bool| rows.iter().map(|(_, r)| f(r)).collect::<Vec<bool>>().into_pyarray(py);
    let ints = |f: fn(&Row) -> u64| rows.iter().map(|(_, r)| f(r) as i64).collect::<Vec<i64>>().into_pyarray(py);
    let objects = |f: fn(&Row) -> Option<String>| -> PyResult<_> {
        let items = rows
            .iter()
            .map(|(_, r)| Ok(f(r).into_pyobject(py)?.unbind()))
            .collect::<PyResult<Vec<Py<PyAny>>>>()?;
        Ok(items.into_pyarray(py))
    };
    if with_index {
        d.set_item("index", rows.iter().map(|(i, _)| *i as i64).collect::<Vec<i64>>().into_pyarray(py))?;
    }
    d.set_item("converged", bools(|r| r.converged))?;
    d.set_item("failed", objects(|r| r.failed.name().map(str::to_owned))?)?;
    d.set_item("diverged", bools(|r| r.diverged))?;
    d.set_item("steps_run", ints(|r| r.steps_run))?;
    d.set_item("samples_judged", ints(|r| r.samples_judged))?;
    d.set_item("final_leg", ints(|r| r.final_leg))?;
    for (name, f) in FLOAT_COLUMNS {
        d.set_item(name, rows.iter().map(|(_, r)| f(r)).collect::<Vec<f64>>().into_pyarray(py))?;
    }
    d.set_item("error", objects(|r| r.error.as_ref().map(|e| e.to_string()))?)?;
    Ok(d)
}

fn window_fraction_arg(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    convert::number(obj, "window_fraction")
}

fn position_tolerance_arg(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    convert::number(obj, "position_tolerance_m")
}

fn heading_tolerance_arg(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    convert::number(obj, "heading_tolerance_rad")
}

fn yaw_rate_tolerance_arg(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    convert::number(obj, "yaw_rate_tolerance_rad_s")
}
