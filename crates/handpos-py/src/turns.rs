//! The turn and curvature conditions of a curved path (the core's `check_turns`): one dict per
//! condition and piece of the path, the keys of a condition (`Controller.check`'s) with the
//! piece's.

use handpos_core::nalgebra::Vector2;
use handpos_core::{check_turns, min_turn_radius_m, smallest_turn_radius_m, turn_condition_count, Mode, OwnedPath, PieceKind, TurnCheck, TurnCondition};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert::{self, finite_floats, number};
use crate::errors::to_pyerr;
use crate::path::owned_path;

fn piece_kind(kind: PieceKind) -> &'static str {
    match kind {
        PieceKind::Straight => "straight",
        PieceKind::Arc => "arc",
        PieceKind::Corner { .. } => "corner",
        PieceKind::Spline { .. } => "spline",
    }
}

/// The conditions of flying ``path`` (a path dict, as ``World``'s ``"path"`` takes it) with
/// ``vessel``'s model at ``speed_m_s`` with the hand ``hand_distance_m`` ahead of the pivot
/// point, per piece of the path (its straights, arcs, rounded corners or spline pieces):
///
/// - ``"turn_yaw_rate"``: the yaw rate ``u_d |kappa|`` the piece needs at its smallest radius
///   against 80 % of the steady turn the rudder holds at its limit (``rudder_limits_rad``,
///   ``[min, max]``; ``None``: ideal actuators, and it holds);
/// - ``"turn_thrust"``: the thrust that holds the surge on the turn (the turn's sway and yaw
///   load the surge row) against ``thrust_limits_n`` (``[min, max]``, N), 20 % of the range
///   held back; ``None``: it holds;
/// - ``"turn_hand_distance"``: the radius against ``|l - x_c|``, ``x_c`` the point abeam of
///   the turn's centre: a steady turn going forward exists only beyond it;
/// - ``"turn_zero_dynamics"``: the largest real part of the eigenvalues of the heading left
///   free when ``h`` is held on the turn (still water), which must be negative;
/// - ``"curvature_tube"`` (``mode="path_following"`` with ``start_position_m``, the hand
///   position at the start): the start's distance from the path against the radius of the
///   piece it projects on (the projection is unique only inside that tube).
///
/// Each a dict ``{"name", "piece", "piece_kind", "s_start_m", "length_m", "value", "bound",
/// "relation", "holds", "description", "equation"}``, in order along the path.
#[pyfunction]
#[pyo3(signature = (vessel, path, speed_m_s, hand_distance_m, *, rudder_limits_rad = None, thrust_limits_n = None, start_position_m = None, mode = "tracking"))]
#[allow(clippy::too_many_arguments)] // the Python signature's
pub(crate) fn turn_conditions<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = crate::vessel_arg)] vessel: handpos_core::Vessel<f64>,
    path: &Bound<'_, PyAny>,
    #[pyo3(from_py_with = convert::speed_m_s)] speed_m_s: f64,
    #[pyo3(from_py_with = convert::hand_distance_m)] hand_distance_m: f64,
    rudder_limits_rad: Option<&Bound<'_, PyAny>>,
    thrust_limits_n: Option<&Bound<'_, PyAny>>,
    start_position_m: Option<&Bound<'_, PyAny>>,
    #[pyo3(from_py_with = convert::mode)] mode: &str,
) -> PyResult<Bound<'py, PyList>> {
    let path: OwnedPath<f64> = owned_path(path, "path")?;
    let rudder_rad = rudder_limits_rad.filter(|r| !r.is_none()).map(|r| finite_floats::<2>(r, "rudder_limits_rad")).transpose()?;
    let thrust_n = thrust_limits_n.filter(|t| !t.is_none()).map(|t| finite_floats::<2>(t, "thrust_limits_n")).transpose()?;
    let start_m = start_position_m
        .filter(|s| !s.is_none())
        .map(|s| finite_floats::<2>(s, "start_position_m").map(Vector2::from))
        .transpose()?;
    let mode = if mode == "path_following" { Mode::PathFollowing } else { Mode::Tracking };
    let check = TurnCheck { speed_m_s, hand_distance_m, rudder_rad, thrust_n, mode, start_m };
    let mut out = vec![TurnCondition::default(); turn_condition_count(&path, &check)];
    let n = check_turns(vessel.coefficients(), &path, &check, &mut out).map_err(to_pyerr)?;
    let list = PyList::empty(py);
    for t in &out[..n] {
        let d: Bound<'py, PyDict> = crate::condition_dict(py, &t.condition)?;
        d.set_item("piece", t.piece_index)?;
        d.set_item("piece_kind", piece_kind(t.piece.kind))?;
        d.set_item("s_start_m", t.piece.s_start_m)?;
        d.set_item("length_m", t.piece.length_m)?;
        list.append(d)?;
    }
    Ok(list)
}

/// The smallest radius (m) of a turn that ``turn_conditions``' ``"turn_yaw_rate"`` passes at
/// ``speed_m_s`` with the rudder limited to ``rudder_limit_rad`` (its magnitude on the side the
/// turn needs): the steady turn at full rudder, 20 % held back, for a hand distance small
/// against the radius. A rounded corner's ``turn_radius_m`` below it asks for more than the
/// rudder gives.
#[pyfunction(name = "min_turn_radius_m")]
#[pyo3(signature = (vessel, speed_m_s, rudder_limit_rad))]
pub(crate) fn min_turn_radius_m_py(
    #[pyo3(from_py_with = crate::vessel_arg)] vessel: handpos_core::Vessel<f64>,
    #[pyo3(from_py_with = convert::speed_m_s)] speed_m_s: f64,
    rudder_limit_rad: &Bound<'_, PyAny>,
) -> PyResult<f64> {
    let limit = number(rudder_limit_rad, "rudder_limit_rad")?;
    min_turn_radius_m(vessel.coefficients(), speed_m_s, limit).map_err(to_pyerr)
}

/// The smallest radius (m) of a turn, either way, for which every per-piece condition of
/// ``turn_conditions`` holds (the yaw rate, the thrust, the hand distance and the zero
/// dynamics), with the same arguments: what a rounded corner's ``turn_radius_m`` or a circle's
/// radius must exceed. ``None`` if no radius up to ``1000 max(l, 1 m)`` passes.
#[pyfunction(name = "smallest_turn_radius_m")]
#[pyo3(signature = (vessel, speed_m_s, hand_distance_m, *, rudder_limits_rad = None, thrust_limits_n = None))]
pub(crate) fn smallest_turn_radius_m_py(
    #[pyo3(from_py_with = crate::vessel_arg)] vessel: handpos_core::Vessel<f64>,
    #[pyo3(from_py_with = convert::speed_m_s)] speed_m_s: f64,
    #[pyo3(from_py_with = convert::hand_distance_m)] hand_distance_m: f64,
    rudder_limits_rad: Option<&Bound<'_, PyAny>>,
    thrust_limits_n: Option<&Bound<'_, PyAny>>,
) -> PyResult<Option<f64>> {
    let rudder_rad = rudder_limits_rad.filter(|r| !r.is_none()).map(|r| finite_floats::<2>(r, "rudder_limits_rad")).transpose()?;
    let thrust_n = thrust_limits_n.filter(|t| !t.is_none()).map(|t| finite_floats::<2>(t, "thrust_limits_n")).transpose()?;
    let check = TurnCheck { speed_m_s, hand_distance_m, rudder_rad, thrust_n, mode: Mode::Tracking, start_m: None };
    smallest_turn_radius_m(vessel.coefficients(), &check).map_err(to_pyerr)
}
