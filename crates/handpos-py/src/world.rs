//! The world of a `Simulator` beyond the paper's, from Python values: the plant's extra terms,
//! actuator limits, a drifting current, navigation noise, a waypoint path. Each is a dict of
//! named values, refused by name when a key is unknown or a value out of range.

use std::collections::HashMap;

use handpos_core::nalgebra::Vector2;
use handpos_core::{
    ActuatorLimits, Actuators, Current, GaussMarkovCurrent, LegSpeeds, NavigationNoise, Plant, QuadraticDamping,
    RandomStream, RudderLift, Sensors, Vessel, WaypointPath,
};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString};

use crate::convert::{describe, floats, number, vector2};
use crate::errors::{config_error, to_pyerr};

/// The random stream of each random part, under one seed: a drifting current and navigation
/// noise given the same seed still draw independent numbers.
pub const CURRENT_STREAM: u64 = 0;
/// See [`CURRENT_STREAM`].
pub const NOISE_STREAM: u64 = 1;

/// The items of a dict argument `name`, every key one of `allowed`.
fn fields<'py>(obj: &Bound<'py, PyAny>, name: &str, allowed: &[&str]) -> PyResult<HashMap<String, Bound<'py, PyAny>>> {
    let dict = obj
        .cast::<PyDict>()
        .map_err(|_| config_error(format!("{name} must be a dict with keys {}, got {}", allowed.join(", "), describe(obj))))?;
    let mut out = HashMap::new();
    for (key, value) in dict.iter() {
        let key: String = key
            .cast::<PyString>()
            .map_err(|_| config_error(format!("{name}: keys must be strings, got {}", describe(&key))))?
            .to_str()?
            .to_owned();
        if !allowed.contains(&key.as_str()) {
            return Err(config_error(format!("{name}: unknown key {key:?}; the keys are {}", allowed.join(", "))));
        }
        out.insert(key, value);
    }
    Ok(out)
}

fn required<'a, 'py>(map: &'a HashMap<String, Bound<'py, PyAny>>, name: &str, key: &str) -> PyResult<&'a Bound<'py, PyAny>> {
    map.get(key).ok_or_else(|| config_error(format!("{name}: missing key {key:?}")))
}

fn number_or(map: &HashMap<String, Bound<'_, PyAny>>, name: &str, key: &str, default: f64) -> PyResult<f64> {
    map.get(key).map_or(Ok(default), |v| number(v, &format!("{name}[{key:?}]")))
}

/// A seed: a whole number >= 0 (not a bool or a float).
fn seed(map: &HashMap<String, Bound<'_, PyAny>>, name: &str) -> PyResult<u64> {
    let Some(v) = map.get("seed") else { return Ok(0) };
    if v.is_instance_of::<PyBool>() {
        return Err(config_error(format!("{name}[\"seed\"] must be a whole number >= 0, got {}", describe(v))));
    }
    v.extract::<u64>().map_err(|_| config_error(format!("{name}[\"seed\"] must be a whole number >= 0, got {}", describe(v))))
}

/// The plant: `vessel` with quadratic damping `[X_uu, Y_vv, N_rr]` (SNAME signs) if given and a
/// rudder-lift law.
pub fn plant(vessel: Vessel<f64>, quadratic_damping: Option<&Bound<'_, PyAny>>, rudder_lift: &str) -> PyResult<Plant<f64>> {
    let quadratic = match quadratic_damping.filter(|q| !q.is_none()) {
        None => None,
        Some(q) => {
            let [x_uu, y_vv, n_rr] = floats::<3>(q, "quadratic_damping")?;
            Some(QuadraticDamping { x_uu, y_vv, n_rr })
        }
    };
    let lift = match rudder_lift {
        "constant" => RudderLift::Constant,
        "speed_squared" => RudderLift::SpeedSquared,
        other => return Err(config_error(format!("rudder_lift must be 'constant' or 'speed_squared', got {other:?}"))),
    };
    Plant::new(vessel, quadratic, lift).map_err(to_pyerr)
}

/// `{"thrust_n": [min, max], "rudder_rad": [min, max]}`, or ideal actuators for None.
pub fn actuators(limits: Option<&Bound<'_, PyAny>>) -> PyResult<Actuators<f64>> {
    let Some(limits) = limits.filter(|l| !l.is_none()) else { return Ok(Actuators::Ideal) };
    let map = fields(limits, "limits", &["thrust_n", "rudder_rad"])?;
    let thrust = floats::<2>(required(&map, "limits", "thrust_n")?, "limits[\"thrust_n\"]")?;
    let rudder = floats::<2>(required(&map, "limits", "rudder_rad")?, "limits[\"rudder_rad\"]")?;
    ActuatorLimits::new(thrust, rudder).map(Actuators::Limited).map_err(to_pyerr)
}

/// The current: constant `mean`, or drifting about it by `{"time_constant_s",
/// "speed_sigma_m_s", "direction_sigma_rad", "seed"}`.
pub fn current(mean: Vector2<f64>, drift: Option<&Bound<'_, PyAny>>) -> PyResult<Current<f64>> {
    let Some(drift) = drift.filter(|d| !d.is_none()) else { return Current::constant(mean).map_err(to_pyerr) };
    let name = "current_drift";
    let map = fields(drift, name, &["time_constant_s", "speed_sigma_m_s", "direction_sigma_rad", "seed"])?;
    let time_constant_s = number(required(&map, name, "time_constant_s")?, "current_drift[\"time_constant_s\"]")?;
    let speed_sigma = number_or(&map, name, "speed_sigma_m_s", 0.0)?;
    let direction_sigma = number_or(&map, name, "direction_sigma_rad", 0.0)?;
    let rng = RandomStream::new(seed(&map, name)?, CURRENT_STREAM);
    GaussMarkovCurrent::new(mean, time_constant_s, speed_sigma, direction_sigma, rng)
        .map(Current::GaussMarkov)
        .map_err(to_pyerr)
}

/// Exact navigation for None, else noise `{"position_m", "heading_rad", "speed_m_s",
/// "yaw_rate_rad_s", "seed"}` (standard deviations, each 0 if not given).
pub fn sensors(noise: Option<&Bound<'_, PyAny>>) -> PyResult<Sensors<f64>> {
    let Some(noise) = noise.filter(|n| !n.is_none()) else { return Ok(Sensors::Exact) };
    let name = "noise";
    let map = fields(noise, name, &["position_m", "heading_rad", "speed_m_s", "yaw_rate_rad_s", "seed"])?;
    let rng = RandomStream::new(seed(&map, name)?, NOISE_STREAM);
    NavigationNoise::new(
        number_or(&map, name, "position_m", 0.0)?,
        number_or(&map, name, "heading_rad", 0.0)?,
        number_or(&map, name, "speed_m_s", 0.0)?,
        number_or(&map, name, "yaw_rate_rad_s", 0.0)?,
        rng,
    )
    .map(Sensors::Noisy)
    .map_err(to_pyerr)
}

/// `{"points_m": [[x, y], ...], "speeds_m_s": u or [u, ...], "t0_s": 0, "switch_distance_m": 0}`.
pub fn path(waypoints: Option<&Bound<'_, PyAny>>) -> PyResult<Option<WaypointPath<f64>>> {
    let Some(waypoints) = waypoints.filter(|w| !w.is_none()) else { return Ok(None) };
    let name = "waypoints";
    let map = fields(waypoints, name, &["points_m", "speeds_m_s", "t0_s", "switch_distance_m"])?;
    let points_obj = required(&map, name, "points_m")?;
    let items: Vec<Bound<'_, PyAny>> = points_obj
        .try_iter()
        .map_err(|_| config_error(format!("waypoints[\"points_m\"] must be a sequence of [x, y], got {}", describe(points_obj))))?
        .collect::<PyResult<_>>()?;
    let mut points = Vec::with_capacity(items.len());
    for (i, p) in items.iter().enumerate() {
        points.push(vector2(p, &format!("waypoints[\"points_m\"][{i}]"))?);
    }
    let speeds_obj = required(&map, name, "speeds_m_s")?;
    let per_leg: Vec<f64>;
    let speeds = if let Ok(u) = number(speeds_obj, "waypoints[\"speeds_m_s\"]") {
        LegSpeeds::Uniform(u)
    } else {
        let items: Vec<Bound<'_, PyAny>> = speeds_obj
            .try_iter()
            .map_err(|_| config_error(format!("waypoints[\"speeds_m_s\"] must be a number or one per leg, got {}", describe(speeds_obj))))?
            .collect::<PyResult<_>>()?;
        per_leg = items
            .iter()
            .enumerate()
            .map(|(i, v)| number(v, &format!("waypoints[\"speeds_m_s\"][{i}]")))
            .collect::<PyResult<_>>()?;
        LegSpeeds::PerLeg(&per_leg)
    };
    let t0_s = number_or(&map, name, "t0_s", 0.0)?;
    let switch = number_or(&map, name, "switch_distance_m", 0.0)?;
    WaypointPath::new(&points, speeds, t0_s, switch).map(Some).map_err(to_pyerr)
}

/// The limits a condition report checks the steady inputs against, `{"thrust_n": [min, max]
/// or None, "rudder_rad": [min, max] or None}` (a missing key or None: that input has no
/// limit, and no condition), as limits (an input without one spans all finite numbers) and
/// which of the two are given.
pub fn steady_limits(limits: &Bound<'_, PyAny>) -> PyResult<(ActuatorLimits<f64>, [bool; 2])> {
    let name = "limits";
    let map = fields(limits, name, &["thrust_n", "rudder_rad"])?;
    let mut given = [false; 2];
    let mut pairs = [[-f64::MAX, f64::MAX]; 2];
    for (i, key) in ["thrust_n", "rudder_rad"].into_iter().enumerate() {
        if let Some(v) = map.get(key).filter(|v| !v.is_none()) {
            pairs[i] = floats::<2>(v, &format!("limits[{key:?}]"))?;
            given[i] = true;
        }
    }
    let limits = ActuatorLimits::new(pairs[0], pairs[1]).map_err(to_pyerr)?;
    Ok((limits, given))
}
