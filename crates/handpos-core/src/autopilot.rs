//! The controllers a [`crate::Simulator`] can fly, behind one enum: the hand-position
//! controller of the paper ([`Controller`], tracking or path following) and the ILOS baseline
//! ([`IlosController`]). An autopilot links either one alone; this enum is only the seam that
//! lets the simulator, the waypoint flight and the batch runs treat them alike.

use nalgebra::Vector2;

use crate::actuators::Saturation;
use crate::conditions::{check_conditions, check_ilos_conditions, ConditionReport};
use crate::controller::{ControlOutput, Controller, Mode};
use crate::curve::{LocalFrame, Steering};
use crate::error::Error;
use crate::ilos::IlosController;
use crate::line::Line;
use crate::vessel::VesselState;
use crate::real::Real;

/// A controller the simulator flies.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub enum Autopilot<T: Real> {
    /// The hand-position controller (eq. 9 with eq. 12 or 34).
    HandPosition(Controller<T>),
    /// Integral line-of-sight path following of the pivot point.
    Ilos(IlosController<T>),
}

impl<T: Real> From<Controller<T>> for Autopilot<T> {
    fn from(c: Controller<T>) -> Self {
        Autopilot::HandPosition(c)
    }
}

impl<T: Real> From<IlosController<T>> for Autopilot<T> {
    fn from(c: IlosController<T>) -> Self {
        Autopilot::Ilos(c)
    }
}

impl<T: Real> Autopilot<T> {
    /// Checks a restored (deserialised) controller as its constructor checks a new one.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        match self {
            Autopilot::HandPosition(c) => c.check_restored(),
            Autopilot::Ilos(c) => c.check_restored(),
        }
    }

    /// The hand-position controller, if that is what this is.
    pub fn hand_position(&self) -> Option<&Controller<T>> {
        match self {
            Autopilot::HandPosition(c) => Some(c),
            Autopilot::Ilos(_) => None,
        }
    }

    /// The ILOS controller, if that is what this is.
    pub fn ilos(&self) -> Option<&IlosController<T>> {
        match self {
            Autopilot::Ilos(c) => Some(c),
            Autopilot::HandPosition(_) => None,
        }
    }

    /// What the reference asks of the vessel: ILOS is path following (no clock along the line).
    pub fn mode(&self) -> Mode {
        match self {
            Autopilot::HandPosition(c) => c.mode(),
            Autopilot::Ilos(_) => Mode::PathFollowing,
        }
    }

    /// The distance ahead of the pivot point of the point the controller steers (m): `l` for
    /// the hand-position controller, 0 for ILOS (the pivot itself). Waypoint switching uses it.
    pub fn hand_distance_m(&self) -> T {
        match self {
            Autopilot::HandPosition(c) => c.hand_distance_m(),
            Autopilot::Ilos(_) => T::zero(),
        }
    }

    /// The line followed.
    pub fn line(&self) -> &Line<T> {
        match self {
            Autopilot::HandPosition(c) => c.line(),
            Autopilot::Ilos(c) => c.line(),
        }
    }

    /// The integral states as the output reports them (line frame; `[0, y_int]` for ILOS).
    pub fn integral(&self) -> Vector2<T> {
        match self {
            Autopilot::HandPosition(c) => c.integral_m_s(),
            Autopilot::Ilos(c) => Vector2::new(T::zero(), c.integral_s()),
        }
    }

    /// The NED heading (rad) of the steady state on the present line in the constant current
    /// `current_m_s`, as the condition report gives it: the crab angle of Theorem 1 /
    /// Corollary 1 ([`check_conditions`]) for the hand-position controller,
    /// `chi - asin(V_perp / u_d)` for ILOS ([`check_ilos_conditions`], clamped to +-90 deg from
    /// the course where `|V_perp| >= u_d` and no heading holds the line: a run judged against
    /// it does not converge, as a single run's verdict says, instead of failing).
    pub fn predicted_heading_rad(&self, current_m_s: Vector2<T>) -> Result<T, Error> {
        Ok(self.check(current_m_s)?.steady_state.heading_rad)
    }

    /// The continuous-time conditions and steady state on the present line in the constant
    /// current `current_m_s` (NED, m/s): [`check_conditions`] or [`check_ilos_conditions`].
    pub fn check(&self, current_m_s: Vector2<T>) -> Result<ConditionReport<T>, Error> {
        match self {
            Autopilot::HandPosition(c) => check_conditions(c, current_m_s),
            Autopilot::Ilos(c) => check_ilos_conditions(c, current_m_s),
        }
    }

    /// Back to the state after construction: zero integral states, no previous update.
    pub fn reset(&mut self) {
        match self {
            Autopilot::HandPosition(c) => c.reset(),
            Autopilot::Ilos(c) => c.reset(),
        }
    }

    /// Sets the integral states as [`Autopilot::integral`] reports them (line frame; only
    /// `y_int = integral.y` for ILOS).
    pub fn set_integral_states(&mut self, integral: Vector2<T>) -> Result<(), Error> {
        match self {
            Autopilot::HandPosition(c) => c.set_integral_m_s(integral),
            Autopilot::Ilos(c) => c.set_integral_s(integral.y),
        }
    }

    /// A bumpless start from a known current (NED, m/s): the integral states it has at steady
    /// state ([`Controller::set_current_estimate_m_s`], [`IlosController::set_current_estimate_m_s`]).
    pub fn set_current_estimate_m_s(&mut self, current_m_s: Vector2<T>) -> Result<(), Error> {
        match self {
            Autopilot::HandPosition(c) => c.set_current_estimate_m_s(current_m_s),
            Autopilot::Ilos(c) => c.set_current_estimate_m_s(current_m_s),
        }
    }

    /// The point steered (NED, m) and its error in the line frame (`[along, cross]`, m) at
    /// `t_s` for `state` ([`Controller::position_error`], [`IlosController::position_error`]).
    pub fn position_error(&self, t_s: f64, state: &VesselState<T>) -> (Vector2<T>, Vector2<T>) {
        match self {
            Autopilot::HandPosition(c) => c.position_error(t_s, state),
            Autopilot::Ilos(c) => c.position_error(state),
        }
    }

    /// The longest interval between updates that is integrated (s).
    pub fn max_gap_s(&self) -> f64 {
        match self {
            Autopilot::HandPosition(c) => c.max_gap_s(),
            Autopilot::Ilos(c) => c.max_gap_s(),
        }
    }

    /// Sets the longest interval between updates that is integrated (s, > 0).
    pub fn set_max_gap_s(&mut self, max_gap_s: f64) -> Result<(), Error> {
        match self {
            Autopilot::HandPosition(c) => c.set_max_gap_s(max_gap_s),
            Autopilot::Ilos(c) => c.set_max_gap_s(max_gap_s),
        }
    }

    /// The next update starts from the integral states as they are, integrating nothing.
    pub(crate) fn restart_integration(&mut self) -> Result<(), Error> {
        match self {
            Autopilot::HandPosition(c) => c.set_integral_m_s(c.integral_m_s()),
            Autopilot::Ilos(c) => c.set_integral_s(c.integral_s()),
        }
    }

    /// Whether a curved path's feed-forward is set (a controller given a curve's frame).
    #[cfg(feature = "serde")]
    pub(crate) fn on_curve_frame(&self) -> bool {
        match self {
            Autopilot::HandPosition(c) => c.has_feed_forward(),
            Autopilot::Ilos(c) => c.has_course_rate(),
        }
    }

    /// Drops a curved path's feed-forward or course rate: a controller copied from a simulator
    /// on a curve flies its line as the paper's law.
    pub(crate) fn clear_curve_frame(&mut self) {
        match self {
            Autopilot::HandPosition(c) => c.clear_feed_forward(),
            Autopilot::Ilos(c) => c.clear_course_rate(),
        }
    }

    /// How the controller steers, for the steady state on a curved path
    /// ([`crate::curve::steady_on_path`]).
    pub fn steering(&self) -> Steering<T> {
        match self {
            Autopilot::HandPosition(c) => Steering::HandPosition { mode: c.mode(), hand_distance_m: c.hand_distance_m() },
            Autopilot::Ilos(_) => Steering::Ilos,
        }
    }

    /// Moves the controller onto a curved path's local frame ([`crate::curve`]): its tangent
    /// line, with the outer loop's feed-forward (hand position) or the course rate (ILOS),
    /// keeping the integral states (the same vector in NED, or ILOS's `y_int`) and the
    /// previous update.
    #[inline]
    pub(crate) fn set_frame(&mut self, frame: &LocalFrame<T>) {
        match self {
            Autopilot::HandPosition(c) => c.set_frame(frame.line, frame.acceleration_m_s2),
            Autopilot::Ilos(c) => c.set_frame(frame.line, frame.course_rate_rad_s),
        }
    }

    /// The current estimate in NED (m/s) the path-following feed-forward uses
    /// ([`crate::curve`]): the integral states' (the cross-track gains' `k_Iy / k_vy` on the
    /// whole NED vector in path following, whose along-track part the law does not use);
    /// zero for ILOS, whose feed-forward is water-relative.
    pub(crate) fn current_estimate_ned_m_s(&self) -> Vector2<T> {
        match self {
            Autopilot::HandPosition(c) => {
                let g = c.gains();
                let integral = c.line().vector_to_ned(&c.integral_m_s());
                match c.mode() {
                    Mode::Tracking => c.line().vector_to_ned(&c.integral_m_s().component_mul(&g.ki.component_div(&g.kv))),
                    Mode::PathFollowing => integral * (g.ki.y / g.kv.y),
                }
            }
            Autopilot::Ilos(_) => Vector2::zeros(),
        }
    }

    /// Follows `line` from `t_s` on (a new leg).
    pub fn set_line(&mut self, line: Line<T>, t_s: f64) -> Result<(), Error> {
        match self {
            Autopilot::HandPosition(c) => c.set_line(line, t_s),
            Autopilot::Ilos(c) => c.set_line(line, t_s),
        }
    }

    /// Anti-windup: which applied input is at a limit.
    pub fn set_saturation(&mut self, saturation: Saturation) {
        match self {
            Autopilot::HandPosition(c) => c.set_saturation(saturation),
            Autopilot::Ilos(c) => c.set_saturation(saturation),
        }
    }

    /// The sampled controller at `t_s`.
    pub fn update(&mut self, t_s: f64, state: &VesselState<T>) -> Result<ControlOutput<T>, Error> {
        match self {
            Autopilot::HandPosition(c) => c.update(t_s, state),
            Autopilot::Ilos(c) => c.update(t_s, state),
        }
    }

    #[inline(always)]
    pub(crate) fn update_trig(&mut self, t_s: f64, state: &VesselState<T>, trig: (T, T)) -> Result<ControlOutput<T>, Error> {
        match self {
            Autopilot::HandPosition(c) => c.update_trig(t_s, state, trig),
            Autopilot::Ilos(c) => c.update_trig(t_s, state, trig),
        }
    }

    /// The law as a pure function, `elapsed_s` after the line's origin (ILOS has no clock).
    #[inline(always)]
    pub(crate) fn evaluate_elapsed(&self, elapsed_s: T, state: &VesselState<T>, integral: &Vector2<T>, trig: (T, T)) -> ControlOutput<T> {
        match self {
            Autopilot::HandPosition(c) => c.evaluate_elapsed(elapsed_s, state, integral, trig),
            Autopilot::Ilos(c) => c.evaluate_trig(state, integral, trig),
        }
    }

    /// The integral rate of `out` with the parts that would wind up a saturated input dropped.
    #[inline(always)]
    pub(crate) fn unwound_rate(&self, out: &ControlOutput<T>, trig: (T, T), saturation: Saturation) -> Vector2<T> {
        match self {
            Autopilot::HandPosition(c) => c.unwound_rate(out.integral_rate_m, trig, saturation),
            Autopilot::Ilos(c) => c.unwound_rate(out.integral_rate_m, saturation),
        }
    }

    /// Moves a waiting reference's schedule on to `t_s` (hand position with an
    /// [`crate::approach::Approach`] only; see [`Controller::schedule_delay_s`]).
    pub(crate) fn advance_schedule(&mut self, t_s: f64) -> Result<(), Error> {
        match self {
            Autopilot::HandPosition(c) => c.advance_schedule(t_s),
            Autopilot::Ilos(_) => Ok(()),
        }
    }

    /// How long the reference has waited so far (s; 0 for ILOS, whose path has no schedule).
    pub fn schedule_delay_s(&self) -> f64 {
        match self {
            Autopilot::HandPosition(c) => c.schedule_delay_s(),
            Autopilot::Ilos(_) => 0.0,
        }
    }

    /// Adopts the integral states of `output` (an evaluation at `t_s`).
    pub fn set_integral(&mut self, t_s: f64, output: &ControlOutput<T>) {
        match self {
            Autopilot::HandPosition(c) => c.set_integral(t_s, output),
            Autopilot::Ilos(c) => c.set_integral(t_s, output),
        }
    }
}
