//! Python values in and out: numbers, sequences or numpy arrays of numbers, checked for type and
//! shape here (the core checks their domain).
//!
//! Every argument goes through this module, so that every bad one, whatever its type, raises a
//! `ConfigError` naming the argument, never a bare `TypeError` or `OverflowError` from PyO3's
//! default extraction. A number is a real number that is not a bool: `float`, `int`, or any
//! `numbers.Real` (numpy's float and int scalars); a bool, a complex, a string or `None` is not.

use handpos_core::nalgebra::{Matrix3, Matrix3x2, Vector2};
use handpos_core::{ControlOutput, VesselState};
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
    speed_m_s: f64 = number() as "speed_m_s";
    t_s: f64 = number() as "t_s";
    hand_distance_m: f64 = number() as "hand_distance_m";
    dt_s: f64 = number() as "dt_s";
    t0_s: f64 = number() as "t0_s";
    max_gap_s: f64 = number() as "max_gap_s";
    duration_s: f64 = number() as "duration_s";
    record_every: u64 = count() as "record_every";
    frame: &'static str = choice(&["centre", "pivot"]) as "frame";
    mode: &'static str = choice(&["tracking", "path_following"]) as "mode";
    sampling: &'static str = choice(&["hold", "continuous"]) as "sampling";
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
    Ok(d)
}
