//! Whether a run has converged: a streaming judge of the end of a run against the steady state
//! the theorem predicts, so that a run that never settles is not reported as a success.
//!
//! # The criterion
//!
//! A run from `t_start_s` to `t_end_s` is judged on its last part, the *window*: every sample
//! with `t_s >= t_end_s - window_fraction (t_end_s - t_start_s)` (default: the last 10 %).
//! It has converged when the window holds at least one sample and every sample in it has
//! - a position error within `position_tolerance_m` (default 0.1 m): in tracking the length
//!   of the error `h - p_d` (along and across the line), in path following the cross-track
//!   error only, as path following sets no along-track position (eq. 34a, Corollary 1);
//! - a heading error `psi - psi_ss`, wrapped to `[-pi, pi]` (a vessel that settled after a
//!   whole number of turns has settled), within `heading_tolerance_rad` (default 1 deg), with
//!   `psi_ss` the heading of the predicted steady state
//!   ([`crate::SteadyState::heading_rad`], the crab angle of Theorem 1 / Corollary 1). In a
//!   constant current `psi_ss` is one number ([`ConvergenceMonitor::observe`]); in a drifting
//!   one the steady heading moves with the current (the crab angle `atan2(-V_y, u_d - V_x)`
//!   turns by degrees as `V` drifts), so each sample is compared with the steady heading of
//!   the true current at that sample ([`ConvergenceMonitor::observe_against`]), not that of
//!   the mean current: a vessel that follows the drift exactly has converged;
//! - a yaw rate `|r|` within `yaw_rate_tolerance_rad_s` (default 0.5 deg/s), since the
//!   equilibrium has `r = 0`: this catches a vessel whose hand position tracks the line while
//!   its heading spins (no sway damping, Assumption 6 broken), whose position error alone
//!   would look converged;
//!
//! **On a curved path** ([`ConvergenceMonitor::observe_on_path`], [`crate::curve`]) the error
//! is the same `[along, cross]` of the path's local frame at the reference (tracking) or the
//! projection (path following), and the steady state is not one heading: each sample's
//! heading and yaw rate are compared with the *quasi-steady* state at its point of the path
//! ([`crate::curve::steady_on_path`]: the heading that moves the steered point along the path
//! in the true current with the sway of a steady turn, and `r = kappa` times the point's
//! ground speed along the path), with the same tolerances: `|psi - psi_qs|` and
//! `|r - r_qs|`. A vessel that spins on a curve fails the yaw-rate test as on a line;
//!
//! and every value observed (in the window or not) is finite. A run that ended early (stopped,
//! or diverged) has no sample in its window and is not converged.
//!
//! Times are `f64` whatever the working precision: `f32` cannot resolve a 20 ms step at
//! `t = 1e5 s`.

use nalgebra::Vector2;

use crate::controller::Mode;
use crate::error::{finite, Error};
use crate::real::{c, to_f64, Real};
// Defined with the float type, below the controllers that use it too; public here as before.
pub use crate::real::wrap_pi;

/// The tolerances of the criterion in the module documentation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceCriterion<T: Real> {
    /// The last part of the run that is judged, as a fraction of its length, in `(0, 1]`.
    /// Default 0.1.
    pub window_fraction: T,
    /// Largest position error (m): the length of `[along, cross]` in tracking, `|cross|` in
    /// path following. Default 0.1 m.
    pub position_tolerance_m: T,
    /// Largest `|psi - psi_ss|`, wrapped to `[-pi, pi]` (rad). Default 1 deg.
    pub heading_tolerance_rad: T,
    /// Largest `|r|` (rad/s). Default 0.5 deg/s.
    pub yaw_rate_tolerance_rad_s: T,
}

impl<T: Real> Default for ConvergenceCriterion<T> {
    fn default() -> Self {
        Self {
            window_fraction: c(0.1),
            position_tolerance_m: c(0.1),
            heading_tolerance_rad: c(1f64.to_radians()),
            yaw_rate_tolerance_rad_s: c(0.5f64.to_radians()),
        }
    }
}

/// The names of the tests, as [`Verdict::failed`] gives them.
pub mod test_names {
    /// A non-finite time, error, heading or yaw rate was observed.
    pub const NON_FINITE: &str = "non_finite";
    /// No sample fell in the window (the run ended early).
    pub const NO_SAMPLES: &str = "no_samples_in_window";
    /// The position error exceeded its tolerance.
    pub const POSITION: &str = "position";
    /// The heading error exceeded its tolerance.
    pub const HEADING: &str = "heading";
    /// The yaw rate exceeded its tolerance.
    pub const YAW_RATE: &str = "yaw_rate";
}

/// The outcome of a [`ConvergenceMonitor`].
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict<T: Real> {
    /// Whether the run converged by the criterion.
    pub converged: bool,
    /// How many samples fell in the window.
    pub samples_judged: u64,
    /// The largest position error in the window (m), as the criterion measures it.
    pub worst_position_error_m: T,
    /// The root mean square of the position error over the window's samples (m), as the
    /// criterion measures it; 0 if none.
    pub rms_position_error_m: T,
    /// The largest `|psi - psi_ss|` in the window, wrapped to `[-pi, pi]` (rad).
    pub worst_heading_error_rad: T,
    /// The largest `|r|` in the window (rad/s); on a curved path `|r - r_qs|`.
    pub worst_yaw_rate_rad_s: T,
    /// The first test that failed (the earliest sample; at one sample in the order non-finite,
    /// position, heading, yaw rate), one of [`test_names`]; `None` if converged.
    pub failed: Option<&'static str>,
}

/// Judges a run sample by sample, without storing it (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceMonitor<T: Real> {
    criterion: ConvergenceCriterion<T>,
    mode: Mode,
    predicted_heading_rad: T,
    window_start_s: f64,
    samples: u64,
    worst_position: T,
    sum_sq_position: T,
    worst_heading: T,
    worst_yaw_rate: T,
    failed: Option<&'static str>,
}

impl<T: Real> ConvergenceMonitor<T> {
    /// A monitor for a run of `mode` from `t_start_s` to `t_end_s` (s) expected to settle at
    /// the NED heading `predicted_heading_rad` ([`crate::SteadyState::heading_rad`]).
    ///
    /// Fails unless the window fraction is in `(0, 1]`, the tolerances are positive, the
    /// heading is finite and `t_start_s < t_end_s` are finite.
    pub fn new(
        criterion: ConvergenceCriterion<T>,
        mode: Mode,
        predicted_heading_rad: T,
        t_start_s: f64,
        t_end_s: f64,
    ) -> Result<Self, Error> {
        let fraction = criterion.window_fraction;
        if !(fraction > T::zero() && fraction <= T::one()) {
            return Err(Error::InvalidParameter {
                name: "window fraction",
                value: to_f64(fraction),
                expected: "in (0, 1]",
            });
        }
        crate::error::positive("position tolerance (m)", criterion.position_tolerance_m)?;
        crate::error::positive("heading tolerance (rad)", criterion.heading_tolerance_rad)?;
        crate::error::positive("yaw rate tolerance (rad/s)", criterion.yaw_rate_tolerance_rad_s)?;
        finite("predicted heading (rad)", predicted_heading_rad)?;
        finite("run start time (s)", t_start_s)?;
        finite("run end time (s)", t_end_s)?;
        if !(t_end_s > t_start_s) {
            return Err(Error::InvalidParameter {
                name: "run end time (s)",
                value: t_end_s,
                expected: "later than the run start time",
            });
        }
        let window_start_s = t_end_s - to_f64(fraction) * (t_end_s - t_start_s);
        Ok(Self {
            criterion,
            mode,
            predicted_heading_rad,
            window_start_s,
            samples: 0,
            worst_position: T::zero(),
            sum_sq_position: T::zero(),
            worst_heading: T::zero(),
            worst_yaw_rate: T::zero(),
            failed: None,
        })
    }

    /// The first time (s) that is judged.
    pub fn window_start_s(&self) -> f64 {
        self.window_start_s
    }

    /// One recorded sample: time (s), position error `[along, cross]` of `h` in the line frame
    /// (m), heading psi (rad, NED, unwrapped is fine) and yaw rate r (rad/s), its heading
    /// compared with the monitor's predicted heading (a constant current). Samples before the
    /// window are only checked for finiteness.
    #[inline]
    pub fn observe(&mut self, t_s: f64, error_m: Vector2<T>, heading_rad: T, yaw_rate_rad_s: T) {
        self.judge(t_s, error_m, heading_rad, yaw_rate_rad_s, self.predicted_heading_rad);
    }

    /// [`ConvergenceMonitor::observe`] with the sample's own steady heading
    /// `reference_heading_rad` (rad, NED) in place of the monitor's: in a drifting current,
    /// the predicted heading for the true current at that sample (see the module
    /// documentation). A non-finite reference fails the run as a non-finite value does.
    #[inline]
    pub fn observe_against(&mut self, t_s: f64, error_m: Vector2<T>, heading_rad: T, yaw_rate_rad_s: T, reference_heading_rad: T) {
        if !reference_heading_rad.is_finite() {
            self.fail(test_names::NON_FINITE);
            return;
        }
        self.judge(t_s, error_m, heading_rad, yaw_rate_rad_s, reference_heading_rad);
    }

    /// [`ConvergenceMonitor::observe`] on a curved path: the sample's heading and yaw rate
    /// compared with the quasi-steady state at its point of the path, `reference` =
    /// `(heading (rad, NED), yaw rate (rad/s))` (see the module documentation). Where there is
    /// none (`None`, or not finite: the current outruns the vessel there, no heading holds the
    /// path), a sample in the window fails the heading test: no heading can be right.
    #[inline]
    pub fn observe_on_path(&mut self, t_s: f64, error_m: Vector2<T>, heading_rad: T, yaw_rate_rad_s: T, reference: Option<(T, T)>) {
        let nan = c::<T>(f64::NAN);
        let (heading, rate) = reference.unwrap_or((nan, nan));
        // A NaN reference passes no tolerance (the comparisons are written so), and is not
        // taken for a non-finite value of the run, which the judge checks first.
        self.judge_rate(t_s, error_m, heading_rad, yaw_rate_rad_s, heading, if rate.is_finite() { rate } else { T::zero() });
    }

    #[inline(always)]
    fn judge(&mut self, t_s: f64, error_m: Vector2<T>, heading_rad: T, yaw_rate_rad_s: T, reference_heading_rad: T) {
        self.judge_rate(t_s, error_m, heading_rad, yaw_rate_rad_s, reference_heading_rad, T::zero());
    }

    #[inline(always)]
    fn judge_rate(&mut self, t_s: f64, error_m: Vector2<T>, heading_rad: T, yaw_rate_rad_s: T, reference_heading_rad: T, reference_rate_rad_s: T) {
        let all_finite =
            t_s.is_finite() && error_m.x.is_finite() && error_m.y.is_finite() && heading_rad.is_finite() && yaw_rate_rad_s.is_finite();
        if !all_finite {
            self.fail(test_names::NON_FINITE);
            return;
        }
        if t_s < self.window_start_s {
            return;
        }
        self.samples += 1;
        let position = match self.mode {
            Mode::Tracking => error_m.norm(),
            Mode::PathFollowing => error_m.y.abs(),
        };
        let heading = wrap_pi(heading_rad - reference_heading_rad).abs();
        let yaw_rate = (yaw_rate_rad_s - reference_rate_rad_s).abs();
        self.worst_position = self.worst_position.max(position);
        self.sum_sq_position += position * position;
        self.worst_heading = self.worst_heading.max(heading);
        self.worst_yaw_rate = self.worst_yaw_rate.max(yaw_rate);
        let k = &self.criterion;
        if !(position <= k.position_tolerance_m) {
            self.fail(test_names::POSITION);
        } else if !(heading <= k.heading_tolerance_rad) {
            self.fail(test_names::HEADING);
        } else if !(yaw_rate <= k.yaw_rate_tolerance_rad_s) {
            self.fail(test_names::YAW_RATE);
        }
    }

    fn fail(&mut self, test: &'static str) {
        if self.failed.is_none() {
            self.failed = Some(test);
        }
    }

    /// The verdict on the samples observed so far.
    pub fn verdict(&self) -> Verdict<T> {
        let failed = match self.failed {
            Some(f) => Some(f),
            None if self.samples == 0 => Some(test_names::NO_SAMPLES),
            None => None,
        };
        Verdict {
            converged: failed.is_none(),
            samples_judged: self.samples,
            worst_position_error_m: self.worst_position,
            rms_position_error_m: if self.samples == 0 {
                T::zero()
            } else {
                (self.sum_sq_position / c::<T>(self.samples as f64)).sqrt()
            },
            worst_heading_error_rad: self.worst_heading,
            worst_yaw_rate_rad_s: self.worst_yaw_rate,
            failed,
        }
    }
}

