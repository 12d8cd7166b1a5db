//! The world a `Simulator` flies in, from Python values: `handpos.World`, one description of
//! the current (constant or drifting), the actuator limits, the navigation noise, the plant's
//! terms beyond the model and a waypoint path. Each part is a dict of named values (or a
//! number, a string), refused by name when a key is unknown or a value out of range; a World
//! holds them as given (every key filled in) and the core's values built from them, so that a
//! scenario builds it once and every simulator flown in it copies the same world.

use std::collections::HashMap;
use std::f64::consts::PI;

use handpos_core::nalgebra::Vector2;
use handpos_core::{
    ActuatorDynamics, ActuatorLimits, Actuators, Current, CurvePath, GaussMarkovCurrent, KalmanSettings, LegSpeeds, Navigation,
    NavigationNoise, Plant, QuadraticDamping, RandomStream, RudderLift, Sensors, Vessel, WaypointPath, World,
};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList, PyString, PyTuple, PyType};

use crate::convert::{self, describe, floats, number, vector2};
use crate::errors::{config_error, to_pyerr};
use crate::path::{owned_path, path_dict};

/// The random stream of each random part, under one seed: a drifting current and navigation
/// noise given the same seed still draw independent numbers.
pub const CURRENT_STREAM: u64 = 0;
/// See [`CURRENT_STREAM`].
pub const NOISE_STREAM: u64 = 1;

/// The items of a dict argument `name`, every key one of `allowed`.
pub(crate) fn fields<'py>(obj: &Bound<'py, PyAny>, name: &str, allowed: &[&str]) -> PyResult<HashMap<String, Bound<'py, PyAny>>> {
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

pub(crate) fn required<'a, 'py>(map: &'a HashMap<String, Bound<'py, PyAny>>, name: &str, key: &str) -> PyResult<&'a Bound<'py, PyAny>> {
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

/// Quadratic damping `[X_uu, Y_vv, N_rr]` (SNAME signs, each <= 0), None for None.
fn quadratic(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<QuadraticDamping<f64>>> {
    let Some(q) = obj.filter(|q| !q.is_none()) else { return Ok(None) };
    let [x_uu, y_vv, n_rr] = floats::<3>(q, "quadratic_damping")?;
    let q = QuadraticDamping { x_uu, y_vv, n_rr };
    q.validate().map_err(to_pyerr)?;
    Ok(Some(q))
}

fn lift(name: &str) -> PyResult<RudderLift> {
    match name {
        "constant" => Ok(RudderLift::Constant),
        "speed_squared" => Ok(RudderLift::SpeedSquared),
        other => Err(config_error(format!("rudder_lift must be 'constant' or 'speed_squared', got {other:?}"))),
    }
}

fn lift_name(lift: RudderLift) -> &'static str {
    match lift {
        RudderLift::SpeedSquared => "speed_squared",
        _ => "constant",
    }
}

/// The plant: `vessel` with quadratic damping `[X_uu, Y_vv, N_rr]` (SNAME signs) if given and a
/// rudder-lift law.
pub fn plant(vessel: Vessel<f64>, quadratic_damping: Option<&Bound<'_, PyAny>>, rudder_lift: &str) -> PyResult<Plant<f64>> {
    Plant::new(vessel, quadratic(quadratic_damping)?, lift(rudder_lift)?).map_err(to_pyerr)
}

/// `{"thrust_n": [min, max], "rudder_rad": [min, max]}`, both required.
fn limits(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<ActuatorLimits<f64>>> {
    let Some(limits) = obj.filter(|l| !l.is_none()) else { return Ok(None) };
    let map = fields(limits, "limits", &["thrust_n", "rudder_rad"])?;
    let thrust = floats::<2>(required(&map, "limits", "thrust_n")?, "limits[\"thrust_n\"]")?;
    let rudder = floats::<2>(required(&map, "limits", "rudder_rad")?, "limits[\"rudder_rad\"]")?;
    ActuatorLimits::new(thrust, rudder).map(Some).map_err(to_pyerr)
}

/// The keys of `actuator_dynamics`: rates, time constants, and the output at the start.
const DYNAMICS_KEYS: [&str; 5] =
    ["thrust_rate_n_s", "rudder_rate_rad_s", "thrust_time_constant_s", "rudder_time_constant_s", "initial_f"];

/// `{"thrust_rate_n_s", "rudder_rate_rad_s", "thrust_time_constant_s",
/// "rudder_time_constant_s"}` (each > 0, or absent or None: none) and `"initial_f"`
/// (`[thrust N, rudder rad]`, or absent or None: the first command, clamped). Without any rate
/// or time constant there are no dynamics (None).
fn dynamics(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<ActuatorDynamics<f64>>> {
    let Some(d) = obj.filter(|d| !d.is_none()) else { return Ok(None) };
    let name = "actuator_dynamics";
    let map = fields(d, name, &DYNAMICS_KEYS)?;
    let mut given = [None; 4];
    for (i, key) in DYNAMICS_KEYS[..4].iter().enumerate() {
        if let Some(v) = map.get(*key).filter(|v| !v.is_none()) {
            let x = number(v, &format!("{name}[{key:?}]"))?;
            if !(x > 0.0 && x.is_finite()) {
                return Err(config_error(format!("{name}[{key:?}] must be finite and > 0, got {x:?}")));
            }
            given[i] = Some(x);
        }
    }
    if given.iter().all(Option::is_none) {
        return Ok(None);
    }
    let dynamics = ActuatorDynamics::new(given[0], given[1], given[2], given[3]).map_err(to_pyerr)?;
    match map.get("initial_f").filter(|v| !v.is_none()) {
        None => Ok(Some(dynamics)),
        Some(v) => {
            let a0 = vector2(v, &format!("{name}[\"initial_f\"]"))?;
            dynamics.starting_at(a0).map(Some).map_err(to_pyerr)
        }
    }
}

/// A drifting current's parameters, every key filled in.
#[derive(Debug, Clone, PartialEq)]
struct Drift {
    time_constant_s: f64,
    speed_sigma_m_s: f64,
    direction_sigma_rad: f64,
    seed: u64,
}

/// `{"time_constant_s", "speed_sigma_m_s", "direction_sigma_rad", "seed"}` (the sigmas and
/// the seed 0 if not given).
fn drift(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Drift>> {
    let Some(drift) = obj.filter(|d| !d.is_none()) else { return Ok(None) };
    let name = "current_drift";
    let map = fields(drift, name, &["time_constant_s", "speed_sigma_m_s", "direction_sigma_rad", "seed"])?;
    Ok(Some(Drift {
        time_constant_s: number(required(&map, name, "time_constant_s")?, "current_drift[\"time_constant_s\"]")?,
        speed_sigma_m_s: number_or(&map, name, "speed_sigma_m_s", 0.0)?,
        direction_sigma_rad: number_or(&map, name, "direction_sigma_rad", 0.0)?,
        seed: seed(&map, name)?,
    }))
}

/// The current: constant `mean`, or drifting about it.
fn current(mean: Vector2<f64>, drift: Option<&Drift>) -> PyResult<Current<f64>> {
    let Some(d) = drift else { return Current::constant(mean).map_err(to_pyerr) };
    let rng = RandomStream::new(d.seed, CURRENT_STREAM);
    GaussMarkovCurrent::new(mean, d.time_constant_s, d.speed_sigma_m_s, d.direction_sigma_rad, rng)
        .map(Current::GaussMarkov)
        .map_err(to_pyerr)
}

/// Navigation noise, every key filled in.
#[derive(Debug, Clone, PartialEq)]
struct Noise {
    position_m: f64,
    heading_rad: f64,
    speed_m_s: f64,
    yaw_rate_rad_s: f64,
    seed: u64,
}

const NOISE_KEYS: [&str; 5] = ["position_m", "heading_rad", "speed_m_s", "yaw_rate_rad_s", "seed"];

/// `{"position_m", "heading_rad", "speed_m_s", "yaw_rate_rad_s", "seed"}` (standard
/// deviations, each 0 if not given), None for exact navigation.
fn noise(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Noise>> {
    let Some(noise) = obj.filter(|n| !n.is_none()) else { return Ok(None) };
    let name = "noise";
    let map = fields(noise, name, &NOISE_KEYS)?;
    Ok(Some(Noise {
        position_m: number_or(&map, name, "position_m", 0.0)?,
        heading_rad: number_or(&map, name, "heading_rad", 0.0)?,
        speed_m_s: number_or(&map, name, "speed_m_s", 0.0)?,
        yaw_rate_rad_s: number_or(&map, name, "yaw_rate_rad_s", 0.0)?,
        seed: seed(&map, name)?,
    }))
}

fn sensors(noise: Option<&Noise>) -> PyResult<Sensors<f64>> {
    let Some(n) = noise else { return Ok(Sensors::Exact) };
    let rng = RandomStream::new(n.seed, NOISE_STREAM);
    NavigationNoise::new(n.position_m, n.heading_rad, n.speed_m_s, n.yaw_rate_rad_s, rng)
        .map(Sensors::Noisy)
        .map_err(to_pyerr)
}

/// A navigation filter's settings, every key filled in (SI units, the names of
/// `KalmanSettings`).
#[derive(Debug, Clone, PartialEq)]
struct Filter {
    values: [f64; 10],
}

/// The keys of `navigation` but `"filter"`, in the order of `KalmanSettings::new`.
const FILTER_KEYS: [&str; 10] = [
    "speed_walk_m_s_per_sqrt_s",
    "yaw_rate_walk_rad_s_per_sqrt_s",
    "current_walk_m_s_per_sqrt_s",
    "acceleration_walk_m_s2_per_sqrt_s",
    "yaw_acceleration_walk_rad_s2_per_sqrt_s",
    "position_sigma_m",
    "heading_sigma_rad",
    "speed_sigma_m_s",
    "yaw_rate_sigma_rad_s",
    "initial_current_sigma_m_s",
];

/// The process noises and the initial current sigma when not given: those tuned on
/// lauv-realistic (README, "Navigation filter"; 0.05 deg/s and 0.05 deg/s^2 per sqrt s for yaw,
/// as in the scenario table); the measurement sigmas default to the noise's.
const FILTER_DEFAULTS: [f64; 5] = [0.002, 0.05 * (PI / 180.0), 0.02, 0.001, 0.05 * (PI / 180.0)];
/// See [`FILTER_DEFAULTS`].
const INITIAL_CURRENT_SIGMA_M_S: f64 = 0.3;

/// `{"filter": "none" | "kalman", ...settings}`, None for no filter; the measurement sigmas
/// default to `noise`'s (refused by name when neither is given or the noise's is 0).
fn navigation(obj: Option<&Bound<'_, PyAny>>, noise: Option<&Noise>) -> PyResult<Option<Filter>> {
    let Some(nav) = obj.filter(|n| !n.is_none()) else { return Ok(None) };
    let name = "navigation";
    let mut allowed = vec!["filter"];
    allowed.extend(FILTER_KEYS);
    let map = fields(nav, name, &allowed)?;
    let kind = match map.get("filter") {
        None => "kalman".to_owned(),
        Some(v) => v
            .cast::<PyString>()
            .map_err(|_| config_error(format!("navigation[\"filter\"] must be \"none\" or \"kalman\", got {}", describe(v))))?
            .to_str()?
            .to_owned(),
    };
    match kind.as_str() {
        "none" => {
            if map.len() > 1 {
                return Err(config_error("navigation: settings given with filter = \"none\"".to_owned()));
            }
            return Ok(None);
        }
        "kalman" => {}
        other => return Err(config_error(format!("navigation[\"filter\"] must be \"none\" or \"kalman\", got {other:?}"))),
    }
    let measured = noise.map(|n| [n.position_m, n.heading_rad, n.speed_m_s, n.yaw_rate_rad_s]);
    let mut values = [0.0; 10];
    for (i, key) in FILTER_KEYS.iter().enumerate() {
        values[i] = match (map.get(*key), i) {
            (Some(v), _) => number(v, &format!("navigation[{key:?}]"))?,
            (None, 0..=4) => FILTER_DEFAULTS[i],
            (None, 9) => INITIAL_CURRENT_SIGMA_M_S,
            (None, _) => match measured.map(|m| m[i - 5]).filter(|s| *s > 0.0) {
                Some(sigma) => sigma,
                None => {
                    return Err(config_error(format!(
                        "navigation: missing key {key:?} (it defaults to the noise's standard deviation, which is not given or 0)"
                    )));
                }
            },
        };
    }
    settings(&Filter { values })?;
    Ok(Some(Filter { values }))
}

fn settings(f: &Filter) -> PyResult<KalmanSettings<f64>> {
    let v = f.values;
    KalmanSettings::new(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9]).map_err(to_pyerr)
}

/// The legs' speeds as given: one for all, or one per leg.
#[derive(Debug, Clone, PartialEq)]
enum Speeds {
    Uniform(f64),
    PerLeg(Vec<f64>),
}

/// A waypoint path as given, every key filled in (in a World, one speed per leg).
#[derive(Debug, Clone, PartialEq)]
struct Waypoints {
    points_m: Vec<Vector2<f64>>,
    speeds_m_s: Speeds,
    t0_s: f64,
    switch_distance_m: f64,
}

impl Waypoints {
    fn path(&self) -> PyResult<WaypointPath<f64>> {
        let speeds = match &self.speeds_m_s {
            Speeds::Uniform(u) => LegSpeeds::Uniform(*u),
            Speeds::PerLeg(v) => LegSpeeds::PerLeg(v),
        };
        WaypointPath::new(&self.points_m, speeds, self.t0_s, self.switch_distance_m).map_err(to_pyerr)
    }
}

/// `{"points_m": [[x, y], ...], "speeds_m_s": u or [u, ...], "t0_s": 0, "switch_distance_m": 0}`.
fn waypoints(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Waypoints>> {
    let Some(waypoints) = obj.filter(|w| !w.is_none()) else { return Ok(None) };
    let name = "waypoints";
    let map = fields(waypoints, name, &["points_m", "speeds_m_s", "t0_s", "switch_distance_m"])?;
    let points_obj = required(&map, name, "points_m")?;
    let items: Vec<Bound<'_, PyAny>> = points_obj
        .try_iter()
        .map_err(|_| config_error(format!("waypoints[\"points_m\"] must be a sequence of [x, y], got {}", describe(points_obj))))?
        .collect::<PyResult<_>>()?;
    let mut points_m = Vec::with_capacity(items.len());
    for (i, p) in items.iter().enumerate() {
        points_m.push(vector2(p, &format!("waypoints[\"points_m\"][{i}]"))?);
    }
    let speeds_obj = required(&map, name, "speeds_m_s")?;
    let speeds_m_s = if let Ok(u) = number(speeds_obj, "waypoints[\"speeds_m_s\"]") {
        Speeds::Uniform(u)
    } else {
        let items: Vec<Bound<'_, PyAny>> = speeds_obj
            .try_iter()
            .map_err(|_| config_error(format!("waypoints[\"speeds_m_s\"] must be a number or one per leg, got {}", describe(speeds_obj))))?
            .collect::<PyResult<_>>()?;
        Speeds::PerLeg(
            items
                .iter()
                .enumerate()
                .map(|(i, v)| number(v, &format!("waypoints[\"speeds_m_s\"][{i}]")))
                .collect::<PyResult<_>>()?,
        )
    };
    let t0_s = number_or(&map, name, "t0_s", 0.0)?;
    let switch_distance_m = number_or(&map, name, "switch_distance_m", 0.0)?;
    Ok(Some(Waypoints { points_m, speeds_m_s, t0_s, switch_distance_m }))
}

/// The path of a `waypoints` dict as `World` takes it, for `handpos.Mission`.
pub(crate) fn waypoint_path(obj: &Bound<'_, PyAny>) -> PyResult<WaypointPath<f64>> {
    match waypoints(Some(obj))? {
        Some(w) => w.path(),
        None => Err(config_error("waypoints must be a dict {\"points_m\": [[x, y], ...], \"speeds_m_s\": ...}, got None".into())),
    }
}

/// The keys of a World's `path`.
const CURVE_KEYS: [&str; 4] = ["path", "speed_m_s", "s0_m", "t0_s"];

/// `{"path": <path dict> (crate::path), "speed_m_s": u (m/s, > 0), "s0_m": m, "t0_s": s}`:
/// the curved path flown and the reference's schedule on it, at arc length `s0_m` at `t0_s`
/// (both 0 if not given), None for none. Each value is refused naming its key.
fn curve(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<CurvePath<f64>>> {
    let Some(c) = obj.filter(|c| !c.is_none()) else { return Ok(None) };
    let name = "path";
    let map = fields(c, name, &CURVE_KEYS)?;
    let path = owned_path(required(&map, name, "path")?, "path[\"path\"]")?;
    let speed_m_s = number(required(&map, name, "speed_m_s")?, "path[\"speed_m_s\"]")?;
    if !(speed_m_s > 0.0 && speed_m_s.is_finite()) {
        return Err(config_error(format!("path[\"speed_m_s\"] must be finite and > 0, got {speed_m_s:?}")));
    }
    let mut schedule = [0.0; 2];
    for (i, key) in ["s0_m", "t0_s"].into_iter().enumerate() {
        schedule[i] = number_or(&map, name, key, 0.0)?;
        if !schedule[i].is_finite() {
            return Err(config_error(format!("path[{key:?}] must be finite, got {:?}", schedule[i])));
        }
    }
    CurvePath::new(path, speed_m_s, schedule[0], schedule[1]).map(Some).map_err(to_pyerr)
}

/// `True` or `False`, or None for the default.
fn flag(obj: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<Option<bool>> {
    let Some(v) = obj.filter(|v| !v.is_none()) else { return Ok(None) };
    v.cast::<PyBool>()
        .map(|b| Some(b.is_true()))
        .map_err(|_| config_error(format!("{name} must be True or False, got {}", describe(v))))
}

/// The world a vehicle flies in, everything but the vessel, the controller, the start and
/// the step.
///
/// ``World(current_m_s, *, current_drift=None, limits=None, anti_windup=None, noise=None,
/// quadratic_damping=None, rudder_lift="constant", waypoints=None, actuator_dynamics=None,
/// navigation=None, path=None)``; every part but the
/// current is optional, and ``World(current_m_s)`` alone is the paper's world:
///
/// - ``current_m_s``: ``[V_x, V_y]`` (NED, m/s), the constant current (Assumption 4), or the
///   mean of a drifting one;
/// - ``current_drift``: ``{"time_constant_s": s, "speed_sigma_m_s": m/s,
///   "direction_sigma_rad": rad, "seed": int}``, a Gauss-Markov current about that mean
///   (sigmas and seed 0 if not given);
/// - ``limits``: ``{"thrust_n": [min, max] (N), "rudder_rad": [min, max] (rad)}``, the
///   applied inputs clamped to them;
/// - ``anti_windup``: whether the controller is told which input is saturated (conditional
///   integration); default True with ``limits`` or ``actuator_dynamics``, False without;
/// - ``actuator_dynamics``: ``{"thrust_rate_n_s": N/s, "rudder_rate_rad_s": rad/s,
///   "thrust_time_constant_s": s, "rudder_time_constant_s": s, "initial_f": [N, rad]}``, each
///   optional (> 0; without any rate or time constant, none): rate limits and first-order lags
///   of the thruster and the fin servo, stepped at the sampling instants (hold sampling only),
///   from the output ``initial_f`` (default: the first command, clamped);
/// - ``noise``: ``{"position_m": m, "heading_rad": rad, "speed_m_s": m/s, "yaw_rate_rad_s":
///   rad/s, "seed": int}``, standard deviations of what the controller measures (each 0 if
///   not given);
/// - ``quadratic_damping``: ``[X_uu kg/m, Y_vv kg/m, N_rr kg m^2]`` (SNAME signs, each <= 0)
///   and ``rudder_lift`` (``"constant"`` or ``"speed_squared"``): the plant's terms beyond the
///   model of eq. (1);
/// - ``waypoints``: ``{"points_m": [[x, y], ...] (m), "speeds_m_s": u or [u per leg] (m/s),
///   "t0_s": s, "switch_distance_m": m}``, a path of legs the simulator switches along;
/// - ``path``: ``{"path": {"kind": "circle", ...}, "speed_m_s": m/s, "s0_m": m, "t0_s": s}``,
///   a curved path (a segment, arc, circle, waypoints with rounded corners or a spline: the
///   dicts of ``handpos_py::path``) the simulator flies instead of the controller's line, the
///   reference at arc length ``s0_m`` at ``t0_s`` (both default 0) moving at ``speed_m_s``
///   (hold sampling only); not with ``waypoints``;
/// - ``navigation``: ``{"filter": "kalman", "speed_walk_m_s_per_sqrt_s": m/s/sqrt(s),
///   "yaw_rate_walk_rad_s_per_sqrt_s": rad/s/sqrt(s), "current_walk_m_s_per_sqrt_s":
///   m/s/sqrt(s), "acceleration_walk_m_s2_per_sqrt_s": m/s^2/sqrt(s),
///   "yaw_acceleration_walk_rad_s2_per_sqrt_s": rad/s^2/sqrt(s), "position_sigma_m": m, "heading_sigma_rad": rad, "speed_sigma_m_s": m/s,
///   "yaw_rate_sigma_rad_s": rad/s, "initial_current_sigma_m_s": m/s}``, a Kalman filter
///   between the sensors and the controller (the core's ``navigation`` module: process noises
///   0.002, 0.05 deg, 0.02, 0.001, 0.05 deg in these units and initial current sigma 0.3 if
///   not given, measurement sigmas the noise's); ``{"filter": "none"}`` or None: no filter.
///
/// Each part is checked here and a bad one refused by name. Immutable; its properties return
/// the parts with every key filled in. Compares by its parts (``==``), pickles and copies.
/// A Simulator copies the world it is given, so one World flown by several simulators (a
/// batch) gives each the same start: the same seeds draw the same numbers.
#[pyclass(name = "World", module = "handpos._handpos", frozen, eq)]
#[derive(Debug, Clone)]
pub struct PyWorld {
    current_m_s: Vector2<f64>,
    drift: Option<Drift>,
    limits: Option<ActuatorLimits<f64>>,
    dynamics: Option<ActuatorDynamics<f64>>,
    noise: Option<Noise>,
    quadratic: Option<QuadraticDamping<f64>>,
    lift: RudderLift,
    waypoints: Option<Waypoints>,
    navigation: Option<Filter>,
    /// Built from the parts above (and the anti-windup flag, which only it holds).
    core: World<f64>,
    path: Option<WaypointPath<f64>>,
    /// The curved path, as given (its own description: it compares, and is rebuilt, by it).
    curve: Option<CurvePath<f64>>,
}

/// Equal parts: the core's values are built from them (a path of one speed and one of that
/// speed per leg are one path, though the core may hold them apart).
impl PartialEq for PyWorld {
    fn eq(&self, other: &Self) -> bool {
        self.current_m_s == other.current_m_s
            && self.drift == other.drift
            && self.limits == other.limits
            && self.dynamics == other.dynamics
            && self.core.anti_windup == other.core.anti_windup
            && self.noise == other.noise
            && self.quadratic == other.quadratic
            && self.lift == other.lift
            && self.waypoints == other.waypoints
            && self.navigation == other.navigation
            && self.curve == other.curve
    }
}

impl PyWorld {
    /// The paper's world: a constant current, nothing else.
    pub fn paper(current_m_s: Vector2<f64>) -> PyResult<Self> {
        Ok(Self {
            current_m_s,
            drift: None,
            limits: None,
            dynamics: None,
            noise: None,
            quadratic: None,
            lift: RudderLift::Constant,
            waypoints: None,
            navigation: None,
            core: World::paper(current_m_s).map_err(to_pyerr)?,
            path: None,
            curve: None,
        })
    }

    /// The core's world (current, actuators, anti-windup, sensors), to copy into a simulator.
    pub fn core(&self) -> &World<f64> {
        &self.core
    }

    /// The waypoint path, if any.
    pub fn path(&self) -> Option<&WaypointPath<f64>> {
        self.path.as_ref()
    }

    /// The curved path and its schedule, if any (a simulator flies it by `Simulator::on_path`).
    pub fn curve(&self) -> Option<&CurvePath<f64>> {
        self.curve.as_ref()
    }

    /// The plant: `vessel` with this world's quadratic damping and rudder lift.
    pub fn plant(&self, vessel: Vessel<f64>) -> PyResult<Plant<f64>> {
        Plant::new(vessel, self.quadratic, self.lift).map_err(to_pyerr)
    }

    /// The parts that differ from the paper's world, as keyword arguments of `World(...)`.
    fn parts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        if let Some(v) = self.current_drift(py)? {
            d.set_item("current_drift", v)?;
        }
        if let Some(v) = self.limits(py)? {
            d.set_item("limits", v)?;
        }
        if let Some(v) = self.actuator_dynamics(py)? {
            d.set_item("actuator_dynamics", v)?;
        }
        if self.core.anti_windup != (self.limits.is_some() || self.dynamics.is_some()) {
            d.set_item("anti_windup", self.core.anti_windup)?;
        }
        if let Some(v) = self.noise(py)? {
            d.set_item("noise", v)?;
        }
        if let Some(v) = self.quadratic_damping() {
            d.set_item("quadratic_damping", v)?;
        }
        if self.lift != RudderLift::Constant {
            d.set_item("rudder_lift", lift_name(self.lift))?;
        }
        if let Some(v) = self.waypoints(py)? {
            d.set_item("waypoints", v)?;
        }
        if let Some(v) = self.navigation(py)? {
            d.set_item("navigation", v)?;
        }
        if let Some(v) = self.path_parts(py)? {
            d.set_item("path", v)?;
        }
        Ok(d)
    }
}

#[pymethods]
impl PyWorld {
    #[new]
    #[pyo3(signature = (
        current_m_s, *, current_drift = None, limits = None, anti_windup = None, noise = None,
        quadratic_damping = None, rudder_lift = "constant", waypoints = None, actuator_dynamics = None, navigation = None,
        path = None
    ))]
    // One argument per part of the world, each named and keyword-only.
    #[allow(clippy::too_many_arguments)]
    fn new(
        current_m_s: &Bound<'_, PyAny>,
        current_drift: Option<&Bound<'_, PyAny>>,
        limits: Option<&Bound<'_, PyAny>>,
        anti_windup: Option<&Bound<'_, PyAny>>,
        noise: Option<&Bound<'_, PyAny>>,
        quadratic_damping: Option<&Bound<'_, PyAny>>,
        #[pyo3(from_py_with = convert::rudder_lift)] rudder_lift: &str,
        waypoints: Option<&Bound<'_, PyAny>>,
        actuator_dynamics: Option<&Bound<'_, PyAny>>,
        navigation: Option<&Bound<'_, PyAny>>,
        path: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mean = vector2(current_m_s, "current_m_s")?;
        let drift = drift(current_drift)?;
        let current = current(mean, drift.as_ref())?;
        let limits = self::limits(limits)?;
        let dynamics = self::dynamics(actuator_dynamics)?;
        // Anti-windup is on by default where there are limits (magnitude or rate) to wind up
        // against.
        let anti_windup = flag(anti_windup, "anti_windup")?.unwrap_or(limits.is_some() || dynamics.is_some());
        let noise = self::noise(noise)?;
        let sensors = sensors(noise.as_ref())?;
        let navigation = self::navigation(navigation, noise.as_ref())?;
        let core_navigation = navigation.as_ref().map(settings).transpose()?.map_or(Navigation::None, Navigation::Kalman);
        let quadratic = quadratic(quadratic_damping)?;
        let lift = lift(rudder_lift)?;
        let mut waypoints = self::waypoints(waypoints)?;
        let curve = self::curve(path)?;
        if curve.is_some() && waypoints.is_some() {
            return Err(config_error(
                "path and waypoints cannot be combined: give waypoints (legs switched one after the other) or path (one curve, \
                 e.g. {\"kind\": \"rounded\", ...} for waypoints with rounded corners)"
                    .to_owned(),
            ));
        }
        let path = waypoints.as_ref().map(Waypoints::path).transpose()?;
        // One speed for all legs is that speed on each: the same path, an equal World.
        if let Some(w) = waypoints.as_mut()
            && let Speeds::Uniform(u) = w.speeds_m_s
        {
            w.speeds_m_s = Speeds::PerLeg(vec![u; w.points_m.len().saturating_sub(1)]);
        }
        let actuators = limits.map_or(Actuators::Ideal, Actuators::Limited);
        let core = World::paper(mean)
            .map_err(to_pyerr)?
            .with_current(current)
            .with_actuators(actuators, anti_windup)
            .with_actuator_dynamics(dynamics)
            .with_sensors(sensors)
            .with_navigation(core_navigation);
        Ok(Self { current_m_s: mean, drift, limits, dynamics, noise, quadratic, lift, waypoints, navigation, core, path, curve })
    }

    /// The current ``(V_x, V_y)`` (NED, m/s): constant, or the mean of a drifting one.
    #[getter]
    fn current_m_s(&self) -> (f64, f64) {
        (self.current_m_s.x, self.current_m_s.y)
    }

    /// The Gauss-Markov drift ``{"time_constant_s", "speed_sigma_m_s",
    /// "direction_sigma_rad", "seed"}`` (s, m/s, rad), or None for a constant current.
    #[getter]
    fn current_drift<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(d) = &self.drift else { return Ok(None) };
        let out = PyDict::new(py);
        out.set_item("time_constant_s", d.time_constant_s)?;
        out.set_item("speed_sigma_m_s", d.speed_sigma_m_s)?;
        out.set_item("direction_sigma_rad", d.direction_sigma_rad)?;
        out.set_item("seed", d.seed)?;
        Ok(Some(out))
    }

    /// ``{"thrust_n": [min, max], "rudder_rad": [min, max]}`` (N, rad), or None for ideal
    /// actuators.
    #[getter]
    fn limits<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(l) = &self.limits else { return Ok(None) };
        let out = PyDict::new(py);
        out.set_item("thrust_n", l.thrust_n().to_vec())?;
        out.set_item("rudder_rad", l.rudder_rad().to_vec())?;
        Ok(Some(out))
    }

    /// The actuators' rate limits and lags ``{"thrust_rate_n_s", "rudder_rate_rad_s",
    /// "thrust_time_constant_s", "rudder_time_constant_s", "initial_f"}`` (N/s, rad/s, s, s,
    /// [N, rad]; None where absent), or None for actuators that make each command at once.
    #[getter]
    fn actuator_dynamics<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(d) = &self.dynamics else { return Ok(None) };
        let out = PyDict::new(py);
        out.set_item("thrust_rate_n_s", d.thrust_rate_n_s())?;
        out.set_item("rudder_rate_rad_s", d.rudder_rate_rad_s())?;
        out.set_item("thrust_time_constant_s", d.thrust_time_constant_s())?;
        out.set_item("rudder_time_constant_s", d.rudder_time_constant_s())?;
        out.set_item("initial_f", d.initial_f().map(|a| vec![a.x, a.y]))?;
        Ok(Some(out))
    }

    /// Whether the controller is told which input is saturated (conditional integration).
    #[getter]
    fn anti_windup(&self) -> bool {
        self.core.anti_windup
    }

    /// The navigation noise's standard deviations ``{"position_m", "heading_rad",
    /// "speed_m_s", "yaw_rate_rad_s"}`` and its ``"seed"``, or None for exact navigation.
    #[getter]
    fn noise<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(n) = &self.noise else { return Ok(None) };
        let out = PyDict::new(py);
        for (key, value) in NOISE_KEYS.iter().zip([n.position_m, n.heading_rad, n.speed_m_s, n.yaw_rate_rad_s]) {
            out.set_item(*key, value)?;
        }
        out.set_item("seed", n.seed)?;
        Ok(Some(out))
    }

    /// The plant's quadratic damping ``(X_uu, Y_vv, N_rr)`` (kg/m, kg/m, kg m^2), or None.
    #[getter]
    fn quadratic_damping(&self) -> Option<(f64, f64, f64)> {
        self.quadratic.map(|q| (q.x_uu, q.y_vv, q.n_rr))
    }

    /// How the rudder's force depends on the speed: ``"constant"`` (the model's) or
    /// ``"speed_squared"``.
    #[getter]
    fn rudder_lift(&self) -> &'static str {
        lift_name(self.lift)
    }

    /// The waypoint path ``{"points_m", "speeds_m_s" (one per leg), "t0_s",
    /// "switch_distance_m"}``, or None for the controller's own line.
    #[getter]
    fn waypoints<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(w) = &self.waypoints else { return Ok(None) };
        let out = PyDict::new(py);
        let points: Vec<Vec<f64>> = w.points_m.iter().map(|p| vec![p.x, p.y]).collect();
        out.set_item("points_m", points)?;
        match &w.speeds_m_s {
            Speeds::Uniform(u) => out.set_item("speeds_m_s", *u)?,
            Speeds::PerLeg(v) => out.set_item("speeds_m_s", PyList::new(py, v)?)?,
        }
        out.set_item("t0_s", w.t0_s)?;
        out.set_item("switch_distance_m", w.switch_distance_m)?;
        Ok(Some(out))
    }

    /// The curved path ``{"path": <path dict, every key filled in>, "speed_m_s", "s0_m",
    /// "t0_s"}`` (m/s, m, s), or None for the controller's own line (or waypoints).
    #[getter(path)]
    fn path_parts<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(c) = &self.curve else { return Ok(None) };
        let out = PyDict::new(py);
        out.set_item("path", path_dict(py, c.path())?)?;
        out.set_item("speed_m_s", c.speed_m_s())?;
        out.set_item("s0_m", c.s0_m())?;
        out.set_item("t0_s", c.t0_s())?;
        Ok(Some(out))
    }

    /// The navigation filter ``{"filter": "kalman", ...}`` with every setting filled in (SI
    /// units), or None for no filter.
    #[getter]
    fn navigation<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(f) = &self.navigation else { return Ok(None) };
        let out = PyDict::new(py);
        out.set_item("filter", "kalman")?;
        for (key, value) in FILTER_KEYS.iter().zip(f.values) {
            out.set_item(*key, value)?;
        }
        Ok(Some(out))
    }

    /// ``World((V_x, V_y), part=...)`` with the parts that differ from the paper's world.
    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let mut out = format!("World(({:?}, {:?})", self.current_m_s.x, self.current_m_s.y);
        for (key, value) in self.parts(py)?.iter() {
            out.push_str(&format!(", {}={}", key, value.repr()?));
        }
        out.push(')');
        Ok(out)
    }

    /// A World from ``current_m_s`` and the dict of its other parts (for unpickling).
    #[classmethod]
    fn _from_parts<'py>(cls: &Bound<'py, PyType>, current_m_s: &Bound<'py, PyAny>, parts: &Bound<'py, PyDict>) -> PyResult<Bound<'py, PyAny>> {
        cls.call((current_m_s,), Some(parts))
    }

    /// Pickling and ``copy.deepcopy``: rebuilt from its arguments by ``World._from_parts``.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let restore = py.get_type::<Self>().getattr("_from_parts")?;
        let args = (self.current_m_s(), self.parts(py)?).into_pyobject(py)?;
        Ok((restore, args))
    }
}

/// The `world` argument of a Simulator: a `World`, or a plain current `[V_x, V_y]` (NED,
/// m/s) for the paper's world.
pub fn world_arg(obj: &Bound<'_, PyAny>) -> PyResult<Py<PyWorld>> {
    if let Ok(w) = obj.cast::<PyWorld>() {
        return Ok(w.clone().unbind());
    }
    let current = vector2(obj, "world").map_err(|e| {
        let why = e.value(obj.py()).str().map(|s| s.to_string()).unwrap_or_default();
        config_error(format!("{why} (world is a handpos.World or the current [V_x, V_y], m/s)"))
    })?;
    Py::new(obj.py(), PyWorld::paper(current)?)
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
