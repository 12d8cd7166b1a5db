//! Python bindings of handpos-core: `handpos._handpos`.
//!
//! `#[pyclass]` cannot be generic, so each class is a concrete newtype over the f64 core type.
//! Inputs are checked here for shape and type, and by the core for their domain; every
//! failure is an exception of the `HandposError` hierarchy (see `errors.rs`), never a panic.

// A panic would surface in Python as PanicException; errors go through `to_pyerr` instead.
#![deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod batch;
mod convert;
mod csv;
mod errors;
mod ilos;
mod mission;
mod path;
mod record;
mod saved;
mod turns;
mod world;

use handpos_core::nalgebra::Vector2;
use handpos_core::verdict::{ConvergenceCriterion, ConvergenceMonitor, Verdict};
use handpos_core::{
    check_conditions, steady_input_conditions, ActuatorLimits, Actuators, Approach, Autopilot, Plant, ConditionReport, Controller, Envelope, Frame, Gains, Line, Mode,
    Sampling, Simulator, Vessel,
};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple, PyType};
use std::time::{Duration, Instant};

use convert::{array2, describe, finite_floats, matrix3, matrix3x2, matrix_to_numpy, output_dict, vector2};
use errors::{config_error, to_pyerr, ConfigError, DivergenceError, HandposError, ModelError, SimulatorBusyError};
use record::{Recorder, RUN_KEYS};

/// 3-DOF surge-sway-yaw model (paper eq. 1-3), stored at its pivot point (Assumption 5).
///
/// ``Vessel(mass, damping, actuation, frame="centre")``: M (added mass included, kg, kg m,
/// kg m^2), D (eq. 2, positive diagonal) and B (3x2, columns thrust [N] and rudder [rad]) about
/// an origin on the centre line (``frame="centre"``, moved to the pivot point) or already at
/// the pivot point (``frame="pivot"``). Immutable. Pickles and copies exactly (matrices,
/// coefficients and pivot offset equal bit for bit).
#[pyclass(name = "Vessel", module = "handpos._handpos", frozen)]
#[derive(Clone)]
struct PyVessel(Vessel<f64>);

#[pymethods]
impl PyVessel {
    #[new]
    #[pyo3(signature = (mass, damping, actuation, frame = "centre"))]
    fn new(
        mass: &Bound<'_, PyAny>,
        damping: &Bound<'_, PyAny>,
        actuation: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = convert::frame)] frame: &str,
    ) -> PyResult<Self> {
        let frame = match frame {
            "centre" => Frame::Centre,
            "pivot" => Frame::Pivot,
            other => return Err(config_error(format!("frame must be 'centre' or 'pivot', got {other:?}"))),
        };
        let m = matrix3(mass, "mass")?;
        let d = matrix3(damping, "damping")?;
        let b = matrix3x2(actuation, "actuation")?;
        Vessel::from_matrices(m, d, b, frame).map(Self).map_err(to_pyerr)
    }

    /// The LAUV of the paper's case study (Sec. VII), moved to its pivot point, 0.154 m ahead
    /// of its centre.
    #[staticmethod]
    fn lauv() -> PyResult<Self> {
        Vessel::lauv().map(Self).map_err(to_pyerr)
    }

    /// The same vessel with M times ``mass_scale`` and D times ``damping_scale`` (a plant
    /// that differs from the model; the pivot point does not move).
    fn scaled(
        &self,
        #[pyo3(from_py_with = convert::mass_scale)] mass_scale: f64,
        #[pyo3(from_py_with = convert::damping_scale)] damping_scale: f64,
    ) -> PyResult<Self> {
        self.0.scaled(mass_scale, damping_scale).map(Self).map_err(to_pyerr)
    }

    /// A vessel from its pivot-point matrices and pivot offset, as `__reduce__` saves them
    /// (for unpickling: exact, where ``Vessel(..., frame="pivot")`` would move the model again
    /// by the rounding residual of its pivot point and forget the offset).
    #[classmethod]
    fn _from_pivot_model(
        _cls: &Bound<'_, PyType>,
        mass: &Bound<'_, PyAny>,
        damping: &Bound<'_, PyAny>,
        actuation: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = convert::pivot_offset_m)] pivot_offset_m: f64,
    ) -> PyResult<Self> {
        let m = matrix3(mass, "mass")?;
        let d = matrix3(damping, "damping")?;
        let b = matrix3x2(actuation, "actuation")?;
        Vessel::from_pivot_model(m, d, b, pivot_offset_m).map(Self).map_err(to_pyerr)
    }

    /// Pickling and ``copy.deepcopy``: the pivot-point matrices and the pivot offset, restored
    /// bit for bit by ``Vessel._from_pivot_model``.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.get_type::<Self>().getattr("_from_pivot_model")?;
        let args = (
            convert::matrix_rows_of(self.0.mass()),
            convert::matrix_rows_of(self.0.damping()),
            convert::matrix_rows_of(self.0.actuation()),
            self.0.pivot_offset_m(),
        )
            .into_pyobject(py)?;
        Ok((restore, args))
    }

    /// How far the pivot point lies ahead of the origin the matrices were given about (m):
    /// the point of Assumption 5 where the rudder makes no sway acceleration.
    #[getter]
    fn pivot_offset_m(&self) -> f64 {
        self.0.pivot_offset_m()
    }

    /// How far the point ``x_m`` ahead of the model's origin (m; the centre of gravity for
    /// ``Vessel.lauv()``) lies ahead of the pivot point: ``x_m - pivot_offset_m``, the
    /// ``offset_m`` of ``pivot_state_from_point`` and ``point_state_from_pivot``.
    fn offset_from_pivot_m(&self, #[pyo3(from_py_with = convert::x_m)] x_m: f64) -> PyResult<f64> {
        if !x_m.is_finite() {
            return Err(config_error(format!("x_m must be a finite number, got {x_m:?}")));
        }
        Ok(self.0.offset_from_pivot_m(x_m))
    }

    /// M at the pivot point (3x3); the zeros of eq. (2) are exact (entries given below 1e-12
    /// of their neighbours are stored as 0).
    #[getter]
    fn mass<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_to_numpy(py, self.0.mass())
    }

    /// D at the pivot point (3x3), with the zeros of eq. (2) exact as in `mass`.
    #[getter]
    fn damping<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_to_numpy(py, self.0.damping())
    }

    /// B at the pivot point (3x2, columns thrust and rudder), its off-pattern entries exactly 0.
    #[getter]
    fn actuation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        matrix_to_numpy(py, self.0.actuation())
    }

    /// The scalar coefficients of eq. (3) and Appendix I at the pivot point: the entries m_ij,
    /// d_ij, b_ij, ``det = m22 m33 - m23^2`` (the printed eq. 40-41 drop the square), X1, X2
    /// (eq. 40), Y1, Y2 (eq. 41), and ``tau_u_per_thrust``, ``tau_r_per_rudder``.
    #[getter]
    fn coefficients<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let k = self.0.coefficients();
        let d = PyDict::new(py);
        for (name, value) in [
            ("X1", k.x1),
            ("X2", k.x2),
            ("Y1", k.y1),
            ("Y2", k.y2),
            ("det", k.det),
            ("m11", k.m11),
            ("m22", k.m22),
            ("m23", k.m23),
            ("m33", k.m33),
            ("d11", k.d11),
            ("d22", k.d22),
            ("d23", k.d23),
            ("d32", k.d32),
            ("d33", k.d33),
            ("b11", k.b11),
            ("b22", k.b22),
            ("b32", k.b32),
            ("tau_u_per_thrust", k.tau_u_per_thrust),
            ("tau_r_per_rudder", k.tau_r_per_rudder),
        ] {
            d.set_item(name, value)?;
        }
        Ok(d)
    }

    /// The model inputs ``[tau_u, tau_r]`` of eq. (3) from physical inputs
    /// ``f = [thrust N, rudder rad]``.
    fn tau_from_f<'py>(&self, py: Python<'py>, f: &Bound<'_, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(array2(py, &self.0.tau_from_f(&finite_floats::<2>(f, "f")?.into())))
    }

    /// The physical inputs ``f = [thrust N, rudder rad]`` that make ``tau = [tau_u, tau_r]``
    /// (eq. 3).
    fn f_from_tau<'py>(&self, py: Python<'py>, tau: &Bound<'_, PyAny>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(array2(py, &self.0.f_from_tau(&finite_floats::<2>(tau, "tau")?.into())))
    }

    /// Right-hand side of eq. (1) for ``state = [x m, y m, psi rad, u_r m/s, v_r m/s, r rad/s]``
    /// (pivot point, NED; velocities relative to the water), physical inputs
    /// ``f = [thrust N, rudder rad]`` and a constant current ``current_m_s`` (NED, m/s).
    fn derivative<'py>(
        &self,
        py: Python<'py>,
        state: &Bound<'_, PyAny>,
        f: &Bound<'_, PyAny>,
        current_m_s: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let y = finite_floats::<6>(state, "state")?;
        let f = finite_floats::<2>(f, "f")?;
        let current = finite_floats::<2>(current_m_s, "current_m_s")?;
        let d = self.0.derivative(&y.into(), &f.into(), &current.into());
        Ok(d.as_slice().to_vec().into_pyarray(py))
    }

    /// The pivot offset (m) and X1, X2, Y1, Y2 of eq. (40)-(41).
    fn __repr__(&self) -> String {
        let k = self.0.coefficients();
        format!(
            "Vessel(pivot_offset_m={:.4}, X1={:.4}, X2={:.4}, Y1={:.4}, Y2={:.4})",
            self.0.pivot_offset_m(),
            k.x1,
            k.x2,
            k.y1,
            k.y2
        )
    }
}

/// Straight reference: `start_m + speed_m_s * (t - t0_s) * (cos course, sin course)`.
///
/// ``Line(start_m=(0, 0), course_rad=0.0, speed_m_s=1.0, t0_s=0.0, *, course_deg=None)``:
/// start (NED, m), course chi (rad from north, clockwise; or ``course_deg`` in degrees, as
/// scenario files give it, but not both), speed u_d (m/s, > 0) and the time t0_s (s, the
/// controller's clock) at which the reference point is at the start. Immutable; pickles and
/// copies exactly.
#[pyclass(name = "Line", module = "handpos._handpos", frozen)]
#[derive(Clone)]
struct PyLine(Line<f64>);

#[pymethods]
impl PyLine {
    #[new]
    #[pyo3(signature = (start_m = None, course_rad = None, speed_m_s = 1.0, t0_s = 0.0, *, course_deg = None))]
    fn new(
        start_m: Option<&Bound<'_, PyAny>>,
        course_rad: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = convert::speed_m_s)] speed_m_s: f64,
        #[pyo3(from_py_with = convert::t0_s)] t0_s: f64,
        course_deg: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let course_rad = match (course_rad, course_deg) {
            (Some(rad), Some(deg)) => {
                return Err(config_error(format!(
                    "give course_rad or course_deg, not both: got course_rad = {} and course_deg = {}",
                    describe(rad),
                    describe(deg)
                )));
            }
            (Some(rad), None) => convert::course_rad(rad)?,
            // The same product as Python's math.radians.
            (None, Some(deg)) => convert::course_deg(deg)?.to_radians(),
            (None, None) => 0.0,
        };
        let start = match start_m {
            Some(s) => vector2(s, "start_m")?,
            None => Vector2::zeros(),
        };
        Line::new(start, course_rad, speed_m_s).and_then(|l| l.with_time_origin(t0_s)).map(Self).map_err(to_pyerr)
    }

    /// The time at which the reference point is at `start_m` (s, the controller's clock).
    #[getter]
    fn t0_s(&self) -> f64 {
        self.0.t0_s()
    }

    /// The start point, where the reference point is at ``t0_s`` (NED, m).
    #[getter]
    fn start_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array2(py, &self.0.start_m())
    }

    /// The course chi (rad, NED, clockwise from north).
    #[getter]
    fn course_rad(&self) -> f64 {
        self.0.course_rad()
    }

    /// The course chi in degrees (``math.degrees(course_rad)``).
    #[getter]
    fn course_deg(&self) -> f64 {
        self.0.course_rad().to_degrees()
    }

    /// The speed u_d of the reference point along the line (m/s; eq. 12: xi_3d = u_d).
    #[getter]
    fn speed_m_s(&self) -> f64 {
        self.0.speed_m_s()
    }

    /// Pickling and ``copy.deepcopy``: the constructor's arguments, which rebuild the line
    /// exactly.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let s = self.0.start_m();
        let args = ((s.x, s.y), self.0.course_rad(), self.0.speed_m_s(), self.0.t0_s()).into_pyobject(py)?;
        Ok((py.get_type::<Self>().into_any(), args))
    }

    /// The reference point p_d(t_s) = start_m + u_d (t_s - t0_s) (cos chi, sin chi) (NED, m;
    /// t_s in s).
    fn point<'py>(&self, py: Python<'py>, #[pyo3(from_py_with = convert::t_s)] t_s: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if !t_s.is_finite() {
            return Err(config_error(format!("t_s must be finite, got {t_s:?}")));
        }
        Ok(array2(py, &self.0.point(t_s)))
    }

    /// The constructor call that makes this line.
    fn __repr__(&self) -> String {
        let s = self.0.start_m();
        format!(
            "Line(start_m=({}, {}), course_rad={}, speed_m_s={}, t0_s={})",
            s.x,
            s.y,
            self.0.course_rad(),
            self.0.speed_m_s(),
            self.0.t0_s()
        )
    }
}

fn mode_name(mode: Mode) -> &'static str {
    match mode {
        Mode::Tracking => "tracking",
        Mode::PathFollowing => "path_following",
        _ => "unknown",
    }
}

fn mode_from_name(mode: &str) -> PyResult<Mode> {
    match mode {
        "tracking" => Ok(Mode::Tracking),
        "path_following" => Ok(Mode::PathFollowing),
        other => Err(config_error(format!("mode must be 'tracking' or 'path_following', got {other:?}"))),
    }
}

/// Feedback linearization (eq. 9) with the PID outer loop of eq. 12 or eq. 34.
///
/// ``Controller(vessel, line, hand_distance_m, kp, kv, ki, mode="tracking")``: the hand
/// distance l (m, > 0), gains per axis of the line frame ``[along, cross]`` (kp 1/s^2, kv 1/s,
/// ki 1/s^3, each > 0) and ``mode`` "tracking" (eq. 12, Theorem 1) or "path_following"
/// (eq. 34, Corollary 1).
///
/// What is copied: the controller keeps a copy of the vessel's coefficients (the model it
/// believes; the vessel object itself is not kept) and of the line. ``Simulator(...)`` takes a
/// copy of the controller, integral states included, and steps that copy: this object is not
/// changed by a run (``Simulator.controller`` returns a copy of the simulator's one).
///
/// Its state is the integral states, the time and integral rate of the last ``update`` (the
/// trapezoid continues from them) and ``max_gap_s``: pickling and ``copy.deepcopy`` keep all
/// of it, so that the next ``update`` of a copy equals the original's bit for bit.
#[pyclass(name = "Controller", module = "handpos._handpos")]
#[derive(Clone)]
struct PyController(Controller<f64>);

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (vessel, line, hand_distance_m, kp, kv, ki, mode = "tracking", *,
                        steerage_speed_m_s = None, approach_speed_m_s = None, wait_distance_m = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = vessel_arg)] vessel: Vessel<f64>,
        #[pyo3(from_py_with = line_arg)] line: Line<f64>,
        #[pyo3(from_py_with = convert::hand_distance_m)] hand_distance_m: f64,
        kp: &Bound<'_, PyAny>,
        kv: &Bound<'_, PyAny>,
        ki: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = convert::mode)] mode: &str,
        steerage_speed_m_s: Option<&Bound<'_, PyAny>>,
        approach_speed_m_s: Option<&Bound<'_, PyAny>>,
        wait_distance_m: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mode = mode_from_name(mode)?;
        let gains = gains_arg(kp, kv, ki)?;
        let approach = approach_arg(line.speed_m_s(), steerage_speed_m_s, approach_speed_m_s, wait_distance_m)?;
        let controller = Controller::new(&vessel, line, hand_distance_m, gains, mode).map_err(to_pyerr)?;
        Ok(Self(controller.with_approach(approach)))
    }

    /// The shaping of the outer loop for getting under way (``crate::approach`` of the core),
    /// as ``{"steerage_speed_m_s", "approach_speed_m_s", "wait_distance_m"}``, or None for the
    /// paper's law.
    #[getter]
    fn approach<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(a) = self.0.approach() else { return Ok(None) };
        let d = PyDict::new(py);
        d.set_item("steerage_speed_m_s", a.steerage_speed_m_s())?;
        d.set_item("approach_speed_m_s", a.approach_speed_m_s())?;
        d.set_item("wait_distance_m", a.wait_distance_m())?;
        Ok(Some(d))
    }

    /// How long a waiting reference has waited so far (s): how far behind the line's schedule
    /// the run is (0 without ``wait_distance_m``).
    #[getter]
    fn schedule_delay_s(&self) -> f64 {
        self.0.schedule_delay_s()
    }

    /// One sample of the sampled controller at time ``t_s`` (s, the line's clock) and
    /// ``state = [x m, y m, psi rad, u_r m/s, v_r m/s, r rad/s]``: integrates the position
    /// error since the last call (trapezoid rule; an interval over ``max_gap_s`` is held, not
    /// integrated, and reported as ``gap_s``), then evaluates eq. (6), the outer loop (12) or
    /// (34) and the linearization (9). Returns the ``ControlOutput`` dict: ``tau``, ``f``
    /// (thrust N, rudder rad), ``mu`` (m/s^2), errors (line frame), integral states (m s),
    /// the current estimate (eq. 23 corrected, NED m/s).
    fn update<'py>(
        &mut self,
        py: Python<'py>,
        #[pyo3(from_py_with = convert::t_s)] t_s: f64,
        state: &Bound<'_, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let s = convert::state(state, "state")?;
        let out = self.0.update(t_s, &s).map_err(|e| update_error(e, t_s, &s))?;
        output_dict(py, &out)
    }

    /// Back to the state after construction: zero integral states, no previous update.
    fn reset(&mut self) {
        self.0.reset();
    }

    /// Follows ``line`` from time ``t_s`` (s) on, keeping the NED current estimate: the
    /// integral states are rotated into the new line's frame (eq. 23 corrected; in path
    /// following only the cross-line part carries over).
    fn set_line(
        &mut self,
        #[pyo3(from_py_with = line_arg)] line: Line<f64>,
        #[pyo3(from_py_with = convert::t_s)] t_s: f64,
    ) -> PyResult<()> {
        self.0.set_line(line, t_s).map_err(to_pyerr)
    }

    /// Sets the integral states ``int (h - p_d) dt`` (line frame ``[along, cross]``, m s); the
    /// along-track one is 0 in path following (eq. 34a has no integral term).
    fn set_integral_m_s(&mut self, integral_m_s: &Bound<'_, PyAny>) -> PyResult<()> {
        self.0.set_integral_m_s(vector2(integral_m_s, "integral_m_s")?).map_err(to_pyerr)
    }

    /// A bumpless start from a known current (NED, m/s): sets the integral states to their
    /// steady-state values in it, ``int e_i = k_vi V_i / k_Ii`` (eq. 23 corrected).
    fn set_current_estimate_m_s(&mut self, current_m_s: &Bound<'_, PyAny>) -> PyResult<()> {
        self.0.set_current_estimate_m_s(vector2(current_m_s, "current_m_s")?).map_err(to_pyerr)
    }

    /// Anti-windup: tells the controller which applied input was held at which limit over the
    /// interval since the last update, each ``"free"``, ``"upper"`` or ``"lower"`` (what the
    /// actuators or their limits made of the last command); kept until set again. The next
    /// update drops an integral state's increment that would push a saturated input further
    /// past its limit (conditional integration); nothing changes while both are ``"free"``.
    #[pyo3(signature = (*, thrust, rudder))]
    fn set_saturation(&mut self, thrust: &Bound<'_, PyAny>, rudder: &Bound<'_, PyAny>) -> PyResult<()> {
        self.0.set_saturation(mission::saturation_arg(thrust, rudder)?);
        Ok(())
    }

    /// The saturation last set: ``{"thrust": side, "rudder": side}``.
    #[getter]
    fn saturation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        mission::saturation_dict(py, self.0.saturation())
    }

    /// The longest interval between updates that is integrated (s, > 0; default 1 s); a
    /// longer one holds the integral states.
    #[getter]
    fn get_max_gap_s(&self) -> f64 {
        self.0.max_gap_s()
    }

    #[setter]
    fn set_max_gap_s(&mut self, #[pyo3(from_py_with = convert::max_gap_s)] max_gap_s: f64) -> PyResult<()> {
        self.0.set_max_gap_s(max_gap_s).map_err(to_pyerr)
    }

    /// The integral states ``int (h - p_d) dt``, line frame ``[along, cross]`` (m s); the
    /// along-track one stays 0 in path following.
    #[getter]
    fn integral_m_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array2(py, &self.0.integral_m_s())
    }

    /// The current estimate from the integral states, ``V_i = k_Ii int e_i / k_vi`` (eq. 23
    /// corrected), NED (m/s); NaN in path following, which observes only the cross-line part.
    #[getter]
    fn current_estimate_m_s<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array2(py, &self.0.current_estimate_m_s().unwrap_or(Vector2::new(f64::NAN, f64::NAN)))
    }

    /// "tracking" (eq. 12) or "path_following" (eq. 34).
    #[getter]
    fn mode(&self) -> &'static str {
        mode_name(self.0.mode())
    }

    /// The hand distance l (m): h = p + l (cos psi, sin psi) (eq. 6).
    #[getter]
    fn hand_distance_m(&self) -> f64 {
        self.0.hand_distance_m()
    }

    /// Position gains ``[k_px, k_py]`` of eq. (12)/(34), line frame (1/s^2); a new array.
    #[getter]
    fn kp<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array2(py, &self.0.gains().kp)
    }

    /// Velocity gains ``[k_vx, k_vy]`` of eq. (12)/(34), line frame (1/s); a new array.
    #[getter]
    fn kv<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array2(py, &self.0.gains().kv)
    }

    /// Integral gains ``[k_Ix, k_Iy]`` of eq. (12)/(34), line frame (1/s^3); a new array.
    #[getter]
    fn ki<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        array2(py, &self.0.gains().ki)
    }

    /// The reference line (a copy; ``set_line`` changes it).
    #[getter]
    fn line(&self) -> PyLine {
        PyLine(*self.0.line())
    }

    /// Pickling and ``copy.deepcopy``: the constructor's arguments (a vessel rebuilt exactly
    /// from the controller's coefficients, which are all it keeps of its vessel) and the state
    /// for ``__setstate__``: ``max_gap_s``, the integral states and the last update.
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let c = &self.0;
        let g = c.gains();
        let vessel = Py::new(py, PyVessel(convert::believed_vessel(c.coefficients()).map_err(to_pyerr)?))?;
        let args = (
            vessel,
            PyLine(*c.line()),
            c.hand_distance_m(),
            (g.kp.x, g.kp.y),
            (g.kv.x, g.kv.y),
            (g.ki.x, g.ki.y),
            mode_name(c.mode()),
        )
            .into_pyobject(py)?;
        Ok((py.get_type::<Self>().into_any(), args, convert::controller_state(py, c)?))
    }

    /// Restores the state ``__reduce__`` saved (``max_gap_s``, ``integral_m_s`` and
    /// ``last_update``, the time and integral rate of the previous update or None).
    fn __setstate__(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        convert::restore_controller_state(&mut self.0, state)
    }

    /// The mode, l (m), the gains and the line (not the vessel: only its coefficients are kept).
    fn __repr__(&self) -> String {
        let c = &self.0;
        let g = c.gains();
        let line = PyLine(*c.line()).__repr__();
        format!(
            "Controller(mode='{}', hand_distance_m={:?}, kp=[{:?}, {:?}], kv=[{:?}, {:?}], ki=[{:?}, {:?}], line={line})",
            mode_name(c.mode()),
            c.hand_distance_m(),
            g.kp.x,
            g.kp.y,
            g.kv.x,
            g.kv.y,
            g.ki.x,
            g.ki.y
        )
    }

    /// The conditions of Theorem 1 / Corollary 1 in `current_m_s`; with `dt_s`, also those
    /// of the hold-sampled outer loop at that step; with `limits`, also the steady inputs
    /// against them (see [`SteadyInputs`]).
    #[pyo3(signature = (current_m_s, dt_s = None, *, limits = None, plant_vessel = None, quadratic_damping = None))]
    fn check<'py>(
        &self,
        py: Python<'py>,
        current_m_s: &Bound<'_, PyAny>,
        dt_s: Option<&Bound<'_, PyAny>>,
        limits: Option<&Bound<'_, PyAny>>,
        plant_vessel: Option<&Bound<'_, PyAny>>,
        quadratic_damping: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let steady = SteadyInputs::parse(self.0.coefficients(), limits, plant_vessel, quadratic_damping)?;
        let current = finite_floats::<2>(current_m_s, "current_m_s")?;
        let report = match dt_s {
            None => check_conditions(&self.0, current.into()),
            Some(dt) => sampled_report(&Autopilot::HandPosition(self.0.clone()), current.into(), convert::dt_s(dt)?),
        };
        steady.report_dict(py, &report.map_err(to_pyerr)?)
    }
}

/// The outer loop's gains from the `kp`, `kv`, `ki` arguments of a Controller or a Mission
/// (each a pair; checked by the core's constructor).
pub(crate) fn gains_arg(kp: &Bound<'_, PyAny>, kv: &Bound<'_, PyAny>, ki: &Bound<'_, PyAny>) -> PyResult<Gains<f64>> {
    Ok(Gains { kp: vector2(kp, "kp")?, kv: vector2(kv, "kv")?, ki: vector2(ki, "ki")? })
}

/// The shaping of a Controller's outer loop from its keyword arguments: on when
/// `steerage_speed_m_s` is given, the approach speed defaulting to the line's speed; the other
/// two without it are refused by name.
pub(crate) fn approach_arg<'a, 'py>(
    line_speed_m_s: f64,
    steerage_speed_m_s: Option<&'a Bound<'py, PyAny>>,
    approach_speed_m_s: Option<&'a Bound<'py, PyAny>>,
    wait_distance_m: Option<&'a Bound<'py, PyAny>>,
) -> PyResult<Option<Approach<f64>>> {
    fn given<'a, 'py>(x: Option<&'a Bound<'py, PyAny>>) -> Option<&'a Bound<'py, PyAny>> {
        x.filter(|v| !v.is_none())
    }
    let Some(steerage) = given(steerage_speed_m_s) else {
        for (name, v) in [("approach_speed_m_s", approach_speed_m_s), ("wait_distance_m", wait_distance_m)] {
            if given(v).is_some() {
                return Err(config_error(format!("{name} needs steerage_speed_m_s (the shaping of the outer loop is on only with it)")));
            }
        }
        return Ok(None);
    };
    let steerage = convert::number(steerage, "steerage_speed_m_s")?;
    let closing = match given(approach_speed_m_s) {
        Some(v) => convert::number(v, "approach_speed_m_s")?,
        None => line_speed_m_s,
    };
    let wait = given(wait_distance_m).map(|v| convert::number(v, "wait_distance_m")).transpose()?;
    Approach::new(steerage, closing, wait).map(Some).map_err(to_pyerr)
}

/// The error of a controller's `update` at `t_s` and `state`: finite inputs whose output
/// overflows name the inputs, not only the output.
fn update_error(e: handpos_core::Error, t_s: f64, state: &handpos_core::VesselState<f64>) -> PyErr {
    match e {
        handpos_core::Error::Overflow { .. } => {
            config_error(format!("{e} for t_s = {t_s:?} and state = {:?}", state.to_vector().as_slice()))
        }
        other => to_pyerr(other),
    }
}

/// The report of `check(current, dt_s)` for a controller alone: the whole sampled loop on the
/// vessel the controller believes (its own model), hold sampling.
fn sampled_report(autopilot: &Autopilot<f64>, current: Vector2<f64>, dt_s: f64) -> Result<ConditionReport<f64>, handpos_core::Error> {
    let coefficients = match autopilot {
        Autopilot::HandPosition(c) => *c.coefficients(),
        Autopilot::Ilos(c) => *c.coefficients(),
        _ => return autopilot.check(current),
    };
    let plant = Plant::linear(Vessel::believed(&coefficients)?);
    handpos_core::check_sampled(&plant, autopilot, current, dt_s, Sampling::Hold)
}

/// The `limits`, `plant_vessel` and `quadratic_damping` arguments of a `check`: the limits the
/// steady thrust and rudder of its report are checked against
/// ([`handpos_core::steady_input_conditions`], one condition per input given a limit), and the
/// plant whose drag the steady thrust is computed from (without either, the controller's
/// linear model; `quadratic_damping` alone adds it to the model's vessel).
pub(crate) struct SteadyInputs {
    limits: Option<(ActuatorLimits<f64>, [bool; 2])>,
    plant: Option<Plant<f64>>,
}

impl SteadyInputs {
    pub(crate) fn parse(
        model: &handpos_core::Coefficients<f64>,
        limits: Option<&Bound<'_, PyAny>>,
        plant_vessel: Option<&Bound<'_, PyAny>>,
        quadratic_damping: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let limits = limits.filter(|l| !l.is_none()).map(world::steady_limits).transpose()?;
        let vessel = plant_vessel
            .filter(|v| !v.is_none())
            .map(|v| {
                vessel_arg(v).map_err(|_| config_error(format!("plant_vessel must be a handpos.Vessel, got {}", describe(v))))
            })
            .transpose()?;
        let quadratic = quadratic_damping.filter(|q| !q.is_none());
        let plant = match (vessel, quadratic) {
            (None, None) => None,
            (Some(v), q) => Some(world::plant(v, q, "constant")?),
            (None, q) => Some(world::plant(convert::believed_vessel(model).map_err(to_pyerr)?, q, "constant")?),
        };
        Ok(Self { limits, plant })
    }

    /// The report's dict, with the steady-input conditions after the report's own (and `ok`
    /// over them too).
    pub(crate) fn report_dict<'py>(&self, py: Python<'py>, r: &ConditionReport<f64>) -> PyResult<Bound<'py, PyDict>> {
        let Some((limits, given)) = &self.limits else { return report_dict(py, r) };
        let steady = steady_input_conditions(&r.steady_state, limits, self.plant.as_ref());
        let extra: Vec<_> = steady.iter().zip(given).filter(|(_, given)| **given).map(|(c, _)| *c).collect();
        report_dict_with(py, r, &extra)
    }

    /// The steady inputs of a simulator's world: its plant's drag against its actuators'
    /// limits (none for ideal actuators; an input whose range spans +-1e299 or more, which
    /// `Scenario` gives an input its `[actuators]` leaves out, has no condition).
    pub(crate) fn of_world(plant: &Plant<f64>, actuators: &Actuators<f64>) -> Self {
        let limits = match actuators {
            Actuators::Limited(l) => {
                let limited = |[lo, hi]: [f64; 2]| lo > -1e299 || hi < 1e299;
                Some((*l, [limited(l.thrust_n()), limited(l.rudder_rad())]))
            }
            _ => None,
        };
        Self { limits, plant: Some(plant.clone()) }
    }
}

pub(crate) fn condition_dict<'py>(py: Python<'py>, c: &handpos_core::Condition<f64>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", c.name)?;
    d.set_item("equation", c.equation)?;
    d.set_item("description", c.description)?;
    d.set_item("value", c.value)?;
    d.set_item("relation", c.relation.symbol())?;
    d.set_item("bound", c.bound)?;
    d.set_item("holds", c.holds)?;
    Ok(d)
}

fn report_dict<'py>(py: Python<'py>, r: &ConditionReport<f64>) -> PyResult<Bound<'py, PyDict>> {
    report_dict_with(py, r, &[])
}

/// The report's dict, with the conditions `extra` after the report's own (and in `ok`).
fn report_dict_with<'py>(py: Python<'py>, r: &ConditionReport<f64>, extra: &[handpos_core::Condition<f64>]) -> PyResult<Bound<'py, PyDict>> {
    let list = PyList::empty(py);
    for c in r.conditions().iter().chain(extra) {
        list.append(condition_dict(py, c)?)?;
    }
    let s = &r.steady_state;
    let ss = PyDict::new(py);
    ss.set_item("crab_angle_rad", s.crab_angle_rad)?;
    ss.set_item("heading_rad", s.heading_rad)?;
    ss.set_item("relative_speed_m_s", s.relative_speed_m_s)?;
    ss.set_item("tau_u", s.tau_u)?;
    ss.set_item("tau_r", s.tau_r)?;
    ss.set_item("thrust_N", s.thrust_n)?;
    ss.set_item("rudder_rad", s.rudder_rad)?;
    let d = PyDict::new(py);
    d.set_item("ok", r.ok() && extra.iter().all(|c| c.holds))?;
    d.set_item("conditions", list)?;
    d.set_item("steady_state", ss)?;
    d.set_item("eq13_max_speed_m_s", r.eq13_max_speed_m_s)?;
    d.set_item("eq13_max_cross_current_m_s", r.eq13_max_cross_current_m_s())?;
    d.set_item("largest_stable_dt_s", r.largest_stable_dt_s)?;
    Ok(d)
}

/// The condition report of Theorem 1 / Corollary 1 for a controller in a current (and of the
/// sampled loop at `dt_s`, if given).
#[pyfunction(name = "check_conditions")]
#[pyo3(signature = (controller, current_m_s, dt_s = None))]
fn check_conditions_py<'py>(
    py: Python<'py>,
    #[pyo3(from_py_with = controller_arg)] controller: Controller<f64>,
    current_m_s: &Bound<'_, PyAny>,
    dt_s: Option<&Bound<'_, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    PyController(controller).check(py, current_m_s, dt_s, None, None, None)
}

/// Judges recorded samples by the convergence criterion of `handpos_core::verdict` (the last
/// `window_fraction` of the run from `t_start_s` to `t_end_s`); arrays of equal length.
/// `predicted_heading_rad` is one heading (a constant current) or an array with one per
/// sample (a drifting current: the steady heading of each sample's true current).
#[pyfunction]
#[pyo3(signature = (
    t_s, along_m, cross_m, psi_rad, r_rad_s, *, mode, predicted_heading_rad, t_start_s, t_end_s,
    window_fraction = 0.1, position_tolerance_m = 0.1, heading_tolerance_rad = 1f64.to_radians(),
    yaw_rate_tolerance_rad_s = 0.5f64.to_radians()
))]
#[allow(clippy::too_many_arguments)]
fn judge_convergence<'py>(
    py: Python<'py>,
    t_s: PyReadonlyArray1<'_, f64>,
    along_m: PyReadonlyArray1<'_, f64>,
    cross_m: PyReadonlyArray1<'_, f64>,
    psi_rad: PyReadonlyArray1<'_, f64>,
    r_rad_s: PyReadonlyArray1<'_, f64>,
    #[pyo3(from_py_with = convert::mode)] mode: &str,
    predicted_heading_rad: &Bound<'_, PyAny>,
    t_start_s: f64,
    t_end_s: f64,
    window_fraction: f64,
    position_tolerance_m: f64,
    heading_tolerance_rad: f64,
    yaw_rate_tolerance_rad_s: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let mode = mode_from_name(mode)?;
    let criterion = ConvergenceCriterion { window_fraction, position_tolerance_m, heading_tolerance_rad, yaw_rate_tolerance_rad_s };
    // An array first: a one-sample array would also convert to a float.
    let per_sample = predicted_heading_rad.extract::<PyReadonlyArray1<'_, f64>>().ok();
    let constant = match &per_sample {
        Some(_) => None,
        None => Some(predicted_heading_rad.extract::<f64>().map_err(|_| {
            config_error(format!(
                "predicted_heading_rad must be a number or a 1-D float64 array with one heading per sample, got {}",
                describe(predicted_heading_rad)
            ))
        })?),
    };
    let (t, along, cross, psi, r) = (t_s.as_array(), along_m.as_array(), cross_m.as_array(), psi_rad.as_array(), r_rad_s.as_array());
    let n = t.len();
    let reference = per_sample.as_ref().map(|a| a.as_array());
    let reference_len = reference.as_ref().map(|a| a.len());
    for (name, len) in [("along_m", Some(along.len())), ("cross_m", Some(cross.len())), ("psi_rad", Some(psi.len())), ("r_rad_s", Some(r.len())), ("predicted_heading_rad", reference_len)] {
        if let Some(len) = len
            && len != n
        {
            return Err(config_error(format!("{name} must have as many samples as t_s ({n}), got {len}")));
        }
    }
    // With a per-sample reference the monitor's own heading is not used (every sample is
    // judged against its own, a non-finite one failing as `non_finite`).
    let heading = constant.unwrap_or(0.0);
    let mut monitor = ConvergenceMonitor::new(criterion, mode, heading, t_start_s, t_end_s).map_err(to_pyerr)?;
    match &reference {
        None => {
            for i in 0..n {
                monitor.observe(t[i], Vector2::new(along[i], cross[i]), psi[i], r[i]);
            }
        }
        Some(reference) => {
            for i in 0..n {
                monitor.observe_against(t[i], Vector2::new(along[i], cross[i]), psi[i], r[i], reference[i]);
            }
        }
    }
    verdict_dict(py, &monitor.verdict(), monitor.window_start_s(), &criterion)
}

/// The dict of `judge_convergence` and of `Simulator.last_verdict`.
fn verdict_dict<'py>(
    py: Python<'py>,
    v: &Verdict<f64>,
    window_start_s: f64,
    criterion: &ConvergenceCriterion<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("converged", v.converged)?;
    d.set_item("failed", v.failed)?;
    d.set_item("samples_judged", v.samples_judged)?;
    d.set_item("window_start_s", window_start_s)?;
    d.set_item("worst_position_error_m", v.worst_position_error_m)?;
    d.set_item("worst_heading_error_rad", v.worst_heading_error_rad)?;
    d.set_item("worst_yaw_rate_rad_s", v.worst_yaw_rate_rad_s)?;
    let c = PyDict::new(py);
    c.set_item("window_fraction", criterion.window_fraction)?;
    c.set_item("position_tolerance_m", criterion.position_tolerance_m)?;
    c.set_item("heading_tolerance_rad", criterion.heading_tolerance_rad)?;
    c.set_item("yaw_rate_tolerance_rad_s", criterion.yaw_rate_tolerance_rad_s)?;
    d.set_item("criterion", c)?;
    Ok(d)
}

/// A convergence criterion from a dict with the keys of ``judge_convergence``'s tolerances
/// (``window_fraction``, ``position_tolerance_m``, ``heading_tolerance_rad``,
/// ``yaw_rate_tolerance_rad_s``), each optional (the defaults of the core).
fn criterion_arg(obj: &Bound<'_, PyAny>) -> PyResult<ConvergenceCriterion<f64>> {
    let Ok(d) = obj.cast::<PyDict>() else {
        return Err(config_error(format!("criterion must be a dict of tolerances, got {}", describe(obj))));
    };
    let mut c = ConvergenceCriterion::default();
    for (key, value) in d.iter() {
        let key: String = key.extract().map_err(|_| config_error("criterion keys must be strings".into()))?;
        let x: f64 = value
            .extract()
            .map_err(|_| config_error(format!("criterion {key} must be a number, got {}", describe(&value))))?;
        match key.as_str() {
            "window_fraction" => c.window_fraction = x,
            "position_tolerance_m" => c.position_tolerance_m = x,
            "heading_tolerance_rad" => c.heading_tolerance_rad = x,
            "yaw_rate_tolerance_rad_s" => c.yaw_rate_tolerance_rad_s = x,
            other => {
                return Err(config_error(format!(
                    "criterion has no key {other:?} (window_fraction, position_tolerance_m, heading_tolerance_rad, yaw_rate_tolerance_rad_s)"
                )))
            }
        }
    }
    Ok(c)
}

/// The verdict of a judged run (`Simulator.run(..., criterion=...)`), kept for `last_verdict`.
#[derive(Clone)]
struct Judged {
    row: handpos_batch::Row,
    verdict: Verdict<f64>,
    window_start_s: f64,
    criterion: ConvergenceCriterion<f64>,
    planned_steps: u64,
}

/// Fixed-step RK4 plant plus controller.
///
/// ``Simulator(vessel, controller, world, initial_state, dt_s, sampling="hold", t0_s=0.0)``:
/// the plant ``vessel`` (which may differ from the model the controller believes), the
/// ``world`` it flies in (a ``World``: current, limits, noise, the plant's terms beyond the
/// model, waypoints; or a plain current ``[V_x, V_y]`` (NED, m/s) for the paper's world,
/// constant and nothing else), the step dt_s (s) and ``sampling`` "hold" (the
/// controller once a step, its output held: an autopilot) or "continuous" (inside every RK4
/// stage: the closed loop of Theorem 1). The initial state is either ``initial_state =
/// [x m, y m, psi rad, u_r m/s, v_r m/s, r rad/s]`` of the pivot point, or, instead, the hand
/// position: ``hand_position_m=(x, y)`` (NED, m) with ``heading_rad`` and optionally
/// ``velocity=(u_r, v_r, r)`` (default 0), from which the pivot point is
/// ``h - l (cos psi, sin psi)`` with the controller's l (eq. 6).
///
/// What is copied: the simulator keeps copies of the vessel and of the controller (with its
/// integral states) and steps its own copy; ``controller`` returns a copy of that one, so
/// the object passed in never changes; the world is copied too (one World flown by several
/// simulators starts each the same). Its controller's ``max_gap_s`` is raised to at least
/// 1.5 dt_s. Pickling and ``copy.deepcopy`` keep the whole state, in any world and with
/// either controller (sample, controller, time, step count, envelope, the drifting current and
/// the noise with their random streams, the waypoint leg): a copy continues exactly as the
/// original does.
///
/// Threads: ``run`` releases the GIL while it steps, so other threads run meanwhile, but the
/// simulator is in use until ``run`` returns. Reading it then (``state``, ``output``,
/// ``t_s``, ``steps``, ``dt_s``, ``controller``, pickling) raises ``SimulatorBusyError``
/// rather than waiting, which could wait for the whole run or, from a callback inside the run,
/// forever; ``step`` or ``run`` called meanwhile raises RuntimeError. Distinct simulators are
/// independent: running several in threads at once is safe.
#[pyclass(name = "Simulator", module = "handpos._handpos")]
struct PySimulator(Simulator<f64>, Option<Judged>, Py<world::PyWorld>);

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(signature = (
        vessel, controller, world, initial_state = None, dt_s = None, sampling = "hold", t0_s = 0.0,
        *, hand_position_m = None, heading_rad = None, velocity = None
    ))]
    // Ten named parameters, one Rust argument each: the world is one of them (a World), the
    // other nine are the vehicle, its controller, its start and the step.
    #[allow(clippy::too_many_arguments)]
    fn new(
        #[pyo3(from_py_with = vessel_arg)] vessel: Vessel<f64>,
        #[pyo3(from_py_with = autopilot_arg)] controller: Autopilot<f64>,
        #[pyo3(from_py_with = world::world_arg)] world: Py<world::PyWorld>,
        initial_state: Option<&Bound<'_, PyAny>>,
        dt_s: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = convert::sampling)] sampling: &str,
        #[pyo3(from_py_with = convert::t0_s)] t0_s: f64,
        hand_position_m: Option<&Bound<'_, PyAny>>,
        heading_rad: Option<&Bound<'_, PyAny>>,
        velocity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let sampling = sampling_from_name(sampling)?;
        let Some(dt_s) = dt_s else {
            return Err(config_error("dt_s is required (the step, s)".into()));
        };
        let dt_s = convert::dt_s(dt_s)?;
        let initial = convert::initial_state(
            initial_state,
            hand_position_m,
            heading_rad,
            velocity,
            controller.hand_distance_m(),
        )?;
        let w = world.get();
        let plant = w.plant(vessel)?;
        let (core, path) = (w.core().clone(), w.path().cloned());
        let built = match w.curve() {
            Some(curve) => Simulator::on_path(plant, controller, core, curve.clone(), initial, dt_s, sampling, t0_s),
            None => Simulator::in_world(plant, controller, core, path, initial, dt_s, sampling, t0_s),
        };
        built
            .map(|s| Self(s, None, world))
            .map_err(|e| match e {
                // The first controller output overflowed: name the inputs it came from.
                handpos_core::Error::Overflow { .. } => config_error(format!(
                    "{e} for t0_s = {t0_s:?} and initial_state = {:?}",
                    initial.to_vector().as_slice()
                )),
                other => to_pyerr(other),
            })
    }

    /// Advances one step (the GIL is kept: one step is far cheaper than releasing it).
    fn step(&mut self, py: Python<'_>) -> PyResult<()> {
        match self.0.step() {
            Ok(_) => Ok(()),
            Err(e) => {
                // As from run(): `partial` is what this call recorded, the last good sample.
                let mut rec = Recorder::with_capacity(1).for_sensors(&self.0.world().sensors);
                rec.push(self.0.sample());
                Err(divergence_or(py, e, rec)?)
            }
        }
    }

    /// The time of the present sample (s): t0_s + steps dt_s.
    #[getter]
    fn t_s(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(not_running(slf)?.0.sample().t_s)
    }

    /// The steps taken so far.
    #[getter]
    fn steps(slf: &Bound<'_, Self>) -> PyResult<u64> {
        Ok(not_running(slf)?.0.sample().step)
    }

    /// The time step of the RK4 integration and of the hold-sampled controller (s).
    #[getter]
    fn dt_s(slf: &Bound<'_, Self>) -> PyResult<f64> {
        Ok(not_running(slf)?.0.dt_s())
    }

    /// The present state ``[x m, y m, psi rad, u_r m/s, v_r m/s, r rad/s]``: the pivot point
    /// in NED, the heading, the body velocities relative to the water (eq. 1); a new array.
    #[getter]
    fn state<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(not_running(slf)?.0.sample().state.to_vector().as_slice().to_vec().into_pyarray(slf.py()))
    }

    /// The controller output at the present state (the ``ControlOutput`` dict of
    /// ``Controller.update``): in hold sampling, the inputs applied over the next step.
    #[getter]
    fn output<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        output_dict(slf.py(), &not_running(slf)?.0.sample().output)
    }

    /// A copy of the simulator's controller (a ``Controller`` or an ``IlosController``) with
    /// its present integral states and last update (the simulator steps its own; changing the
    /// copy changes nothing here).
    #[getter]
    fn controller<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        match not_running(slf)?.0.autopilot() {
            Autopilot::Ilos(c) => Ok(Bound::new(py, ilos::PyIlosController(c.clone()))?.into_any()),
            Autopilot::HandPosition(c) => Ok(Bound::new(py, PyController(c.clone()))?.into_any()),
            _ => Err(HandposError::new_err("this Simulator flies a controller the bindings do not know")),
        }
    }

    /// A copy of the vessel the simulator integrates (the plant, which may differ from the
    /// controller's model).
    #[getter]
    fn vessel(slf: &Bound<'_, Self>) -> PyResult<PyVessel> {
        Ok(PyVessel(not_running(slf)?.0.vessel().clone()))
    }

    /// The World this simulator was built in (its description: a drifting current's seed and
    /// mean, not where the current has drifted to; that is ``current_m_s``).
    #[getter]
    fn world(slf: &Bound<'_, Self>) -> PyResult<Py<world::PyWorld>> {
        Ok(not_running(slf)?.2.clone_ref(slf.py()))
    }

    /// On a curved path (``World(path=...)``): where the controller is measured on it now and
    /// the quasi-steady state there, ``{"s_m", "leg", "heading_rad", "yaw_rate_rad_s"}``
    /// (handpos_core::curve: the heading and yaw rate that hold the steered point on the path
    /// at this point in the true current; None where no such state exists); None without a
    /// curved path.
    #[getter]
    fn on_path<'py>(slf: &Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let this = not_running(slf)?;
        if this.0.curve().is_none() {
            return Ok(None);
        }
        let s = this.0.sample();
        let d = PyDict::new(slf.py());
        d.set_item("s_m", s.path_s_m)?;
        d.set_item("leg", s.leg)?;
        d.set_item("heading_rad", s.path_steady.map(|q| q.heading_rad))?;
        d.set_item("yaw_rate_rad_s", s.path_steady.map(|q| q.yaw_rate_rad_s))?;
        Ok(Some(d))
    }

    /// The true current now (NED, m/s); a new array.
    #[getter]
    fn current_m_s<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(array2(slf.py(), &not_running(slf)?.0.current_m_s()))
    }

    /// The verdict of the last ``run(..., criterion=...)`` (the dict of ``judge_convergence``,
    /// plus ``settling_time_s`` (None when the errors never stay inside 0.5 m for the rest of
    /// the run) and ``planned_steps``), judged on every step it took; None before such a run.
    #[getter]
    fn last_verdict<'py>(slf: &Bound<'py, Self>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let this = not_running(slf)?;
        let Some(j) = &this.1 else { return Ok(None) };
        let d = verdict_dict(slf.py(), &j.verdict, j.window_start_s, &j.criterion)?;
        let settling = j.row.settling_time_s;
        d.set_item("settling_time_s", settling.is_finite().then_some(settling))?;
        d.set_item("planned_steps", j.planned_steps)?;
        Ok(Some(d))
    }

    /// How many steps ``run(duration_s)`` takes: ``duration_s / dt_s`` rounded to the nearest
    /// whole step (halves away from zero), at least one.
    fn steps_for(slf: &Bound<'_, Self>, #[pyo3(from_py_with = convert::duration_s)] duration_s: f64) -> PyResult<u64> {
        not_running(slf)?.0.steps_for(duration_s).map_err(to_pyerr)
    }

    /// The conditions of the controller flown, in the mean current, for this simulator as it
    /// runs (the dict of ``Controller.check``): the continuous-time ones; the sampled outer
    /// loop (``sampled_x``, ``sampled_y``, hand position in hold sampling); ``sampled_loop``,
    /// the whole loop with this plant, step and sampling linearised at its equilibrium (local);
    /// and with ``preflight_s`` the start flown for that long on a copy of this simulator, in
    /// this world (``preflight_envelope``, ``preflight_inputs``), with what it saw under
    /// ``preflight``.
    #[pyo3(signature = (*, preflight_s = None))]
    fn check<'py>(slf: &Bound<'py, Self>, preflight_s: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let this = not_running(slf)?;
        let sim = &this.0;
        let current = sim.world().current.mean_m_s();
        let mut report = handpos_core::check_sampled(sim.plant(), sim.autopilot(), current, sim.dt_s(), sim.sampling())
            .map_err(to_pyerr)?;
        let mut seen = None;
        if let Some(duration) = preflight_s {
            let steps = sim.steps_for(duration).map_err(to_pyerr)?;
            let mut copy = sim.clone();
            let p = handpos_core::preflight(&mut copy, steps);
            handpos_core::add_preflight(&mut report, &p);
            seen = Some(p);
        }
        let d = SteadyInputs::of_world(sim.plant(), &sim.world().actuators).report_dict(py, &report)?;
        if let Some(p) = seen {
            let pre = PyDict::new(py);
            pre.set_item("steps_planned", p.steps_planned)?;
            pre.set_item("steps_flown", p.steps_flown)?;
            pre.set_item("duration_s", p.steps_flown as f64 * sim.dt_s())?;
            match p.diverged {
                Some((step, t_s, what, value)) => {
                    pre.set_item("left_envelope", (step, t_s, what, value))?;
                }
                None => pre.set_item("left_envelope", py.None())?,
            }
            pre.set_item("limit_switches", p.limit_switches)?;
            pre.set_item("switching_input", (!p.switching_input.is_empty()).then_some(p.switching_input))?;
            d.set_item("preflight", pre)?;
        }
        Ok(d)
    }

    /// ``"hold"`` or ``"continuous"``.
    #[getter]
    fn sampling(slf: &Bound<'_, Self>) -> PyResult<&'static str> {
        Ok(sampling_name(not_running(slf)?.0.sampling()))
    }

    /// A simulator in a saved state, as ``__reduce__`` saves it (for unpickling).
    #[classmethod]
    #[allow(clippy::too_many_arguments)]
    fn _from_parts(
        _cls: &Bound<'_, PyType>,
        #[pyo3(from_py_with = vessel_arg)] plant: Vessel<f64>,
        #[pyo3(from_py_with = controller_arg)] controller: Controller<f64>,
        current_m_s: &Bound<'_, PyAny>,
        #[pyo3(from_py_with = convert::dt_s)] dt_s: f64,
        #[pyo3(from_py_with = convert::sampling)] sampling: &str,
        #[pyo3(from_py_with = convert::t0_s)] t0_s: f64,
        envelope: &Bound<'_, PyAny>,
        sample: &Bound<'_, PyAny>,
        position_carry: &Bound<'_, PyAny>,
    ) -> PyResult<Self> {
        let sampling = sampling_from_name(sampling)?;
        let current = vector2(current_m_s, "current_m_s")?;
        let [max_position_m, max_speed_m_s, max_yaw_rate_rad_s, max_heading_rad] = convert::floats::<4>(envelope, "envelope")?;
        let envelope = Envelope::new(max_position_m, max_speed_m_s, max_yaw_rate_rad_s, max_heading_rad).map_err(to_pyerr)?;
        let sample = convert::sample_from_state(&controller, sample)?;
        let carry = vector2(position_carry, "position_carry")?;
        let world = Py::new(_cls.py(), world::PyWorld::paper(current)?)?;
        Simulator::from_parts(plant, controller, current, dt_s, sampling, t0_s, envelope, sample, carry)
            .map(|s| Self(s, None, world))
            .map_err(to_pyerr)
    }

    /// A simulator from the bytes ``__reduce__`` saves and the World it was built in (for
    /// unpickling): checked as a new one, HandposError naming a value that is not.
    #[classmethod]
    fn _from_saved(_cls: &Bound<'_, PyType>, data: &[u8], world: Py<world::PyWorld>) -> PyResult<Self> {
        saved::from_bytes(data).map(|s| Self(s, None, world))
    }

    /// Pickling and ``copy.deepcopy``, in any world and with either controller: the whole
    /// state (plant, controller with its integral states, the world's current, limits, noise
    /// and their random streams, the waypoint flight and its leg, step, time, envelope, the
    /// present sample) as bytes, and the World it was built in, rebuilt by
    /// ``Simulator._from_saved`` so that the copy continues bit for bit as the original.
    /// (Pickles of the paper's world made before this still load, by ``_from_parts``.)
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let this = not_running(slf)?;
        let data = saved::to_bytes(&this.0)?;
        let args = (pyo3::types::PyBytes::new(py, &data), this.2.clone_ref(py)).into_pyobject(py)?;
        Ok((py.get_type::<Self>().getattr("_from_saved")?, args))
    }

    /// Steps for `duration_s` (whole steps) with the GIL released, and returns the samples
    /// this call produced, keyed by RUN_KEYS: every `record_every`-th step (counted from the
    /// simulator's step 0) and always the last one. The starting sample (step 0) comes only
    /// from a run that starts there, so the results of consecutive runs concatenate into the
    /// one run of their total duration, with no time repeated.
    ///
    /// `progress(fraction_done)` is called from this thread, with the GIL, about every 0.1 s
    /// and at least every SIGNAL_CHECK_STEPS steps, and with 1.0 at the end. An exception
    /// from it, or a Ctrl-C, stops the run: it propagates carrying `partial` (the data
    /// recorded so far, ending on the last step taken). On divergence raises DivergenceError
    /// carrying the data recorded up to the last good step.
    ///
    /// With ``criterion`` (a dict of tolerances, ``{}`` for the defaults; the keys of
    /// ``judge_convergence``) every step is judged as it is taken, exactly as ``run_batch``
    /// judges a run (the true state, every step, whatever ``record_every`` records), and the
    /// verdict is kept in ``last_verdict``, also when the run stops early.
    #[pyo3(signature = (duration_s, record_every = 1, progress = None, *, criterion = None))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        #[pyo3(from_py_with = convert::duration_s)] duration_s: f64,
        #[pyo3(from_py_with = convert::record_every)] record_every: u64,
        progress: Option<Bound<'py, PyAny>>,
        criterion: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let steps = self.0.steps_for(duration_s).map_err(to_pyerr)?;
        let criterion = criterion.filter(|c| !c.is_none()).map(criterion_arg).transpose()?;
        let mut judge = match criterion {
            Some(c) => Some((handpos_batch::RunJudge::new(&self.0, duration_s, c).map_err(to_pyerr)?, c)),
            None => None,
        };
        self.1 = None;
        let progress = progress.filter(|p| !p.is_none());
        if let Some(p) = &progress
            && !p.is_callable()
        {
            return Err(config_error(format!("progress must be a callable or None, got {}", describe(p))));
        }
        let start = self.0.sample().step;
        let include_start = start == 0;
        // Samples at the steps after `start` that are multiples of record_every, the last one,
        // and the start: an exact upper bound, reserved once.
        let end = start.saturating_add(steps);
        let rows = (end / record_every - start / record_every) + 1 + u64::from(include_start);
        let (max_rows, why) = record::max_rows();
        if rows > max_rows {
            return Err(config_error(format!(
                "run({duration_s:?} s) would record {rows} samples ({}), more than the {max_rows} \
                 that fit in {why}: raise record_every or run in shorter pieces",
                record::gib(rows.saturating_mul(record::BYTES_PER_ROW)),
            )));
        }
        let mut rec = Recorder::try_with_capacity(rows)?.for_sensors(&self.0.world().sensors);
        let (sim, judged) = (&mut self.0, &mut self.1);
        if include_start {
            rec.push(sim.sample());
            if let Some((j, _)) = judge.as_mut() {
                j.observe(sim.sample());
            }
        } else {
            rec.skip(start);
        }
        // The verdict of the steps taken so far, kept on every way out of the run.
        let keep = |judged: &mut Option<Judged>, judge: &Option<(handpos_batch::RunJudge, ConvergenceCriterion<f64>)>, sim: &Simulator<f64>, stop: Option<handpos_core::Error>| {
            *judged = judge.as_ref().map(|(j, criterion)| {
                let (row, verdict) = j.outcome(sim, stop);
                Judged { row, verdict, window_start_s: j.window_start_s(), criterion: *criterion, planned_steps: j.planned_steps() }
            });
        };
        let mut left = steps;
        while left > 0 {
            // The GIL is released for at most SIGNAL_CHECK_STEPS steps or about 0.1 s, then
            // taken back to let Python handle a pending signal and to report progress.
            let chunk = left.min(SIGNAL_CHECK_STEPS);
            let stepped: Result<u64, handpos_core::Error> = py.detach(|| {
                let began = Instant::now();
                let mut done = 0;
                while done < chunk {
                    let n = (chunk - done).min(TIME_CHECK_STEPS);
                    sim.run(n, |s| {
                        if let Some((j, _)) = judge.as_mut() {
                            j.observe(s);
                        }
                        // Every step when record_every = 1, without a division per step.
                        if record_every == 1 || s.step % record_every == 0 {
                            rec.push(s);
                        }
                    })?;
                    done += n;
                    if began.elapsed() >= PROGRESS_EVERY {
                        break;
                    }
                }
                Ok(done)
            });
            match stepped {
                Ok(done) => left -= done,
                Err(e) => {
                    keep(judged, &judge, sim, Some(e.clone()));
                    finish(&mut rec, sim);
                    return Err(divergence_or(py, e, rec)?);
                }
            }
            // KeyboardInterrupt, or an exception of the callback, keeps what was recorded,
            // as DivergenceError does.
            if let Err(stop) = py.check_signals() {
                keep(judged, &judge, sim, None);
                return Err(stopped(py, stop, rec, sim));
            }
            if let Some(p) = &progress
                && let Err(stop) = p.call1(((steps - left) as f64 / steps as f64,))
            {
                keep(judged, &judge, sim, None);
                return Err(stopped(py, stop, rec, sim));
            }
        }
        keep(judged, &judge, sim, None);
        finish(&mut rec, sim);
        rec.into_dict(py)
    }
}

/// The simulator, borrowed for reading, or a SimulatorBusyError while a run holds it.
fn not_running<'py>(slf: &Bound<'py, PySimulator>) -> PyResult<PyRef<'py, PySimulator>> {
    slf.try_borrow().map_err(|_| {
        SimulatorBusyError::new_err(
            "the Simulator is running (Simulator.run in another thread, or a callback inside its run): \
             read or copy it after the run returns",
        )
    })
}

fn sampling_from_name(sampling: &str) -> PyResult<Sampling> {
    match sampling {
        "hold" => Ok(Sampling::Hold),
        "continuous" => Ok(Sampling::Continuous),
        other => Err(config_error(format!("sampling must be 'hold' or 'continuous', got {other:?}"))),
    }
}

fn sampling_name(sampling: Sampling) -> &'static str {
    match sampling {
        Sampling::Hold => "hold",
        Sampling::Continuous => "continuous",
        _ => "unknown",
    }
}

/// Steps between two looks at pending Python signals (and calls of `progress`) in `Simulator.run`.
const SIGNAL_CHECK_STEPS: u64 = 100_000;

/// Steps between two looks at the clock inside a stretch of `Simulator.run` without the GIL.
const TIME_CHECK_STEPS: u64 = 4_096;

/// Wall time after which `Simulator.run` takes the GIL back to look for signals and report progress.
const PROGRESS_EVERY: Duration = Duration::from_millis(100);

/// Ends a recording on the last good sample, recorded or not.
fn finish(rec: &mut Recorder, sim: &Simulator<f64>) {
    if rec.last_step() != Some(sim.sample().step) {
        rec.push(sim.sample());
    }
}

/// `stop` (a KeyboardInterrupt or the progress callback's exception) carrying `partial`, the
/// data recorded so far. Should the exception refuse the attribute, it propagates without it.
fn stopped(py: Python<'_>, stop: PyErr, mut rec: Recorder, sim: &Simulator<f64>) -> PyErr {
    finish(&mut rec, sim);
    if let Ok(partial) = rec.into_dict(py) {
        let _ = stop.value(py).setattr("partial", partial);
    }
    stop
}

/// The Python exception for an error of a run: a DivergenceError carries `partial` (the
/// recorded data), `step` and `t`; any other error is converted as usual.
fn divergence_or(py: Python<'_>, e: handpos_core::Error, recorder: Recorder) -> PyResult<PyErr> {
    let handpos_core::Error::Diverged { step, t_s, .. } = e else {
        return Ok(to_pyerr(e));
    };
    let err = to_pyerr(e);
    let value = err.value(py);
    value.setattr("partial", recorder.into_dict(py)?)?;
    value.setattr("step", step)?;
    value.setattr("t_s", t_s)?;
    Ok(err)
}

/// A `Vessel` argument; anything else is a ConfigError naming the argument.
pub(crate) fn vessel_arg(obj: &Bound<'_, PyAny>) -> PyResult<Vessel<f64>> {
    match obj.cast::<PyVessel>() {
        Ok(v) => Ok(v.get().0.clone()),
        Err(_) => Err(config_error(format!("vessel must be a handpos.Vessel, got {}", describe(obj)))),
    }
}

fn line_arg(obj: &Bound<'_, PyAny>) -> PyResult<Line<f64>> {
    match obj.cast::<PyLine>() {
        Ok(l) => Ok(l.get().0),
        Err(_) => Err(config_error(format!("line must be a handpos.Line, got {}", describe(obj)))),
    }
}

/// A `Controller` or an `IlosController`, for the Simulator.
fn autopilot_arg(obj: &Bound<'_, PyAny>) -> PyResult<Autopilot<f64>> {
    if let Ok(c) = obj.cast::<ilos::PyIlosController>() {
        return Ok(Autopilot::Ilos(c.try_borrow()?.0.clone()));
    }
    match obj.cast::<PyController>() {
        Ok(c) => Ok(Autopilot::HandPosition(c.try_borrow()?.0.clone())),
        Err(_) => Err(config_error(format!(
            "controller must be a handpos.Controller or a handpos.IlosController, got {}",
            describe(obj)
        ))),
    }
}

fn controller_arg(obj: &Bound<'_, PyAny>) -> PyResult<Controller<f64>> {
    match obj.cast::<PyController>() {
        Ok(c) => Ok(c.try_borrow()?.0.clone()),
        Err(_) => Err(config_error(format!("controller must be a handpos.Controller, got {}", describe(obj)))),
    }
}

#[pymodule]
fn _handpos(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("HandposError", py.get_type::<HandposError>())?;
    m.add("ModelError", py.get_type::<ModelError>())?;
    m.add("ConfigError", py.get_type::<ConfigError>())?;
    m.add("DivergenceError", py.get_type::<DivergenceError>())?;
    m.add("SimulatorBusyError", py.get_type::<SimulatorBusyError>())?;
    m.add("RUN_KEYS", RUN_KEYS.to_vec())?;
    m.add_class::<PyVessel>()?;
    m.add_class::<PyLine>()?;
    m.add_class::<PyController>()?;
    m.add_class::<ilos::PyIlosController>()?;
    m.add_class::<world::PyWorld>()?;
    m.add_class::<PySimulator>()?;
    m.add_class::<mission::PyMission>()?;
    m.add_function(wrap_pyfunction!(mission::pivot_state_from_point, m)?)?;
    m.add_function(wrap_pyfunction!(mission::point_state_from_pivot, m)?)?;
    m.add_function(wrap_pyfunction!(check_conditions_py, m)?)?;
    m.add_function(wrap_pyfunction!(turns::turn_conditions, m)?)?;
    m.add_function(wrap_pyfunction!(path::path_projection, m)?)?;
    m.add_function(wrap_pyfunction!(path::path_points, m)?)?;
    m.add_function(wrap_pyfunction!(turns::min_turn_radius_m_py, m)?)?;
    m.add_function(wrap_pyfunction!(turns::smallest_turn_radius_m_py, m)?)?;
    m.add_function(wrap_pyfunction!(judge_convergence, m)?)?;
    m.add_function(wrap_pyfunction!(csv::write_csv, m)?)?;
    m.add("BATCH_COLUMNS", batch::columns())?;
    m.add_function(wrap_pyfunction!(batch::run_batch, m)?)?;
    Ok(())
}
