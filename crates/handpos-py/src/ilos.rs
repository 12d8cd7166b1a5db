//! The ILOS baseline controller (`handpos_core::ilos`) as `handpos.IlosController`.

use handpos_core::{check_ilos_conditions, Autopilot, IlosController, IlosGains, Line, Vessel};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::convert::{self, describe, finite_floats, number, output_dict, vector2};
use crate::errors::{config_error, to_pyerr};
use crate::{line_arg, update_error, vessel_arg, PyLine, PyVessel, SteadyInputs};

/// Integral line-of-sight path following of the pivot point (Borhaug et al. CDC 2008;
/// Caharija et al. IEEE TCST 2016), the baseline the paper is compared with.
///
/// ``IlosController(vessel, line, lookahead_m=4.0, sigma_m_s=0.5, surge_gain_1_s=0.5,
/// heading_gain_1_s2=1.0, yaw_rate_gain_1_s=2.0)`` (None for a gain is its default): guidance
/// ``psi_d = chi - atan((y_e + sigma y_int) / Delta)``,
/// ``y_int' = Delta y_e / ((y_e + sigma y_int)^2 + Delta^2)`` (``y_int`` in s, ``sigma`` in
/// m/s), a surge loop ``u_r' = -k_u (u_r - u_d)`` and a yaw loop
/// ``r' = -k_psi (psi - psi_d) - k_r (r - r_d)``, both feedback-linearizing on eq. (3), with
/// ``r_d = psi_d'`` taken analytically (see ``handpos_core::ilos``). The line's speed is the
/// desired relative surge ``u_d``. The defaults work on the LAUV: Delta and sigma are LSTS
/// DUNE's (etc/auv/control.ini), the yaw loop is critically damped at 1 rad/s.
///
/// Pickling and ``copy.deepcopy`` keep the integral state and the last update.
#[pyclass(name = "IlosController", module = "handpos._handpos")]
#[derive(Clone)]
pub(crate) struct PyIlosController(pub(crate) IlosController<f64>);

#[pymethods]
impl PyIlosController {
    #[new]
    #[pyo3(signature = (vessel, line, lookahead_m = None, sigma_m_s = None, surge_gain_1_s = None,
                        heading_gain_1_s2 = None, yaw_rate_gain_1_s = None))]
    fn new(
        #[pyo3(from_py_with = vessel_arg)] vessel: Vessel<f64>,
        #[pyo3(from_py_with = line_arg)] line: Line<f64>,
        lookahead_m: Option<&Bound<'_, PyAny>>,
        sigma_m_s: Option<&Bound<'_, PyAny>>,
        surge_gain_1_s: Option<&Bound<'_, PyAny>>,
        heading_gain_1_s2: Option<&Bound<'_, PyAny>>,
        yaw_rate_gain_1_s: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        // None (or omitted) is the LAUV default of `IlosGains::lauv`.
        let defaults = IlosGains::lauv();
        let gain = |obj: Option<&Bound<'_, PyAny>>, name: &str, default: f64| match obj {
            Some(o) if !o.is_none() => number(o, name),
            _ => Ok(default),
        };
        let gains = IlosGains {
            lookahead_m: gain(lookahead_m, "lookahead_m", defaults.lookahead_m)?,
            sigma_m_s: gain(sigma_m_s, "sigma_m_s", defaults.sigma_m_s)?,
            surge_gain_1_s: gain(surge_gain_1_s, "surge_gain_1_s", defaults.surge_gain_1_s)?,
            heading_gain_1_s2: gain(heading_gain_1_s2, "heading_gain_1_s2", defaults.heading_gain_1_s2)?,
            yaw_rate_gain_1_s: gain(yaw_rate_gain_1_s, "yaw_rate_gain_1_s", defaults.yaw_rate_gain_1_s)?,
        };
        IlosController::new(&vessel, line, gains).map(Self).map_err(to_pyerr)
    }

    /// One sample at time ``t_s`` (s) and ``state = [x m, y m, psi rad, u_r m/s, v_r m/s,
    /// r rad/s]`` (the pivot point): integrates ``y_int`` since the last call (trapezoid;
    /// an interval over ``max_gap_s`` is held), then evaluates the law. Returns the
    /// ``ControlOutput`` dict of ``Controller.update``, with ``hand_position_m`` the pivot,
    /// ``error_m`` = ``[0, y_e]``, ``integral_m_s`` = ``[0, y_int]`` (s), ``mu`` =
    /// ``[u_r', r']`` commanded.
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

    /// Back to the state after construction: zero integral state, no previous update.
    fn reset(&mut self) {
        self.0.reset();
    }

    /// Follows ``line`` from time ``t_s`` (s) on, keeping the learnt cross current projected
    /// on the new line's cross axis.
    fn set_line(
        &mut self,
        #[pyo3(from_py_with = line_arg)] line: Line<f64>,
        #[pyo3(from_py_with = convert::t_s)] t_s: f64,
    ) -> PyResult<()> {
        self.0.set_line(line, t_s).map_err(to_pyerr)
    }

    /// Sets the integral state ``y_int`` (s).
    fn set_integral_s(&mut self, integral_s: &Bound<'_, PyAny>) -> PyResult<()> {
        self.0.set_integral_s(number(integral_s, "integral_s")?).map_err(to_pyerr)
    }

    /// A bumpless start from a known current (NED, m/s): sets ``y_int`` to hold its part
    /// across the line.
    fn set_current_estimate_m_s(&mut self, current_m_s: &Bound<'_, PyAny>) -> PyResult<()> {
        self.0.set_current_estimate_m_s(vector2(current_m_s, "current_m_s")?).map_err(to_pyerr)
    }

    /// The longest interval between updates that is integrated (s, > 0; default 1 s).
    #[getter]
    fn get_max_gap_s(&self) -> f64 {
        self.0.max_gap_s()
    }

    #[setter]
    fn set_max_gap_s(&mut self, #[pyo3(from_py_with = convert::max_gap_s)] max_gap_s: f64) -> PyResult<()> {
        self.0.set_max_gap_s(max_gap_s).map_err(to_pyerr)
    }

    /// The integral state ``y_int`` (s).
    #[getter]
    fn integral_s(&self) -> f64 {
        self.0.integral_s()
    }

    /// The cross current ``y_int`` holds at equilibrium, ``u_d sin(atan(sigma y_int /
    /// Delta))`` (m/s, to starboard of the line).
    #[getter]
    fn cross_current_estimate_m_s(&self) -> f64 {
        self.0.cross_current_estimate_m_s()
    }

    /// Always ``"ilos"``.
    #[getter]
    fn mode(&self) -> &'static str {
        "ilos"
    }

    /// 0.0: ILOS steers the pivot point itself (the point waypoint switching uses).
    #[getter]
    fn hand_distance_m(&self) -> f64 {
        0.0
    }

    /// Lookahead distance Delta (m).
    #[getter]
    fn lookahead_m(&self) -> f64 {
        self.0.gains().lookahead_m
    }

    /// Integral gain sigma (m/s).
    #[getter]
    fn sigma_m_s(&self) -> f64 {
        self.0.gains().sigma_m_s
    }

    /// Surge loop gain k_u (1/s).
    #[getter]
    fn surge_gain_1_s(&self) -> f64 {
        self.0.gains().surge_gain_1_s
    }

    /// Heading gain k_psi (1/s^2).
    #[getter]
    fn heading_gain_1_s2(&self) -> f64 {
        self.0.gains().heading_gain_1_s2
    }

    /// Yaw-rate gain k_r (1/s).
    #[getter]
    fn yaw_rate_gain_1_s(&self) -> f64 {
        self.0.gains().yaw_rate_gain_1_s
    }

    /// The line followed (a copy).
    #[getter]
    fn line(&self) -> PyLine {
        PyLine(*self.0.line())
    }

    /// The heading psi_d (NED, rad) the guidance asks for at ``state`` with the present
    /// integral state.
    fn desired_heading_rad(&self, state: &Bound<'_, PyAny>) -> PyResult<f64> {
        Ok(self.0.desired_heading_rad(&convert::state(state, "state")?))
    }

    /// The conditions of the ILOS theorem (Borhaug et al. 2008, Caharija et al. 2016) in
    /// ``current_m_s`` and the predicted steady state, as the dict of ``Controller.check``.
    /// With ``dt_s``, also ``sampled_loop``: the whole loop on the controller's own model, hold
    /// sampling at that step, linearised at its equilibrium (as ``Controller.check``).
    /// ``limits``, ``plant_vessel`` and ``quadratic_damping`` as for ``Controller.check``.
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
            None => check_ilos_conditions(&self.0, current.into()),
            Some(dt) => crate::sampled_report(&Autopilot::Ilos(self.0.clone()), current.into(), convert::dt_s(dt)?),
        };
        steady.report_dict(py, &report.map_err(to_pyerr)?)
    }

    /// Pickling and ``copy.deepcopy``: the constructor's arguments and the state
    /// (``max_gap_s``, ``integral_s``, ``last_update``).
    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let c = &self.0;
        let g = c.gains();
        let vessel = Py::new(py, PyVessel(convert::believed_vessel(c.coefficients()).map_err(to_pyerr)?))?;
        let args = (vessel, PyLine(*c.line()), g.lookahead_m, g.sigma_m_s, g.surge_gain_1_s, g.heading_gain_1_s2, g.yaw_rate_gain_1_s)
            .into_pyobject(py)?;
        let state = PyDict::new(py);
        state.set_item("max_gap_s", c.max_gap_s())?;
        state.set_item("integral_s", c.integral_s())?;
        state.set_item("last_update", c.last_update())?;
        Ok((py.get_type::<Self>().into_any(), args, state))
    }

    /// Restores what ``__reduce__`` saved.
    fn __setstate__(&mut self, state: &Bound<'_, PyAny>) -> PyResult<()> {
        let get = |key: &str| -> PyResult<Bound<'_, PyAny>> {
            state.get_item(key).map_err(|_| config_error(format!("IlosController state has no {key:?}, got {}", describe(state))))
        };
        let max_gap_s = number(&get("max_gap_s")?, "max_gap_s")?;
        let integral_s = number(&get("integral_s")?, "integral_s")?;
        let last = get("last_update")?;
        let last = if last.is_none() {
            None
        } else {
            let (t_s, rate): (f64, f64) =
                last.extract().map_err(|_| config_error(format!("last_update must be None or (t_s, rate), got {}", describe(&last))))?;
            Some((t_s, rate))
        };
        let mut restored = self.0.clone();
        restored.set_max_gap_s(max_gap_s).map_err(to_pyerr)?;
        restored.restore(integral_s, last).map_err(to_pyerr)?;
        self.0 = restored;
        Ok(())
    }

    /// The gains and the line.
    fn __repr__(&self) -> String {
        let g = self.0.gains();
        format!(
            "IlosController(lookahead_m={:?}, sigma_m_s={:?}, surge_gain_1_s={:?}, heading_gain_1_s2={:?}, yaw_rate_gain_1_s={:?}, line={})",
            g.lookahead_m,
            g.sigma_m_s,
            g.surge_gain_1_s,
            g.heading_gain_1_s2,
            g.yaw_rate_gain_1_s,
            PyLine(*self.0.line()).__repr__()
        )
    }
}
