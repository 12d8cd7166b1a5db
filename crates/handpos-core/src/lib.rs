//! # handpos-core
//!
//! Hand-position trajectory tracking for under-actuated marine vehicles, after
//! D. Paliotta, E. Lefeber, K. Y. Pettersen, "Trajectory tracking of under-actuated marine
//! vehicles", IEEE CDC 2016 ("the paper" below; equation numbers are the paper's).
//!
//! A vehicle with thrust and rudder but no sway actuator is controlled through a point
//! `h = p + l (cos psi, sin psi)` at distance `l` ahead of the pivot point `p`. Input-output
//! feedback linearization (eq. 9) makes `h` a double integrator; a PID outer loop (eq. 12, or
//! eq. 34 for path following) makes it track a straight line in an unknown constant current,
//! and the integral states estimate that current (eq. 23, corrected form in `docs/ERRATA.md`).
//!
//! Layout:
//! - [`vessel`]: the 3-DOF model (eq. 1-3, Appendix I), moved to its pivot point (Assumption 5);
//! - [`line`]: the straight reference line;
//! - [`path`]: curved paths by arc length (arcs, circles, rounded waypoint corners, splines) and
//!   a constant-speed time reference along them;
//! - [`reference`](mod@reference): a path of straight legs through waypoints, and a [`Mission`] that flies it
//!   leg by leg with the controller;
//! - [`controller`]: the control law, stateless ([`Controller::evaluate`]) or sampled
//!   ([`Controller::update`]);
//! - [`ilos`]: integral line-of-sight path following, the baseline the paper is compared with;
//! - [`autopilot`]: either controller, for the simulator;
//! - [`rk4`]: a classic fixed-step Runge-Kutta integrator, generic over the state dimension;
//! - [`curve`]: the local frame either controller flies a curved path in, its feed-forward,
//!   and the quasi-steady state there;
//! - [`simulator`]: plant plus controller stepped at a fixed rate, `hold` or `continuous` sampling;
//! - [`conditions`]: the conditions of Theorem 1 / Corollary 1, the predicted steady state, and
//!   the stability of the sampled outer loop;
//! - [`verdict`]: whether a run has converged to that steady state (the criterion sweeps use);
//! - [`telemetry`]: a record of one update for an autopilot's log (`serde` with that feature).
//!
//! Layers, bottom to top: a module uses only modules of lower layers (earlier lines), by
//! their path (`crate::real::Real`, never the re-exports below), so the imports have no cycle
//! (`tests/layers.rs` checks it from the sources):
//! 1. `real`, `random`: the float type, `c`, `to_f64`, `wrap_pi`; the seeded random streams;
//! 2. `error`, `trig`, `rk4`: the error type and its checks (`finite`, `positive`,
//!    `no_overflow`, `finite_time`); the near-step `sin`, `cos`; the integrator;
//! 3. `vessel`, `line`, `path`, `approach`, `actuators`, `environment`: the model, the line, the
//!    curved paths, the shaping of the outer loop for getting under way, the limits, the current;
//! 4. `plant`, `sensors`, `navigation`, `controller`: the plant's extra forces, the navigation
//!    (the sensors and the filter after them), the control law;
//! 5. `ilos`, `verdict`, `integration`, `telemetry`, `curve_tracking`, `curve`: the baseline
//!    controller, the verdict, the hold step, the record of an update, the controller on a
//!    curved reference; the local frame of a curved path for either controller;
//! 6. `conditions`: the conditions of the controllers (using the plant and the limits);
//! 7. `autopilot`, `reference`: either controller; the waypoint path flown leg by leg;
//! 8. `simulator`: the run;
//! 9. `sampled`: the sampled closed loop and the pre-flight, which fly the simulator.
//!
//! This root only declares the modules and re-exports their public API.
//!
//! Everything is generic over the float type (`f32`, `f64`), allocation-free, and builds
//! without `std` (`--no-default-features --features libm`).
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]
#![forbid(unsafe_code)]
// No panic reachable from the public API: errors are values (`Error`), checked by clippy here.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]
// (Indexing is into fixed-size nalgebra matrices with constant indices, in bounds by type.)
// `!(x > 0)` is deliberate where it appears: unlike `x <= 0` it is also true for NaN, which
// must be refused too.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[cfg(not(any(feature = "std", feature = "libm")))]
compile_error!("handpos-core needs a source of sin/cos: enable the `std` (default) or the `libm` feature");

pub use nalgebra;

pub mod actuators;
pub mod approach;
pub mod autopilot;
pub mod conditions;
pub mod controller;
pub mod curve;
pub mod curve_tracking;
pub mod environment;
pub mod error;
pub mod ilos;
mod integration;
pub mod line;
pub mod navigation;
pub mod path;
pub mod plant;
pub mod random;
mod real;
pub mod reference;
pub mod rk4;
pub mod sampled;
pub mod sensors;
pub mod simulator;
pub mod telemetry;
mod trig;
pub mod verdict;
pub mod vessel;

pub use conditions::{
    check_conditions, check_conditions_sampled, check_ilos_conditions, largest_stable_dt_s, sampled_spectral_radii, Condition,
    ConditionReport, Relation, SteadyState, SAMPLED_STEP_MARGIN,
};
pub use conditions::steady_input_conditions;
pub use approach::Approach;
pub use actuators::{ActuatorDynamics, ActuatorLimits, ActuatorStep, Actuators, Saturation, Side};
pub use autopilot::Autopilot;
pub use ilos::{IlosController, IlosGains};
pub use controller::{ControlOutput, Controller, Gains, Mode};
pub use curve::{steady_on_path, CurvePath, LocalFrame, Steering, SteadyOnPath};
pub use curve_tracking::{CurveOutput, CurveTracker};
pub use environment::{Current, GaussMarkovCurrent};
pub use plant::{Plant, QuadraticDamping, RudderLift};
pub use random::RandomStream;
pub use sensors::{NavigationNoise, Sensors};
pub use navigation::{KalmanFilter, KalmanSettings, Navigation};
pub use error::Error;
pub use line::Line;
pub use path::{AnyPath, Arc, CatmullRom, Circle, OwnedPath, Path, PathPoint, PathReference, PathSpec, Piece, PieceKind, Projection, ReferenceState, RoundedLeg, RoundedWaypoints, Segment, Spline, SplinePiece};
pub use reference::{LegSpeeds, Mission, OwnedMission, WaypointPath, Waypoints, MAX_WAYPOINTS};
pub use sampled::{add_preflight, check_sampled, largest_stable_loop_dt_s, preflight, sampled_loop, Preflight, SampledLoop};
pub use simulator::{Envelope, Sample, Sampling, Simulator, World};
pub use telemetry::Telemetry;
pub use vessel::{Coefficients, Frame, Vessel, VesselState};

pub use real::Real;
