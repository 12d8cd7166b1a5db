//! A record of one controller update for logging: the errors, the current estimate, the
//! integral states, the saturation, a gap, the leg, the mode, the time and the inputs
//! commanded and applied, in one small `Copy` struct that an autopilot writes to its log at
//! every sample (with the `serde` feature: `Serialize`, `Deserialize`).

use nalgebra::Vector2;

use crate::actuators::Saturation;
use crate::controller::{ControlOutput, Mode};
use crate::real::Real;

/// One update of the controller, as an autopilot logs it. Vectors marked "line frame" are in
/// the frame of the active line or leg (x along it, y across it, to starboard), as in
/// [`ControlOutput`], from which the record is built ([`Telemetry::new`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Telemetry<T: Real> {
    /// Time of the update (s, the controller's clock).
    pub t_s: f64,
    /// Tracking or path following.
    pub mode: Mode,
    /// The active leg of a mission (0 for a single line).
    pub leg: usize,
    /// `h - p_d`, line frame: `[along-track, cross-track]` (m) ([`ControlOutput::error_m`]).
    pub error_m: Vector2<T>,
    /// `[xi_3 - u_d, xi_4]`, line frame (m/s) ([`ControlOutput::velocity_error_m_s`]).
    pub velocity_error_m_s: Vector2<T>,
    /// Integral states `int (h - p_d) dt`, line frame (m s) ([`ControlOutput::integral_m_s`]).
    pub integral_m_s: Vector2<T>,
    /// The current estimate, NED (m/s; `None` in path following)
    /// ([`ControlOutput::current_estimate_m_s`]).
    pub current_estimate_m_s: Option<Vector2<T>>,
    /// The current across the line from the cross-track integral, `k_Iy int e_y / k_vy` (m/s)
    /// ([`ControlOutput::cross_current_estimate_m_s`]).
    pub cross_current_estimate_m_s: T,
    /// Which input was held at which limit: what the anti-windup of this update integrated
    /// with ([`crate::Controller::saturation`]) or, for a log of the actuators, what the
    /// limits made of this command; the caller says which.
    pub saturation: Saturation,
    /// `Some(interval)` (s) when this update held the integral states over a gap longer than
    /// the controller's largest one ([`ControlOutput::gap_s`]).
    pub gap_s: Option<f64>,
    /// How far behind the line's schedule a waiting reference is (s;
    /// [`ControlOutput::schedule_delay_s`]).
    pub schedule_delay_s: f64,
    /// Whether the outer loop's demand was shaped for getting under way
    /// ([`ControlOutput::approach_active`]).
    pub approach_active: bool,
    /// `[thrust (N), rudder (rad)]` commanded ([`ControlOutput::f`]).
    pub commanded_f: Vector2<T>,
    /// `[thrust (N), rudder (rad)]` applied: the command through the actuators' limits (the
    /// command itself with ideal actuators).
    pub applied_f: Vector2<T>,
}

impl<T: Real> Telemetry<T> {
    /// The record of the update `out` at `t_s` (s) in `mode`, on leg `leg`, whose command was
    /// applied as `applied_f` with `saturation`. Copies; computes nothing.
    pub fn new(t_s: f64, mode: Mode, leg: usize, out: &ControlOutput<T>, applied_f: Vector2<T>, saturation: Saturation) -> Self {
        Self {
            t_s,
            mode,
            leg,
            error_m: out.error_m,
            velocity_error_m_s: out.velocity_error_m_s,
            integral_m_s: out.integral_m_s,
            current_estimate_m_s: out.current_estimate_m_s,
            cross_current_estimate_m_s: out.cross_current_estimate_m_s,
            saturation,
            gap_s: out.gap_s,
            schedule_delay_s: out.schedule_delay_s,
            approach_active: out.approach_active,
            commanded_f: out.f,
            applied_f,
        }
    }
}
