//! The hand-position controller: feedback linearization (eq. 9) and the outer loops of
//! eq. (12) (trajectory tracking) and eq. (34) (path following).

use nalgebra::Vector2;

use crate::actuators::Saturation;
use crate::approach::Approach;
use crate::error::{finite, finite_time, no_overflow, positive, Error};
use crate::line::Line;
use crate::vessel::{Coefficients, Vessel, VesselState};
use crate::real::{c, to_f64, Real};

/// The default [`Controller::max_gap_s`] (s): 1 s, some 10 to 100 periods of a marine
/// autopilot; the outer loop's slowest poles (about -0.025 1/s with the paper's gains) barely
/// move in that time, while a longer dropout would weigh one stale error too heavily.
pub const DEFAULT_MAX_GAP_S: f64 = 1.0;

/// A largest integration gap (s): finite and > 0 (for [`Controller::set_max_gap_s`] and the
/// other controllers').
pub(crate) fn checked_max_gap_s(max_gap_s: f64) -> Result<f64, Error> {
    let max_gap_s = finite_time("largest integration gap (s)", max_gap_s)?;
    if !(max_gap_s > 0.0) {
        return Err(Error::InvalidParameter { name: "largest integration gap (s)", value: max_gap_s, expected: "> 0" });
    }
    Ok(max_gap_s)
}

/// The time of a change of line (s): finite and not before the previous update at `last_t_s`.
pub(crate) fn checked_switch_time(t_s: f64, last_t_s: Option<f64>) -> Result<f64, Error> {
    let t_s = finite_time("line switch time t (s)", t_s)?;
    match last_t_s {
        Some(t_last) if t_s < t_last => Err(Error::TimeWentBackwards { t_s, last_t_s: t_last }),
        _ => Ok(t_s),
    }
}

/// What the outer loop makes the hand position do.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Track the moving reference point of the line (eq. 12, Theorem 1).
    Tracking,
    /// Reach the line and move along it at relative speed `u_d`, with no along-line time
    /// constraint (eq. 34, Corollary 1).
    PathFollowing,
}

/// PID gains of the outer loop, per axis of the line frame (`x` along, `y` across).
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains<T: Real> {
    /// Position gains `[k_px, k_py]` (1/s^2).
    pub kp: Vector2<T>,
    /// Velocity gains `[k_vx, k_vy]` (1/s).
    pub kv: Vector2<T>,
    /// Integral gains `[k_Ix, k_Iy]` (1/s^3).
    pub ki: Vector2<T>,
}

impl<T: Real> Gains<T> {
    /// The same gains on both axes.
    pub fn uniform(kp: T, kv: T, ki: T) -> Self {
        Self { kp: Vector2::new(kp, kp), kv: Vector2::new(kv, kv), ki: Vector2::new(ki, ki) }
    }

    fn validate(&self) -> Result<(), Error> {
        positive("kp x", self.kp.x)?;
        positive("kp y", self.kp.y)?;
        positive("kv x", self.kv.x)?;
        positive("kv y", self.kv.y)?;
        positive("ki x", self.ki.x)?;
        positive("ki y", self.ki.y)?;
        Ok(())
    }
}

/// One evaluation of the control law, with the terms that made it (for logging and plots).
/// Vectors marked "line frame" have x along the line and y across it.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput<T: Real> {
    /// `[tau_u, tau_r]`, the model inputs of eq. (3) (eq. 9).
    pub tau: Vector2<T>,
    /// `[thrust (N), rudder (rad)]`, the physical inputs that make `tau`.
    pub f: Vector2<T>,
    /// `[mu_1, mu_2]`, the outer-loop inputs of eq. (12) or (34), line frame (m/s^2).
    pub mu: Vector2<T>,
    /// Hand position `h = p + l (cos psi, sin psi)`, NED (m).
    pub hand_position_m: Vector2<T>,
    /// Reference point of the line at this time, NED (m).
    pub reference_m: Vector2<T>,
    /// `h - p_d`, line frame: `[along-track, cross-track]` (m).
    pub error_m: Vector2<T>,
    /// `[xi_3 - u_d, xi_4]`, line frame (m/s).
    pub velocity_error_m_s: Vector2<T>,
    /// Integral states `int (h - p_d) dt`, line frame (m s); the along-track one stays 0 in
    /// path following.
    pub integral_m_s: Vector2<T>,
    /// What the integral states integrate: `error_m`, with the along-track part 0 in path
    /// following.
    pub integral_rate_m: Vector2<T>,
    /// Current estimate from the integral states (eq. 23 corrected: `V_i = k_Ii int e_i / k_vi`),
    /// NED (m/s); `None` in path following, which has no along-track integral.
    pub current_estimate_m_s: Option<Vector2<T>>,
    /// The current across the line (to starboard of it) from the cross-track integral state,
    /// `k_Iy int e_y / k_vy` (m/s): observable in both modes, the only part of the current that
    /// path following (eq. 34) estimates.
    pub cross_current_estimate_m_s: T,
    /// `Some(interval)` (s) when the time since the previous [`Controller::update`] exceeded
    /// [`Controller::max_gap_s`]: the integral states were held over that interval instead of
    /// integrated across it (see [`Controller::update`]); `None` otherwise.
    pub gap_s: Option<f64>,
    /// How far the reference is behind the line's schedule (s): the time a reference that
    /// waits ([`Approach`]) has waited so far; 0 without one.
    pub schedule_delay_s: f64,
    /// Whether the outer loop's demand was shaped ([`Approach`]: bounded or turned for
    /// steerage) at this evaluation; the integral states are held over the next interval then.
    pub approach_active: bool,
}

/// The controller of the paper for one vessel, one line and one set of gains.
///
/// [`Controller::evaluate`] is the control law as a pure function of time, state and integral
/// states (what the theorem's continuous-time closed loop uses); [`Controller::update`] is the
/// sampled controller an autopilot calls at a fixed rate: it integrates the position error
/// between calls itself (trapezoid rule) and starts with zero integral states, or with the
/// current estimate it is given ([`Controller::set_current_estimate_m_s`]).
///
/// Times are `f64` seconds on the autopilot's clock, whatever `T` (see [`Line`]); pass the
/// clock the line's time origin ([`Line::with_time_origin`]) refers to.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub struct Controller<T: Real> {
    k: Coefficients<T>,
    line: Line<T>,
    hand_distance_m: T,
    gains: Gains<T>,
    mode: Mode,
    integral_m_s: Vector2<T>,
    /// Time and integral rate of the previous update.
    last: Option<(f64, Vector2<T>)>,
    /// Longest interval between updates that is integrated (s); see [`Controller::update`].
    max_gap_s: f64,
    /// Which applied input was held at a limit over the last interval (anti-windup).
    saturation: Saturation,
    /// Reciprocals taken once here, so that the law multiplies instead of dividing.
    inv: Reciprocals<T>,
    /// The shaping of the outer loop for getting under way; `None`: the paper's law.
    approach: Option<Approach<T>>,
    /// How long a waiting reference has waited (s); `line`'s time origin is moved by it.
    schedule_delay_s: f64,
    /// Whether the last update's demand was shaped (the integral states are then held).
    approach_active: bool,
    /// The reference's acceleration in the line frame (m/s^2), added to the outer loop's
    /// demand: set by the simulator on a curved path ([`crate::curve`]), `None` on a line
    /// (the paper's law, which then does exactly the arithmetic it did).
    #[cfg_attr(feature = "serde", serde(default = "crate::real::none"))]
    feed_forward_m_s2: Option<Vector2<T>>,
}

#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reciprocals<T: Real> {
    /// `1 / l` (1/m).
    hand_distance: T,
    /// `1 / m11` and `1 / det` (the denominators of `F_ur` and `F_r`, eq. 39 and 43).
    m11: T,
    det: T,
    /// `thrust / tau_u`.
    thrust_per_tau_u: T,
    /// `rudder / tau_r`.
    rudder_per_tau_r: T,
    /// `[k_Ix / k_vx, k_Iy / k_vy]` (eq. 23 corrected).
    current_per_integral: Vector2<T>,
    /// `[1 / k_vx, 1 / k_vy]`, for the outer loop's velocity correction ([`Approach`]).
    kv: Vector2<T>,
}

impl<T: Real> Reciprocals<T> {
    /// The reciprocals for coefficients `k`, hand distance `hand_distance_m` (> 0) and `gains`
    /// (validated), each finite.
    fn of(k: &Coefficients<T>, hand_distance_m: T, gains: &Gains<T>) -> Result<Self, Error> {
        positive("hand distance l (m)", hand_distance_m)?;
        gains.validate()?;
        let inv = Reciprocals {
            hand_distance: T::one() / hand_distance_m,
            m11: T::one() / k.m11,
            det: T::one() / k.det,
            thrust_per_tau_u: T::one() / k.tau_u_per_thrust,
            rudder_per_tau_r: T::one() / k.tau_r_per_rudder,
            current_per_integral: gains.ki.component_div(&gains.kv),
            kv: Vector2::new(T::one() / gains.kv.x, T::one() / gains.kv.y),
        };
        // Positive finite inputs can still have infinite reciprocals (subnormal l or k_v).
        finite("1 / hand distance l (1/m)", inv.hand_distance)?;
        finite("1 / m11", inv.m11)?;
        finite("1 / det", inv.det)?;
        finite("thrust per unit tau_u (1 / actuation effect)", inv.thrust_per_tau_u)?;
        finite("rudder per unit tau_r (1 / actuation effect)", inv.rudder_per_tau_r)?;
        finite("ki x / kv x", inv.current_per_integral.x)?;
        finite("ki y / kv y", inv.current_per_integral.y)?;
        finite("1 / kv x", inv.kv.x)?;
        finite("1 / kv y", inv.kv.y)?;
        Ok(inv)
    }
}

impl<T: Real> Controller<T> {
    /// A controller for `vessel` (only its coefficients are used: the model the controller
    /// believes), tracking or following `line` with hand distance `hand_distance_m` (> 0).
    pub fn new(
        vessel: &Vessel<T>,
        line: Line<T>,
        hand_distance_m: T,
        gains: Gains<T>,
        mode: Mode,
    ) -> Result<Self, Error> {
        let k = *vessel.coefficients();
        let inv = Reciprocals::of(&k, hand_distance_m, &gains)?;
        Ok(Self {
            inv,
            k,
            line,
            hand_distance_m,
            gains,
            mode,
            integral_m_s: Vector2::zeros(),
            last: None,
            max_gap_s: DEFAULT_MAX_GAP_S,
            saturation: Saturation::NONE,
            approach: None,
            schedule_delay_s: 0.0,
            approach_active: false,
            feed_forward_m_s2: None,
        })
    }

    /// This controller with the outer loop's demand shaped for getting under way from any
    /// start ([`Approach`]; `None`: the paper's law), from the next update on.
    pub fn with_approach(mut self, approach: Option<Approach<T>>) -> Self {
        self.set_approach(approach);
        self
    }

    /// Sets the shaping of [`Controller::with_approach`].
    pub fn set_approach(&mut self, approach: Option<Approach<T>>) {
        self.approach = approach;
        self.approach_active = false;
    }

    /// Whether the last update's demand was shaped, so that the next update holds the
    /// integral states (with [`Controller::schedule_delay_s`], the state of the shaping).
    pub fn approach_active(&self) -> bool {
        self.approach_active
    }

    /// Restores a saved [`Controller::schedule_delay_s`] (s, finite, >= 0) and
    /// [`Controller::approach_active`] for a controller whose line is already the line as
    /// flown ([`Controller::line`] of the saved one): the line is not moved again.
    pub fn restore_approach(&mut self, schedule_delay_s: f64, active: bool) -> Result<(), Error> {
        if !(schedule_delay_s >= 0.0 && schedule_delay_s.is_finite()) {
            return Err(Error::InvalidParameter { name: "schedule delay (s)", value: schedule_delay_s, expected: "finite and >= 0" });
        }
        self.schedule_delay_s = schedule_delay_s;
        self.approach_active = active && self.approach.is_some();
        Ok(())
    }

    /// The shaping of the outer loop, if any.
    pub fn approach(&self) -> Option<&Approach<T>> {
        self.approach.as_ref()
    }

    /// How long a waiting reference ([`Approach::wait_distance_m`]) has waited so far (s): how
    /// far the run is behind the line's schedule. [`Controller::line`] is the line as flown,
    /// its time origin later by this much.
    pub fn schedule_delay_s(&self) -> f64 {
        self.schedule_delay_s
    }

    /// Checks a restored (deserialised) controller as [`Controller::new`] checks a new one:
    /// its line, hand distance, gains and coefficients, its reciprocals exactly those `new`
    /// computes, and its state (integral, last update, largest gap) finite.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        self.line.check_restored()?;
        self.k.check_finite()?;
        if let Some(ff) = self.feed_forward_m_s2 {
            finite("curve feed-forward along (m/s^2)", ff.x)?;
            finite("curve feed-forward across (m/s^2)", ff.y)?;
        }
        if Reciprocals::of(&self.k, self.hand_distance_m, &self.gains)? != self.inv {
            return Err(Error::InvalidParameter {
                name: "controller reciprocals",
                value: crate::real::to_f64(self.hand_distance_m),
                expected: "those of its coefficients, hand distance and gains (the saved controller was altered)",
            });
        }
        finite("controller integral x (m s)", self.integral_m_s.x)?;
        finite("controller integral y (m s)", self.integral_m_s.y)?;
        if let Some((t_s, error)) = self.last {
            finite_time("controller last update t (s)", t_s)?;
            finite("controller last error x (m)", error.x)?;
            finite("controller last error y (m)", error.y)?;
        }
        checked_max_gap_s(self.max_gap_s)?;
        if let Some(approach) = &self.approach {
            approach.check_restored()?;
        }
        if !(self.schedule_delay_s >= 0.0 && self.schedule_delay_s.is_finite()) {
            return Err(Error::InvalidParameter { name: "schedule delay (s)", value: self.schedule_delay_s, expected: "finite and >= 0" });
        }
        if self.approach_active && self.approach.is_none() {
            return Err(Error::InvalidParameter { name: "approach active", value: 1.0, expected: "false without an approach (the saved controller was altered)" });
        }
        Ok(())
    }

    /// The reference line.
    pub fn line(&self) -> &Line<T> {
        &self.line
    }

    /// The gains.
    pub fn gains(&self) -> &Gains<T> {
        &self.gains
    }

    /// Tracking or path following.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The hand distance `l` (m).
    pub fn hand_distance_m(&self) -> T {
        self.hand_distance_m
    }

    /// The vessel coefficients the controller uses.
    pub fn coefficients(&self) -> &Coefficients<T> {
        &self.k
    }

    /// The integral states `int (h - p_d) dt`, line frame (m s).
    pub fn integral_m_s(&self) -> Vector2<T> {
        self.integral_m_s
    }

    /// The current estimate from the present integral states (NED, m/s); `None` in path
    /// following.
    pub fn current_estimate_m_s(&self) -> Option<Vector2<T>> {
        self.current_from_integral(&self.integral_m_s)
    }

    /// Back to the state after construction: zero integral states, no previous update.
    pub fn reset(&mut self) {
        self.integral_m_s = Vector2::zeros();
        self.last = None;
        if self.schedule_delay_s != 0.0 {
            self.line = self.line.with_time_origin(self.line.t0_s() - self.schedule_delay_s).unwrap_or(self.line);
            self.schedule_delay_s = 0.0;
        }
        self.approach_active = false;
        self.feed_forward_m_s2 = None;
    }

    /// Anti-windup: tells the controller which applied input was held at which limit over the
    /// interval since the last update (what [`crate::ActuatorLimits::apply`] returned for its
    /// command); kept until set again. The next update integrates conditionally, as the
    /// production autopilots do (ArduPilot `AC_PID` `limit`, PX4 `setSaturationStatus`): an
    /// integral state's increment is dropped when it would push a saturated input further past
    /// its limit. Its effect on the inputs follows from eq. (9): with `(c, s)` the cosine and
    /// sine of the heading relative to the line,
    /// `d tau_u = -(c k_Ix d int e_x + s k_Iy d int e_y)` and
    /// `d tau_r = -(-s k_Ix d int e_x + c k_Iy d int e_y) / l`, times the thrust and rudder
    /// per unit `tau`. Increments that move an input back inside its range, and every
    /// increment while no input is saturated, are integrated as usual, so at a steady state
    /// inside the limits the estimate is the same as without limits.
    ///
    /// Conditional integration rather than back-calculation: it needs no tracking gain, and a
    /// frozen state cannot be driven by the difference between an unreachable command and the
    /// limit, which here would mix the two axes of the line frame through `R(psi)`.
    pub fn set_saturation(&mut self, saturation: Saturation) {
        self.saturation = saturation;
    }

    /// The saturation last given with [`Controller::set_saturation`].
    pub fn saturation(&self) -> Saturation {
        self.saturation
    }

    /// The increment of the integral states with the parts that would wind up dropped
    /// (see [`Controller::set_saturation`]).
    #[inline(always)]
    fn unwound(&self, increment: Vector2<T>, sin: T, cos: T) -> Vector2<T> {
        self.unwound_with(increment, sin, cos, self.saturation)
    }

    /// [`Controller::unwound`] for a given saturation and the NED heading's `(sin, cos)`: the
    /// integral rate of the continuous-time loop, for the continuous-sampling simulator.
    #[inline(always)]
    pub(crate) fn unwound_rate(&self, rate: Vector2<T>, (sin_psi, cos_psi): (T, T), saturation: Saturation) -> Vector2<T> {
        let rot = self.line.rotation();
        let (cos_chi, sin_chi) = (rot[(0, 0)], rot[(1, 0)]);
        let sin = sin_psi * cos_chi - cos_psi * sin_chi;
        let cos = cos_psi * cos_chi + sin_psi * sin_chi;
        self.unwound_with(rate, sin, cos, saturation)
    }

    #[inline(always)]
    fn unwound_with(&self, increment: Vector2<T>, sin: T, cos: T, saturation: Saturation) -> Vector2<T> {
        let (thrust, rudder) = (saturation.thrust.sign(), saturation.rudder.sign());
        if thrust == 0 && rudder == 0 {
            return increment;
        }
        let ki = &self.gains.ki;
        // d f / d int e per axis (eq. 9): thrust and rudder per unit increment of each state.
        let d_thrust = [-cos * ki.x * self.inv.thrust_per_tau_u, -sin * ki.y * self.inv.thrust_per_tau_u];
        let per_rudder = self.inv.rudder_per_tau_r * self.inv.hand_distance;
        let d_rudder = [sin * ki.x * per_rudder, -cos * ki.y * per_rudder];
        let winds = |side: i8, effect: T| match side {
            1 => effect > T::zero(),
            -1 => effect < T::zero(),
            _ => false,
        };
        let mut out = increment;
        for i in 0..2 {
            if winds(thrust, d_thrust[i] * increment[i]) || winds(rudder, d_rudder[i] * increment[i]) {
                out[i] = T::zero();
            }
        }
        out
    }

    /// The longest interval between two updates that is integrated (s); default
    /// [`DEFAULT_MAX_GAP_S`].
    pub fn max_gap_s(&self) -> f64 {
        self.max_gap_s
    }

    /// Sets [`Controller::max_gap_s`] (> 0): a few sample periods of the autopilot is right.
    pub fn set_max_gap_s(&mut self, max_gap_s: f64) -> Result<(), Error> {
        self.max_gap_s = checked_max_gap_s(max_gap_s)?;
        Ok(())
    }

    /// Follows `line` from now on (a mission's next leg), switching at time `t_s`, and keeps
    /// what the integral states know of the current: the NED current estimate is rotated into
    /// the new line's frame (`int e_i = k_vi V_i / k_Ii` per axis, eq. 23 corrected, docs/ERRATA.md
    /// item 5). In path following only the cross-line part is observed, so the estimate carried
    /// over is the old cross-line current projected on the new line's cross axis. The trapezoid
    /// restarts at the next update: the old line's error is not integrated into the new one.
    ///
    /// A reference that has waited ([`Controller::schedule_delay_s`]) stays as late on the new
    /// line: its time origin is moved by the delay.
    ///
    /// Fails, leaving the controller unchanged, if `t_s` is not finite or earlier than the
    /// previous update.
    pub fn set_line(&mut self, line: Line<T>, t_s: f64) -> Result<(), Error> {
        checked_switch_time(t_s, self.last.map(|(t_last, _)| t_last))?;
        let line = if self.schedule_delay_s != 0.0 { line.with_time_origin(line.t0_s() + self.schedule_delay_s)? } else { line };
        let current_ned = self.line.vector_to_ned(&self.integral_m_s.component_mul(&self.inv.current_per_integral));
        self.line = line;
        self.integral_m_s = self.integral_for_current(&current_ned);
        self.last = None;
        // A straight leg: no curve's feed-forward (crate::curve) carries over.
        self.feed_forward_m_s2 = None;
        Ok(())
    }

    /// Whether a curved path's feed-forward is set ([`crate::curve`]): only a simulator on a
    /// curve has one.
    #[cfg(feature = "serde")]
    pub(crate) fn has_feed_forward(&self) -> bool {
        self.feed_forward_m_s2.is_some()
    }

    /// Drops a curved path's feed-forward (a copy taken from a simulator on a curve, flown on
    /// its line).
    pub(crate) fn clear_feed_forward(&mut self) {
        self.feed_forward_m_s2 = None;
    }

    /// Moves the controller onto the local frame `line` of a curved path ([`crate::curve`]),
    /// with the reference's acceleration `feed_forward_m_s2` in that frame: the integral
    /// states and the previous update's integral rate are the same vectors in NED, rotated
    /// into the new frame, so that the trapezoid goes on across the change of frame (unlike
    /// [`Controller::set_line`], a new leg, which starts it again). Both components are kept
    /// in path following too: there the integral is that of the cross-track error along the
    /// normal of the moment, a vector in NED whose part across the path is eq. (34b)'s state.
    pub(crate) fn set_frame(&mut self, line: Line<T>, feed_forward_m_s2: Vector2<T>) {
        let into_new = |v: &Vector2<T>| line.vector_to_line(&self.line.vector_to_ned(v));
        self.integral_m_s = into_new(&self.integral_m_s);
        self.last = self.last.map(|(t_s, rate)| (t_s, into_new(&rate)));
        self.line = line;
        self.feed_forward_m_s2 = Some(feed_forward_m_s2);
    }

    /// Sets the integral states `int (h - p_d) dt` (line frame, m s); in path following the
    /// along-track one is set to 0 (eq. 34a has no integral term). The next update starts the
    /// trapezoid from them.
    pub fn set_integral_m_s(&mut self, integral_m_s: Vector2<T>) -> Result<(), Error> {
        finite("integral state along (m s)", integral_m_s.x)?;
        finite("integral state across (m s)", integral_m_s.y)?;
        self.integral_m_s = match self.mode {
            Mode::Tracking => integral_m_s,
            Mode::PathFollowing => Vector2::new(T::zero(), integral_m_s.y),
        };
        self.last = None;
        Ok(())
    }

    /// A bumpless start from a known current (NED, m/s; from a previous mission, a current
    /// meter or a tide table): sets the integral states to the values they reach at steady
    /// state in that current, `int e_i = k_vi V_i / k_Ii` (eq. 23 corrected), so that the
    /// integral term compensates the current from the first update. In path following only
    /// the cross-line part is used.
    pub fn set_current_estimate_m_s(&mut self, current_m_s: Vector2<T>) -> Result<(), Error> {
        finite("current estimate x (m/s)", current_m_s.x)?;
        finite("current estimate y (m/s)", current_m_s.y)?;
        let integral = self.integral_for_current(&current_m_s);
        finite("integral state along (m s)", integral.x)?;
        finite("integral state across (m s)", integral.y)?;
        self.integral_m_s = integral;
        self.last = None;
        Ok(())
    }

    /// The time (s) and the integral rate (line frame, m) of the previous
    /// [`Controller::update`], from which the next one continues the trapezoid; `None` after
    /// construction, [`Controller::reset`] or a `set_*` (the next update then integrates
    /// nothing). With [`Controller::integral_m_s`] and [`Controller::max_gap_s`] this is the
    /// whole state of the controller, for saving it ([`Controller::restore`]).
    pub fn last_update(&self) -> Option<(f64, Vector2<T>)> {
        self.last
    }

    /// Restores a saved state: the integral states and the previous update, as
    /// [`Controller::integral_m_s`] and [`Controller::last_update`] returned them, so that the
    /// next update equals the next update of the saved controller bit for bit. In path
    /// following the along-track parts are set to 0, as they always are there. Fails, leaving
    /// the controller unchanged, if a value is not finite.
    pub fn restore(&mut self, integral_m_s: Vector2<T>, last_update: Option<(f64, Vector2<T>)>) -> Result<(), Error> {
        finite("integral state along (m s)", integral_m_s.x)?;
        finite("integral state across (m s)", integral_m_s.y)?;
        if let Some((t_s, rate)) = last_update {
            finite_time("time of the previous update (s)", t_s)?;
            finite("integral rate along of the previous update (m)", rate.x)?;
            finite("integral rate across of the previous update (m)", rate.y)?;
        }
        // Path following has no along-track integral (eq. 34a).
        let observed = |v: Vector2<T>| match self.mode {
            Mode::Tracking => v,
            Mode::PathFollowing => Vector2::new(T::zero(), v.y),
        };
        self.integral_m_s = observed(integral_m_s);
        self.last = last_update.map(|(t_s, rate)| (t_s, observed(rate)));
        Ok(())
    }

    /// The integral states whose current estimate is `current_ned` (NED, m/s).
    fn integral_for_current(&self, current_ned: &Vector2<T>) -> Vector2<T> {
        let integral = self.line.vector_to_line(current_ned).component_div(&self.inv.current_per_integral);
        match self.mode {
            Mode::Tracking => integral,
            Mode::PathFollowing => Vector2::new(T::zero(), integral.y),
        }
    }

    /// The sampled controller: integrates the position error since the previous call by the
    /// trapezoid rule (the first call after construction, [`Controller::reset`] or a
    /// `set_*` starts from the integral states as they are), then evaluates the law.
    ///
    /// Gaps: an interval longer than [`Controller::max_gap_s`] since the previous call (a
    /// navigation dropout, a late sample) is not integrated: the trapezoid across it would
    /// weigh one stale error by the whole gap (one sample 30 s late moved the LAUV's current
    /// estimate from -0.050 to -0.365 m/s), so the integral states are held and the gap is
    /// reported in [`ControlOutput::gap_s`]. The law is still evaluated at the new state.
    ///
    /// Fails if `t_s` is earlier than the previous call, if an input is non-finite
    /// ([`Error::NonFinite`]) or if the law overflows ([`Error::Overflow`]); the controller is
    /// left unchanged then.
    pub fn update(&mut self, t_s: f64, state: &VesselState<T>) -> Result<ControlOutput<T>, Error> {
        finite_time("controller time t (s)", t_s)?;
        state.check_finite("controller state")?;
        self.update_trig(t_s, state, state.heading_rad.sin_cos())
    }

    /// [`Controller::update`] for a finite state whose `(sin psi, cos psi)` the caller has
    /// (the simulator gets them by angle addition within its step).
    #[inline(always)]
    pub(crate) fn update_trig(&mut self, t_s: f64, state: &VesselState<T>, trig: (T, T)) -> Result<ControlOutput<T>, Error> {
        if self.approach.is_some() {
            return self.update_shaped(t_s, state, trig);
        }
        let coords = self.coordinates(self.line.elapsed(t_s), state, trig);
        let rate_now = self.integral_rate(&coords.error);
        let (integral, gap_s) = match self.last {
            None => (self.integral_m_s, None),
            Some((t_last, _)) if t_s < t_last => {
                return Err(Error::TimeWentBackwards { t_s, last_t_s: t_last });
            }
            Some((t_last, _)) if t_s - t_last > self.max_gap_s => (self.integral_m_s, Some(t_s - t_last)),
            // The interval in f64, then in T: exact to T's precision whatever the clock reads.
            Some((t_last, rate_last)) => {
                let increment = (rate_last + rate_now) * (c::<T>(t_s - t_last) * c(0.5));
                (self.integral_m_s + self.unwound(increment, coords.sin, coords.cos), None)
            }
        };
        let mut out = self.law(&coords, state, &integral);
        out.gap_s = gap_s;
        no_overflow("controller output tau_u", out.tau.x)?;
        no_overflow("controller output tau_r", out.tau.y)?;
        // f = tau / (tau per unit input) can overflow where tau does not (a tiny b11 / m11).
        no_overflow("controller output thrust", out.f.x)?;
        no_overflow("controller output rudder", out.f.y)?;
        self.integral_m_s = integral;
        self.last = Some((t_s, rate_now));
        Ok(out)
    }

    /// [`Controller::update_trig`] with an [`Approach`]: the reference's schedule moves on by
    /// the wait of the previous sample, and a shaped demand holds the integral states (see
    /// [`crate::approach`]). A separate function, so that the paper's update is the code it was.
    #[inline(never)]
    fn update_shaped(&mut self, t_s: f64, state: &VesselState<T>, trig: (T, T)) -> Result<ControlOutput<T>, Error> {
        if let Some((t_last, _)) = self.last
            && t_s < t_last
        {
            return Err(Error::TimeWentBackwards { t_s, last_t_s: t_last });
        }
        let saved = (self.line, self.schedule_delay_s);
        self.advance_schedule(t_s)?;
        let coords = self.coordinates(self.line.elapsed(t_s), state, trig);
        let rate_now = self.integral_rate(&coords.error);
        let (integral, gap_s) = match self.last {
            None => (self.integral_m_s, None),
            Some((t_last, _)) if t_s - t_last > self.max_gap_s => (self.integral_m_s, Some(t_s - t_last)),
            Some(_) if self.approach_active => (self.integral_m_s, None),
            Some((t_last, rate_last)) => {
                let increment = (rate_last + rate_now) * (c::<T>(t_s - t_last) * c(0.5));
                (self.integral_m_s + self.unwound(increment, coords.sin, coords.cos), None)
            }
        };
        let mut out = self.law(&coords, state, &integral);
        out.gap_s = gap_s;
        out.schedule_delay_s = self.schedule_delay_s;
        let checked = no_overflow("controller output tau_u", out.tau.x)
            .and_then(|_| no_overflow("controller output tau_r", out.tau.y))
            .and_then(|_| no_overflow("controller output thrust", out.f.x))
            .and_then(|_| no_overflow("controller output rudder", out.f.y));
        if let Err(e) = checked {
            (self.line, self.schedule_delay_s) = saved;
            return Err(e);
        }
        self.integral_m_s = integral;
        self.last = Some((t_s, rate_now));
        self.approach_active = out.approach_active;
        Ok(out)
    }

    /// Moves a waiting reference's schedule on to `t_s`: by `(1 - g) (t_s - t_last)`, with `g`
    /// ([`Approach::reference_speed_scale`]) of the error at the previous update (in tracking
    /// the integral rate is the error). Nothing in path following or without a wait distance.
    pub(crate) fn advance_schedule(&mut self, t_s: f64) -> Result<(), Error> {
        let (Some(approach), Some((t_last, error_last)), Mode::Tracking) = (&self.approach, self.last, self.mode) else {
            return Ok(());
        };
        let wait = 1.0 - to_f64(approach.reference_speed_scale(&error_last));
        if wait > 0.0 && t_s > t_last {
            let delay = wait * (t_s - t_last);
            self.line = self.line.with_time_origin(self.line.t0_s() + delay)?;
            self.schedule_delay_s += delay;
        }
        Ok(())
    }

    /// Adopts the integral states of `output`, an [`Controller::evaluate`] at time `t_s`, for
    /// a caller that integrates them itself (as the continuous-sampling simulator does); the
    /// next [`Controller::update`] integrates from there.
    pub fn set_integral(&mut self, t_s: f64, output: &ControlOutput<T>) {
        self.integral_m_s = output.integral_m_s;
        self.last = Some((t_s, output.integral_rate_m));
        self.approach_active = output.approach_active;
    }

    /// The hand position `h = p + l (cos psi, sin psi)` (NED, m) of `state` and its error
    /// `h - p_d(t_s)` in the line frame (`[along, cross]`, m): what [`ControlOutput`] reports,
    /// for a state the controller was not given (the true state, beside the measured one).
    pub fn position_error(&self, t_s: f64, state: &VesselState<T>) -> (Vector2<T>, Vector2<T>) {
        let q = self.coordinates(self.line.elapsed(t_s), state, state.heading_rad.sin_cos());
        (state.position_m + self.line.vector_to_ned(&q.hand_offset), q.error)
    }

    /// The control law at time `t_s` for `state` and integral states `integral_m_s` (line
    /// frame): eq. (6) coordinates, eq. (12) or (34) outer loop, eq. (9) linearization.
    #[inline]
    pub fn evaluate(&self, t_s: f64, state: &VesselState<T>, integral_m_s: &Vector2<T>) -> ControlOutput<T> {
        self.evaluate_elapsed(self.line.elapsed(t_s), state, integral_m_s, state.heading_rad.sin_cos())
    }

    /// [`Controller::evaluate`] `elapsed_s` after the line's time origin, with
    /// `(sin psi, cos psi)` already computed.
    #[inline(always)]
    pub(crate) fn evaluate_elapsed(
        &self,
        elapsed_s: T,
        state: &VesselState<T>,
        integral_m_s: &Vector2<T>,
        trig: (T, T),
    ) -> ControlOutput<T> {
        self.law(&self.coordinates(elapsed_s, state, trig), state, integral_m_s)
    }

    /// eq. (6) in the line frame, and the errors against the reference of eq. (12),
    /// `elapsed_s` after the line's origin; `(sin_psi, cos_psi)` of the NED heading.
    #[inline(always)]
    fn coordinates(&self, elapsed_s: T, state: &VesselState<T>, (sin_psi, cos_psi): (T, T)) -> Coordinates<T> {
        let l = self.hand_distance_m;
        let u_d = self.line.speed_m_s();
        let (u, v, r) = (state.velocity.x, state.velocity.y, state.velocity.z);
        // Heading in the line frame, psi - chi (by the angle-difference formulas, exact for
        // chi = 0); the model is invariant under rotation, so the paper's x-axis equations
        // hold there.
        let rot = self.line.rotation();
        let (cos_chi, sin_chi) = (rot[(0, 0)], rot[(1, 0)]);
        let sin = sin_psi * cos_chi - cos_psi * sin_chi;
        let cos = cos_psi * cos_chi + sin_psi * sin_chi;
        // eq. (6c-f): xi_1,2 = h; xi_3,4 = R(psi) [u_r, v_r + l r] (velocity of h relative to
        // the water).
        let pivot = self.line.to_line_frame(&state.position_m);
        let hand_offset = Vector2::new(cos, sin) * l;
        let side = v + l * r;
        let xi34 = Vector2::new(u * cos - side * sin, u * sin + side * cos);
        // eq. (12): xi_1d = u_d (t - t0), xi_2d = 0, xi_3d = u_d, xi_4d = 0.
        Coordinates {
            elapsed_s,
            sin,
            cos,
            hand_offset,
            error: pivot + hand_offset - Vector2::new(u_d * elapsed_s, T::zero()),
            velocity_error: xi34 - Vector2::new(u_d, T::zero()),
        }
    }

    /// What the integral states integrate: the position error, without its along-track part
    /// in path following (eq. 34a has no integral term).
    #[inline(always)]
    fn integral_rate(&self, error: &Vector2<T>) -> Vector2<T> {
        match self.mode {
            Mode::Tracking => *error,
            Mode::PathFollowing => Vector2::new(T::zero(), error.y),
        }
    }

    #[inline(always)]
    fn law(&self, q: &Coordinates<T>, state: &VesselState<T>, integral_m_s: &Vector2<T>) -> ControlOutput<T> {
        let k = &self.k;
        let l = self.hand_distance_m;
        let g = &self.gains;
        let (u, v, r) = (state.velocity.x, state.velocity.y, state.velocity.z);
        let (e, ev) = (&q.error, &q.velocity_error);

        let (mu, shaped_active) = match &self.approach {
            None => {
                // eq. (12b) / (34b).
                let mu_cross = -g.kv.y * ev.y - g.kp.y * e.y - g.ki.y * integral_m_s.y;
                let mu_along = match self.mode {
                    Mode::Tracking => -g.kv.x * ev.x - g.kp.x * e.x - g.ki.x * integral_m_s.x, // (12a)
                    Mode::PathFollowing => -g.kv.x * ev.x,                                      // (34a)
                };
                (Vector2::new(mu_along, mu_cross), false)
            }
            Some(approach) => self.shaped_outer_loop(approach, q, integral_m_s),
        };
        // A curved path's reference accelerates (eq. 9 takes any twice-differentiable p_d).
        let mu = match &self.feed_forward_m_s2 {
            None => mu,
            Some(ff) => mu + ff,
        };

        // eq. (5)/(8) in body axes (with `l r^2` in the surge row, docs/ERRATA.md item 2):
        // d/dt xi_34 = R(psi) ([a1, a2] + [tau_u, l tau_r]).
        let a1 = k.f_ur_times_m11(u, v, r) * self.inv.m11 - v * r - l * r * r;
        let a2 = u * r + k.x_of(u) * r + k.y_of(u) * v + l * (k.f_r_times_det(u, v, r) * self.inv.det);
        // eq. (9): [tau_u, l tau_r] = R(psi)^T mu - [a1, a2].
        let tau_u = q.cos * mu.x + q.sin * mu.y - a1;
        let tau_r = (-q.sin * mu.x + q.cos * mu.y - a2) * self.inv.hand_distance;

        ControlOutput {
            tau: Vector2::new(tau_u, tau_r),
            f: Vector2::new(tau_u * self.inv.thrust_per_tau_u, tau_r * self.inv.rudder_per_tau_r),
            mu,
            hand_position_m: state.position_m + self.line.vector_to_ned(&q.hand_offset),
            reference_m: self.line.point_after(q.elapsed_s),
            error_m: *e,
            velocity_error_m_s: *ev,
            integral_m_s: *integral_m_s,
            integral_rate_m: self.integral_rate(e),
            current_estimate_m_s: self.current_from_integral(integral_m_s),
            cross_current_estimate_m_s: integral_m_s.y * self.inv.current_per_integral.y,
            gap_s: None,
            schedule_delay_s: 0.0,
            approach_active: shaped_active,
        }
    }

    /// eq. (9) for an outer-loop demand `mu` given in NED (m/s^2) at the NED heading whose
    /// `(sin psi, cos psi)` are given: `[tau_u, l tau_r] = R(psi)^T mu - [a1, a2]`, and the
    /// physical inputs `f`, as [`Controller::update`] computes them in the line frame (the
    /// model is invariant under rotation, so the same formula holds in any fixed frame). For a
    /// reference that is not this controller's line ([`crate::curve_tracking`]).
    #[inline]
    pub(crate) fn linearize_ned(&self, state: &VesselState<T>, (sin_psi, cos_psi): (T, T), mu: &Vector2<T>) -> (Vector2<T>, Vector2<T>) {
        let k = &self.k;
        let l = self.hand_distance_m;
        let (u, v, r) = (state.velocity.x, state.velocity.y, state.velocity.z);
        let a1 = k.f_ur_times_m11(u, v, r) * self.inv.m11 - v * r - l * r * r;
        let a2 = u * r + k.x_of(u) * r + k.y_of(u) * v + l * (k.f_r_times_det(u, v, r) * self.inv.det);
        let tau_u = cos_psi * mu.x + sin_psi * mu.y - a1;
        let tau_r = (-sin_psi * mu.x + cos_psi * mu.y - a2) * self.inv.hand_distance;
        (Vector2::new(tau_u, tau_r), Vector2::new(tau_u * self.inv.thrust_per_tau_u, tau_r * self.inv.rudder_per_tau_r))
    }

    /// The outer loop of eq. (12) / (34) written as a velocity loop, `mu = -k_v (xi_34 - w)`,
    /// with the demanded velocity `w` shaped by `approach` (see [`crate::approach`]).
    #[inline(never)]
    fn shaped_outer_loop(&self, approach: &Approach<T>, q: &Coordinates<T>, integral_m_s: &Vector2<T>) -> (Vector2<T>, bool) {
        let g = &self.gains;
        let (e, ev) = (&q.error, &q.velocity_error);
        let u_d = self.line.speed_m_s();
        let cross = (g.kp.y * e.y + g.ki.y * integral_m_s.y) * self.inv.kv.y;
        let (reference, correction) = match self.mode {
            Mode::Tracking => (
                Vector2::new(u_d * approach.reference_speed_scale(e), T::zero()),
                Vector2::new((g.kp.x * e.x + g.ki.x * integral_m_s.x) * self.inv.kv.x, cross),
            ),
            Mode::PathFollowing => (Vector2::new(u_d, T::zero()), Vector2::new(T::zero(), cross)),
        };
        let shaped = approach.shape(reference, correction, q.sin, q.cos);
        // xi_34 = ev + [u_d, 0] (eq. 6, 12).
        let xi34 = ev + Vector2::new(u_d, T::zero());
        let mu = -(xi34 - shaped.velocity_m_s).component_mul(&g.kv);
        (mu, shaped.active)
    }

    /// eq. (23), corrected (docs/ERRATA.md item 5): at steady state `k_Ii int e_i = k_vi V_i` per axis
    /// of the line frame; rotated to NED.
    #[inline(always)]
    fn current_from_integral(&self, integral_m_s: &Vector2<T>) -> Option<Vector2<T>> {
        match self.mode {
            Mode::Tracking => {
                Some(self.line.vector_to_ned(&integral_m_s.component_mul(&self.inv.current_per_integral)))
            }
            Mode::PathFollowing => None,
        }
    }
}

/// The coordinates of eq. (6) in the line frame at one instant, shared by the law and the
/// integrator of the sampled controller (one sin/cos per sample).
#[derive(Debug, Clone, Copy)]
struct Coordinates<T: Real> {
    /// Time since the line's origin (s).
    elapsed_s: T,
    sin: T,
    cos: T,
    /// `l (cos psi, sin psi)`, line frame.
    hand_offset: Vector2<T>,
    error: Vector2<T>,
    velocity_error: Vector2<T>,
}
