//! A curved path from a Python dict, the same everywhere (`World`'s `"path"`, the turn
//! conditions), one to one with the core's [`PathSpec`] and built by [`OwnedPath::new`]:
//!
//! - `{"kind": "segment", "start_m": [x, y], "end_m": [x, y]}`
//! - `{"kind": "arc", "centre_m": [x, y], "radius_m": R, "start_angle_rad": a, "sweep_rad": s,
//!   "clockwise": bool}`
//! - `{"kind": "circle", "centre_m": [x, y], "radius_m": R, "start_angle_rad": a,
//!   "clockwise": bool}`
//! - `{"kind": "rounded", "points_m": [[x, y], ...], "turn_radius_m": R}`
//! - `{"kind": "spline", "points_m": [[x, y], ...], "catmull_rom": "uniform" | "centripetal" |
//!   "chordal"}`
//!
//! NED (x north, y east, m); angles in rad, the position angle about the centre measured from
//! north, clockwise (the core's `path.rs`). `start_angle_rad` defaults to 0, `clockwise` to
//! False (a port turn, as the scenario file's default) and `catmull_rom` to "centripetal" (no
//! cusp or self-intersection within a piece). A key of another kind, or an unknown one, is
//! refused by name as `World` refuses its keys; a radius <= 0 or a non-finite number is refused
//! here naming its key, and what only the constructor can judge (corners that overlap, points
//! that coincide) by the core's error.

use handpos_core::nalgebra::Vector2;
use handpos_core::path::MAX_PATH_POINTS;
use handpos_core::{CatmullRom, OwnedPath, PathSpec};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString};

use crate::convert::{choice, describe, number, vector2};
use crate::errors::{config_error, to_pyerr};
use crate::world::{fields, required};

/// The kinds, and the keys each takes (`"kind"` included).
const KINDS: [(&str, &[&str]); 5] = [
    ("segment", &["kind", "start_m", "end_m"]),
    ("arc", &["kind", "centre_m", "radius_m", "start_angle_rad", "sweep_rad", "clockwise"]),
    ("circle", &["kind", "centre_m", "radius_m", "start_angle_rad", "clockwise"]),
    ("rounded", &["kind", "points_m", "turn_radius_m"]),
    ("spline", &["kind", "points_m", "catmull_rom"]),
];

const CATMULL_ROM: [&str; 3] = ["uniform", "centripetal", "chordal"];

/// The path of the dict `obj` (named `name` in errors, e.g. `path` or `world["path"]["path"]`).
pub(crate) fn owned_path(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<OwnedPath<f64>> {
    let dict = obj
        .cast::<PyDict>()
        .map_err(|_| config_error(format!("{name} must be a dict with a \"kind\" (segment, arc, circle, rounded, spline), got {}", describe(obj))))?;
    let kind_obj = dict.get_item("kind")?.ok_or_else(|| config_error(format!("{name}: missing key \"kind\"")))?;
    let kinds: [&'static str; 5] = KINDS.map(|(k, _)| k);
    let kind = choice(&kind_obj, &format!("{name}[\"kind\"]"), &kinds)?;
    let allowed = KINDS.iter().find(|(k, _)| *k == kind).map_or(&[][..], |(_, keys)| *keys);
    let map = fields(obj, name, allowed)?;
    let key = |k: &str| format!("{name}[{k:?}]");
    let point = |k: &str| -> PyResult<Vector2<f64>> { finite_point(required(&map, name, k)?, &key(k)) };
    let scalar = |k: &str, default: Option<f64>| -> PyResult<f64> {
        let x = match (map.get(k), default) {
            (Some(v), _) => number(v, &key(k))?,
            (None, Some(d)) => d,
            (None, None) => return Err(config_error(format!("{name}: missing key {k:?}"))),
        };
        if !x.is_finite() {
            return Err(config_error(format!("{} must be finite, got {x}", key(k))));
        }
        Ok(x)
    };
    let radius = |k: &str| -> PyResult<f64> {
        let r = scalar(k, None)?;
        if r > 0.0 {
            Ok(r)
        } else {
            Err(config_error(format!("{} must be > 0, got {r}", key(k))))
        }
    };
    let clockwise = || -> PyResult<bool> {
        match map.get("clockwise") {
            None => Ok(false),
            Some(v) => v
                .cast::<PyBool>()
                .map(|b| b.is_true())
                .map_err(|_| config_error(format!("{} must be True or False, got {}", key("clockwise"), describe(v)))),
        }
    };
    let points: Vec<Vector2<f64>>;
    let spec = match kind {
        "segment" => PathSpec::Segment { start_m: point("start_m")?, end_m: point("end_m")? },
        "arc" => PathSpec::Arc {
            centre_m: point("centre_m")?,
            radius_m: radius("radius_m")?,
            start_angle_rad: scalar("start_angle_rad", Some(0.0))?,
            sweep_rad: scalar("sweep_rad", None)?,
            clockwise: clockwise()?,
        },
        "circle" => PathSpec::Circle {
            centre_m: point("centre_m")?,
            radius_m: radius("radius_m")?,
            start_angle_rad: scalar("start_angle_rad", Some(0.0))?,
            clockwise: clockwise()?,
        },
        "rounded" => {
            points = point_list(required(&map, name, "points_m")?, &key("points_m"))?;
            PathSpec::Rounded { points_m: &points, turn_radius_m: radius("turn_radius_m")? }
        }
        _ => {
            points = point_list(required(&map, name, "points_m")?, &key("points_m"))?;
            let kind = match map.get("catmull_rom") {
                None => CatmullRom::Centripetal,
                Some(v) => match choice(v, &key("catmull_rom"), &CATMULL_ROM)? {
                    "uniform" => CatmullRom::Uniform,
                    "chordal" => CatmullRom::Chordal,
                    _ => CatmullRom::Centripetal,
                },
            };
            PathSpec::Spline { points_m: &points, kind }
        }
    };
    OwnedPath::new(spec).map_err(to_pyerr)
}

/// `[x, y]`, both finite.
fn finite_point(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector2<f64>> {
    let p = vector2(obj, name)?;
    match [p.x, p.y].iter().position(|x| !x.is_finite()) {
        Some(i) => Err(config_error(format!("{name}[{i}] must be finite, got {}", p[i]))),
        None => Ok(p),
    }
}

/// A sequence of at most [`MAX_PATH_POINTS`] finite `[x, y]`.
fn point_list(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vec<Vector2<f64>>> {
    let not_points = || config_error(format!("{name} must be a sequence of [x, y], got {}", describe(obj)));
    if obj.is_instance_of::<PyString>() {
        return Err(not_points());
    }
    let items: Vec<Bound<'_, PyAny>> = obj.try_iter().map_err(|_| not_points())?.collect::<PyResult<_>>()?;
    if items.len() > MAX_PATH_POINTS {
        return Err(config_error(format!("{name} must have at most {MAX_PATH_POINTS} points, got {}", items.len())));
    }
    items.iter().enumerate().map(|(i, p)| finite_point(p, &format!("{name}[{i}]"))).collect()
}

/// The dict of a path, as [`owned_path`] takes it (every key filled in): what a `World` gives
/// back and pickles.
pub(crate) fn path_dict<'py>(py: Python<'py>, path: &OwnedPath<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let xy = |p: &Vector2<f64>| vec![p.x, p.y];
    let list = |points: &[Vector2<f64>]| -> PyResult<Bound<'py, PyList>> { PyList::new(py, points.iter().map(xy)) };
    match path.spec() {
        PathSpec::Segment { start_m, end_m } => {
            d.set_item("kind", "segment")?;
            d.set_item("start_m", xy(&start_m))?;
            d.set_item("end_m", xy(&end_m))?;
        }
        PathSpec::Arc { centre_m, radius_m, start_angle_rad, sweep_rad, clockwise } => {
            d.set_item("kind", "arc")?;
            d.set_item("centre_m", xy(&centre_m))?;
            d.set_item("radius_m", radius_m)?;
            d.set_item("start_angle_rad", start_angle_rad)?;
            d.set_item("sweep_rad", sweep_rad)?;
            d.set_item("clockwise", clockwise)?;
        }
        PathSpec::Circle { centre_m, radius_m, start_angle_rad, clockwise } => {
            d.set_item("kind", "circle")?;
            d.set_item("centre_m", xy(&centre_m))?;
            d.set_item("radius_m", radius_m)?;
            d.set_item("start_angle_rad", start_angle_rad)?;
            d.set_item("clockwise", clockwise)?;
        }
        PathSpec::Rounded { points_m, turn_radius_m } => {
            d.set_item("kind", "rounded")?;
            d.set_item("points_m", list(points_m)?)?;
            d.set_item("turn_radius_m", turn_radius_m)?;
        }
        PathSpec::Spline { points_m, kind } => {
            d.set_item("kind", "spline")?;
            d.set_item("points_m", list(points_m)?)?;
            let name = match kind {
                CatmullRom::Uniform => "uniform",
                CatmullRom::Centripetal => "centripetal",
                CatmullRom::Chordal => "chordal",
            };
            d.set_item("catmull_rom", name)?;
        }
    }
    Ok(d)
}

/// The projection of each point `(x_m[i], y_m[i])` (NED, m) of a run on the curved `path` (a
/// path dict): ``{"s_m": arc length, "cross_track_m": signed distance to starboard}``, new
/// arrays. The points are taken in order, each searched near the previous projection (within
/// `window_m` of it, m) and over the whole path where that does not converge (the first point,
/// a jump): the projection a path-following controller makes (handpos_core::curve), for a
/// vessel's track measured against a curve.
#[pyfunction]
#[pyo3(signature = (path, x_m, y_m, *, window_m = 20.0))]
pub(crate) fn path_projection<'py>(
    py: Python<'py>,
    path: &Bound<'py, PyAny>,
    x_m: numpy::PyReadonlyArray1<'py, f64>,
    y_m: numpy::PyReadonlyArray1<'py, f64>,
    window_m: f64,
) -> PyResult<Bound<'py, PyDict>> {
    use handpos_core::CurvePath;
    use numpy::IntoPyArray;
    let curve = CurvePath::new(owned_path(path, "path")?, 1.0, 0.0, 0.0).map_err(to_pyerr)?;
    let (x, y) = (x_m.as_slice()?, y_m.as_slice()?);
    if x.len() != y.len() {
        return Err(config_error(format!("x_m and y_m must have the same length, got {} and {}", x.len(), y.len())));
    }
    if !(window_m > 0.0 && window_m.is_finite()) {
        return Err(config_error(format!("window_m must be a finite number > 0, got {window_m}")));
    }
    let mut s = Vec::with_capacity(x.len());
    let mut cross = Vec::with_capacity(x.len());
    let mut hint: Option<f64> = None;
    for (i, (&xi, &yi)) in x.iter().zip(y).enumerate() {
        let p = Vector2::new(xi, yi);
        if !(xi.is_finite() && yi.is_finite()) {
            return Err(config_error(format!("point {i} of the run is not finite: ({xi}, {yi})")));
        }
        let projection = match hint {
            None => curve.project_globally(&p, 0.0),
            Some(h) => curve.project(&p, h, window_m),
        };
        hint = Some(projection.point.s_m);
        s.push(projection.point.s_m);
        cross.push(projection.cross_track_m);
    }
    let d = PyDict::new(py);
    d.set_item("s_m", s.into_pyarray(py))?;
    d.set_item("cross_track_m", cross.into_pyarray(py))?;
    Ok(d)
}

/// Points along the curved `path` (a path dict), for drawing it: `count` (>= 2) points equally
/// spaced in arc length from its start to its end (one lap of a circle), ``{"s_m", "x_m",
/// "y_m"}`` (NED, m), new arrays.
#[pyfunction]
#[pyo3(signature = (path, count = 512))]
pub(crate) fn path_points<'py>(py: Python<'py>, path: &Bound<'py, PyAny>, count: usize) -> PyResult<Bound<'py, PyDict>> {
    use handpos_core::Path;
    use numpy::IntoPyArray;
    if count < 2 {
        return Err(config_error(format!("count must be at least 2, got {count}")));
    }
    let path = owned_path(path, "path")?;
    let length = path.length_m();
    let (mut s, mut x, mut y) = (Vec::with_capacity(count), Vec::with_capacity(count), Vec::with_capacity(count));
    for i in 0..count {
        let at = length * (i as f64) / ((count - 1) as f64);
        let p = path.point_at(at);
        s.push(at);
        x.push(p.position_m.x);
        y.push(p.position_m.y);
    }
    let d = PyDict::new(py);
    d.set_item("s_m", s.into_pyarray(py))?;
    d.set_item("x_m", x.into_pyarray(py))?;
    d.set_item("y_m", y.into_pyarray(py))?;
    Ok(d)
}
