//! # handpos-batch
//!
//! Many closed-loop runs in one call, for Monte-Carlo sweeps (issue 13): each
//! [`Simulator<f64>`], already built with its own world and random seeds, is stepped for the
//! same duration and reduced to one summary [`Row`] as it goes, so that a million runs need no
//! memory for trajectories. The runs go in parallel over a rayon pool of `workers` threads.
//!
//! std-only (threads), so that `handpos-core` stays `no_std`.
//!
//! ```
//! use handpos_batch::{run, Control, Options};
//! use handpos_core::nalgebra::{Vector2, Vector3};
//! use handpos_core::{Controller, Gains, Line, Mode, Sampling, Simulator, Vessel, VesselState};
//!
//! let vessel = Vessel::lauv()?;
//! let gains = Gains::uniform(0.5, 10.0, 0.007);
//! let controller = Controller::new(&vessel, Line::along_x(1.0)?, 1.0, gains, Mode::Tracking)?;
//! // The paper's case study from two initial headings.
//! let sims = [0.0f64, 90.0]
//!     .map(|deg| {
//!         let psi = deg.to_radians();
//!         let start = VesselState {
//!             position_m: Vector2::new(-10.0 - psi.cos(), 50.0 - psi.sin()),
//!             heading_rad: psi,
//!             velocity: Vector3::zeros(),
//!         };
//!         let current = Vector2::new(-0.05, 0.16);
//!         Simulator::new(vessel.clone(), controller.clone(), current, start, 0.05, Sampling::Hold, 0.0)
//!     })
//!     .into_iter()
//!     .collect::<Result<Vec<_>, _>>()?;
//! let control = Control::default(); // share it with another thread to cancel or watch
//! let rows = run(&sims, 60.0, &Options::default(), &control)?;
//! // Too short to settle: judged on the last 6 s, the runs have not converged yet.
//! assert!(rows.iter().all(|r| r.as_ref().is_some_and(|r| !r.converged && r.steps_run == 1200)));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # What a row says
//!
//! Judged as a single run's `converged` verdict of `summary.json` is (`simulate()` in
//! `python/handpos/scenario.py`): a [`ConvergenceMonitor`] over every sample the run makes
//! (the starting one too when the simulator is at step 0), on the window of the last
//! `window_fraction` of the planned run `[t_start, t_start + steps dt]`, against the
//! steady-state heading of the leg active at the end. A waypoint run keeps one monitor per
//! leg that can still be the last one, and reads the verdict of the leg it ended on. A run
//! that diverged ([`Error::Diverged`]) or stopped on any other error is not converged.
//! In a drifting current ([`Current::GaussMarkov`]) that heading is, at each judged sample,
//! the steady heading for the true current of that sample ([`Sample::current_m_s`], the
//! `current_x`/`current_y` a single run records), as the module doc of
//! [`handpos_core::verdict`] says; in a constant current it is one number per leg, as before.
//!
//! # Determinism
//!
//! Each row is a pure function of its simulator, the duration and the criterion; rows come
//! back in the order of the simulators, whatever the number of threads.
//!
//! # Lanes
//!
//! With [`Options::lanes`] (the default), neighbouring runs (simulators `2i` and `2i + 1`) are
//! stepped together, one in each f64 lane of a 128-bit SIMD register (SSE2, x86-64's
//! baseline), when both are of the common case: the paper's world
//! ([`Simulator::is_paper_world`]: linear plant, constant current, ideal actuators, exact
//! navigation, no waypoint path), hold sampling and the hand-position controller. Each lane
//! has its own vessel, controller, gains, line, current, step and start. The lanes restate the
//! core's hold step and controller update operation for operation, so a lane's every sample
//! is the scalar step's bit for bit (tested sample by sample, and row by row against
//! [`Options::lanes`] false). A step the lanes do not restate (a turn too fast for the step's
//! angle-addition series, a state leaving the envelope, a non-finite output, an integration
//! gap) is left to the scalar step: both lanes' simulators are rebuilt at their last samples
//! ([`Simulator::from_parts`]), take that step and [`ALONE_STEPS`] more alone, and go back
//! into the lanes (the fast turns come in stretches, at the start of a run from a heading far
//! from the line's: with only a way out of the lanes, the paper's case at dt = 0.05 s left
//! them in its first seconds and ran at the scalar speed). The longer run of a pair finishes
//! alone after the shorter one ends. Every other run is stepped alone with
//! [`Simulator::step`].
//! On the bench's paper case a vehicle-step in lanes costs half a single simulator's step
//! (benches/RESULTS.md); four lanes (two registers) measured slower than two.
//!
//! # Cancellation and progress
//!
//! [`Control::cancel`] is polled before each run and every [`CHECK_STEPS`] steps inside one; a
//! run it stops is dropped (its row is `None`), so every row that comes back is that of a
//! whole run. [`Control::done`] counts the runs finished (rows produced).
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::fmt;
use std::num::NonZeroUsize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

pub use handpos_core;
use handpos_core::nalgebra::Vector2;
use handpos_core::verdict::{test_names, wrap_pi, ConvergenceCriterion, ConvergenceMonitor};
use handpos_core::{Autopilot, Current, Error, Mode, Sample, Simulator};
use rayon::prelude::*;

mod lanes;

/// Steps between two looks at [`Control::cancel`] inside a run.
pub const CHECK_STEPS: u64 = 4096;

/// `settling_time_s`: the errors must stay below this (m) from then on (as
/// `handpos.result.SETTLING_TOLERANCE_M`).
pub const SETTLING_TOLERANCE_M: f64 = 0.5;

/// Why a run did not converge: the first test of the criterion that failed, as
/// `summary.json`'s `convergence.failed` names it, or what stopped the run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Failed {
    /// Converged: no test failed.
    None = 0,
    /// A non-finite time, error, heading or yaw rate was observed.
    NonFinite = 1,
    /// No sample fell in the window (the run ended early).
    NoSamplesInWindow = 2,
    /// The position error exceeded its tolerance in the window.
    Position = 3,
    /// The heading error exceeded its tolerance in the window.
    Heading = 4,
    /// The yaw rate exceeded its tolerance in the window.
    YawRate = 5,
    /// The run diverged while every sample it made passed the tests.
    Diverged = 6,
    /// The run stopped on an error other than a divergence (see [`Row::error`]).
    Error = 7,
}

/// The names of [`Failed`] by code (`FAILED_NAMES[code]`); code 0 (converged) has the empty
/// name.
pub const FAILED_NAMES: [&str; 8] =
    ["", test_names::NON_FINITE, test_names::NO_SAMPLES, test_names::POSITION, test_names::HEADING, test_names::YAW_RATE, "diverged", "error"];

impl Failed {
    /// The name (`None` when converged): a [`test_names`] entry, `"diverged"` or `"error"`.
    pub fn name(self) -> Option<&'static str> {
        match self {
            Failed::None => None,
            other => Some(FAILED_NAMES[other as usize]),
        }
    }

    /// The code, the index into [`FAILED_NAMES`].
    pub fn code(self) -> u8 {
        self as u8
    }

    fn from_test(name: &str) -> Self {
        match name {
            test_names::NON_FINITE => Failed::NonFinite,
            test_names::NO_SAMPLES => Failed::NoSamplesInWindow,
            test_names::POSITION => Failed::Position,
            test_names::HEADING => Failed::Heading,
            test_names::YAW_RATE => Failed::YawRate,
            _ => Failed::Error,
        }
    }
}

/// One run, reduced. Angles in degrees, as sweep tables show them; `NaN` where a value does
/// not exist (no settling, no current estimate in path following).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Converged by the criterion, over the whole planned run.
    pub converged: bool,
    /// The first test that failed, or what stopped the run.
    pub failed: Failed,
    /// The run stopped with [`Error::Diverged`].
    pub diverged: bool,
    /// Steps taken (the planned steps, unless the run stopped).
    pub steps_run: u64,
    /// The time of the last good sample (s).
    pub t_end_s: f64,
    /// The first sample time from which `|cross|` (and in tracking `|along|`) stays below
    /// [`SETTLING_TOLERANCE_M`] to the last sample (s), when it stays there for at least the
    /// verdict's window (the criterion's `window_fraction` of the planned run); NaN if the
    /// last sample is outside or the stretch inside is shorter.
    pub settling_time_s: f64,
    /// The along-track error at the last sample, active leg's frame (m).
    pub final_along_m: f64,
    /// The cross-track error at the last sample (m).
    pub final_cross_m: f64,
    /// `psi - psi_ss` at the last sample, wrapped to `[-180, 180]` (deg), against the
    /// steady-state heading of the leg active at the end (in a drifting current, that of the
    /// last sample's current, as the verdict judges it).
    pub final_heading_error_deg: f64,
    /// The yaw rate at the last sample (deg/s): `r` itself, also on a curved path, where the
    /// verdict judges `r - r_qs` (`worst_yaw_rate_deg_s`).
    pub final_yaw_rate_deg_s: f64,
    /// Samples in the window (those the verdict judged).
    pub samples_judged: u64,
    /// The largest position error in the window, as the criterion measures it (m); 0 if none.
    pub worst_position_error_m: f64,
    /// The root mean square of the position error over the window's samples (m); 0 if none.
    pub rms_position_error_m: f64,
    /// The largest wrapped `|psi - psi_ss|` in the window (deg); in a drifting current each
    /// sample's `psi_ss` is that of its own true current.
    pub worst_heading_error_deg: f64,
    /// The largest `|r|` in the window (deg/s).
    pub worst_yaw_rate_deg_s: f64,
    /// The largest applied `|thrust|` over the run (N).
    pub max_abs_thrust_n: f64,
    /// The largest applied `|rudder|` over the run (rad).
    pub max_abs_rudder_rad: f64,
    /// The largest `|tau_u|` the controller asked for over the run.
    pub max_abs_tau_u: f64,
    /// The largest `|tau_r|` the controller asked for over the run.
    pub max_abs_tau_r: f64,
    /// Samples with an applied input at a limit, times dt (s).
    pub saturated_time_s: f64,
    /// The controller's current estimate at the last sample, NED (m/s); NaN in path following.
    pub final_current_estimate_m_s: [f64; 2],
    /// The current across the active leg from the cross-track integral state at the last
    /// sample (m/s), in both modes.
    pub final_cross_current_estimate_m_s: f64,
    /// The leg active at the end (0 for a line).
    pub final_leg: u64,
    /// The error that stopped the run before its planned end ([`Error::Diverged`] when
    /// `diverged`), if any.
    pub error: Option<Error>,
}

/// A float column of [`Row`]: name and accessor, in table order.
pub type FloatColumn = (&'static str, fn(&Row) -> f64);

/// The float columns of a row, in table order (the bool columns are `converged` and
/// `diverged`, the integer ones `steps_run`, `samples_judged`, `final_leg` and `failed`'s
/// code).
pub const FLOAT_COLUMNS: [FloatColumn; 18] = [
    ("t_end_s", |r| r.t_end_s),
    ("settling_time_s", |r| r.settling_time_s),
    ("final_along_m", |r| r.final_along_m),
    ("final_cross_m", |r| r.final_cross_m),
    ("final_heading_error_deg", |r| r.final_heading_error_deg),
    ("final_yaw_rate_deg_s", |r| r.final_yaw_rate_deg_s),
    ("worst_position_error_m", |r| r.worst_position_error_m),
    ("rms_position_error_m", |r| r.rms_position_error_m),
    ("worst_heading_error_deg", |r| r.worst_heading_error_deg),
    ("worst_yaw_rate_deg_s", |r| r.worst_yaw_rate_deg_s),
    ("max_abs_thrust_n", |r| r.max_abs_thrust_n),
    ("max_abs_rudder_rad", |r| r.max_abs_rudder_rad),
    ("max_abs_tau_u", |r| r.max_abs_tau_u),
    ("max_abs_tau_r", |r| r.max_abs_tau_r),
    ("saturated_time_s", |r| r.saturated_time_s),
    ("final_current_estimate_x_m_s", |r| r.final_current_estimate_m_s[0]),
    ("final_current_estimate_y_m_s", |r| r.final_current_estimate_m_s[1]),
    ("final_cross_current_estimate_m_s", |r| r.final_cross_current_estimate_m_s),
];

/// How a batch runs: the criterion, the threads, the lanes. The default: a single run's
/// criterion, the available cores, lanes on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// The convergence criterion (default: a single run's).
    pub criterion: ConvergenceCriterion<f64>,
    /// Threads of the pool; `None`: the available cores.
    pub workers: Option<NonZeroUsize>,
    /// Step two neighbouring runs of the paper's world together in SIMD lanes (see the crate
    /// doc, "Lanes"); the rows are the same bit for bit either way. Default true; false steps
    /// every run with `Simulator::step` (for comparing the two).
    pub lanes: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self { criterion: ConvergenceCriterion::default(), workers: None, lanes: true }
    }
}

/// Shared with the caller while a batch runs: set `cancel` to stop it, read `done` for
/// progress.
#[derive(Debug, Default)]
pub struct Control {
    /// Set to stop the batch: runs not finished are dropped.
    pub cancel: AtomicBool,
    /// The runs finished so far.
    pub done: AtomicU64,
}

/// Why a batch could not start.
#[derive(Debug, Clone, PartialEq)]
pub enum BatchError {
    /// Simulator `run` refused the duration or the criterion, or has no predicted heading.
    Run {
        /// Its index in the batch.
        run: usize,
        /// The core's error.
        error: Error,
    },
    /// The criterion is out of its domain.
    Criterion(Error),
    /// The thread pool could not be built.
    Pool(String),
}

impl fmt::Display for BatchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BatchError::Run { run, error } => write!(f, "simulator {run}: {error}"),
            BatchError::Criterion(e) => write!(f, "convergence criterion: {e}"),
            BatchError::Pool(e) => write!(f, "cannot start the worker threads: {e}"),
        }
    }
}

impl std::error::Error for BatchError {}

/// Everything a run needs besides its simulator, checked before any run starts.
#[derive(Debug, Clone)]
struct Plan {
    steps: u64,
    /// One monitor per leg from the one active at the start (index `first_leg + i`).
    monitors: Vec<ConvergenceMonitor<f64>>,
    headings: Vec<f64>,
    /// In a drifting current, the controller on each of those legs, whose steady heading for
    /// a sample's true current is that sample's reference; empty in a constant current (one
    /// heading per leg, `headings`, and no cost per sample).
    drifting: Vec<Autopilot<f64>>,
    first_leg: usize,
    /// Where the monitors' window starts (the same for all: one planned run).
    window_start_s: f64,
    /// How long the errors must stay inside the band for a settling time: the verdict's
    /// window, `window_fraction` times the planned run (s).
    settle_window_s: f64,
    /// Whether the run flies a curved path: each sample is then judged against its own
    /// quasi-steady state ([`handpos_core::curve`]).
    on_path: bool,
}

fn plan(sim: &Simulator<f64>, duration_s: f64, criterion: ConvergenceCriterion<f64>) -> Result<Plan, Error> {
    let steps = sim.steps_for(duration_s)?;
    let t_start = sim.sample().t_s;
    let t_end = t_start + steps as f64 * sim.dt_s();
    let current = sim.current_m_s();
    let mode = sim.autopilot().mode();
    let (first_leg, legs) = match sim.path() {
        Some((path, leg)) => (leg, path.waypoints().leg_count()),
        None => (0, 1),
    };
    let drifts = !matches!(sim.world().current, Current::Constant(_));
    let mut monitors = Vec::with_capacity(legs - first_leg);
    let mut headings = Vec::with_capacity(legs - first_leg);
    let mut drifting = Vec::with_capacity(if drifts { legs - first_leg } else { 0 });
    for leg in first_leg..legs {
        let heading = sim.predicted_heading_rad(leg, current)?;
        monitors.push(ConvergenceMonitor::new(criterion, mode, heading, t_start, t_end)?);
        headings.push(heading);
        if drifts {
            drifting.push(sim.autopilot_on_leg(leg)?);
        }
    }
    let window_start_s = monitors.first().map_or(f64::NEG_INFINITY, ConvergenceMonitor::window_start_s);
    let on_path = sim.curve().is_some();
    // As `simulate()` computes it in Python (python/handpos/_running.py), operation for operation.
    let settle_window_s = criterion.window_fraction * (t_end - t_start);
    Ok(Plan { steps, monitors, headings, drifting, first_leg, window_start_s, settle_window_s, on_path })
}

/// The streaming reduction of one run to its row.
#[derive(Debug, Clone)]
struct Reducer {
    plan: Plan,
    tracking: bool,
    /// Monitors `plan.monitors[live..]` may still be the last leg's.
    live: usize,
    settled_since: Option<f64>,
    max_thrust: f64,
    max_rudder: f64,
    max_tau_u: f64,
    max_tau_r: f64,
    saturated: u64,
}

impl Reducer {
    fn new(plan: Plan, mode: Mode) -> Self {
        Self {
            plan,
            tracking: mode == Mode::Tracking,
            live: 0,
            settled_since: None,
            max_thrust: 0.0,
            max_rudder: 0.0,
            max_tau_u: 0.0,
            max_tau_r: 0.0,
            saturated: 0,
        }
    }

    #[inline(always)]
    fn observe(&mut self, s: &Sample<f64>) {
        // The true error (the vehicle, not its measurement): a run is judged on what it did.
        let (e, f, tau) = (s.error_m, s.applied_f, s.output.tau);
        let (psi, r) = (s.state.heading_rad, s.state.velocity.z);
        // On a curved path, the quasi-steady state at the sample's point of the path
        // (handpos_core::curve), whatever the current.
        let on_path = self.plan.on_path.then(|| s.path_steady.map(|q| (q.heading_rad, q.yaw_rate_rad_s)));
        self.observe_parts(s.t_s, s.leg, [e.x, e.y], psi, r, [f.x, f.y], [tau.x, tau.y], s.saturation.any(), s.current_m_s, on_path);
    }

    /// [`Reducer::observe`] from the numbers it reads in a sample: time, leg, `[along, cross]`
    /// error, heading, yaw rate, applied inputs, `tau`, whether an input is saturated, the true
    /// current (NED, m/s; read only in a drifting current), and on a curved path the sample's
    /// quasi-steady `(heading, yaw rate)` (`Some(None)` where there is none).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn observe_parts(
        &mut self,
        t_s: f64,
        leg: usize,
        e: [f64; 2],
        psi: f64,
        r: f64,
        f: [f64; 2],
        tau: [f64; 2],
        saturated: bool,
        current_m_s: Vector2<f64>,
        on_path: Option<Option<(f64, f64)>>,
    ) {
        // Legs only move forward: a leg before the active one cannot be the last.
        let live = leg.saturating_sub(self.plan.first_leg).min(self.plan.monitors.len().saturating_sub(1));
        if live > self.live {
            self.live = live;
        }
        // Before the window a monitor only checks that the values are finite: skip the
        // monitors for a finite sample there (the same verdict, without a call per leg).
        let quiet = t_s < self.plan.window_start_s && e[0].is_finite() && e[1].is_finite() && psi.is_finite() && r.is_finite();
        if !quiet {
            let error = Vector2::new(e[0], e[1]);
            if let Some(reference) = on_path {
                for m in &mut self.plan.monitors[self.live..] {
                    m.observe_on_path(t_s, error, psi, r, reference);
                }
            } else if self.plan.drifting.is_empty() {
                for m in &mut self.plan.monitors[self.live..] {
                    m.observe(t_s, error, psi, r);
                }
            } else {
                // The steady heading of this sample's current, leg by leg (only in the window,
                // or for a non-finite sample, which fails whatever the reference).
                for (m, on_leg) in self.plan.monitors[self.live..].iter_mut().zip(&self.plan.drifting[self.live..]) {
                    let reference = on_leg.predicted_heading_rad(current_m_s).unwrap_or(f64::NAN);
                    m.observe_against(t_s, error, psi, r, reference);
                }
            }
        }
        // NaN compares false: a non-finite error counts as outside.
        let inside = e[1].abs() < SETTLING_TOLERANCE_M && (!self.tracking || e[0].abs() < SETTLING_TOLERANCE_M);
        if !inside {
            self.settled_since = None;
        } else if self.settled_since.is_none() {
            self.settled_since = Some(t_s);
        }
        self.max_thrust = self.max_thrust.max(f[0].abs());
        self.max_rudder = self.max_rudder.max(f[1].abs());
        self.max_tau_u = self.max_tau_u.max(tau[0].abs());
        self.max_tau_r = self.max_tau_r.max(tau[1].abs());
        self.saturated += u64::from(saturated);
    }

    /// The start of the last stretch inside the band, if it reaches the last sample (at
    /// `t_last_s`) and lasts at least the verdict's window; else NaN (a run that enters the
    /// band only at its end has not settled).
    fn settling_time_s(&self, t_last_s: f64) -> f64 {
        match self.settled_since {
            Some(since) if t_last_s - since >= self.plan.settle_window_s => since,
            _ => f64::NAN,
        }
    }

    fn row(&self, sim: &Simulator<f64>, start_step: u64, stop: Option<Error>) -> Row {
        let s = sim.sample();
        let index = s.leg.saturating_sub(self.plan.first_leg).min(self.plan.monitors.len().saturating_sub(1));
        let verdict = self.plan.monitors[index].verdict();
        // In a drifting current the final error is against the steady heading of the last
        // sample's current, as the verdict judges it.
        // On a curved path, against the quasi-steady heading at the last sample's point.
        let heading = match (self.plan.on_path, self.plan.drifting.get(index)) {
            (true, _) => s.path_steady.map_or(f64::NAN, |q| q.heading_rad),
            (false, Some(on_leg)) => on_leg.predicted_heading_rad(s.current_m_s).unwrap_or(f64::NAN),
            (false, None) => self.plan.headings[index],
        };
        let diverged = matches!(stop, Some(Error::Diverged { .. }));
        let failed = match (&stop, verdict.failed) {
            (_, Some(test)) => Failed::from_test(test),
            (None, None) => Failed::None,
            (Some(Error::Diverged { .. }), None) => Failed::Diverged,
            (Some(_), None) => Failed::Error,
        };
        let estimate = s.output.current_estimate_m_s.unwrap_or(Vector2::new(f64::NAN, f64::NAN));
        Row {
            converged: verdict.converged && failed == Failed::None,
            failed,
            diverged,
            steps_run: s.step - start_step,
            t_end_s: s.t_s,
            settling_time_s: self.settling_time_s(s.t_s),
            final_along_m: s.error_m.x,
            final_cross_m: s.error_m.y,
            final_heading_error_deg: wrap_pi(s.state.heading_rad - heading).to_degrees(),
            final_yaw_rate_deg_s: s.state.velocity.z.to_degrees(),
            samples_judged: verdict.samples_judged,
            worst_position_error_m: verdict.worst_position_error_m,
            rms_position_error_m: verdict.rms_position_error_m,
            worst_heading_error_deg: verdict.worst_heading_error_rad.to_degrees(),
            worst_yaw_rate_deg_s: verdict.worst_yaw_rate_rad_s.to_degrees(),
            max_abs_thrust_n: self.max_thrust,
            max_abs_rudder_rad: self.max_rudder,
            max_abs_tau_u: self.max_tau_u,
            max_abs_tau_r: self.max_tau_r,
            saturated_time_s: self.saturated as f64 * sim.dt_s(),
            final_current_estimate_m_s: [estimate.x, estimate.y],
            final_cross_current_estimate_m_s: s.output.cross_current_estimate_m_s,
            final_leg: s.leg as u64,
            error: stop,
        }
    }
}

/// Runs a copy of `sim` for its planned steps, reducing each sample as it comes; `None` if
/// `cancel` stopped it.
///
/// (Stepping several runs in lockstep on one thread, one scalar step of each in turn, so that
/// the core has independent steps in flight, was measured and gave nothing: benches/RESULTS.md.
/// Two runs in the two lanes of a SIMD register do: [`run_lanes`].)
fn run_one(sim: &Simulator<f64>, plan: Plan, cancel: &AtomicBool) -> Option<Row> {
    let start_step = sim.sample().step;
    let mut reducer = Reducer::new(plan, sim.autopilot().mode());
    // The starting sample belongs to a run from step 0 (as Simulator.run records it).
    if start_step == 0 {
        reducer.observe(sim.sample());
    }
    let left = reducer.plan.steps;
    finish(sim.clone(), reducer, start_step, left, cancel)
}

/// Steps `sim` for `left` more steps of a run that started at `start_step`, reducing each
/// sample with `reducer`, and makes the row; `None` if `cancel` stopped it.
fn finish(mut sim: Simulator<f64>, mut reducer: Reducer, start_step: u64, mut left: u64, cancel: &AtomicBool) -> Option<Row> {
    let mut stop = None;
    'run: while left > 0 {
        if cancel.load(Ordering::Relaxed) {
            return None;
        }
        let n = left.min(CHECK_STEPS);
        for _ in 0..n {
            match sim.step() {
                Ok(s) => reducer.observe(s),
                Err(e) => {
                    stop = Some(e);
                    break 'run;
                }
            }
        }
        left -= n;
    }
    Some(reducer.row(&sim, start_step, stop))
}

/// Steps a pair in lanes refused, each run alone, before the pair goes back into the lanes: a
/// refusal (a turn too fast for the step's sin/cos series, mostly) tends to come in stretches
/// at the start of a run, and handing the runs back and forth every step would cost more than
/// the lanes save.
pub const ALONE_STEPS: u64 = 32;

/// [`lanes::N`] runs of the paper's world stepped together in SIMD lanes ([`lanes`]) for as
/// long as all run; a step the lanes refuse, and [`ALONE_STEPS`] after it, are taken by each
/// run alone with the scalar step from where the lanes left it, and then the runs go back into
/// the lanes. What is left once one run has ended (or should a simulator not rebuild) is
/// finished alone: the rows of [`run_one`], bit for bit.
fn run_lanes(sims: [&Simulator<f64>; lanes::N], plans: [Plan; lanes::N], cancel: &AtomicBool) -> Vec<Option<Row>> {
    let Some(mut lanes) = lanes::Lanes::new(sims) else {
        return sims.into_iter().zip(plans).map(|(sim, plan)| run_one(sim, plan, cancel)).collect();
    };
    // (A copy of the plans, for a run whose simulator does not rebuild and starts over.)
    let backup = plans.clone();
    let start_steps = sims.map(|s| s.sample().step);
    let mut reducers: Vec<Reducer> = plans.into_iter().zip(sims).map(|(plan, sim)| Reducer::new(plan, sim.autopilot().mode())).collect();
    for (reducer, sim) in reducers.iter_mut().zip(sims) {
        if sim.sample().step == 0 {
            reducer.observe(sim.sample());
        }
    }
    let together = backup.iter().map(|p| p.steps).min().unwrap_or(0);
    // Steps every run has taken, and the simulators the lanes' state was last handed back to
    // (the originals until then: they are the templates the lanes rebuild from).
    let mut taken = 0u64;
    let mut alone: Option<Vec<Simulator<f64>>> = None;
    loop {
        'lanes: while taken < together {
            if cancel.load(Ordering::Relaxed) {
                return vec![None; lanes::N];
            }
            let n = (together - taken).min(CHECK_STEPS);
            for _ in 0..n {
                if !lanes.step() {
                    break 'lanes;
                }
                taken += 1;
                for (lane, reducer) in reducers.iter_mut().enumerate() {
                    let (t, e, psi, r, f, tau) = lanes.observed(lane);
                    // A lane's world is the paper's, its current constant (and not read).
                    reducer.observe_parts(t, 0, e, psi, r, f, tau, false, sims[lane].current_m_s(), None);
                }
            }
        }
        let templates: Vec<&Simulator<f64>> = match &alone {
            Some(sims) => sims.iter().collect(),
            None => sims.to_vec(),
        };
        let rebuilt: Vec<Result<Simulator<f64>, Error>> = (0..lanes::N).map(|lane| lanes.simulator(lane, templates[lane])).collect();
        let mut rebuilt: Vec<Simulator<f64>> = match rebuilt.into_iter().collect::<Result<_, _>>() {
            Ok(rebuilt) if taken < together => rebuilt,
            // One run has ended, or a simulator did not rebuild: each finishes alone.
            Ok(rebuilt) => return finish_each(rebuilt, reducers, start_steps, |_| taken, None, cancel),
            Err(_) => return sims.into_iter().zip(backup).map(|(sim, plan)| run_one(sim, plan, cancel)).collect(),
        };
        // The refused step and ALONE_STEPS after it, each run alone. A run that stops there
        // (it diverged) ends with that error, and the others finish alone from the step they
        // reached.
        let stretch = (together - taken).min(ALONE_STEPS + 1);
        for _ in 0..stretch {
            for lane in 0..lanes::N {
                if let Err(e) = rebuilt[lane].step() {
                    // Runs before `lane` took this step, the rest did not.
                    let reached = |other: usize| taken + u64::from(other < lane);
                    return finish_each(rebuilt, reducers, start_steps, reached, Some((lane, e)), cancel);
                }
                reducers[lane].observe(rebuilt[lane].sample());
            }
            taken += 1;
        }
        match lanes::Lanes::new(core::array::from_fn(|lane| &rebuilt[lane])) {
            Some(next) => lanes = next,
            None => return finish_each(rebuilt, reducers, start_steps, |_| taken, None, cancel),
        }
        alone = Some(rebuilt);
    }
}
/// The rows of runs handed back by the lanes, each finished alone: run `i` has taken
/// `reached(i)` of its steps; `stopped`, a run that ended there on that error.
fn finish_each(
    sims: Vec<Simulator<f64>>,
    reducers: Vec<Reducer>,
    start_steps: [u64; lanes::N],
    reached: impl Fn(usize) -> u64,
    stopped: Option<(usize, Error)>,
    cancel: &AtomicBool,
) -> Vec<Option<Row>> {
    sims.into_iter()
        .zip(reducers)
        .enumerate()
        .map(|(i, (sim, reducer))| match &stopped {
            Some((lane, e)) if *lane == i => Some(reducer.row(&sim, start_steps[i], Some(e.clone()))),
            _ => {
                let left = reducer.plan.steps - reached(i);
                finish(sim, reducer, start_steps[i], left, cancel)
            }
        })
        .collect()
}

/// Runs every simulator (a copy; the originals are not changed) for `duration_s` (whole
/// steps, [`Simulator::steps_for`]) and reduces each run to its [`Row`], in the order of
/// `simulators`; a row is `None` only for a run that [`Control::cancel`] stopped or never
/// started. Every simulator's duration, criterion and predicted heading are checked before
/// any run starts.
pub fn run(simulators: &[Simulator<f64>], duration_s: f64, options: &Options, control: &Control) -> Result<Vec<Option<Row>>, BatchError> {
    // The criterion on its own first, so that its error does not name a run.
    ConvergenceMonitor::new(options.criterion, Mode::Tracking, 0.0, 0.0, 1.0).map_err(BatchError::Criterion)?;
    let plans = simulators
        .iter()
        .enumerate()
        .map(|(run, sim)| plan(sim, duration_s, options.criterion).map_err(|error| BatchError::Run { run, error }))
        .collect::<Result<Vec<_>, _>>()?;
    let workers = options.workers.map_or_else(default_workers, NonZeroUsize::get);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(workers).build().map_err(|e| BatchError::Pool(e.to_string()))?;
    let count = |row: &Option<Row>| {
        if row.is_some() {
            control.done.fetch_add(1, Ordering::Relaxed);
        }
    };
    // One run (or pair of runs in lanes) per task (with_max_len(1)), so that a long run does
    // not hold others behind it; collect keeps the order of the simulators.
    let rows = pool.install(|| {
        if !options.lanes {
            return simulators
                .par_iter()
                .zip(plans)
                .with_max_len(1)
                .map(|(sim, plan)| {
                    let row = run_one(sim, plan, &control.cancel);
                    count(&row);
                    row
                })
                .collect();
        }
        simulators
            .par_chunks(lanes::N)
            .zip(plans.par_chunks(lanes::N))
            .with_max_len(1)
            .flat_map_iter(|(sims, plans)| {
                let rows: Vec<Option<Row>> = if sims.len() == lanes::N {
                    run_lanes(core::array::from_fn(|i| &sims[i]), core::array::from_fn(|i| plans[i].clone()), &control.cancel)
                } else {
                    sims.iter().zip(plans).map(|(sim, plan)| run_one(sim, plan.clone(), &control.cancel)).collect()
                };
                rows.iter().for_each(count);
                rows
            })
            .collect()
    });
    Ok(rows)
}

/// The available cores (1 if they cannot be read).
pub fn default_workers() -> usize {
    std::thread::available_parallelism().map_or(1, NonZeroUsize::get)
}

/// One run judged step by step exactly as [`run`] judges each of its runs: the reduction a row
/// is made of, for a caller that steps the simulator itself (`Simulator.run` of the Python
/// bindings, which records samples too). Feeding it every step of a run gives the row and the
/// verdict the batch gives for the same simulator and duration, whatever the caller records.
#[derive(Debug, Clone)]
pub struct RunJudge {
    reducer: Reducer,
    start_step: u64,
}

impl RunJudge {
    /// A judge of `sim` run for `duration_s` from its present sample (as [`run`] plans it:
    /// [`Simulator::steps_for`] steps, the window the last `criterion.window_fraction` of
    /// them, against the predicted heading of each leg that can be the last). A run from step
    /// 0 is judged on its starting sample too: hand that to [`RunJudge::observe`] first.
    pub fn new(sim: &Simulator<f64>, duration_s: f64, criterion: ConvergenceCriterion<f64>) -> Result<Self, Error> {
        let plan = plan(sim, duration_s, criterion)?;
        Ok(Self { reducer: Reducer::new(plan, sim.autopilot().mode()), start_step: sim.sample().step })
    }

    /// The steps the run is planned for.
    pub fn planned_steps(&self) -> u64 {
        self.reducer.plan.steps
    }

    /// The first time judged (s).
    pub fn window_start_s(&self) -> f64 {
        self.reducer.plan.window_start_s
    }

    /// One sample of the run.
    #[inline(always)]
    pub fn observe(&mut self, sample: &Sample<f64>) {
        self.reducer.observe(sample);
    }

    /// The row of the run as `sim` now stands (its last good sample), stopped by `stop` if it
    /// ended early, and the verdict of the leg active at the end (radians, as the core gives
    /// it; the row's angles are degrees).
    pub fn outcome(&self, sim: &Simulator<f64>, stop: Option<Error>) -> (Row, handpos_core::verdict::Verdict<f64>) {
        let index = sim.sample().leg.saturating_sub(self.reducer.plan.first_leg).min(self.reducer.plan.monitors.len().saturating_sub(1));
        let verdict = self.reducer.plan.monitors[index].verdict();
        (self.reducer.row(sim, self.start_step, stop), verdict)
    }
}
