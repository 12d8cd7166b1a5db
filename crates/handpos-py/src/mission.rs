//! What an autopilot written in Python needs beside `Controller` (issue 18, part 4): the
//! saturation feedback for the anti-windup, `Mission` (the core's `OwnedMission`, a waypoint
//! path flown leg by leg), and the navigation state at another point of the centre line.

use handpos_core::nalgebra::Vector2;
use handpos_core::{Mode, OwnedMission, Saturation, Side, Vessel, VesselState};
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert::{self, array2, choice, output_dict, vector2};
use crate::errors::to_pyerr;
use crate::{mode_from_name, mode_name, update_error, vessel_arg, PyController};

/// The sides an input can be at, as Python names them.
const SIDES: [&str; 3] = ["free", "upper", "lower"];

/// `"free"`, `"upper"` or `"lower"` for the input `name` (nothing else: not an int, not
/// another string), as the core's [`Side`].
pub(crate) fn side_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Side> {
    Ok(match choice(obj, name, &SIDES)? {
        "upper" => Side::Upper,
        "lower" => Side::Lower,
        _ => Side::Free,
    })
}

fn side_name(side: Side) -> &'static str {
    match side {
        Side::Upper => "upper",
        Side::Lower => "lower",
        _ => "free",
    }
}

/// `Saturation` from the `thrust=` and `rudder=` keywords.
pub(crate) fn saturation_arg(thrust: &Bound<'_, PyAny>, rudder: &Bound<'_, PyAny>) -> PyResult<Saturation> {
    Ok(Saturation { thrust: side_arg(thrust, "thrust")?, rudder: side_arg(rudder, "rudder")? })
}

/// `{"thrust": side, "rudder": side}`.
pub(crate) fn saturation_dict<'py>(py: Python<'py>, s: Saturation) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("thrust", side_name(s.thrust))?;
    d.set_item("rudder", side_name(s.rudder))?;
    Ok(d)
}

/// The paper's controller flying a waypoint path leg by leg (the core's ``Mission``).
///
/// ``Mission(vessel, waypoints, hand_distance_m, kp, kv, ki, mode="tracking")``: ``waypoints``
/// is the dict ``World`` takes, ``{"points_m": [[x, y], ...] (m, 2 to 64), "speeds_m_s": u or
/// [u per leg] (m/s), "t0_s": s (default 0), "switch_distance_m": m (default 0, path following
/// only)}``; the rest as for ``Controller``. The leg changes by time in tracking (the
/// reference point moves along the legs at their speeds from ``t0_s``), by the hand position
/// crossing the line across the leg ``switch_distance_m`` before its end waypoint in path
/// following; the integral states carry the current estimate over (eq. 23 corrected).
///
/// ``update(t_s, state)`` returns what ``Controller.update`` returns, with ``"leg"``, the
/// active leg, and ``"complete"``, ``is_complete()`` after it. ``set_saturation`` is the
/// anti-windup feedback, as for ``Controller``. Not picklable (yet).
#[pyclass(name = "Mission", module = "handpos._handpos")]
pub(crate) struct PyMission(OwnedMission<f64>);

#[pymethods]
impl PyMission {
    #[new]
    #[pyo3(signature = (vessel, waypoints, hand_distance_m, kp, kv, ki, mode = "tracking", *,
                        steerage_speed_m_s = None, approach_speed_m_s = None, wait_distance_m = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = vessel_arg)] vessel: Vessel<f64>,
        waypoints: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = convert::hand_distance_m)] hand_distance_m: f64,
        kp: &Bound<'_, PyAny>,
        kv: &Bound<'_, PyAny>,
        ki: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = convert::mode)] mode: &str,
        steerage_speed_m_s: Option<&Bound<'_, PyAny>>,
        approach_speed_m_s: Option<&Bound<'_, PyAny>>,
        wait_distance_m: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mode: Mode = mode_from_name(mode)?;
        let path = crate::world::waypoint_path(waypoints)?;
        let gains = crate::gains_arg(kp, kv, ki)?;
        // The closing speed defaults to the first leg's speed, as a Controller's to its line's.
        let first_speed_m_s = path.waypoints().leg_line(0).map_err(to_pyerr)?.speed_m_s();
        let approach = crate::approach_arg(first_speed_m_s, steerage_speed_m_s, approach_speed_m_s, wait_distance_m)?;
        let mut mission = OwnedMission::new(&vessel, path, hand_distance_m, gains, mode).map_err(to_pyerr)?;
        mission.set_approach(approach);
        Ok(Self(mission))
    }

    /// One sample at time ``t_s`` (s) and ``state = [x m, y m, psi rad, u_r m/s, v_r m/s,
    /// r rad/s]`` (the pivot point's; see ``pivot_state_from_point``): moves to the leg that
    /// is active now, then ``Controller.update``. Returns its dict with ``"leg"`` (the active
    /// leg) and ``"complete"`` (``is_complete()``). Fails, unchanged, for a time earlier than
    /// the previous update or a non-finite input.
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        #[pyo3(from_py_with = convert::t_s)] t_s: f64,
        state: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let s = convert::state(state, "state")?;
        let (out, leg) = self.0.update(t_s, &s).map_err(|e| update_error(e, t_s, &s))?;
        let d = output_dict(py, &out)?;
        d.set_item("leg", leg)?;
        d.set_item("complete", self.0.is_complete())?;
        Ok(d)
    }

    /// Whether the path has been flown to its end (latched): in tracking, an update came at or
    /// after the time the reference reaches the last waypoint; in path following, the hand
    /// position reached the last leg's finish line (``switch_distance_m`` before the last
    /// waypoint, along the leg).
    fn is_complete(&self) -> bool {
        self.0.is_complete()
    }

    /// Anti-windup: which input was held at which limit since the last update, each
    /// ``"free"``, ``"upper"`` or ``"lower"``; kept across leg changes until set again. See
    /// ``Controller.set_saturation``.
    #[pyo3(signature = (*, thrust, rudder))]
    fn set_saturation(&mut self, thrust: &Bound<'_, PyAny>, rudder: &Bound<'_, PyAny>) -> PyResult<()> {
        self.0.set_saturation(saturation_arg(thrust, rudder)?);
        Ok(())
    }

    /// The saturation last set: ``{"thrust": side, "rudder": side}``.
    #[getter]
    fn saturation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        saturation_dict(py, self.0.saturation())
    }

    /// The index of the active leg (0 first).
    #[getter]
    fn leg(&self) -> usize {
        self.0.leg()
    }

    /// The number of legs (waypoints minus 1).
    #[getter]
    fn leg_count(&self) -> usize {
        self.0.path().waypoints().leg_count()
    }

    /// "tracking" or "path_following".
    #[getter]
    fn mode(&self) -> &'static str {
        mode_name(self.0.controller().mode())
    }

    /// A copy of the mission's controller, whose line is the active leg.
    #[getter]
    fn controller(&self) -> PyController {
        PyController(self.0.controller().clone())
    }

    /// The current estimate (NED, m/s); NaN in path following.
    #[getter]
    fn current_estimate_m_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array2(py, &self.0.current_estimate_m_s().unwrap_or(Vector2::new(f64::NAN, f64::NAN)))
    }

    /// A bumpless start from a known current (NED, m/s): ``Controller.set_current_estimate_m_s``.
    fn set_current_estimate_m_s(&mut self, current_m_s: &Bound<'_, PyAny>) -> PyResult<()> {
        self.0.set_current_estimate_m_s(vector2(current_m_s, "current_m_s")?).map_err(to_pyerr)
    }

    /// The longest interval between updates that is integrated (s, > 0; default 1 s).
    #[getter]
    fn get_max_gap_s(&self) -> f64 {
        self.0.controller().max_gap_s()
    }

    #[setter]
    fn set_max_gap_s(&mut self, #[pyo3(from_py_with = convert::max_gap_s)] max_gap_s: f64) -> PyResult<()> {
        self.0.set_max_gap_s(max_gap_s).map_err(to_pyerr)
    }

    fn __repr__(&self) -> String {
        format!(
            "Mission(mode='{}', legs={}, leg={}, complete={})",
            mode_name(self.0.controller().mode()),
            self.0.path().waypoints().leg_count(),
            self.0.leg(),
            if self.0.is_complete() { "True" } else { "False" }
        )
    }
}

/// The state ``[x, y, psi, u, v, r]`` of the centre-line point ``offset_m`` ahead of the
/// pivot point (m; negative behind it) from the pivot point's state: ``p_A = p_P + d (cos psi,
/// sin psi)``, ``v_A = v_P + d r`` (sway), surge, yaw rate and heading unchanged, with
/// ``d = offset_m`` (planar rigid-body kinematics; the same for velocities relative to the
/// water and over the ground). ``Vessel.offset_from_pivot_m(x_m)`` gives ``offset_m`` for a
/// point ``x_m`` ahead of the vessel's model origin (its centre of gravity, say).
#[pyfunction]
pub(crate) fn point_state_from_pivot<'py>(
    py: Python<'py>,
    state: &Bound<'_, PyAny>,
    offset_m: &Bound<'_, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let s = convert::state(state, "state")?;
    finite_state(py, s.at_point(offset_arg(offset_m)?))
}

/// The pivot point's state (what ``Controller`` and ``Mission`` take) from the state
/// ``[x, y, psi, u, v, r]`` a navigation system reports at the centre-line point ``offset_m``
/// ahead of the pivot (m; an antenna, an IMU, the centre of gravity): ``p_P = p_A + (x_P -
/// x_A) (cos psi, sin psi)``, ``v_P = v_A + (x_P - x_A) r``, surge, yaw rate and heading
/// unchanged; the inverse of ``point_state_from_pivot``.
#[pyfunction]
pub(crate) fn pivot_state_from_point<'py>(
    py: Python<'py>,
    state: &Bound<'_, PyAny>,
    offset_m: &Bound<'_, PyAny>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let s = convert::state(state, "state")?;
    finite_state(py, VesselState::pivot_from_point(&s, offset_arg(offset_m)?))
}

/// A finite offset (m), named `offset_m` when refused.
fn offset_arg(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    let d = convert::number(obj, "offset_m")?;
    if !d.is_finite() {
        return Err(crate::errors::config_error(format!("offset_m must be a finite number, got {d:?}")));
    }
    Ok(d)
}

/// The state as an array, refused by name (not `NaN`s passed on) if it is not finite.
fn finite_state<'py>(py: Python<'py>, s: VesselState<f64>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    s.check_finite("point state").map_err(to_pyerr)?;
    Ok(s.to_vector().as_slice().to_vec().into_pyarray(py))
}
