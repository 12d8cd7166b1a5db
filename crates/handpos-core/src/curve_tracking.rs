//! Tracking a curved reference: the paper's controller on any twice-differentiable `p_d(t)`
//! ([`crate::path::PathReference`]), the first step of flying the curved paths.
//!
//! # The law
//!
//! The paper's eq. (12) is written in the frame of its straight line. On a curve it is
//! written in a fixed frame, NED, with the reference's acceleration as feed-forward (eq. (9)
//! takes any twice-differentiable reference):
//!
//! `mu = p_d'' - k_v (xi_34 - p_d') - k_p e - k_I int e`,   `e = h - p_d`,
//!
//! with `xi_34 = R(psi) [u_r, v_r + l r]` the hand position's velocity through the water
//! (eq. 6) and eq. (9) turning `mu` into `[tau_u, l tau_r] = R(psi)^T mu - [a1, a2]`
//! ([`crate::Controller`]'s linearization, the same formula in any fixed frame). The error
//! moves with the ground velocity, `e' = xi_34 + V - p_d'`, so `xi_34' = mu` gives
//!
//! `e'' = -k_v (e' - V) - k_p e - k_I int e + V'`:
//!
//! the line's error equation, whatever the curve (the derivation in [`crate::path`]'s doc).
//! For a constant current `V` the equilibrium is `e = 0`, `k_I int e = k_v V` (the current
//! estimate of eq. (23), in NED), and the closed loop has the polynomial of condition (15),
//! `s^3 + k_v s^2 + k_p s + k_I`: Hurwitz when `k_v k_p > k_I`. What is left is the yaw, which
//! the linearization leaves free (Theorem 1's zero dynamics); on a circle it follows the
//! reference's course plus a crab angle that turns with it, and the vessel turns once per lap.
//!
//! # Choices and limits
//!
//! - The same gains on both axes (refused otherwise, by name): per-axis gains belong to a
//!   frame along and across the path, which turns with the course on a curve, and there a
//!   constant current turns too: the integral states would have to follow a sinusoid, and
//!   the current estimate would be lost.
//! - Tracking only (eq. 12), for a caller that runs its own loop; the simulator flies curves
//!   in either mode, and ILOS, through [`crate::curve`] (the same law in the path's moving
//!   frame, tested against this one).
//! - The integral is the trapezoid of [`crate::Controller::update`], with its gap policy
//!   ([`crate::Controller::max_gap_s`]); there is no anti-windup and no shaping for getting
//!   under way yet: this is the paper's law on a curve, for a vessel whose inputs are not
//!   limited.

use nalgebra::Vector2;

use crate::controller::{Controller, Mode};
use crate::error::{finite_time, no_overflow, Error};
use crate::path::ReferenceState;
use crate::real::{c, to_f64, Real};
use crate::vessel::VesselState;

/// What one [`CurveTracker::update`] gives (all NED where a frame applies).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurveOutput<T: Real> {
    /// `[tau_u, tau_r]` of eq. (9).
    pub tau: Vector2<T>,
    /// The physical inputs `[thrust (N), rudder (rad)]`.
    pub f: Vector2<T>,
    /// The outer loop's demand `mu` (m/s^2).
    pub mu: Vector2<T>,
    /// The hand position `h` (m).
    pub hand_position_m: Vector2<T>,
    /// The reference point `p_d` (m).
    pub reference_m: Vector2<T>,
    /// `e = h - p_d` (m).
    pub error_m: Vector2<T>,
    /// The integral states `int e` (m s).
    pub integral_m_s: Vector2<T>,
    /// The current estimate `k_I int e / k_v` (m/s), eq. (23) in NED.
    pub current_estimate_m_s: Vector2<T>,
    /// The interval since the previous update, when it exceeded the gap policy and was not
    /// integrated (s).
    pub gap_s: Option<f64>,
}

/// The paper's controller tracking a curved reference (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct CurveTracker<T: Real> {
    controller: Controller<T>,
    integral_m_s: Vector2<T>,
    /// Time and integral rate (the error) of the previous update.
    last: Option<(f64, Vector2<T>)>,
}

impl<T: Real> CurveTracker<T> {
    /// A tracker with `controller`'s vessel model, hand distance, gains and gap policy (its
    /// line is not used). Refused unless the controller tracks (eq. 12) with the same gains
    /// on both axes, each pair named.
    pub fn new(controller: Controller<T>) -> Result<Self, Error> {
        if controller.mode() != Mode::Tracking {
            return Err(Error::InvalidParameter {
                name: "curve tracking: the controller's mode (0 tracking, 1 path following)",
                value: 1.0,
                expected: "tracking (eq. 12): path following on a curve is not there yet",
            });
        }
        let g = controller.gains();
        for (name, pair) in [("curve tracking: k_py - k_px (1/s^2)", g.kp),
                             ("curve tracking: k_vy - k_vx (1/s)", g.kv),
                             ("curve tracking: k_Iy - k_Ix (1/s^3)", g.ki)] {
            if pair.x != pair.y {
                return Err(Error::InvalidParameter {
                    name,
                    value: to_f64(pair.y - pair.x),
                    expected: "0: the same gain on both axes (a curve turns the axes)",
                });
            }
        }
        Ok(Self { controller, integral_m_s: Vector2::zeros(), last: None })
    }

    /// The controller whose model and gains it flies.
    pub fn controller(&self) -> &Controller<T> {
        &self.controller
    }

    /// The integral states `int e` (NED, m s).
    pub fn integral_m_s(&self) -> Vector2<T> {
        self.integral_m_s
    }

    /// Forgets the integral states and the previous update.
    pub fn reset(&mut self) {
        self.integral_m_s = Vector2::zeros();
        self.last = None;
    }

    /// One sample at time `t_s` (s) of `state` against `reference` (its position, velocity
    /// and acceleration at `t_s`, [`crate::path::PathReference::reference_at`]): integrates
    /// the error since the previous update (trapezoid) and returns the inputs. Time going
    /// backwards, a non-finite state or reference, and an output that overflows are errors
    /// (the state is then unchanged).
    pub fn update(&mut self, t_s: f64, state: &VesselState<T>, reference: &ReferenceState<T>) -> Result<CurveOutput<T>, Error> {
        finite_time("curve tracking time t (s)", t_s)?;
        state.check_finite("curve tracking state")?;
        for (name, v) in [("reference position (m)", reference.point.position_m),
                          ("reference velocity (m/s)", reference.velocity_m_s),
                          ("reference acceleration (m/s^2)", reference.acceleration_m_s2)] {
            crate::error::finite(name, v.x)?;
            crate::error::finite(name, v.y)?;
        }
        let g = *self.controller.gains();
        let l = self.controller.hand_distance_m();
        let (sin_psi, cos_psi) = state.heading_rad.sin_cos();
        let (u, v, r) = (state.velocity.x, state.velocity.y, state.velocity.z);
        // eq. (6): h = p + l (cos psi, sin psi), xi_34 = R(psi) [u_r, v_r + l r], in NED.
        let hand = state.position_m + Vector2::new(cos_psi, sin_psi) * l;
        let side = v + l * r;
        let xi34 = Vector2::new(u * cos_psi - side * sin_psi, u * sin_psi + side * cos_psi);
        let error = hand - reference.point.position_m;
        let (integral, gap_s) = match self.last {
            None => (self.integral_m_s, None),
            Some((t_last, _)) if t_s < t_last => return Err(Error::TimeWentBackwards { t_s, last_t_s: t_last }),
            Some((t_last, _)) if t_s - t_last > self.controller.max_gap_s() => (self.integral_m_s, Some(t_s - t_last)),
            Some((t_last, rate_last)) => (self.integral_m_s + (rate_last + error) * (c::<T>(t_s - t_last) * c(0.5)), None),
        };
        // The outer loop in NED with the feed-forward p_d'' (the module doc); one gain per
        // kind, the same on both axes.
        let mu = reference.acceleration_m_s2
            - (xi34 - reference.velocity_m_s) * g.kv.x
            - error * g.kp.x
            - integral * g.ki.x;
        let (tau, f) = self.controller.linearize_ned(state, (sin_psi, cos_psi), &mu);
        no_overflow("curve tracking output tau_u", tau.x)?;
        no_overflow("curve tracking output tau_r", tau.y)?;
        no_overflow("curve tracking output thrust", f.x)?;
        no_overflow("curve tracking output rudder", f.y)?;
        self.integral_m_s = integral;
        self.last = Some((t_s, error));
        Ok(CurveOutput {
            tau,
            f,
            mu,
            hand_position_m: hand,
            reference_m: reference.point.position_m,
            error_m: error,
            integral_m_s: integral,
            current_estimate_m_s: integral * (g.ki.x / g.kv.x),
            gap_s,
        })
    }
}
