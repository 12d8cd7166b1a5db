//! Python values in and out: sequences or numpy arrays of floats, checked for shape.

use handpos_core::nalgebra::{Matrix3, Matrix3x2, Vector2};
use handpos_core::{ControlOutput, VesselState};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::config_error;

/// `N` floats from a 1-D numpy array or any sequence of numbers.
pub fn floats<const N: usize>(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[f64; N]> {
    let values: Vec<f64> = if let Ok(a) = obj.extract::<PyReadonlyArray1<'_, f64>>() {
        a.as_slice().map(|s| s.to_vec()).unwrap_or_else(|_| a.as_array().to_vec())
    } else {
        obj.extract::<Vec<f64>>().map_err(|_| {
            config_error(format!("{name} must be a sequence of {N} numbers, got {}", describe(obj)))
        })?
    };
    let n = values.len();
    values
        .try_into()
        .map_err(|_| config_error(format!("{name} must have {N} numbers, got {n}")))
}

/// A `rows x cols` matrix (row-major, as numpy and nested lists are) from nested sequences.
pub fn matrix_rows(obj: &Bound<'_, PyAny>, name: &str, rows: usize, cols: usize) -> PyResult<Vec<f64>> {
    let nested: Vec<Vec<f64>> = obj.extract().map_err(|_| {
        config_error(format!("{name} must be a {rows}x{cols} array of numbers, got {}", describe(obj)))
    })?;
    let shape_ok = nested.len() == rows && nested.iter().all(|r| r.len() == cols);
    if !shape_ok {
        let got: Vec<usize> = nested.iter().map(Vec::len).collect();
        return Err(config_error(format!(
            "{name} must be {rows}x{cols}, got {} rows of lengths {got:?}",
            nested.len()
        )));
    }
    Ok(nested.into_iter().flatten().collect())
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

fn describe(obj: &Bound<'_, PyAny>) -> String {
    let ty = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    let repr = obj.repr().map(|r| r.to_string()).unwrap_or_default();
    let short: String = repr.chars().take(60).collect();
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
    d.set_item("hand_position", array2(py, &o.hand_position_m))?;
    d.set_item("reference", array2(py, &o.reference_m))?;
    d.set_item("error", array2(py, &o.error_m))?;
    d.set_item("velocity_error", array2(py, &o.velocity_error_m_s))?;
    d.set_item("integral", array2(py, &o.integral_m_s))?;
    let est = o.current_estimate_m_s.unwrap_or(Vector2::new(f64::NAN, f64::NAN));
    d.set_item("current_estimate", array2(py, &est))?;
    Ok(d)
}
