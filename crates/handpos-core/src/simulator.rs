//! A plant and a controller, stepped at a fixed rate with RK4, in a world: the current, the
//! actuators between the controller and the plant, the sensors between the plant and the
//! controller, and the reference the controller follows (a line, or waypoints leg by leg).
//! Each of these is a small part of its own ([`crate::environment`], [`crate::actuators`],
//! [`crate::sensors`], [`crate::navigation`], [`crate::reference`], [`crate::plant`]); the
//! simulator only wires them.

use nalgebra::{SVector, Vector2, Vector6};

use crate::actuators::{ActuatorDynamics, ActuatorStep, Actuators, Saturation};
use crate::autopilot::Autopilot;
use crate::controller::{ControlOutput, Controller, Mode};
use crate::curve::{steady_on_path, water_velocity, CurvePath, LocalFrame, SteadyOnPath};
use crate::environment::Current;
use crate::error::{finite, finite_time, positive, Error};
use crate::integration::hold_step;
use crate::navigation::{KalmanFilter, Navigation};
use crate::path::Path;
use crate::plant::Plant;
use crate::reference::WaypointPath;
use crate::rk4::rk4_increment_from;
use crate::sensors::Sensors;
use crate::vessel::{Vessel, VesselState};
use crate::real::{c, to_f64, Real};

/// How the controller is sampled inside a step.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Sampling {
    /// Once at the start of each step, its output held over the step (zero-order hold), as an
    /// embedded autopilot runs it; the integral states by the trapezoid rule.
    #[default]
    Hold,
    /// Inside every RK4 stage, with the integral states part of the integrated state: the
    /// continuous-time closed loop that Theorem 1 is about.
    Continuous,
}

/// The region a run must stay in; leaving it (or any value becoming non-finite) stops the run
/// with [`Error::Diverged`]. The defaults are far outside anything a marine vehicle does and
/// far inside what floats hold, so they only catch runs that have blown up.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope<T: Real> {
    /// Largest |x|, |y| of the pivot point (m). Default 1e7 (beyond the Earth's size).
    pub max_position_m: T,
    /// Largest |u_r|, |v_r| (m/s). Default 1e3.
    pub max_speed_m_s: T,
    /// Largest |r| (rad/s). Default 1e3.
    pub max_yaw_rate_rad_s: T,
    /// Largest |psi| (rad); psi is not wrapped, so it may wind up. Default 1e6.
    pub max_heading_rad: T,
}

impl<T: Real> Default for Envelope<T> {
    fn default() -> Self {
        Self {
            max_position_m: c(1e7),
            max_speed_m_s: c(1e3),
            max_yaw_rate_rad_s: c(1e3),
            max_heading_rad: c(1e6),
        }
    }
}

impl<T: Real> Envelope<T> {
    /// An envelope with the given bounds (each > 0).
    pub fn new(max_position_m: T, max_speed_m_s: T, max_yaw_rate_rad_s: T, max_heading_rad: T) -> Result<Self, Error> {
        Ok(Self {
            max_position_m: positive("envelope max position (m)", max_position_m)?,
            max_speed_m_s: positive("envelope max speed (m/s)", max_speed_m_s)?,
            max_yaw_rate_rad_s: positive("envelope max yaw rate (rad/s)", max_yaw_rate_rad_s)?,
            max_heading_rad: positive("envelope max heading (rad)", max_heading_rad)?,
        })
    }

    /// The first quantity outside the envelope (NaN counts as outside), if any.
    #[inline]
    pub fn violation(&self, s: &VesselState<T>) -> Option<(&'static str, T)> {
        let checks = [
            ("x (m)", s.position_m.x, self.max_position_m),
            ("y (m)", s.position_m.y, self.max_position_m),
            ("psi (rad)", s.heading_rad, self.max_heading_rad),
            ("u_r (m/s)", s.velocity.x, self.max_speed_m_s),
            ("v_r (m/s)", s.velocity.y, self.max_speed_m_s),
            ("r (rad/s)", s.velocity.z, self.max_yaw_rate_rad_s),
        ];
        checks.into_iter().find(|(_, x, max)| !(x.abs() <= *max)).map(|(what, x, _)| (what, x))
    }
}

/// One recorded instant: the state, what the controller saw of it and the control output
/// computed from that (the output applied over the following step in `hold` sampling, clamped
/// by the actuators).
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<T: Real> {
    /// Steps taken so far.
    pub step: u64,
    /// Time (s), f64 whatever `T` (see [`crate::Line`]).
    pub t_s: f64,
    /// Vessel state.
    pub state: VesselState<T>,
    /// The state the controller was given: `state`, or `state` with navigation noise, or,
    /// with a navigation filter ([`World::navigation`]), the filter's estimate from the
    /// measurements so far (the raw measurement is not kept).
    pub measured: VesselState<T>,
    /// The point the controller steers (`h`; the pivot for ILOS) of the true `state`, NED (m).
    /// With noise, `output.hand_position_m` is that of the measured state.
    pub hand_position_m: Vector2<T>,
    /// The error of that point against the reference, line frame `[along, cross]` (m), of the
    /// true `state`: what a run is judged on. With noise, `output.error_m` is the measured one
    /// the controller acted on.
    pub error_m: Vector2<T>,
    /// Control output at the measured state; `output.f` is the commanded input.
    pub output: ControlOutput<T>,
    /// The input applied over the following step (`[thrust N, rudder rad]`): `output.f`
    /// clamped by the actuators, or with [`World::actuator_dynamics`] the actuator's output at
    /// the step's end ([`ActuatorDynamics`]).
    pub applied_f: Vector2<T>,
    /// Which applied input is at a limit: its magnitude limit, or its rate limit
    /// ([`ActuatorDynamics`]); what the controller's anti-windup is told.
    pub saturation: Saturation,
    /// The true current over the following step (NED, m/s).
    pub current_m_s: Vector2<T>,
    /// The active leg of a waypoint path (0 for a line); on a curved path its leg at
    /// `path_s_m` ([`crate::path::Path::leg_at`]: a rounded path's leg, a spline's piece).
    pub leg: usize,
    /// On a curved path ([`Simulator::on_path`]): the arc length of the point the controller
    /// was measured against (the reference in tracking, the projection in path following and
    /// ILOS), m; 0 without one.
    #[cfg_attr(feature = "serde", serde(default = "crate::real::zero"))]
    pub path_s_m: T,
    /// On a curved path: the quasi-steady state at that point in the true current
    /// ([`crate::curve::steady_on_path`]), what the verdict judges the heading and yaw rate
    /// against there; `None` without a curved path, or where it does not exist.
    #[cfg_attr(feature = "serde", serde(default = "crate::real::none"))]
    pub path_steady: Option<SteadyOnPath<T>>,
}

/// The world a [`Simulator`] runs in beyond its plant and controller. [`World::paper`] is the
/// paper's: a constant current, ideal actuators, exact navigation.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub struct World<T: Real> {
    /// The current.
    pub current: Current<T>,
    /// The actuators' magnitude limits.
    pub actuators: Actuators<T>,
    /// The actuators' rate limits and lags (`None`: each command is applied at once, the
    /// paper's assumption and the default).
    pub actuator_dynamics: Option<ActuatorDynamics<T>>,
    /// Whether the controller is told which input is saturated (conditional integration,
    /// [`Controller::set_saturation`]).
    pub anti_windup: bool,
    /// What the controller sees.
    pub sensors: Sensors<T>,
    /// What stands between the sensors and the controller ([`Navigation::None`]: nothing).
    pub navigation: Navigation<T>,
}

impl<T: Real> World<T> {
    /// The paper's world: the constant current `current_m_s` (NED, m/s), ideal actuators,
    /// exact navigation.
    pub fn paper(current_m_s: Vector2<T>) -> Result<Self, Error> {
        Ok(Self {
            current: Current::constant(current_m_s)?,
            actuators: Actuators::Ideal,
            actuator_dynamics: None,
            anti_windup: false,
            sensors: Sensors::Exact,
            navigation: Navigation::None,
        })
    }

    /// This world with another current.
    pub fn with_current(mut self, current: Current<T>) -> Self {
        self.current = current;
        self
    }

    /// This world with actuators, and anti-windup on or off.
    pub fn with_actuators(mut self, actuators: Actuators<T>, anti_windup: bool) -> Self {
        self.actuators = actuators;
        self.anti_windup = anti_windup;
        self
    }

    /// This world with actuator dynamics (rate limits, lags; `None` for none), beside the
    /// magnitude limits of [`World::with_actuators`].
    pub fn with_actuator_dynamics(mut self, dynamics: Option<ActuatorDynamics<T>>) -> Self {
        self.actuator_dynamics = dynamics;
        self
    }

    /// This world with other sensors.
    pub fn with_sensors(mut self, sensors: Sensors<T>) -> Self {
        self.sensors = sensors;
        self
    }

    /// Refuses `sampling` if this world needs the sampling instants that only `hold` sampling
    /// has (a controller evaluated inside every RK4 stage has none): navigation noise is drawn
    /// there, a navigation filter runs there, actuator dynamics are stepped there.
    pub(crate) fn check_sampling(&self, sampling: Sampling, dt_s: T) -> Result<(), Error> {
        if sampling != Sampling::Continuous {
            return Ok(());
        }
        // Each message names its own part only: the Python layer finds the scenario table a
        // message is about by the words in it.
        let (name, expected) = if matches!(self.sensors, Sensors::Noisy(_)) {
            ("navigation noise with continuous sampling", "hold sampling (noise is drawn at the controller's sampling instants)")
        } else if !matches!(self.navigation, Navigation::None) {
            ("navigation filter with continuous sampling", "hold sampling (the filter runs at the controller's sampling instants)")
        } else if self.actuator_dynamics.is_some() {
            (
                "actuator dynamics with continuous sampling",
                "hold sampling (the actuator's output is stepped at the controller's sampling instants)",
            )
        } else {
            return Ok(());
        };
        Err(Error::InvalidParameter { name, value: to_f64(dt_s), expected })
    }

    /// This world with a navigation filter (or none).
    pub fn with_navigation(mut self, navigation: Navigation<T>) -> Self {
        self.navigation = navigation;
        self
    }
}

/// A waypoint path being flown: the path, the active leg and when its reference passed the
/// leg's first waypoint.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
struct Flight<T: Real> {
    path: WaypointPath<T>,
    leg: usize,
    leg_start_s: f64,
    /// In tracking, when the reference leaves the active leg (s; infinite on the last leg):
    /// the step needs no geometry before then. Not saved: restoring computes it again.
    #[cfg_attr(feature = "serde", serde(skip))]
    leg_end_s: f64,
}

impl<T: Real> Flight<T> {
    fn new(path: WaypointPath<T>, leg: usize, leg_start_s: f64) -> Self {
        let leg_end_s = Self::end_of(&path, leg, leg_start_s);
        Self { path, leg, leg_start_s, leg_end_s }
    }

    fn end_of(path: &WaypointPath<T>, leg: usize, leg_start_s: f64) -> f64 {
        let waypoints = path.waypoints();
        if leg >= waypoints.last_leg() {
            f64::INFINITY
        } else {
            leg_start_s + waypoints.leg_duration_s(leg).unwrap_or(f64::INFINITY)
        }
    }
}

/// A curved path being flown: the path and the arc length the controller was last measured
/// at (the projection's hint in path following).
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
struct CurveFlight<T: Real> {
    path: CurvePath<T>,
    s_m: T,
}

impl<T: Real> CurveFlight<T> {
    /// The local frame of the controller at `t_s` for `measured` ([`crate::curve`]): the
    /// reference's in tracking, the projection's of the steered point (`h`, or the pivot for
    /// ILOS) otherwise, searched near the last one (over the whole path if `global`, or if
    /// that fails). Remembers its arc length.
    #[inline(never)]
    fn frame(&mut self, controller: &Autopilot<T>, t_s: f64, measured: &VesselState<T>, trig: (T, T), dt_s: T, global: bool) -> Result<LocalFrame<T>, Error> {
        let frame = if controller.mode() == Mode::Tracking {
            self.path.tracking_frame(t_s)?
        } else {
            let l = controller.hand_distance_m();
            let point = measured.position_m + Vector2::new(trig.1, trig.0) * l;
            let velocity = water_velocity(measured, trig, l);
            let projection = if global {
                self.path.project_globally(&point, self.s_m)
            } else {
                // Far wider than a step's travel, narrow enough to stay on this part of the path.
                let window = (velocity.norm() + self.path.speed_m_s()) * dt_s * c(4.0) + c(2.0);
                self.path.project(&point, self.s_m, window)
            };
            self.path.following_frame(t_s, &projection, &velocity, &controller.current_estimate_ned_m_s())?
        };
        self.s_m = frame.point.s_m;
        Ok(frame)
    }
}

/// The quasi-steady state at the frame's point in `current_m_s`, for the sample: of the
/// controller's model, as a line's predicted heading is ([`crate::check_conditions`]). With a
/// plant unlike the model (quadratic damping, another vessel) a turn's sway differs, and the
/// heading the verdict expects on a curve with it.
fn steady_at<T: Real>(controller: &Autopilot<T>, path: &CurvePath<T>, frame: &LocalFrame<T>, current_m_s: Vector2<T>) -> Option<SteadyOnPath<T>> {
    let k = match controller {
        Autopilot::HandPosition(c) => c.coefficients(),
        Autopilot::Ilos(c) => c.coefficients(),
    };
    steady_on_path(k, controller.steering(), &frame.point, path.speed_m_s(), current_m_s)
}

/// Refuses a controller a curved path cannot fly ([`Simulator::on_path`]), by name: the
/// shaping for getting under way, and in tracking different gains along and across.
fn check_curve_controller<T: Real>(controller: &Autopilot<T>) -> Result<(), Error> {
    if let Autopilot::HandPosition(c) = controller {
        if c.approach().is_some() {
            return Err(Error::InvalidParameter {
                name: "curved path: the shaping for getting under way (approach)",
                value: 1.0,
                expected: "none: the shaping is written for a straight line",
            });
        }
        let g = c.gains();
        if c.mode() == Mode::Tracking {
            for (name, pair) in [("curved path tracking: k_py - k_px (1/s^2)", g.kp),
                                 ("curved path tracking: k_vy - k_vx (1/s)", g.kv),
                                 ("curved path tracking: k_Iy - k_Ix (1/s^3)", g.ki)] {
                if pair.x != pair.y {
                    return Err(Error::InvalidParameter {
                        name,
                        value: to_f64(pair.y - pair.x),
                        expected: "0: the same gain along and across (a curve turns the axes, and a constant current with them)",
                    });
                }
            }
        }
    }
    Ok(())
}

/// A sample's `path_s_m`, `path_steady` and `leg` on a curved path flown in `frame`; without
/// one, `(0, None, leg)`.
#[inline]
fn on_path_fields<T: Real>(
    controller: &Autopilot<T>,
    curve: Option<&CurveFlight<T>>,
    frame: Option<&LocalFrame<T>>,
    current_m_s: Vector2<T>,
    leg: usize,
) -> (T, Option<SteadyOnPath<T>>, usize) {
    match (curve, frame) {
        (Some(curve), Some(frame)) => {
            let s_m = frame.point.s_m;
            (s_m, steady_at(controller, &curve.path, frame, current_m_s), curve.path.path().leg_at(s_m))
        }
        _ => (T::zero(), None, leg),
    }
}

/// A [`Plant`] (which may differ from the controller's model) and a [`Controller`], stepped at
/// a fixed `dt_s` in a [`World`], following the controller's line or a waypoint path.
///
/// Invariant: [`Simulator::sample`] is always consistent, its output computed from its
/// (measured) state.
///
/// With the `serde` feature a simulator serialises with its whole state (the controller's
/// integral states, the drifting current and the noise with their random streams, the
/// waypoint flight), so that a deserialised one continues bit for bit as the original would;
/// it is checked as a constructed one is ([`Simulator::from_parts`]'s checks, and each part's
/// constructor's), so that altered data fails with the value it names. A new part of the
/// state needs only the same `cfg_attr(derive)` on its type (and a check of its own); a new
/// field here, a line in `SavedSimulator` too (else restoring does not compile).
#[derive(Debug, Clone)]
pub struct Simulator<T: Real> {
    plant: Plant<T>,
    controller: Autopilot<T>,
    world: World<T>,
    /// The navigation filter running, when the world has one.
    filter: Option<KalmanFilter<T>>,
    flight: Option<Flight<T>>,
    /// The curved path being flown ([`Simulator::on_path`]), if any.
    curve: Option<CurveFlight<T>>,
    dt_s: T,
    /// `dt_s` as f64, for the time of each step.
    dt_f64: f64,
    t0_s: f64,
    sampling: Sampling,
    envelope: Envelope<T>,
    sample: Sample<T>,
    /// The world's actuator dynamics for the step `dt_s`, if any; their state, the output,
    /// is `sample.applied_f`.
    actuator: Option<ActuatorStep<T>>,
    /// Whether positions are summed with compensation (f32 and other short floats).
    compensate: bool,
    /// The rounding error of the position sums so far (Kahan), NED (m).
    position_carry: Vector2<T>,
}

/// Checks `t0_s` and `dt_s` and returns `dt_s` as f64.
fn check_times<T: Real>(dt_s: T, t0_s: f64) -> Result<f64, Error> {
    positive("dt (s)", dt_s)?;
    finite_time("t0 (s)", t0_s)?;
    let dt_f64 = to_f64(dt_s);
    if !(t0_s + dt_f64 > t0_s) {
        return Err(Error::InvalidParameter {
            name: "t0 (s)",
            value: t0_s,
            expected: "small enough that t0 + dt > t0 (else time cannot advance)",
        });
    }
    Ok(dt_f64)
}

/// The steered point and its error of the true `state` at `t_s`: the output's own when the
/// controller saw the true state (exact navigation, no filter), else recomputed from `state`
/// on the line the output was computed for.
#[inline(always)]
fn truth<T: Real>(
    sensors: &Sensors<T>,
    filter: &Option<KalmanFilter<T>>,
    controller: &Autopilot<T>,
    t_s: f64,
    state: &VesselState<T>,
    output: &ControlOutput<T>,
) -> (Vector2<T>, Vector2<T>) {
    match (sensors, filter) {
        (Sensors::Exact, None) => (output.hand_position_m, output.error_m),
        _ => controller.position_error(t_s, state),
    }
}

/// The error for a non-finite controller output of step `step`: the divergence it is.
fn as_divergence(step: u64, t_s: f64) -> impl Fn(Error) -> Error {
    move |e| match e {
        Error::Overflow { what, value } => Error::Diverged { step, t_s, what, value },
        other => other,
    }
}

impl<T: Real> Simulator<T> {
    /// A simulator of the paper's world: `plant` in the constant current `current_m_s`, ideal
    /// actuators, exact navigation, following the controller's line; see
    /// [`Simulator::in_world`].
    pub fn new(
        plant: Vessel<T>,
        controller: impl Into<Autopilot<T>>,
        current_m_s: Vector2<T>,
        initial: VesselState<T>,
        dt_s: T,
        sampling: Sampling,
        t0_s: f64,
    ) -> Result<Self, Error> {
        Self::in_world(Plant::linear(plant), controller, World::paper(current_m_s)?, None, initial, dt_s, sampling, t0_s)
    }

    /// A simulator from `initial` at time `t0_s`, of `plant` in `world`, with `controller`
    /// following its own line or, if given, `path` leg by leg (the controller's line is then
    /// replaced by the leg active at `t0_s`, keeping its current estimate; see
    /// [`crate::Mission`] for the switching rule). The controller starts from the integral
    /// states it has (zero for a new one; [`Controller::set_current_estimate_m_s`] for a
    /// bumpless start); its [`Controller::max_gap_s`] is raised to at least 1.5 `dt_s`, so that
    /// no step of the simulator counts as a gap.
    ///
    /// Navigation noise and a navigation filter need `hold` sampling (a controller evaluated
    /// inside every RK4 stage has no sampling instants to draw noise at, or to filter at), and
    /// so do actuator dynamics (their output is stepped at the sampling instants,
    /// [`ActuatorDynamics`]); an initial actuator output ([`ActuatorDynamics::starting_at`])
    /// must be inside the magnitude limits. The filter starts from the first measurement, with
    /// the controller's model as its process ([`crate::navigation`]); each step it predicts
    /// with the input applied over the step just flown and corrects with the new measurement,
    /// and the controller is given its estimate.
    ///
    /// Positions are summed with Kahan's compensation when `T` is shorter than f64 (f32): the
    /// plant's position grows by some 0.01 m a step, and at 600 m f32 rounds each increment by
    /// up to 3e-5 m, a drift of 3e-3 m/s that the integral states would take for current.
    #[allow(clippy::too_many_arguments)]
    pub fn in_world(
        plant: Plant<T>,
        controller: impl Into<Autopilot<T>>,
        world: World<T>,
        path: Option<WaypointPath<T>>,
        initial: VesselState<T>,
        dt_s: T,
        sampling: Sampling,
        t0_s: f64,
    ) -> Result<Self, Error> {
        Self::build(plant, controller.into(), world, path, None, initial, dt_s, sampling, t0_s)
    }

    /// A simulator as [`Simulator::in_world`], flying the curved path `path` ([`crate::curve`])
    /// instead of the controller's line: in tracking against the reference moving along it,
    /// in path following and ILOS against the projection of the steered point, which starts
    /// from the nearest point of the whole path. The controller's line is replaced at every
    /// step by the path's tangent there, its integral states kept.
    ///
    /// Refused, by name: `continuous` sampling (the frame moves at the sampling instants);
    /// tracking with different gains along and across (module doc of [`crate::curve`]);
    /// the shaping for getting under way ([`crate::Approach`], written for a line).
    #[allow(clippy::too_many_arguments)]
    pub fn on_path(
        plant: Plant<T>,
        controller: impl Into<Autopilot<T>>,
        world: World<T>,
        path: CurvePath<T>,
        initial: VesselState<T>,
        dt_s: T,
        sampling: Sampling,
        t0_s: f64,
    ) -> Result<Self, Error> {
        let controller = controller.into();
        if sampling == Sampling::Continuous {
            return Err(Error::InvalidParameter {
                name: "a curved path with continuous sampling",
                value: to_f64(dt_s),
                expected: "hold sampling (the path's frame moves at the controller's sampling instants)",
            });
        }
        check_curve_controller(&controller)?;
        let s_m = path.s0_m();
        Self::build(plant, controller, world, None, Some(CurveFlight { path, s_m }), initial, dt_s, sampling, t0_s)
    }

    #[allow(clippy::too_many_arguments)]
    fn build(
        plant: Plant<T>,
        mut controller: Autopilot<T>,
        mut world: World<T>,
        path: Option<WaypointPath<T>>,
        mut curve: Option<CurveFlight<T>>,
        initial: VesselState<T>,
        dt_s: T,
        sampling: Sampling,
        t0_s: f64,
    ) -> Result<Self, Error> {
        let dt_f64 = check_times(dt_s, t0_s)?;
        world.check_sampling(sampling, dt_s)?;
        let actuator = world.actuator_dynamics.map(|d| d.discretized(dt_s)).transpose()?;
        initial.check_finite("initial state")?;
        let envelope = Envelope::default();
        if let Some((what, value)) = envelope.violation(&initial) {
            return Err(Error::InvalidParameter {
                name: what,
                value: to_f64(value),
                expected: "inside the envelope in the initial state (|position| <= 1e7 m, |speed| <= 1e3 m/s, |r| <= 1e3 rad/s, |psi| <= 1e6 rad)",
            });
        }
        // 1.5 dt, or the largest f64 for a step so long that 1.5 dt overflows.
        let gap_s = (1.5 * dt_f64).min(f64::MAX);
        if controller.max_gap_s() < gap_s {
            controller.set_max_gap_s(gap_s)?;
        }
        // The first update integrates nothing: the controller starts from its integral states.
        controller.restart_integration()?;
        let measured = world.sensors.measure(&initial);
        let filter = match &world.navigation {
            Navigation::None => None,
            Navigation::Kalman(settings) => {
                let model = match &controller {
                    Autopilot::HandPosition(c) => *c.coefficients(),
                    Autopilot::Ilos(c) => *c.coefficients(),
                };
                Some(KalmanFilter::new(*settings, &model, &measured)?)
            }
        };
        // (A filter's first estimate is the first measurement.)
        let mut flight = None;
        if let Some(path) = path {
            let waypoints = path.waypoints();
            let (leg, leg_start_s) = waypoints.next_leg(
                controller.mode(),
                (0, waypoints.t0_s()),
                t0_s,
                &measured,
                controller.hand_distance_m(),
                path.switch_distance_m(),
            );
            controller.set_line(waypoints.line(leg, leg_start_s)?, t0_s)?;
            flight = Some(Flight::new(path, leg, leg_start_s));
        }
        let frame = match &mut curve {
            None => {
                controller.clear_curve_frame();
                None
            }
            Some(curve) => {
                let frame = curve.frame(&controller, t0_s, &measured, measured.heading_rad.sin_cos(), dt_s, true)?;
                controller.set_frame(&frame);
                Some(frame)
            }
        };
        let output = controller.update(t0_s, &measured)?;
        let (applied_f, saturation) = match (&actuator, world.actuator_dynamics.and_then(|d| d.initial_f())) {
            (None, _) => world.actuators.apply(&output.f),
            (Some(step), start) => {
                let start = match start {
                    None => world.actuators.apply(&output.f).0,
                    Some(a0) => {
                        let (clamped, _) = world.actuators.apply(&a0);
                        for (name, x, y) in [("initial thrust (N)", a0.x, clamped.x), ("initial rudder (rad)", a0.y, clamped.y)] {
                            if x != y {
                                return Err(Error::InvalidParameter { name, value: to_f64(x), expected: "inside the actuator limits" });
                            }
                        }
                        a0
                    }
                };
                step.apply(&world.actuators, &start, &output.f)
            }
        };
        if world.anti_windup {
            controller.set_saturation(saturation);
        }
        let leg = flight.as_ref().map_or(0, |f| f.leg);
        let current_m_s = world.current.velocity_m_s();
        let (hand_position_m, error_m) = truth(&world.sensors, &filter, &controller, t0_s, &initial, &output);
        let (path_s_m, path_steady, leg) = on_path_fields(&controller, curve.as_ref(), frame.as_ref(), current_m_s, leg);
        let sample = Sample {
            step: 0,
            t_s: t0_s,
            state: initial,
            measured,
            hand_position_m,
            error_m,
            output,
            applied_f,
            saturation,
            current_m_s,
            leg,
            path_s_m,
            path_steady,
        };
        let compensate = c::<T>(1.0 + 1e-10) == T::one();
        Ok(Self {
            plant,
            controller,
            world,
            filter,
            flight,
            curve,
            dt_s,
            dt_f64,
            t0_s,
            sampling,
            envelope,
            sample,
            actuator,
            compensate,
            position_carry: Vector2::zeros(),
        })
    }

    /// A simulator of the paper's world in a saved state, for restoring one (pickling) so that
    /// it continues bit for bit as the saved one would: the arguments are what
    /// [`Simulator::vessel`], [`Simulator::controller`], [`Simulator::current_m_s`],
    /// [`Simulator::dt_s`], [`Simulator::sampling`], [`Simulator::t0_s`],
    /// [`Simulator::envelope`], [`Simulator::sample`] (its step, time, state and output) and
    /// [`Simulator::position_carry`] returned. Unlike [`Simulator::new`] it neither updates
    /// the controller nor changes its largest gap: the sample's output is the one the next
    /// step applies (in hold sampling) as it is. (A simulator with a world beyond the paper's,
    /// [`Simulator::is_paper_world`] false, cannot be restored this way.)
    ///
    /// Validated as by [`Simulator::new`], and the sample must be consistent: its time exactly
    /// `t0_s + dt_s * step` (as [`Simulator::step`] computes it), its state finite and inside
    /// the envelope, its inputs `tau` and `f` finite, and the carry finite.
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts(
        plant: Vessel<T>,
        controller: Controller<T>,
        current_m_s: Vector2<T>,
        dt_s: T,
        sampling: Sampling,
        t0_s: f64,
        envelope: Envelope<T>,
        (step, t_s, state, output): (u64, f64, VesselState<T>, ControlOutput<T>),
        position_carry: Vector2<T>,
    ) -> Result<Self, Error> {
        let world = World::paper(current_m_s)?;
        let dt_f64 = check_times(dt_s, t0_s)?;
        Envelope::new(envelope.max_position_m, envelope.max_speed_m_s, envelope.max_yaw_rate_rad_s, envelope.max_heading_rad)?;
        if t_s != t0_s + dt_f64 * (step as f64) {
            return Err(Error::InvalidParameter {
                name: "sample time t (s)",
                value: t_s,
                expected: "t0 + dt * step, as the simulator computes it",
            });
        }
        state.check_finite("sample state")?;
        if let Some((what, value)) = envelope.violation(&state) {
            return Err(Error::InvalidParameter { name: what, value: to_f64(value), expected: "inside the envelope in the sample" });
        }
        for (what, x) in [
            ("sample output tau_u", output.tau.x),
            ("sample output tau_r", output.tau.y),
            ("sample output thrust", output.f.x),
            ("sample output rudder", output.f.y),
            ("sample integral x (m s)", output.integral_m_s.x),
            ("sample integral y (m s)", output.integral_m_s.y),
            ("position carry x (m)", position_carry.x),
            ("position carry y (m)", position_carry.y),
        ] {
            finite(what, x)?;
        }
        let sample = Sample {
            step,
            t_s,
            state,
            measured: state,
            hand_position_m: output.hand_position_m,
            error_m: output.error_m,
            output,
            applied_f: output.f,
            saturation: Saturation::NONE,
            current_m_s,
            leg: 0,
            path_s_m: T::zero(),
            path_steady: None,
        };
        let compensate = c::<T>(1.0 + 1e-10) == T::one();
        Ok(Self {
            plant: Plant::linear(plant),
            controller: Autopilot::HandPosition(controller),
            world,
            filter: None,
            flight: None,
            curve: None,
            dt_s,
            dt_f64,
            t0_s,
            sampling,
            envelope,
            sample,
            actuator: None,
            compensate,
            position_carry,
        })
    }

    /// Whether this is the paper's world exactly (linear plant, constant current, ideal
    /// actuators, exact navigation, the controller's own line): what [`Simulator::from_parts`]
    /// restores.
    pub fn is_paper_world(&self) -> bool {
        self.plant.is_linear()
            && self.controller.hand_position().is_some_and(|c| c.approach().is_none())
            && matches!(self.world.current, Current::Constant(_))
            && matches!(self.world.actuators, Actuators::Ideal)
            && self.world.actuator_dynamics.is_none()
            && !self.world.anti_windup
            && matches!(self.world.sensors, Sensors::Exact)
            && matches!(self.world.navigation, Navigation::None)
            && self.flight.is_none()
            && self.curve.is_none()
    }

    /// `y + increment` for the six plant states, the position with compensated summation when
    /// [`Simulator::new`] chose it; returns the new carry too.
    #[inline(always)]
    fn advance(&self, y: &Vector6<T>, increment: &Vector6<T>) -> (Vector6<T>, Vector2<T>) {
        let mut y_next = y + increment;
        let mut carry = self.position_carry;
        if self.compensate {
            for i in 0..2 {
                let d = increment[i] - carry[i];
                let sum = y[i] + d;
                carry[i] = (sum - y[i]) - d;
                y_next[i] = sum;
            }
        }
        (y_next, carry)
    }

    /// The present sample.
    pub fn sample(&self) -> &Sample<T> {
        &self.sample
    }

    /// The step (s).
    pub fn dt_s(&self) -> T {
        self.dt_s
    }

    /// The sampling mode.
    pub fn sampling(&self) -> Sampling {
        self.sampling
    }

    /// The controller flown (with its present integral states).
    pub fn autopilot(&self) -> &Autopilot<T> {
        &self.controller
    }

    /// The curved path flown ([`Simulator::on_path`]), if any.
    pub fn curve(&self) -> Option<&CurvePath<T>> {
        self.curve.as_ref().map(|f| &f.path)
    }

    /// The hand-position controller, if that is what is flown (with its present integral
    /// states); `None` for ILOS ([`Simulator::autopilot`]).
    pub fn controller(&self) -> Option<&Controller<T>> {
        self.controller.hand_position()
    }

    /// The NED heading (rad) of the steady state on leg `leg` of the waypoint path flown (or
    /// on the controller's line, for any `leg`, without a path) in the constant current
    /// `current_m_s` (NED, m/s), for the controller flown
    /// ([`Autopilot::predicted_heading_rad`]): what a run's verdict compares the heading with.
    pub fn predicted_heading_rad(&self, leg: usize, current_m_s: Vector2<T>) -> Result<T, Error> {
        self.autopilot_on_leg(leg)?.predicted_heading_rad(current_m_s)
    }

    /// A copy of the controller flown, on leg `leg` of the waypoint path (on its own line,
    /// for any `leg`, without a path): whose [`Autopilot::predicted_heading_rad`] is
    /// [`Simulator::predicted_heading_rad`]. Made once, it gives the steady heading of that
    /// leg for any current without a copy per call (a drifting current's verdict asks for it
    /// at every judged sample).
    pub fn autopilot_on_leg(&self, leg: usize) -> Result<Autopilot<T>, Error> {
        let Some(flight) = &self.flight else {
            return Ok(self.controller.clone());
        };
        let waypoints = flight.path.waypoints();
        if leg > waypoints.last_leg() {
            return Err(Error::InvalidParameter {
                name: "leg",
                value: leg as f64,
                expected: "a leg of the path (0 to the number of waypoints - 2)",
            });
        }
        let mut on_leg = self.controller.clone();
        on_leg.set_line(waypoints.line(leg, flight.leg_start_s)?, self.sample.t_s)?;
        Ok(on_leg)
    }

    /// The plant.
    pub fn plant(&self) -> &Plant<T> {
        &self.plant
    }

    /// The plant's linear part, the vessel it was built from.
    pub fn vessel(&self) -> &Vessel<T> {
        self.plant.vessel()
    }

    /// The world.
    pub fn world(&self) -> &World<T> {
        &self.world
    }

    /// The navigation filter running (its estimate, covariance and model), if the world has
    /// one.
    pub fn navigation_filter(&self) -> Option<&KalmanFilter<T>> {
        self.filter.as_ref()
    }

    /// The navigation filter running, to restore a saved estimate into
    /// ([`KalmanFilter::set_estimate`]).
    pub fn navigation_filter_mut(&mut self) -> Option<&mut KalmanFilter<T>> {
        self.filter.as_mut()
    }

    /// The waypoint path flown, if any, and the active leg.
    pub fn path(&self) -> Option<(&WaypointPath<T>, usize)> {
        self.flight.as_ref().map(|f| (&f.path, f.leg))
    }

    /// The true current now (NED, m/s).
    pub fn current_m_s(&self) -> Vector2<T> {
        self.sample.current_m_s
    }

    /// The time of step 0 (s).
    pub fn t0_s(&self) -> f64 {
        self.t0_s
    }

    /// The envelope (see [`Envelope`]).
    pub fn envelope(&self) -> &Envelope<T> {
        &self.envelope
    }

    /// The rounding error carried by the compensated position sums (NED, m; zero for f64).
    pub fn position_carry(&self) -> Vector2<T> {
        self.position_carry
    }

    /// Replaces the envelope (see [`Envelope`]).
    pub fn set_envelope(&mut self, envelope: Envelope<T>) {
        self.envelope = envelope;
    }
    /// How many steps make `duration_s`, rounded to the nearest whole step; fails unless the
    /// duration is finite, positive and at least one step long.
    pub fn steps_for(&self, duration_s: T) -> Result<u64, Error> {
        positive("duration (s)", duration_s)?;
        let steps = to_f64((duration_s / self.dt_s).round());
        // "At least one step": a duration a rounding error short of dt still counts as one.
        if steps < 1.0 || duration_s < self.dt_s * c(1.0 - 1e-9) {
            return Err(Error::InvalidParameter {
                name: "duration (s)",
                value: to_f64(duration_s),
                expected: "at least one step dt long",
            });
        }
        if !(steps < 9.0e15) {
            return Err(Error::InvalidParameter {
                name: "duration (s)",
                value: to_f64(duration_s),
                expected: "fewer than 9e15 steps",
            });
        }
        Ok(steps as u64)
    }

    /// Advances one step. On [`Error::Diverged`] the simulator keeps its last good sample (a
    /// drifting current or noisy sensors will have drawn their random numbers, though, and on a
    /// curved path the controller is in the new step's frame already).
    pub fn step(&mut self) -> Result<&Sample<T>, Error> {
        let now = &self.sample;
        let step = now.step + 1;
        // Time from the step count, so that it does not accumulate rounding over long runs.
        let t_next = self.t0_s + self.dt_f64 * (step as f64);
        let y = now.state.to_vector();
        let diverged = |what: &'static str, value: T| Error::Diverged {
            step,
            t_s: to_f64(t_next),
            what,
            value: to_f64(value),
        };
        let mut frame_now: Option<LocalFrame<T>> = None;
        let (state, measured, output, carry) = match self.sampling {
            Sampling::Hold => {
                let (increment, trig) = if self.plant.is_linear() {
                    hold_step(self.plant.vessel(), &now.applied_f, &now.current_m_s, &y, self.dt_s)
                } else {
                    hold_step(&self.plant, &now.applied_f, &now.current_m_s, &y, self.dt_s)
                };
                let (y_next, carry) = self.advance(&y, &increment);
                let state = VesselState::from_vector(&y_next);
                if let Some((what, value)) = self.envelope.violation(&state) {
                    return Err(diverged(what, value));
                }
                let measured = match &mut self.world.sensors {
                    Sensors::Exact => state,
                    sensors => sensors.measure(&state),
                };
                // The filter, when on: predicted with the input applied over the step just
                // flown, corrected with this measurement. The heading's sin/cos is the plant
                // step's (by angle addition) only when the controller is given the true state.
                let (measured, trig) = match (&mut self.filter, &self.world.sensors) {
                    (None, Sensors::Exact) => (measured, trig),
                    (None, _) => (measured, measured.heading_rad.sin_cos()),
                    (Some(filter), _) => {
                        let e = filter.step(&measured, &now.applied_f, self.dt_s).map_err(as_divergence(step, t_next))?;
                        (e, e.heading_rad.sin_cos())
                    }
                };
                self.switch_leg(t_next, &measured)?;
                if let Some(curve) = &mut self.curve {
                    let frame = curve.frame(&self.controller, t_next, &measured, trig, self.dt_s, false).map_err(as_divergence(step, t_next))?;
                    self.controller.set_frame(&frame);
                    frame_now = Some(frame);
                }
                // The state is finite and time moves forward, so only a non-finite output
                // can fail here; report it as the divergence it is.
                let output = self.controller.update_trig(t_next, &measured, trig).map_err(as_divergence(step, t_next))?;
                (state, measured, output, carry)
            }
            Sampling::Continuous => {
                let mut y8 = SVector::<T, 8>::zeros();
                y8.fixed_rows_mut::<6>(0).copy_from(&y);
                y8.fixed_rows_mut::<2>(6).copy_from(&now.output.integral_m_s);
                let (plant, controller, world) = (&self.plant, &self.controller, &self.world);
                let current = now.current_m_s;
                // Stage times as offsets from the step's start, added to the time since the
                // line's origin in T (the f64 clock is never rounded to T).
                let elapsed_now = controller.line().elapsed(now.t_s);
                let mut closed_loop = |t, y8: &SVector<T, 8>| {
                    let y6: Vector6<T> = y8.fixed_rows::<6>(0).into_owned();
                    let integral = Vector2::new(y8[6], y8[7]);
                    // One sin/cos per stage, shared by the controller and the plant.
                    let trig = y6[2].sin_cos();
                    let out = controller.evaluate_elapsed(elapsed_now + t, &VesselState::from_vector(&y6), &integral, trig);
                    let (f, saturation) = world.actuators.apply(&out.f);
                    let rate = if out.approach_active {
                        // A shaped demand holds the integral states (crate::approach).
                        Vector2::zeros()
                    } else if world.anti_windup {
                        controller.unwound_rate(&out, trig, saturation)
                    } else {
                        out.integral_rate_m
                    };
                    let d6 = plant.derivative_trig(&y6, trig, &f, &current);
                    let mut d8 = SVector::<T, 8>::zeros();
                    d8.fixed_rows_mut::<6>(0).copy_from(&d6);
                    d8.fixed_rows_mut::<2>(6).copy_from(&rate);
                    d8
                };
                let k1 = closed_loop(T::zero(), &y8);
                let increment8 = rk4_increment_from(&mut closed_loop, T::zero(), &y8, &k1, self.dt_s);
                let y8_next = y8 + increment8;
                let (y_next, carry) = self.advance(&y, &increment8.fixed_rows::<6>(0).into_owned());
                let state = VesselState::from_vector(&y_next);
                let integral = Vector2::new(y8_next[6], y8_next[7]);
                if let Some((what, value)) = self.envelope.violation(&state) {
                    return Err(diverged(what, value));
                }
                for (what, x) in [("integral x (m s)", integral.x), ("integral y (m s)", integral.y)] {
                    if !x.is_finite() {
                        return Err(diverged(what, x));
                    }
                }
                let trig = state.heading_rad.sin_cos();
                // A waiting reference's schedule moves on by the wait at the step's start.
                self.controller.advance_schedule(t_next)?;
                let elapsed = self.controller.line().elapsed(t_next);
                let mut output = self.controller.evaluate_elapsed(elapsed, &state, &integral, trig);
                self.controller.set_integral(t_next, &output);
                if self.switch_leg(t_next, &state)? {
                    // The new leg's frame, with the integral states set_line rotated into it.
                    let elapsed = self.controller.line().elapsed(t_next);
                    output = self.controller.evaluate_elapsed(elapsed, &state, &self.controller.integral(), trig);
                    self.controller.set_integral(t_next, &output);
                }
                output.schedule_delay_s = self.controller.schedule_delay_s();
                for (what, x) in [
                    ("controller output tau_u", output.tau.x),
                    ("controller output tau_r", output.tau.y),
                    ("controller output thrust", output.f.x),
                    ("controller output rudder", output.f.y),
                ] {
                    if !x.is_finite() {
                        return Err(diverged(what, x));
                    }
                }
                (state, state, output, carry)
            }
        };
        let (applied_f, saturation) = match &self.actuator {
            None => self.world.actuators.apply(&output.f),
            // From the output the plant was given over this step, where the actuator is now.
            Some(actuator) => actuator.apply(&self.world.actuators, &self.sample.applied_f, &output.f),
        };
        if self.world.anti_windup {
            self.controller.set_saturation(saturation);
        }
        // The current over the next step: a drifting one moves on once per step.
        self.world.current.advance(self.dt_s);
        let current_m_s = self.world.current.velocity_m_s();
        let (hand_position_m, error_m) = truth(&self.world.sensors, &self.filter, &self.controller, t_next, &state, &output);
        let leg = self.flight.as_ref().map_or(0, |f| f.leg);
        let (path_s_m, path_steady, leg) = on_path_fields(&self.controller, self.curve.as_ref(), frame_now.as_ref(), current_m_s, leg);
        // Only now, with the step accepted: a failed step leaves the sample as it was.
        self.sample = Sample {
            step,
            t_s: t_next,
            state,
            measured,
            hand_position_m,
            error_m,
            output,
            applied_f,
            saturation,
            current_m_s,
            leg,
            path_s_m,
            path_steady,
        };
        self.position_carry = carry;
        Ok(&self.sample)
    }

    /// Moves a waypoint flight to the leg active at `t_s` for the measured state; true if the
    /// leg changed (the controller then follows the new leg, its current estimate kept).
    #[inline(always)]
    fn switch_leg(&mut self, t_s: f64, measured: &VesselState<T>) -> Result<bool, Error> {
        let Some(flight) = &mut self.flight else {
            return Ok(false);
        };
        // A reference that has waited is that much behind the path's schedule.
        let schedule_s = t_s - self.controller.schedule_delay_s();
        if self.controller.mode() == Mode::Tracking && schedule_s < flight.leg_end_s {
            return Ok(false);
        }
        let waypoints = flight.path.waypoints();
        let (leg, leg_start_s) = waypoints.next_leg(
            self.controller.mode(),
            (flight.leg, flight.leg_start_s),
            schedule_s,
            measured,
            self.controller.hand_distance_m(),
            flight.path.switch_distance_m(),
        );
        if leg == flight.leg {
            return Ok(false);
        }
        self.controller.set_line(waypoints.line(leg, leg_start_s)?, t_s)?;
        flight.leg = leg;
        flight.leg_start_s = leg_start_s;
        flight.leg_end_s = Flight::end_of(&flight.path, leg, leg_start_s);
        Ok(true)
    }

    /// Takes `steps` steps, handing each new sample to `on_sample`; stops at the first error.
    pub fn run(&mut self, steps: u64, mut on_sample: impl FnMut(&Sample<T>)) -> Result<(), Error> {
        for _ in 0..steps {
            on_sample(self.step()?);
        }
        Ok(())
    }
}

/// The fields of a [`Simulator`] as saved, for serde's derive (`remote`): its (de)serialisers
/// are this private type's, so that the only public way to deserialise a simulator is the
/// checked one below. `dt_f64` and `compensate` follow from `dt_s` and `T`, and are computed
/// again on restoring.
#[cfg(feature = "serde")]
#[derive(serde::Serialize, serde::Deserialize)]
#[serde(remote = "Simulator", rename = "Simulator")]
#[serde(bound(serialize = "T: serde::Serialize", deserialize = "T: serde::Deserialize<'de>"))]
struct SavedSimulator<T: Real> {
    plant: Plant<T>,
    controller: Autopilot<T>,
    world: World<T>,
    flight: Option<Flight<T>>,
    #[serde(default = "crate::real::none")]
    curve: Option<CurveFlight<T>>,
    dt_s: T,
    #[serde(skip)]
    dt_f64: f64,
    t0_s: f64,
    sampling: Sampling,
    envelope: Envelope<T>,
    sample: Sample<T>,
    filter: Option<KalmanFilter<T>>,
    #[serde(skip)]
    actuator: Option<ActuatorStep<T>>,
    #[serde(skip)]
    compensate: bool,
    position_carry: Vector2<T>,
}

#[cfg(feature = "serde")]
impl<T: Real + serde::Serialize> serde::Serialize for Simulator<T> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        SavedSimulator::serialize(self, serializer)
    }
}

#[cfg(feature = "serde")]
impl<'de, T: Real + serde::Deserialize<'de>> serde::Deserialize<'de> for Simulator<T> {
    /// The derived deserialiser, then [`Simulator::restored`]: a failed check is the format's
    /// custom error, its message the [`Error`]'s.
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        SavedSimulator::deserialize(deserializer)?.restored().map_err(serde::de::Error::custom)
    }
}

#[cfg(feature = "serde")]
impl<T: Real> Simulator<T> {
    /// A deserialised simulator checked as a constructed one, with the fields that are not
    /// saved computed again: the checks of [`Simulator::from_parts`] (times, envelope, the
    /// sample's time, state and output), those of every part's constructor, and the waypoint
    /// flight's leg inside its path.
    fn restored(mut self) -> Result<Self, Error> {
        self.dt_f64 = check_times(self.dt_s, self.t0_s)?;
        self.compensate = c::<T>(1.0 + 1e-10) == T::one();
        let e = self.envelope;
        Envelope::new(e.max_position_m, e.max_speed_m_s, e.max_yaw_rate_rad_s, e.max_heading_rad)?;
        self.plant.check_restored()?;
        self.controller.check_restored()?;
        if self.curve.is_none() && self.controller.on_curve_frame() {
            return Err(Error::InvalidParameter {
                name: "curve feed-forward",
                value: 1.0,
                expected: "only in a simulator flying a curved path (the saved simulator was altered)",
            });
        }
        if let Some(curve) = &self.curve {
            curve.path.check_restored()?;
            check_curve_controller(&self.controller)?;
            if self.flight.is_some() {
                return Err(Error::InvalidParameter {
                    name: "waypoint flight beside a curved path",
                    value: 1.0,
                    expected: "one reference: a waypoint path or a curved path (the saved simulator was altered)",
                });
            }
            finite("path arc length s (m)", curve.s_m)?;
            if self.sampling == Sampling::Continuous {
                return Err(Error::InvalidParameter {
                    name: "a curved path with continuous sampling",
                    value: to_f64(self.dt_s),
                    expected: "hold sampling (the saved simulator was altered)",
                });
            }
        }
        self.world.current.check_restored()?;
        self.world.actuators.check_restored()?;
        if let Some(dynamics) = &self.world.actuator_dynamics {
            dynamics.check_restored()?;
        }
        self.world.check_sampling(self.sampling, self.dt_s)?;
        match (&self.world.navigation, &self.filter) {
            (Navigation::None, None) => {}
            (Navigation::Kalman(settings), Some(filter)) if filter.settings() == settings => filter.check_restored()?,
            _ => {
                return Err(Error::InvalidParameter {
                    name: "navigation filter",
                    value: f64::from(u8::from(self.filter.is_some())),
                    expected: "running exactly when the world has one, with its settings (the saved simulator was altered)",
                });
            }
        }
        // Not saved: it follows from the dynamics and the step.
        self.actuator = self.world.actuator_dynamics.map(|d| d.discretized(self.dt_s)).transpose()?;
        self.world.sensors.check_restored()?;
        let s = &self.sample;
        if s.t_s != self.t0_s + self.dt_f64 * (s.step as f64) {
            return Err(Error::InvalidParameter {
                name: "sample time t (s)",
                value: s.t_s,
                expected: "t0 + dt * step, as the simulator computes it",
            });
        }
        s.state.check_finite("sample state")?;
        s.measured.check_finite("sample measured state")?;
        if let Some((what, value)) = self.envelope.violation(&s.state) {
            return Err(Error::InvalidParameter { name: what, value: to_f64(value), expected: "inside the envelope in the sample" });
        }
        let o = &s.output;
        for (what, v) in [
            ("sample output tau", o.tau),
            ("sample output f", o.f),
            ("sample output mu", o.mu),
            ("sample output hand position (m)", o.hand_position_m),
            ("sample output reference (m)", o.reference_m),
            ("sample output error (m)", o.error_m),
            ("sample output velocity error (m/s)", o.velocity_error_m_s),
            ("sample output integral (m s)", o.integral_m_s),
            ("sample output integral rate (m)", o.integral_rate_m),
            ("sample output current estimate (m/s)", o.current_estimate_m_s.unwrap_or_else(Vector2::zeros)),
            ("sample hand position (m)", s.hand_position_m),
            ("sample error (m)", s.error_m),
            ("sample applied input", s.applied_f),
            ("sample current (m/s)", s.current_m_s),
            ("position carry (m)", self.position_carry),
        ] {
            finite(what, v.x)?;
            finite(what, v.y)?;
        }
        finite("sample output cross current estimate (m/s)", o.cross_current_estimate_m_s)?;
        if let Some(gap_s) = o.gap_s {
            finite_time("sample output gap (s)", gap_s)?;
        }
        if let Some(flight) = &mut self.flight {
            let last_leg = flight.path.waypoints().last_leg();
            if flight.leg > last_leg || s.leg != flight.leg {
                return Err(Error::InvalidParameter {
                    name: "waypoint leg",
                    value: flight.leg as f64,
                    expected: "a leg of the path (0 to the number of waypoints - 2), the sample's leg",
                });
            }
            finite_time("leg start t (s)", flight.leg_start_s)?;
            flight.leg_end_s = Flight::end_of(&flight.path, flight.leg, flight.leg_start_s);
        } else if self.curve.is_none() && s.leg != 0 {
            return Err(Error::InvalidParameter { name: "sample leg", value: s.leg as f64, expected: "0 without a waypoint or curved path" });
        }
        Ok(self)
    }
}
