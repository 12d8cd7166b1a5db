//! `cargo bench -p handpos-core`: the control loop, in f64 and f32.
//!
//! - `controller_update`: one sampled controller update (eq. 6 + 12 + 9) from a state;
//! - `closed_loop_step`: one simulator step, `hold` (controller once, RK4 plant) and
//!   `continuous` (controller in every RK4 stage); `mission_step` is the hold step in a real
//!   world: the LAUV's actuator limits with anti-windup, a plant with quadratic damping, and a
//!   six-leg waypoint path (issue 11: a few ns more than the plain step at most is the aim);
//! - `actuator_step`: the hold step of `closed_loop_step/hold` with the LAUV's actuator limits
//!   and anti-windup (`limits`) and with, besides, rate limits and lags on both actuators
//!   (`dynamics`, issue 18), and with the dynamics' branch but neither (`no_rate_no_lag`, the
//!   run of `limits` bit for bit): what the actuator dynamics cost beside the paper's step;
//!   `noisy_step` is the plain hold step with lauv-realistic's navigation noise, and
//!   `filter_step` the same with the navigation filter (the EKF of `navigation`) on: their
//!   difference is the filter's cost; `shaped_step` is the plain hold step with the shaping for
//!   getting under way (`approach`), `flyable_step` the step with everything that makes the
//!   controller flyable (limits, rates and lags, plant terms, noise, filter, shaping);
//! - `curve_step`: the hold step of `closed_loop_step/hold` (the paper's world, controller and
//!   gains) tracking a curved path instead of the line (issue 20): a circle of radius 30 m
//!   (`circle`), a path of straight legs with 10 m arcs at its corners (`rounded`, the
//!   lawnmower of lauv-survey), and a centripetal Catmull-Rom spline through eight points
//!   (`spline`); `path_following` is the circle flown in path following (a projection per
//!   step). Beside `closed_loop_step/hold` in the same run: what the curve costs per step;
//! - `rollout`: the paper's case study, 600 s at dt = 0.01 s (60,000 steps), with and without
//!   recording every sample.
//!
//! Results per machine: benches/RESULTS.md at the repository's root.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{
    CatmullRom, CurvePath, OwnedPath, PathSpec,
    ActuatorDynamics, ActuatorLimits, Actuators, Controller, Gains, IlosController, IlosGains, KalmanSettings, LegSpeeds, Line, Mode,
    Navigation, NavigationNoise, Plant, QuadraticDamping, RandomStream, Real, RudderLift, Sample, Sampling, Sensors, Simulator, Vessel,
    VesselState, WaypointPath, World,
};

fn c<T: Real>(x: f64) -> T {
    handpos_core::nalgebra::convert(x)
}

fn controller<T: Real>() -> Controller<T> {
    let vessel = Vessel::<T>::lauv().unwrap();
    Controller::new(&vessel, Line::along_x(c(1.0)).unwrap(), c(1.0), Gains::uniform(c(0.5), c(10.0), c(0.007)), Mode::Tracking)
        .unwrap()
}

fn initial<T: Real>() -> VesselState<T> {
    let psi = 45f64.to_radians();
    VesselState {
        position_m: Vector2::new(c(-10.0 - psi.cos()), c(50.0 - psi.sin())),
        heading_rad: c(psi),
        velocity: Vector3::zeros(),
    }
}

fn simulator<T: Real>(sampling: Sampling) -> Simulator<T> {
    Simulator::new(Vessel::lauv().unwrap(), controller(), Vector2::new(c(-0.05), c(0.16)), initial(), c(0.01), sampling, 0.0)
        .unwrap()
}

/// The hold step with limits and anti-windup, quadratic damping and a lawnmower of six legs.
fn mission_simulator<T: Real>() -> Simulator<T> {
    let vessel = Vessel::<T>::lauv().unwrap();
    let plant = Plant::new(vessel.clone(), Some(QuadraticDamping { x_uu: c(-2.4), y_vv: c(-80.0), n_rr: c(-9.1) }), RudderLift::Constant)
        .unwrap();
    let limits = ActuatorLimits::new([c(0.0), c(10.0)], [c(-0.4363), c(0.4363)]).unwrap();
    let world = World::paper(Vector2::new(c(-0.05), c(0.16))).unwrap().with_actuators(Actuators::Limited(limits), true);
    let points: [Vector2<T>; 7] = [(0.0, 0.0), (200.0, 0.0), (200.0, 40.0), (0.0, 40.0), (0.0, 80.0), (200.0, 80.0), (200.0, 120.0)]
        .map(|(x, y)| Vector2::new(c(x), c(y)));
    let path = WaypointPath::new(&points, LegSpeeds::Uniform(c(1.0)), 0.0, c(0.0)).unwrap();
    Simulator::in_world(plant, controller(), world, Some(path), initial(), c(0.01), Sampling::Hold, 0.0).unwrap()
}

/// The paper's hold step with the LAUV's limits and anti-windup, and with `dynamics`: 0 none,
/// 1 the dynamics' branch with neither rate nor lag (the same run as 0, bit for bit: what the
/// branch costs), 2 rate limits (5 N/s, 60 deg/s) and lags (0.3 s, 0.1 s) on both actuators
/// (another run, whose own trajectory also sets the step's cost).
fn actuator_simulator<T: Real>(dynamics: u8) -> Simulator<T> {
    let limits = ActuatorLimits::new([c(0.0), c(10.0)], [c(-0.4363), c(0.4363)]).unwrap();
    let dynamics = match dynamics {
        0 => None,
        1 => Some(ActuatorDynamics::new(None, None, None, None).unwrap()),
        _ => Some(ActuatorDynamics::new(Some(c(5.0)), Some(c(60f64.to_radians())), Some(c(0.3)), Some(c(0.1))).unwrap()),
    };
    let world = World::paper(Vector2::new(c(-0.05), c(0.16)))
        .unwrap()
        .with_actuators(Actuators::Limited(limits), true)
        .with_actuator_dynamics(dynamics);
    Simulator::in_world(Plant::linear(Vessel::lauv().unwrap()), controller(), world, None, initial(), c(0.01), Sampling::Hold, 0.0)
        .unwrap()
}

/// The paper's hold step with lauv-realistic's noise (0.1 m, 0.1 deg, 0.005 m/s, 0.05 deg/s),
/// and with the navigation filter at its default settings if `filter`.
fn noisy_simulator<T: Real>(filter: bool) -> Simulator<T> {
    let sigmas: [T; 4] = [c(0.1), c(0.1f64.to_radians()), c(0.005), c(0.05f64.to_radians())];
    let noise = NavigationNoise::new(sigmas[0], sigmas[1], sigmas[2], sigmas[3], RandomStream::new(2, 1)).unwrap();
    let mut world = World::paper(Vector2::new(c(-0.05), c(0.16))).unwrap().with_sensors(Sensors::Noisy(noise));
    if filter {
        let (q_r, q_ra) = (c(0.05f64.to_radians()), c(0.05f64.to_radians()));
        let settings =
            KalmanSettings::new(c(0.002), q_r, c(0.02), c(0.001), q_ra, sigmas[0], sigmas[1], sigmas[2], sigmas[3], c(0.3)).unwrap();
        world = world.with_navigation(Navigation::Kalman(settings));
    }
    Simulator::in_world(Plant::linear(Vessel::lauv().unwrap()), controller(), world, None, initial(), c(0.01), Sampling::Hold, 0.0)
        .unwrap()
}

/// The paper's hold step with the shaping for getting under way (`shaped`: steerage 0.5 m/s,
/// a reference that waits beyond 10 m), alone (`everything` false) or with all of what makes
/// the controller flyable (`everything`): the LAUV's limits with rates (10 N/s, 60 deg/s) and
/// lags (0.3 s, 0.1 s), the plant's quadratic damping and fin lift, lauv-realistic's noise and
/// the navigation filter.
fn flyable_simulator<T: Real>(everything: bool) -> Simulator<T> {
    let approach = handpos_core::Approach::new(c(0.5), c(1.0), Some(c(10.0))).unwrap();
    let controller = controller::<T>().with_approach(Some(approach));
    let mut world = World::paper(Vector2::new(c(-0.05), c(0.16))).unwrap();
    let mut plant = Plant::linear(Vessel::lauv().unwrap());
    if everything {
        let noisy = noisy_simulator::<T>(true);
        let limits = ActuatorLimits::new([c(0.0), c(10.0)], [c(-0.4363), c(0.4363)]).unwrap();
        let dynamics = ActuatorDynamics::new(Some(c(10.0)), Some(c(60f64.to_radians())), Some(c(0.3)), Some(c(0.1))).unwrap();
        world = noisy.world().clone().with_actuators(Actuators::Limited(limits), true).with_actuator_dynamics(Some(dynamics));
        let quadratic = QuadraticDamping { x_uu: c(-2.4), y_vv: c(-80.0), n_rr: c(-9.1) };
        plant = Plant::new(Vessel::lauv().unwrap(), Some(quadratic), RudderLift::SpeedSquared).unwrap();
    }
    Simulator::in_world(plant, controller, world, None, initial(), c(0.01), Sampling::Hold, 0.0).unwrap()
}

/// ILOS on the case study's line, current and start (pivot 50 m off the line), hold sampling.
fn ilos_simulator<T: Real>() -> Simulator<T> {
    let vessel = Vessel::<T>::lauv().unwrap();
    let ilos = IlosController::new(&vessel, Line::along_x(c(1.0)).unwrap(), IlosGains::lauv()).unwrap();
    let world = World::paper(Vector2::new(c(-0.05), c(0.16))).unwrap();
    Simulator::in_world(Plant::linear(vessel), ilos, world, None, initial(), c(0.01), Sampling::Hold, 0.0).unwrap()
}

/// The paper's world, controller and gains on a curved path of kind `kind` (module doc), from
/// 5 m off its start.
fn curve_simulator<T: Real>(kind: &str, mode: Mode) -> Simulator<T> {
    let p = |x: f64, y: f64| Vector2::new(c::<T>(x), c::<T>(y));
    let lawnmower = [p(0.0, 0.0), p(200.0, 0.0), p(200.0, 40.0), p(0.0, 40.0), p(0.0, 80.0), p(200.0, 80.0), p(200.0, 120.0)];
    let spline = [p(0.0, 0.0), p(60.0, 20.0), p(120.0, -10.0), p(180.0, 30.0), p(240.0, 0.0), p(300.0, 40.0), p(360.0, 10.0), p(420.0, 50.0)];
    let spec = match kind {
        "circle" => PathSpec::Circle { centre_m: p(0.0, 30.0), radius_m: c(30.0), start_angle_rad: c(std::f64::consts::PI), clockwise: true },
        "rounded" => PathSpec::Rounded { points_m: &lawnmower, turn_radius_m: c(10.0) },
        _ => PathSpec::Spline { points_m: &spline, kind: CatmullRom::Centripetal },
    };
    let curve = CurvePath::new(OwnedPath::new(spec).unwrap(), c(1.0), c(0.0), 0.0).unwrap();
    let vessel = Vessel::<T>::lauv().unwrap();
    let controller =
        Controller::new(&vessel, Line::along_x(c(1.0)).unwrap(), c(1.0), Gains::uniform(c(0.5), c(10.0), c(0.007)), mode).unwrap();
    let start = VesselState { position_m: p(-5.0, -5.0), heading_rad: c(0.0), velocity: Vector3::zeros() };
    let world = World::paper(Vector2::new(c(-0.05), c(0.16))).unwrap();
    Simulator::on_path(Plant::linear(vessel), controller, world, curve, start, c(0.01), Sampling::Hold, 0.0).unwrap()
}

fn bench_precision<T: Real>(cr: &mut Criterion, name: &str) {
    let mut group = cr.benchmark_group(name);
    // A state from the middle of the case study, so that nothing is trivially zero.
    let state = VesselState {
        position_m: Vector2::new(c(27.44), c(8.12)),
        heading_rad: c(-0.6517),
        velocity: Vector3::new(c(1.499), c(-0.0046), c(0.0144)),
    };
    let mut ctrl = controller::<T>();
    let mut t = 0.0f64;
    group.bench_function("controller_update", |b| {
        b.iter(|| {
            t += 0.01;
            black_box(ctrl.update(black_box(t), black_box(&state)).unwrap());
        })
    });
    for (label, sampling) in [("closed_loop_step/hold", Sampling::Hold), ("closed_loop_step/continuous", Sampling::Continuous)] {
        let mut sim = simulator::<T>(sampling);
        let mut n = 0u32;
        group.bench_function(label, |b| {
            b.iter(|| {
                // Restart well before the envelope could matter; the restart is 1 in 50,000.
                n += 1;
                if n == 50_000 {
                    n = 0;
                    sim = simulator::<T>(sampling);
                }
                black_box(sim.step().unwrap());
            })
        });
    }
    for (label, dynamics) in [("actuator_step/limits", 0), ("actuator_step/no_rate_no_lag", 1), ("actuator_step/dynamics", 2)] {
        let mut sim = actuator_simulator::<T>(dynamics);
        let mut n = 0u32;
        group.bench_function(label, |b| {
            b.iter(|| {
                n += 1;
                if n == 50_000 {
                    n = 0;
                    sim = actuator_simulator::<T>(dynamics);
                }
                black_box(sim.step().unwrap());
            })
        });
    }
    for (label, kind, mode) in [
        ("curve_step/circle", "circle", Mode::Tracking),
        ("curve_step/rounded", "rounded", Mode::Tracking),
        ("curve_step/spline", "spline", Mode::Tracking),
        ("curve_step/path_following", "circle", Mode::PathFollowing),
    ] {
        let mut sim = curve_simulator::<T>(kind, mode);
        let mut n = 0u32;
        group.bench_function(label, |b| {
            b.iter(|| {
                n += 1;
                if n == 50_000 {
                    n = 0;
                    sim = curve_simulator::<T>(kind, mode);
                }
                black_box(sim.step().unwrap());
            })
        });
    }
    // ILOS beside the hand-position step: the same plant, line, current, start and step.
    let mut ilos = ilos_simulator::<T>();
    let mut n = 0u32;
    group.bench_function("ilos_step/hold", |b| {
        b.iter(|| {
            n += 1;
            if n == 50_000 {
                n = 0;
                ilos = ilos_simulator::<T>();
            }
            black_box(ilos.step().unwrap());
        })
    });
    let mut sim = mission_simulator::<T>();
    let mut n = 0u32;
    group.bench_function("mission_step/hold", |b| {
        b.iter(|| {
            n += 1;
            if n == 50_000 {
                n = 0;
                sim = mission_simulator::<T>();
            }
            black_box(sim.step().unwrap());
        })
    });
    for (label, filter) in [("noisy_step/hold", false), ("filter_step/hold", true)] {
        let mut sim = noisy_simulator::<T>(filter);
        let mut n = 0u32;
        group.bench_function(label, |b| {
            b.iter(|| {
                n += 1;
                if n == 50_000 {
                    n = 0;
                    sim = noisy_simulator::<T>(filter);
                }
                black_box(sim.step().unwrap());
            })
        });
    }
    for (label, everything) in [("shaped_step/hold", false), ("flyable_step/hold", true)] {
        let mut sim = flyable_simulator::<T>(everything);
        let mut n = 0u32;
        group.bench_function(label, |b| {
            b.iter(|| {
                n += 1;
                if n == 50_000 {
                    n = 0;
                    sim = flyable_simulator::<T>(everything);
                }
                black_box(sim.step().unwrap());
            })
        });
    }
    group.sample_size(20);
    group.bench_function("rollout/no_record", |b| {
        b.iter_batched(
            || simulator::<T>(Sampling::Hold),
            |mut sim| {
                sim.run(60_000, |s| {
                    black_box(s);
                })
                .unwrap();
                sim
            },
            BatchSize::LargeInput,
        )
    });
    group.bench_function("rollout/record", |b| {
        b.iter_batched(
            || (simulator::<T>(Sampling::Hold), Vec::<Sample<T>>::with_capacity(60_001)),
            |(mut sim, mut rec)| {
                rec.push(*sim.sample());
                sim.run(60_000, |s| rec.push(*s)).unwrap();
                rec
            },
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

fn benches(cr: &mut Criterion) {
    bench_precision::<f64>(cr, "f64");
    bench_precision::<f32>(cr, "f32");
}

criterion_group!(control_loop, benches);
criterion_main!(control_loop);
