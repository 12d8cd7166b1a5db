//! Integral line-of-sight (ILOS) path following, the baseline the paper is measured against
//! (its reference [10]): E. Borhaug, A. Pavlov, K. Y. Pettersen, "Integral LOS control for
//! path following of underactuated marine surface vessels in the presence of constant ocean
//! currents", CDC 2008; W. Caharija et al., "Integral line-of-sight guidance and control of
//! underactuated marine vehicles", IEEE TCST 24(5), 2016.
//!
//! # The law
//!
//! With `y_e` the cross-track error of the pivot point `p` (the vessel's own position; the
//! sway equation of eq. (3) has no rudder term there) to the line of course `chi`:
//! - guidance: `psi_d = chi - atan((y_e + sigma y_int) / Delta)` and
//!   `y_int' = Delta y_e / ((y_e + sigma y_int)^2 + Delta^2)`. `y_int` is in seconds and
//!   `sigma` in m/s (`sigma y_int` is a length); for a given `y_int` the integral rate is
//!   bounded (by `|y_e| / Delta` where `y_e = -sigma y_int`, by 1/2 at `y_int = 0`) and falls
//!   as `1 / |y_e|` far from the line, so the integrator does not wind up on a long approach
//!   (the reason for this form, Borhaug et al. 2008);
//! - surge, feedback-linearizing on eq. (3): `tau_u = -F_ur(u_r, v_r, r) - k_u (u_r - u_d)`,
//!   so that `u_r' = -k_u (u_r - u_d)`;
//! - yaw, feedback-linearizing on eq. (3): `tau_r = -F_r(u_r, v_r, r) - k_psi wrap(psi - psi_d)
//!   - k_r (r - r_d)`, so that the heading error is a damped second-order system driven by
//!   `r_d' ` (left out, as it needs `y_e''`).
//!
//! `r_d = psi_d'` is taken analytically from the guidance law (not from a reference filter,
//! as MSS `LOSobserver.m` does): `r_d = -Delta (y_e' + sigma y_int') / ((y_e + sigma y_int)^2
//! + Delta^2)`. Analytically, because a filter adds states and a lag that the continuous-time
//! loop of the simulator would have to carry, while the derivative of the law is known in
//! closed form. What the controller cannot know is the current's share of `y_e'` (it
//! measures its velocity relative to the water, as the hand-position controller does):
//! `y_e' = u_r sin(psi - chi) + v_r cos(psi - chi) + V_perp`. It uses for `V_perp` the cross
//! current the integral state has learnt, `u_d sin(atan(sigma y_int / Delta))`, which is the
//! true one at the equilibrium (there `psi = psi_d`, `v_r = 0`, `u_r = u_d` and the ground
//! velocity across the line is 0). With the water-relative rate alone, `r_d` would stay at
//! `Delta V_perp / (...)` at steady state and hold the heading off `psi_d` by `k_r r_d / k_psi`
//! (the integral would absorb it, but `psi` would not track `psi_d`).
//!
//! # Steady state
//!
//! On a straight line in a constant current `y_e -> 0`, `u_r -> u_d`, `r -> 0`, hence (sway of
//! eq. 3 with `Y(u_d) < 0`) `v_r -> 0`, and the ground velocity across the line,
//! `u_d sin(psi - chi) + V_perp`, vanishes: `psi -> chi - asin(V_perp / u_d)`, which needs
//! `|V_perp| < u_d` ([`IlosController::predicted_heading_rad`]).
//!
//! # Choices
//!
//! - No corridor reset of the integral state (LSTS DUNE zeroes it when `|y_e|` leaves a
//!   corridor): the rate above already vanishes far from the line, and a reset would make the
//!   state jump and throw away the cross current learnt on the way.
//! - Anti-windup by conditional integration, as for the hand-position controller
//!   ([`crate::Controller::set_saturation`]): an increment of `y_int` is dropped when it would
//!   push a saturated rudder further past its limit.
//! - On a new leg ([`IlosController::set_line`]) the learnt cross current is projected on the
//!   new line's cross axis and `y_int` set to hold it.

use nalgebra::Vector2;

use crate::actuators::Saturation;
use crate::controller::{checked_max_gap_s, checked_switch_time, ControlOutput, DEFAULT_MAX_GAP_S};
use crate::error::{finite, finite_time, no_overflow, positive, Error};
use crate::line::Line;
use crate::vessel::{Coefficients, Vessel, VesselState};
use crate::real::{c, to_f64, wrap_pi, Real};

/// The gains of ILOS guidance and of its surge and yaw loops.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IlosGains<T: Real> {
    /// Lookahead distance `Delta` (m).
    pub lookahead_m: T,
    /// Integral gain `sigma` (m/s): `sigma y_int` is the lookahead's lateral offset (m).
    pub sigma_m_s: T,
    /// Surge loop gain `k_u` (1/s): `u_r' = -k_u (u_r - u_d)`.
    pub surge_gain_1_s: T,
    /// Heading gain `k_psi` (1/s^2).
    pub heading_gain_1_s2: T,
    /// Yaw-rate gain `k_r` (1/s).
    pub yaw_rate_gain_1_s: T,
}

impl<T: Real> IlosGains<T> {
    /// Gains that work on the LAUV (`Vessel::lauv`) from 0.5 to 2 m/s: `Delta = 4 m`,
    /// `sigma = 0.5` (LSTS DUNE `etc/auv/control.ini`), `k_u = 0.5 1/s`, and a yaw loop at
    /// 1 rad/s, critically damped (`k_psi = 1 1/s^2`, `k_r = 2 1/s`), four times as fast as
    /// the guidance's own `u_d / Delta` at 1 m/s, so that the heading follows `psi_d`.
    pub fn lauv() -> Self {
        Self {
            lookahead_m: c(4.0),
            sigma_m_s: c(0.5),
            surge_gain_1_s: c(0.5),
            heading_gain_1_s2: c(1.0),
            yaw_rate_gain_1_s: c(2.0),
        }
    }

    /// Checks every gain (each > 0).
    pub fn validate(&self) -> Result<(), Error> {
        positive("ILOS lookahead Delta (m)", self.lookahead_m)?;
        positive("ILOS sigma (m/s)", self.sigma_m_s)?;
        positive("ILOS surge gain k_u (1/s)", self.surge_gain_1_s)?;
        positive("ILOS heading gain k_psi (1/s^2)", self.heading_gain_1_s2)?;
        positive("ILOS yaw-rate gain k_r (1/s)", self.yaw_rate_gain_1_s)?;
        Ok(())
    }
}

/// ILOS path following of a line for one vessel (see the module documentation).
///
/// As [`crate::Controller`]: [`IlosController::update`] is the sampled controller (the
/// integral state by the trapezoid rule, gaps longer than [`IlosController::max_gap_s`] held),
/// times are `f64` on the autopilot's clock, and the output is a [`ControlOutput`] with:
/// `tau`, `f` the inputs; `mu` = `[u_r', r']` commanded by the loops (m/s^2, rad/s^2);
/// `hand_position_m` the pivot point (ILOS steers the vessel's own position: `l = 0`);
/// `reference_m` the pivot's projection on the line; `error_m` = `[0, y_e]` (no along-track
/// reference in path following); `integral_m_s` = `[0, y_int]` (s); `integral_rate_m` =
/// `[0, y_int']`; `cross_current_estimate_m_s` the learnt cross current;
/// `current_estimate_m_s` `None`.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub struct IlosController<T: Real> {
    k: Coefficients<T>,
    line: Line<T>,
    gains: IlosGains<T>,
    /// `y_int` (s).
    integral_s: T,
    /// Time and integral rate of the previous update.
    last: Option<(f64, T)>,
    max_gap_s: f64,
    saturation: Saturation,
    /// `rudder / tau_r` and `thrust / tau_u`.
    rudder_per_tau_r: T,
    thrust_per_tau_u: T,
    /// The path's course rate `chi_p' = kappa s'` (rad/s), added to `r_d`: set by the
    /// simulator on a curved path ([`crate::curve`]), `None` on a line (the law as it was).
    #[cfg_attr(feature = "serde", serde(default = "crate::real::none"))]
    course_rate_rad_s: Option<T>,
}

/// The guidance at one instant.
#[derive(Debug, Clone, Copy)]
struct Guidance<T: Real> {
    /// Along-track position of the pivot (m) and cross-track error `y_e` (m).
    along_m: T,
    cross_m: T,
    /// `sin`, `cos` of `psi - chi`.
    sin: T,
    cos: T,
}

impl<T: Real> IlosController<T> {
    /// A controller for `vessel` (its coefficients are the model the controller believes),
    /// following `line` (its speed is the desired relative surge `u_d`) with `gains`.
    pub fn new(vessel: &Vessel<T>, line: Line<T>, gains: IlosGains<T>) -> Result<Self, Error> {
        gains.validate()?;
        let k = *vessel.coefficients();
        let rudder_per_tau_r = finite("rudder per unit tau_r (1 / actuation effect)", T::one() / k.tau_r_per_rudder)?;
        let thrust_per_tau_u = finite("thrust per unit tau_u (1 / actuation effect)", T::one() / k.tau_u_per_thrust)?;
        Ok(Self {
            k,
            line,
            gains,
            integral_s: T::zero(),
            last: None,
            max_gap_s: DEFAULT_MAX_GAP_S,
            saturation: Saturation::NONE,
            rudder_per_tau_r,
            thrust_per_tau_u,
            course_rate_rad_s: None,
        })
    }

    /// The line followed.
    pub fn line(&self) -> &Line<T> {
        &self.line
    }

    /// The gains.
    pub fn gains(&self) -> &IlosGains<T> {
        &self.gains
    }

    /// The vessel coefficients the controller uses.
    pub fn coefficients(&self) -> &Coefficients<T> {
        &self.k
    }

    /// The integral state `y_int` (s).
    pub fn integral_s(&self) -> T {
        self.integral_s
    }

    /// The cross current the integral state holds at equilibrium,
    /// `u_d sin(atan(sigma y_int / Delta))` (m/s, to starboard of the line).
    pub fn cross_current_estimate_m_s(&self) -> T {
        self.cross_current_of(self.integral_s)
    }

    fn cross_current_of(&self, integral_s: T) -> T {
        let offset = self.gains.sigma_m_s * integral_s;
        let delta = self.gains.lookahead_m;
        self.line.speed_m_s() * offset / (offset * offset + delta * delta).sqrt()
    }

    /// The `y_int` whose equilibrium cross current is `cross_m_s` (clamped to 0.99 `u_d`, as
    /// no heading holds a stronger one).
    fn integral_for_cross_current(&self, cross_m_s: T) -> T {
        let limit = c::<T>(0.99);
        let s = (cross_m_s / self.line.speed_m_s()).max(-limit).min(limit);
        self.gains.lookahead_m * s / ((T::one() - s * s).sqrt() * self.gains.sigma_m_s)
    }

    /// The NED heading (rad) of the steady state on this line in the constant current
    /// `current_m_s` (NED, m/s): `chi - asin(V_perp / u_d)`. Fails when `|V_perp| >= u_d`
    /// (no heading holds the line against that current at relative speed `u_d`).
    pub fn predicted_heading_rad(&self, current_m_s: Vector2<T>) -> Result<T, Error> {
        finite("current x (m/s)", current_m_s.x)?;
        finite("current y (m/s)", current_m_s.y)?;
        let cross = self.line.vector_to_line(&current_m_s).y;
        let ratio = cross / self.line.speed_m_s();
        if !(ratio.abs() < T::one()) {
            return Err(Error::InvalidParameter {
                name: "current across the line (m/s)",
                value: to_f64(cross),
                expected: "smaller in magnitude than u_d: ILOS holds the line at heading chi - asin(V_perp / u_d)",
            });
        }
        Ok(self.line.course_rad() - ratio.asin())
    }

    /// Back to the state after construction: zero integral state, no previous update.
    pub fn reset(&mut self) {
        self.integral_s = T::zero();
        self.last = None;
        self.course_rate_rad_s = None;
    }

    /// Sets `y_int` (s); the next update starts the trapezoid from it.
    pub fn set_integral_s(&mut self, integral_s: T) -> Result<(), Error> {
        self.integral_s = finite("ILOS integral state y_int (s)", integral_s)?;
        self.last = None;
        Ok(())
    }

    /// A bumpless start from a known current (NED, m/s): sets `y_int` to hold its part across
    /// the line at equilibrium.
    pub fn set_current_estimate_m_s(&mut self, current_m_s: Vector2<T>) -> Result<(), Error> {
        finite("current estimate x (m/s)", current_m_s.x)?;
        finite("current estimate y (m/s)", current_m_s.y)?;
        let integral = self.integral_for_cross_current(self.line.vector_to_line(&current_m_s).y);
        self.set_integral_s(integral)
    }

    /// Follows `line` from now on (a new leg, switching at `t_s`), keeping the learnt cross
    /// current projected on the new cross axis. Fails, leaving the controller unchanged, if
    /// `t_s` is not finite or earlier than the previous update.
    pub fn set_line(&mut self, line: Line<T>, t_s: f64) -> Result<(), Error> {
        checked_switch_time(t_s, self.last.map(|(t_last, _)| t_last))?;
        let cross_ned = self.line.vector_to_ned(&Vector2::new(T::zero(), self.cross_current_estimate_m_s()));
        self.line = line;
        self.integral_s = self.integral_for_cross_current(self.line.vector_to_line(&cross_ned).y);
        self.last = None;
        // A straight leg: no curve's course rate (crate::curve) carries over.
        self.course_rate_rad_s = None;
        Ok(())
    }

    /// Whether a curved path's course rate is set ([`crate::curve`]).
    #[cfg(feature = "serde")]
    pub(crate) fn has_course_rate(&self) -> bool {
        self.course_rate_rad_s.is_some()
    }

    /// Drops a curved path's course rate.
    pub(crate) fn clear_course_rate(&mut self) {
        self.course_rate_rad_s = None;
    }

    /// Moves the controller onto the local frame `line` of a curved path ([`crate::curve`]):
    /// the tangent at the pivot's projection, whose course turns at `course_rate_rad_s`
    /// (`chi_p'`, added to `r_d`, as curved-path ILOS does: Caharija et al. 2016, Sec. V).
    /// `y_int` and the previous update are kept: the integral state is of the cross-track
    /// error to the path, whatever its frame.
    pub(crate) fn set_frame(&mut self, line: Line<T>, course_rate_rad_s: T) {
        self.line = line;
        self.course_rate_rad_s = Some(course_rate_rad_s);
    }

    /// Anti-windup: which applied input was held at a limit over the interval since the last
    /// update (see [`crate::Controller::set_saturation`]); only the rudder's matters here.
    pub fn set_saturation(&mut self, saturation: Saturation) {
        self.saturation = saturation;
    }

    /// The saturation last given.
    pub fn saturation(&self) -> Saturation {
        self.saturation
    }

    /// The longest interval between two updates that is integrated (s).
    pub fn max_gap_s(&self) -> f64 {
        self.max_gap_s
    }

    /// Checks a restored (deserialised) controller as [`IlosController::new`] checks a new
    /// one: its line, gains and coefficients, its reciprocals exactly those `new` computes, and
    /// its state (integral, last update, largest gap) finite.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        self.line.check_restored()?;
        self.k.check_finite()?;
        self.gains.validate()?;
        let rudder_per_tau_r = finite("rudder per unit tau_r (1 / actuation effect)", T::one() / self.k.tau_r_per_rudder)?;
        let thrust_per_tau_u = finite("thrust per unit tau_u (1 / actuation effect)", T::one() / self.k.tau_u_per_thrust)?;
        if rudder_per_tau_r != self.rudder_per_tau_r || thrust_per_tau_u != self.thrust_per_tau_u {
            return Err(Error::InvalidParameter {
                name: "ILOS controller reciprocals",
                value: to_f64(self.rudder_per_tau_r),
                expected: "those of its coefficients (the saved controller was altered)",
            });
        }
        finite("ILOS integral (s)", self.integral_s)?;
        if let Some(rate) = self.course_rate_rad_s {
            finite("ILOS curve course rate (rad/s)", rate)?;
        }
        if let Some((t_s, rate)) = self.last {
            finite_time("ILOS last update t (s)", t_s)?;
            finite("ILOS last integral rate", rate)?;
        }
        checked_max_gap_s(self.max_gap_s)?;
        Ok(())
    }

    /// Sets [`IlosController::max_gap_s`] (> 0).
    pub fn set_max_gap_s(&mut self, max_gap_s: f64) -> Result<(), Error> {
        self.max_gap_s = checked_max_gap_s(max_gap_s)?;
        Ok(())
    }

    /// The time (s) and integral rate of the previous update, for saving the controller.
    pub fn last_update(&self) -> Option<(f64, T)> {
        self.last
    }

    /// Restores a saved state ([`IlosController::integral_s`], [`IlosController::last_update`])
    /// so that the next update equals the saved controller's bit for bit. Fails, leaving the
    /// controller unchanged, if a value is not finite.
    pub fn restore(&mut self, integral_s: T, last_update: Option<(f64, T)>) -> Result<(), Error> {
        finite("ILOS integral state y_int (s)", integral_s)?;
        if let Some((t_s, rate)) = last_update {
            finite_time("time of the previous update (s)", t_s)?;
            finite("integral rate of the previous update", rate)?;
        }
        self.integral_s = integral_s;
        self.last = last_update;
        Ok(())
    }

    /// The sampled controller: integrates `y_int` since the previous call by the trapezoid
    /// rule (held across a gap longer than [`IlosController::max_gap_s`]), then evaluates the
    /// law. Fails if `t_s` is earlier than the previous call, on a non-finite input or an
    /// overflowing output; the controller is left unchanged then.
    pub fn update(&mut self, t_s: f64, state: &VesselState<T>) -> Result<ControlOutput<T>, Error> {
        finite_time("controller time t (s)", t_s)?;
        state.check_finite("controller state")?;
        self.update_trig(t_s, state, state.heading_rad.sin_cos())
    }

    /// [`IlosController::update`] with `(sin psi, cos psi)` known.
    #[inline(always)]
    pub(crate) fn update_trig(&mut self, t_s: f64, state: &VesselState<T>, trig: (T, T)) -> Result<ControlOutput<T>, Error> {
        let g = self.guidance(state, trig);
        let rate_now = self.integral_rate(g.cross_m, self.integral_s);
        let (integral, gap_s) = match self.last {
            None => (self.integral_s, None),
            Some((t_last, _)) if t_s < t_last => return Err(Error::TimeWentBackwards { t_s, last_t_s: t_last }),
            Some((t_last, _)) if t_s - t_last > self.max_gap_s => (self.integral_s, Some(t_s - t_last)),
            Some((t_last, rate_last)) => {
                let increment = (rate_last + rate_now) * (c::<T>(t_s - t_last) * c(0.5));
                (self.integral_s + self.unwound(increment, self.saturation), None)
            }
        };
        let mut out = self.law(&g, state, integral);
        out.gap_s = gap_s;
        no_overflow("controller output tau_u", out.tau.x)?;
        no_overflow("controller output tau_r", out.tau.y)?;
        no_overflow("controller output thrust", out.f.x)?;
        no_overflow("controller output rudder", out.f.y)?;
        self.integral_s = integral;
        // The rate at the integral actually reached (the trapezoid's next end point).
        self.last = Some((t_s, out.integral_rate_m.y));
        Ok(out)
    }

    /// The point steered (the pivot, NED, m) and its error `[0, y_e]` in the line frame (m), as
    /// [`ControlOutput`] reports them, for a state the controller was not given.
    pub fn position_error(&self, state: &VesselState<T>) -> (Vector2<T>, Vector2<T>) {
        let cross = self.line.to_line_frame(&state.position_m).y;
        (state.position_m, Vector2::new(T::zero(), cross))
    }

    /// The law at `state` for the integral state `integral` (`[_, y_int]`, s), as a pure
    /// function (what the continuous-time loop integrates).
    #[inline]
    pub fn evaluate(&self, state: &VesselState<T>, integral: &Vector2<T>) -> ControlOutput<T> {
        self.evaluate_trig(state, integral, state.heading_rad.sin_cos())
    }

    #[inline(always)]
    pub(crate) fn evaluate_trig(&self, state: &VesselState<T>, integral: &Vector2<T>, trig: (T, T)) -> ControlOutput<T> {
        self.law(&self.guidance(state, trig), state, integral.y)
    }

    /// Adopts the integral state of `output`, an evaluation at `t_s`, for a caller that
    /// integrates it itself.
    pub fn set_integral(&mut self, t_s: f64, output: &ControlOutput<T>) {
        self.integral_s = output.integral_m_s.y;
        self.last = Some((t_s, output.integral_rate_m.y));
    }

    /// The rate of `y_int` with the part that would wind up a saturated rudder dropped, for the
    /// continuous-time loop (`rate` = `[_, y_int']`).
    #[inline(always)]
    pub(crate) fn unwound_rate(&self, rate: Vector2<T>, saturation: Saturation) -> Vector2<T> {
        Vector2::new(T::zero(), self.unwound(rate.y, saturation))
    }

    /// `increment` of `y_int`, or 0 if it pushes a saturated rudder further past its limit.
    /// `psi_d` falls as `y_int` grows (`d psi_d / d y_int = -sigma Delta / ((y_e + sigma
    /// y_int)^2 + Delta^2) < 0`), so the heading error grows and `tau_r` falls by `k_psi` times
    /// that: the rudder moves opposite to the increment, times the sign of the rudder per unit
    /// `tau_r`. Only the sign matters, so the magnitude is not computed.
    #[inline(always)]
    fn unwound(&self, increment: T, saturation: Saturation) -> T {
        let side = saturation.rudder.sign();
        if side == 0 {
            return increment;
        }
        let effect = -increment * self.rudder_per_tau_r;
        let winds = (side == 1 && effect > T::zero()) || (side == -1 && effect < T::zero());
        if winds { T::zero() } else { increment }
    }

    /// `y_int' = Delta y_e / ((y_e + sigma y_int)^2 + Delta^2)`.
    #[inline(always)]
    fn integral_rate(&self, cross_m: T, integral_s: T) -> T {
        let g = &self.gains;
        let z = cross_m + g.sigma_m_s * integral_s;
        g.lookahead_m * cross_m / (z * z + g.lookahead_m * g.lookahead_m)
    }

    /// The pivot in the line frame and the heading relative to the line.
    #[inline(always)]
    fn guidance(&self, state: &VesselState<T>, (sin_psi, cos_psi): (T, T)) -> Guidance<T> {
        let rot = self.line.rotation();
        let (cos_chi, sin_chi) = (rot[(0, 0)], rot[(1, 0)]);
        let p = self.line.to_line_frame(&state.position_m);
        Guidance {
            along_m: p.x,
            cross_m: p.y,
            sin: sin_psi * cos_chi - cos_psi * sin_chi,
            cos: cos_psi * cos_chi + sin_psi * sin_chi,
        }
    }

    #[inline(always)]
    fn law(&self, q: &Guidance<T>, state: &VesselState<T>, integral_s: T) -> ControlOutput<T> {
        let g = &self.gains;
        let k = &self.k;
        let (u, v, r) = (state.velocity.x, state.velocity.y, state.velocity.z);
        let u_d = self.line.speed_m_s();
        let delta = g.lookahead_m;
        let z = q.cross_m + g.sigma_m_s * integral_s;
        let denominator = z * z + delta * delta;
        let integral_rate = delta * q.cross_m / denominator;
        // psi_d - chi = -atan(z / Delta); psi - psi_d wrapped, from psi - chi by its sine and
        // cosine (so the line's course needs no unwrapping).
        let relative_heading = q.sin.atan2(q.cos);
        let heading_error = wrap_pi(relative_heading + (z / delta).atan());
        // r_d = psi_d' with y_e' from the water-relative velocity plus the learnt cross current.
        let cross_current = self.cross_current_of(integral_s);
        let cross_rate = u * q.sin + v * q.cos + cross_current;
        let r_d = -delta * (cross_rate + g.sigma_m_s * integral_rate) / denominator;
        let r_d = match self.course_rate_rad_s {
            None => r_d,
            Some(course_rate) => r_d + course_rate,
        };
        let surge_accel = -g.surge_gain_1_s * (u - u_d);
        let yaw_accel = -g.heading_gain_1_s2 * heading_error - g.yaw_rate_gain_1_s * (r - r_d);
        // eq. (3): u_r' = F_ur + tau_u, r' = F_r + tau_r.
        let tau_u = surge_accel - k.f_ur(u, v, r);
        let tau_r = yaw_accel - k.f_r(u, v, r);
        ControlOutput {
            tau: Vector2::new(tau_u, tau_r),
            f: Vector2::new(tau_u * self.thrust_per_tau_u, tau_r * self.rudder_per_tau_r),
            mu: Vector2::new(surge_accel, yaw_accel),
            hand_position_m: state.position_m,
            reference_m: self.line.start_m() + self.line.vector_to_ned(&Vector2::new(q.along_m, T::zero())),
            error_m: Vector2::new(T::zero(), q.cross_m),
            velocity_error_m_s: Vector2::new(u - u_d, cross_rate),
            integral_m_s: Vector2::new(T::zero(), integral_s),
            integral_rate_m: Vector2::new(T::zero(), integral_rate),
            current_estimate_m_s: None,
            cross_current_estimate_m_s: cross_current,
            gap_s: None,
            schedule_delay_s: 0.0,
            approach_active: false,
        }
    }

    /// The heading `psi_d` (NED, rad) the guidance asks for at `state` with the present
    /// integral state.
    pub fn desired_heading_rad(&self, state: &VesselState<T>) -> T {
        let q = self.guidance(state, state.heading_rad.sin_cos());
        let z = q.cross_m + self.gains.sigma_m_s * self.integral_s;
        self.line.course_rad() - (z / self.gains.lookahead_m).atan()
    }
}
