//! Python values in and out: numbers, sequences or numpy arrays of numbers, checked for type and
//! shape here (the core checks their domain).
//!
//! Every argument goes through this module, so that every bad one, whatever its type, raises a
//! `ConfigError` naming the argument, never a bare `TypeError` or `OverflowError` from PyO3's
//! default extraction. A number is a real number that is not a bool: `float`, `int`, or any
//! `numbers.Real` (numpy's float and int scalars); a bool, a complex, a string or `None` is not.

use handpos_core::nalgebra::{Matrix3, Matrix3x2, Vector2};
use handpos_core::{Approach, Coefficients, ControlOutput, Controller, Vessel, VesselState};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyUntypedArray};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyByteArray, PyBytes, PyDict, PyFloat, PyInt, PyList, PySequence, PyString, PyTuple, PyType};

use crate::errors::config_error;

static NUMBERS_REAL: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// What a Python object is, as a number.
enum Number {
    Real(f64),
    /// An integer too large for a float (`float(10**400)` overflows).
    TooLarge,
    /// Not a number: a bool, a string, None, a complex...
    Other,
}

fn as_number(obj: &Bound<'_, PyAny>) -> PyResult<Number> {
    if let Ok(f) = obj.cast::<PyFloat>() {
        return Ok(Number::Real(f.value()));
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Number::Other);
    }
    let real = obj.is_instance_of::<PyInt>() || obj.is_instance(NUMBERS_REAL.import(obj.py(), "numbers", "Real")?)?;
    if !real {
        return Ok(Number::Other);
    }
    // A numbers.Real converts to float; the only failure is an integer beyond f64's range.
    Ok(obj.extract::<f64>().map_or(Number::TooLarge, Number::Real))
}

/// One number named `name` (an argument, or an element such as `mass[1][2]`).
pub fn number(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    match as_number(obj)? {
        Number::Real(x) => Ok(x),
        Number::TooLarge => Err(config_error(format!("{name} must be a finite number, got {}", describe(obj)))),
        Number::Other => Err(config_error(format!("{name} must be a number, got {}", describe(obj)))),
    }
}

/// The items of a sequence (list, tuple, numpy array, other `Sequence`), or `None` for
/// anything else, strings and bytes included (they are sequences, but not of numbers).
fn items<'py>(obj: &Bound<'py, PyAny>) -> PyResult<Option<Vec<Bound<'py, PyAny>>>> {
    if obj.is_instance_of::<PyUntypedArray>() {
        // tolist() turns any dtype into Python scalars (complex, str, object...) that the
        // element check then judges; a 0-d array becomes a scalar, which is no sequence.
        let list = obj.call_method0("tolist")?;
        return Ok(list.cast::<PyList>().ok().map(|l| l.iter().collect()));
    }
    if obj.is_instance_of::<PyString>() || obj.is_instance_of::<PyBytes>() || obj.is_instance_of::<PyByteArray>() {
        return Ok(None);
    }
    if let Ok(list) = obj.cast::<PyList>() {
        return Ok(Some(list.iter().collect()));
    }
    if let Ok(tuple) = obj.cast::<PyTuple>() {
        return Ok(Some(tuple.iter().collect()));
    }
    if obj.cast::<PySequence>().is_ok() {
        return Ok(Some(obj.try_iter()?.collect::<PyResult<_>>()?));
    }
    Ok(None)
}

/// `N` numbers from a 1-D numpy array or any sequence of numbers.
pub fn floats<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    // Fast path: a float64 numpy array (Controller.update is called once a sample).
    if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
        let values = a.as_array();
        return match <[f64; N]>::try_from(values.to_vec()) {
            Ok(v) => Ok(v),
            Err(_) => Err(config_error(format!("{name} must have {N} numbers, got {}", values.len()))),
        };
    }
    let Some(items) = items(obj)? else {
        return Err(config_error(format!("{name} must be a sequence of {N} numbers, got {}", describe(obj))));
    };
    if items.len() != N {
        return Err(config_error(format!("{name} must have {N} numbers, got {}", items.len())));
    }
    let mut out = [0.0; N];
    for (i, (slot, item)) in out.iter_mut().zip(&items).enumerate() {
        *slot = number(item, &format!("{name}[{i}]"))?;
    }
    Ok(out)
}

/// [`floats`], refusing NaN and infinities: for the pure functions (`derivative`, the tau/f
/// maps), whose result would otherwise be a silent NaN.
pub fn finite_floats<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    let values = floats::<N>(obj, name)?;
    match values.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(config_error(format!("{name}[{i}] must be finite, got {:?}", values[i]))),
        None => Ok(values),
    }
}

/// A `rows x cols` matrix (row-major, as numpy and nested lists are) from nested sequences.
pub fn matrix_rows(obj: &Bound<'_, PyAny>, name: &str, rows: usize, cols: usize) -> PyResult<Vec<f64>> {
    let Some(row_items) = items(obj)? else {
        return Err(config_error(format!("{name} must be a {rows}x{cols} array of numbers, got {}", describe(obj))));
    };
    if row_items.len() != rows {
        return Err(config_error(format!("{name} must be {rows}x{cols}, got {} rows", row_items.len())));
    }
    let mut out = Vec::with_capacity(rows * cols);
    for (i, row) in row_items.iter().enumerate() {
        let Some(entries) = items(row)? else {
            return Err(config_error(format!(
                "{name} must be {rows}x{cols}: row {name}[{i}] must be a sequence of {cols} numbers, got {}",
                describe(row)
            )));
        };
        if entries.len() != cols {
            return Err(config_error(format!(
                "{name} must be {rows}x{cols}: row {name}[{i}] has {} numbers",
                entries.len()
            )));
        }
        for (j, entry) in entries.iter().enumerate() {
            out.push(number(entry, &format!("{name}[{i}][{j}]"))?);
        }
    }
    Ok(out)
}

pub fn matrix3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3<f64>> {
    Ok(Matrix3::from_row_slice(&matrix_rows(obj, name, 3, 3)?))
}

pub fn matrix3x2(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3x2<f64>> {
    Ok(Matrix3x2::from_row_slice(&matrix_rows(obj, name, 3, 2)?))
}

pub fn vector2(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector2<f64>> {
    let [x, y] = floats::<2>(obj, name)?;
    Ok(Vector2::new(x, y))
}

pub fn state(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<VesselState<f64>> {
    let v = floats::<6>(obj, name)?;
    Ok(VesselState::from_vector(&v.into()))
}

/// One of `options` (a string argument such as `mode`), as the matching `'static` option.
pub fn choice(obj: &Bound<'_, PyAny>, name: &str, options: &[&'static str]) -> PyResult<&'static str> {
    let given = obj.cast::<PyString>().ok().and_then(|s| s.to_str().ok().map(str::to_owned));
    if let Some(option) = options.iter().find(|o| given.as_deref() == Some(**o)) {
        return Ok(option);
    }
    let listed: Vec<String> = options.iter().map(|o| format!("'{o}'")).collect();
    Err(config_error(format!("{name} must be one of {}, got {}", listed.join(", "), describe(obj))))
}

/// A whole number >= 1 (an `int` or numpy integer, not a bool or a float).
pub fn count(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<u64> {
    let whole = !obj.is_instance_of::<PyBool>() && !obj.is_instance_of::<PyFloat>();
    match obj.extract::<u64>() {
        Ok(n) if whole && n >= 1 => Ok(n),
        _ => Err(config_error(format!("{name} must be a whole number >= 1, got {}", describe(obj)))),
    }
}

/// `from_py_with` functions (`fn(&Bound<PyAny>) -> PyResult<T>`), one per argument so that the
/// error names it.
macro_rules! arguments {
    ($($func:ident: $ty:ty = $conv:ident($($extra:expr),*) as $name:literal;)*) => {
        $(
            pub fn $func(obj: &Bound<'_, PyAny>) -> PyResult<$ty> {
                $conv(obj, $name $(, $extra)*)
            }
        )*
    };
}

arguments! {
    course_rad: f64 = number() as "course_rad";
    course_deg: f64 = number() as "course_deg";
    pivot_offset_m: f64 = number() as "pivot_offset_m";
    x_m: f64 = number() as "x_m";
    speed_m_s: f64 = number() as "speed_m_s";
    t_s: f64 = number() as "t_s";
    hand_distance_m: f64 = number() as "hand_distance_m";
    dt_s: f64 = number() as "dt_s";
    t0_s: f64 = number() as "t0_s";
    max_gap_s: f64 = number() as "max_gap_s";
    mass_scale: f64 = number() as "mass_scale";
    damping_scale: f64 = number() as "damping_scale";
    duration_s: f64 = number() as "duration_s";
    record_every: u64 = count() as "record_every";
    frame: &'static str = choice(&["centre", "pivot"]) as "frame";
    mode: &'static str = choice(&["tracking", "path_following"]) as "mode";
    sampling: &'static str = choice(&["hold", "continuous"]) as "sampling";
    rudder_lift: &'static str = choice(&["constant", "speed_squared"]) as "rudder_lift";
}

/// `type repr` of a value for messages, the repr cut to 60 characters.
pub fn describe(obj: &Bound<'_, PyAny>) -> String {
    let ty = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    let repr = obj.repr().map(|r| r.to_string()).unwrap_or_default();
    let mut short: String = repr.chars().take(60).collect();
    if short.len() < repr.len() {
        short.push_str("...");
    }
    format!("{ty} {short}")
}

pub fn array2<'py>(py: Python<'py>, v: &Vector2<f64>) -> Bound<'py, PyArray1<f64>> {
    vec![v.x, v.y].into_pyarray(py)
}

/// A 3x3 or 3x2 nalgebra matrix as a row-major numpy array.
pub fn matrix_to_numpy<'py, const C: usize>(
    py: Python<'py>,
    m: &handpos_core::nalgebra::SMatrix<f64, 3, C>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rows: Vec<Vec<f64>> = (0..3).map(|i| (0..C).map(|j| m[(i, j)]).collect()).collect();
    Ok(PyArray2::from_vec2(py, &rows)?)
}

pub fn output_dict<'py>(py: Python<'py>, o: &ControlOutput<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("tau", array2(py, &o.tau))?;
    d.set_item("f", array2(py, &o.f))?;
    d.set_item("mu", array2(py, &o.mu))?;
    d.set_item("hand_position_m", array2(py, &o.hand_position_m))?;
    d.set_item("reference_m", array2(py, &o.reference_m))?;
    d.set_item("error_m", array2(py, &o.error_m))?;
    d.set_item("velocity_error_m_s", array2(py, &o.velocity_error_m_s))?;
    d.set_item("integral_m_s", array2(py, &o.integral_m_s))?;
    let est = o.current_estimate_m_s.unwrap_or(Vector2::new(f64::NAN, f64::NAN));
    d.set_item("current_estimate_m_s", array2(py, &est))?;
    d.set_item("cross_current_estimate_m_s", o.cross_current_estimate_m_s)?;
    d.set_item("gap_s", o.gap_s)?;
    d.set_item("schedule_delay_s", o.schedule_delay_s)?;
    d.set_item("approach_active", o.approach_active)?;
    Ok(d)
}

/// A 3xC matrix as rows of Python floats (for pickles: exact, and free of numpy).
pub fn matrix_rows_of<const C: usize>(m: &handpos_core::nalgebra::SMatrix<f64, 3, C>) -> Vec<Vec<f64>> {
    (0..3).map(|i| (0..C).map(|j| m[(i, j)]).collect()).collect()
}

/// The pivot-point vessel whose coefficients are `k`, the model a controller believes: the
/// coefficients are the non-zero entries of its matrices (eq. 2), and a vessel rebuilt from
/// them has the same coefficients bit for bit (they are computed from the same numbers).
pub fn believed_vessel(k: &Coefficients<f64>) -> Result<Vessel<f64>, handpos_core::Error> {
    Vessel::believed(k)
}

/// The value under `key` of a state dict named `name`, or a ConfigError naming both.
fn entry<'py>(obj: &Bound<'py, PyAny>, key: &str, name: &str) -> PyResult<Bound<'py, PyAny>> {
    let Ok(dict) = obj.cast::<PyDict>() else {
        return Err(config_error(format!("{name} must be a dict, got {}", describe(obj))));
    };
    match dict.get_item(key)? {
        Some(v) => Ok(v),
        None => Err(config_error(format!("{name} has no key {key:?}"))),
    }
}

/// The state of a controller beyond its constructor's arguments, for `__setstate__`.
pub fn controller_state<'py>(py: Python<'py>, c: &Controller<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let integral = c.integral_m_s();
    d.set_item("max_gap_s", c.max_gap_s())?;
    d.set_item("integral_m_s", (integral.x, integral.y))?;
    d.set_item("last_update", c.last_update().map(|(t_s, rate)| (t_s, (rate.x, rate.y))))?;
    d.set_item("approach", c.approach().map(|a| (a.steerage_speed_m_s(), a.approach_speed_m_s(), a.wait_distance_m())))?;
    d.set_item("schedule_delay_s", c.schedule_delay_s())?;
    d.set_item("approach_active", c.approach_active())?;
    d.set_item("saturation", crate::mission::saturation_dict(py, c.saturation())?)?;
    Ok(d)
}

/// Restores what [`controller_state`] saved; a bad value is a ConfigError naming it.
pub fn restore_controller_state(c: &mut Controller<f64>, state: &Bound<'_, PyAny>) -> PyResult<()> {
    let name = "Controller state";
    let max_gap_s = number(&entry(state, "max_gap_s", name)?, "max_gap_s")?;
    let integral = vector2(&entry(state, "integral_m_s", name)?, "integral_m_s")?;
    let last = entry(state, "last_update", name)?;
    let last = if last.is_none() {
        None
    } else {
        let [t_s, rate] = match items(&last)?.map(<[Bound<'_, PyAny>; 2]>::try_from) {
            Some(Ok(pair)) => pair,
            _ => {
                return Err(config_error(format!(
                    "last_update must be None or (t_s, (rate_along, rate_cross)), got {}",
                    describe(&last)
                )));
            }
        };
        Some((number(&t_s, "last_update t_s")?, vector2(&rate, "last_update rate")?))
    };
    let mut restored = c.clone();
    restored.set_max_gap_s(max_gap_s).map_err(crate::errors::to_pyerr)?;
    // Saved since the approach shaping came; older pickles have neither key.
    if let Ok(Some(approach)) = state.get_item("approach").map(|a| (!a.is_none()).then_some(a)) {
        let [steer, closing, wait] = match items(&approach)?.map(<[Bound<'_, PyAny>; 3]>::try_from) {
            Some(Ok(parts)) => parts,
            _ => return Err(config_error(format!("approach must be None or (steerage, approach, wait), got {}", describe(&approach)))),
        };
        let wait = if wait.is_none() { None } else { Some(number(&wait, "wait_distance_m")?) };
        let a = Approach::new(number(&steer, "steerage_speed_m_s")?, number(&closing, "approach_speed_m_s")?, wait)
            .map_err(crate::errors::to_pyerr)?;
        restored.set_approach(Some(a));
    }
    if let (Ok(delay), Ok(active)) = (state.get_item("schedule_delay_s"), state.get_item("approach_active")) {
        let active = active.extract::<bool>().map_err(|_| config_error(format!("approach_active must be a bool, got {}", describe(&active))))?;
        restored.restore_approach(number(&delay, "schedule_delay_s")?, active).map_err(crate::errors::to_pyerr)?;
    }
    if let Ok(saturation) = state.get_item("saturation") {
        let side = |key: &str| -> PyResult<Bound<'_, PyAny>> { entry(&saturation, key, "Controller state saturation") };
        restored.set_saturation(crate::mission::saturation_arg(&side("thrust")?, &side("rudder")?)?);
    }
    restored.restore(integral, last).map_err(crate::errors::to_pyerr)?;
    *c = restored;
    Ok(())
}

/// The initial state of a Simulator: `initial_state` (the pivot point's) or the hand position
/// `hand_position_m` with `heading_rad` and `velocity`; any other combination is a ConfigError
/// naming what was given.
pub fn initial_state(
    initial_state: Option<&Bound<'_, PyAny>>,
    hand_position_m: Option<&Bound<'_, PyAny>>,
    heading_rad: Option<&Bound<'_, PyAny>>,
    velocity: Option<&Bound<'_, PyAny>>,
    hand_distance_m: f64,
) -> PyResult<VesselState<f64>> {
    let hand_parts: Vec<&str> = [("heading_rad", heading_rad), ("velocity", velocity)]
        .iter()
        .filter(|(_, v)| v.is_some())
        .map(|(n, _)| *n)
        .collect();
    match (initial_state, hand_position_m) {
        (Some(_), Some(_)) => Err(config_error(
            "give initial_state (the pivot point's state) or hand_position_m, not both".into(),
        )),
        (Some(s), None) if hand_parts.is_empty() => state(s, "initial_state"),
        (Some(_), None) => Err(config_error(format!(
            "{} can only go with hand_position_m: initial_state already holds the heading and velocity",
            hand_parts.join(" and ")
        ))),
        (None, None) => Err(config_error(
            "give initial_state ([x, y, psi, u_r, v_r, r] of the pivot point) or hand_position_m with heading_rad".into(),
        )),
        (None, Some(h)) => {
            let Some(heading) = heading_rad else {
                return Err(config_error("hand_position_m needs heading_rad (the initial heading, rad)".into()));
            };
            let [hx, hy] = finite_floats::<2>(h, "hand_position_m")?;
            let psi = number(heading, "heading_rad")?;
            if !psi.is_finite() {
                return Err(config_error(format!("heading_rad must be finite, got {psi:?}")));
            }
            let [u, v, r] = match velocity {
                Some(vel) => finite_floats::<3>(vel, "velocity")?,
                None => [0.0; 3],
            };
            // h = p + l (cos psi, sin psi) (eq. 6), solved for the pivot point p.
            let y = [hx - hand_distance_m * psi.cos(), hy - hand_distance_m * psi.sin(), psi, u, v, r];
            Ok(VesselState::from_vector(&y.into()))
        }
    }
}

/// The sample a paper-world pickle of before the serde form saved (a dict of `step`, `t_s`,
/// `state` and `output`, every field of the output), as `Simulator::from_parts` takes it, so
/// that such pickles still load. The output is
/// `controller`'s law at the sample, then every field overwritten with the saved value (a
/// `ControlOutput` cannot be built field by field outside the core).
pub fn sample_from_state(
    controller: &Controller<f64>,
    obj: &Bound<'_, PyAny>,
) -> PyResult<(u64, f64, VesselState<f64>, ControlOutput<f64>)> {
    let name = "Simulator sample";
    let step = count_or_zero(&entry(obj, "step", name)?)?;
    let t_s = number(&entry(obj, "t_s", name)?, "sample t_s")?;
    let st = state(&entry(obj, "state", name)?, "sample state")?;
    let o = entry(obj, "output", name)?;
    let name = "Simulator sample output";
    let v = |key: &str| -> PyResult<Vector2<f64>> { vector2(&entry(&o, key, name)?, key) };
    let integral = v("integral_m_s")?;
    let mut out = controller.evaluate(t_s, &st, &integral);
    out.tau = v("tau")?;
    out.f = v("f")?;
    out.mu = v("mu")?;
    out.hand_position_m = v("hand_position_m")?;
    out.reference_m = v("reference_m")?;
    out.error_m = v("error_m")?;
    out.velocity_error_m_s = v("velocity_error_m_s")?;
    out.integral_m_s = integral;
    out.integral_rate_m = v("integral_rate_m")?;
    let est = entry(&o, "current_estimate_m_s", name)?;
    out.current_estimate_m_s = if est.is_none() { None } else { Some(vector2(&est, "current_estimate_m_s")?) };
    out.cross_current_estimate_m_s = number(&entry(&o, "cross_current_estimate_m_s", name)?, "cross_current_estimate_m_s")?;
    let gap = entry(&o, "gap_s", name)?;
    out.gap_s = if gap.is_none() { None } else { Some(number(&gap, "gap_s")?) };
    Ok((step, t_s, st, out))
}

/// A whole number >= 0 (a step count).
fn count_or_zero(obj: &Bound<'_, PyAny>) -> PyResult<u64> {
    let whole = !obj.is_instance_of::<PyBool>() && !obj.is_instance_of::<PyFloat>();
    match obj.extract::<u64>() {
        Ok(n) if whole => Ok(n),
        _ => Err(config_error(format!("sample step must be a whole number >= 0, got {}", describe(obj)))),
    }
}
