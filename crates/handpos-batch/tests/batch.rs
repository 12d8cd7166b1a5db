//! The batch engine against an independent reduction of the same runs, across thread counts,
//! with diverging runs and cancellation.

use std::num::NonZeroUsize;
use std::sync::atomic::Ordering;

use handpos_batch::{run, Control, Failed, Options, Row, FLOAT_COLUMNS, SETTLING_TOLERANCE_M};
use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::verdict::{wrap_pi, ConvergenceCriterion, ConvergenceMonitor};
use handpos_core::{
    check_conditions, ActuatorLimits, Actuators, Controller, Current, GaussMarkovCurrent, Gains, IlosController, IlosGains, LegSpeeds, Line, Mode,
    NavigationNoise, Plant, RandomStream, RudderLift, Sample, Sampling, Sensors, Simulator, Vessel, VesselState,
    WaypointPath, World,
};

const CURRENT: Vector2<f64> = Vector2::new(-0.05, 0.16);

fn controller(mode: Mode) -> Controller<f64> {
    Controller::new(&Vessel::lauv().unwrap(), Line::along_x(1.0).unwrap(), 1.0, Gains::uniform(0.5, 10.0, 0.007), mode).unwrap()
}

fn initial(heading_deg: f64) -> VesselState<f64> {
    let psi = heading_deg.to_radians();
    VesselState { position_m: Vector2::new(-10.0 - psi.cos(), 50.0 - psi.sin()), heading_rad: psi, velocity: Vector3::zeros() }
}

/// The paper's case study from another initial heading.
fn paper(heading_deg: f64, dt_s: f64, mode: Mode) -> Simulator<f64> {
    Simulator::new(Vessel::lauv().unwrap(), controller(mode), CURRENT, initial(heading_deg), dt_s, Sampling::Hold, 0.0).unwrap()
}

/// A world with every part: a lawnmower path, limits with anti-windup, a drifting current and
/// navigation noise seeded by `seed`.
fn mission(seed: u64, mode: Mode) -> Simulator<f64> {
    let vessel = Vessel::lauv().unwrap();
    let plant = Plant::new(vessel, None, RudderLift::Constant).unwrap();
    let limits = ActuatorLimits::new([0.0, 60.0], [-0.4363, 0.4363]).unwrap();
    let gm = GaussMarkovCurrent::new(CURRENT, 60.0, 0.03, 10f64.to_radians(), RandomStream::new(seed, 0)).unwrap();
    let noise = NavigationNoise::new(0.05, 0.1f64.to_radians(), 0.01, 0.05f64.to_radians(), RandomStream::new(seed, 1)).unwrap();
    let world = World::paper(CURRENT)
        .unwrap()
        .with_current(Current::GaussMarkov(gm))
        .with_actuators(Actuators::Limited(limits), true)
        .with_sensors(Sensors::Noisy(noise));
    let points = [(0.0, 0.0), (60.0, 0.0), (60.0, 30.0), (0.0, 30.0)].map(|(x, y)| Vector2::new(x, y));
    let path = WaypointPath::new(&points, LegSpeeds::Uniform(1.0), 0.0, 5.0).unwrap();
    Simulator::in_world(plant, controller(mode), world, Some(path), initial(30.0), 0.05, Sampling::Hold, 0.0).unwrap()
}

/// The ILOS baseline flying the same path in the same world.
fn ilos(seed: u64) -> Simulator<f64> {
    let mission = mission(seed, Mode::PathFollowing);
    let vessel = Vessel::lauv().unwrap();
    let controller = IlosController::new(&vessel, Line::along_x(1.0).unwrap(), IlosGains::lauv()).unwrap();
    let (path, _) = mission.path().unwrap();
    Simulator::in_world(mission.plant().clone(), controller, mission.world().clone(), Some(path.clone()), initial(30.0), 0.05, Sampling::Hold, 0.0)
        .unwrap()
}

fn options(workers: usize) -> Options {
    Options { workers: NonZeroUsize::new(workers), ..Options::default() }
}



/// What a single run gives, reduced independently: every sample recorded (the start too),
/// then judged as `simulate()` does, against the heading the controller of the finished run
/// predicts (the leg active at the end; in a drifting current, for each sample's current).
struct Expected {
    converged: bool,
    failed: Option<&'static str>,
    diverged: bool,
    steps: u64,
    settling_time_s: f64,
    final_heading_error_deg: f64,
    max_abs_thrust_n: f64,
    saturated_time_s: f64,
    worst_position_error_m: f64,
    rms_position_error_m: f64,
}

fn by_hand(mut sim: Simulator<f64>, duration_s: f64) -> Expected {
    let steps = sim.steps_for(duration_s).unwrap();
    let current = sim.current_m_s();
    let mut samples: Vec<Sample<f64>> = vec![*sim.sample()];
    let mut diverged = false;
    for _ in 0..steps {
        match sim.step() {
            Ok(s) => samples.push(*s),
            Err(handpos_core::Error::Diverged { .. }) => {
                diverged = true;
                break;
            }
            Err(e) => panic!("{e}"),
        }
    }
    // The heading `simulate()` compares with: the finished run's controller's prediction, for
    // the current at the start in a constant current, for each sample's own in a drifting one.
    let heading_in = |current: Vector2<f64>| match sim.controller() {
        Some(c) => check_conditions(c, current).unwrap().steady_state.heading_rad,
        None => sim.autopilot().ilos().unwrap().predicted_heading_rad(current).unwrap(),
    };
    let heading = heading_in(current);
    let drifts = !matches!(sim.world().current, Current::Constant(_));
    let mode = sim.autopilot().mode();
    let mut monitor = ConvergenceMonitor::new(ConvergenceCriterion::default(), mode, heading, 0.0, steps as f64 * sim.dt_s()).unwrap();
    for s in &samples {
        if drifts {
            monitor.observe_against(s.t_s, s.error_m, s.state.heading_rad, s.state.velocity.z, heading_in(s.current_m_s));
        } else {
            monitor.observe(s.t_s, s.error_m, s.state.heading_rad, s.state.velocity.z);
        }
    }
    let verdict = monitor.verdict();
    let inside: Vec<bool> = samples
        .iter()
        .map(|s| {
            let e = s.error_m;
            e.y.abs() < SETTLING_TOLERANCE_M && (mode == Mode::PathFollowing || e.x.abs() < SETTLING_TOLERANCE_M)
        })
        .collect();
    // Settled: inside from then to the last sample, for at least the verdict's window.
    let window_s = ConvergenceCriterion::<f64>::default().window_fraction * (steps as f64 * sim.dt_s());
    let settling_time_s = if *inside.last().unwrap() {
        let from = inside.iter().rposition(|i| !i).map_or(0, |i| i + 1);
        let since = samples[from].t_s;
        if samples.last().unwrap().t_s - since >= window_s {
            since
        } else {
            f64::NAN
        }
    } else {
        f64::NAN
    };
    let last = samples.last().unwrap();
    let heading = if drifts { heading_in(last.current_m_s) } else { heading };
    Expected {
        converged: verdict.converged && !diverged,
        failed: verdict.failed,
        diverged,
        steps: last.step,
        settling_time_s,
        final_heading_error_deg: wrap_pi(last.state.heading_rad - heading).to_degrees(),
        max_abs_thrust_n: samples.iter().map(|s| s.applied_f.x.abs()).fold(0.0, f64::max),
        saturated_time_s: samples.iter().filter(|s| s.saturation.any()).count() as f64 * sim.dt_s(),
        worst_position_error_m: verdict.worst_position_error_m,
        rms_position_error_m: verdict.rms_position_error_m,
    }
}

fn assert_row_is(row: &Row, e: &Expected, what: &str) {
    assert_eq!(row.converged, e.converged, "{what}");
    assert_eq!(row.failed.name(), e.failed.or(if e.diverged { Some("diverged") } else { None }), "{what}");
    assert_eq!(row.diverged, e.diverged, "{what}");
    assert_eq!(row.steps_run, e.steps, "{what}");
    assert_eq!(row.settling_time_s.to_bits(), e.settling_time_s.to_bits(), "{what}: {} vs {}", row.settling_time_s, e.settling_time_s);
    assert_eq!(row.final_heading_error_deg, e.final_heading_error_deg, "{what}");
    assert_eq!(row.max_abs_thrust_n, e.max_abs_thrust_n, "{what}");
    assert_eq!(row.saturated_time_s, e.saturated_time_s, "{what}");
    assert_eq!(row.worst_position_error_m, e.worst_position_error_m, "{what}");
    assert_eq!(row.rms_position_error_m, e.rms_position_error_m, "{what}");
}

fn bits(row: &Row) -> Vec<u64> {
    let mut v: Vec<u64> = FLOAT_COLUMNS.iter().map(|(_, f)| f(row).to_bits()).collect();
    v.extend([row.converged as u64, row.diverged as u64, row.failed.code() as u64, row.steps_run, row.samples_judged, row.final_leg]);
    v
}

#[test]
fn rows_equal_an_independent_reduction_of_the_same_runs() {
    let duration = 600.0;
    let sims: Vec<Simulator<f64>> = [0.0, 45.0, 135.0, 270.0].iter().map(|&h| paper(h, 0.05, Mode::Tracking)).chain([paper(90.0, 0.05, Mode::PathFollowing)]).collect();
    let rows = run(&sims, duration, &options(2), &Control::default()).unwrap();
    let mut converged = 0;
    for (i, (sim, row)) in sims.iter().zip(&rows).enumerate() {
        let row = row.as_ref().unwrap();
        assert_row_is(row, &by_hand(sim.clone(), duration), &format!("run {i}"));
        converged += row.converged as usize;
    }
    // They settle within 600 s; the short run below does not.
    assert!(converged > 0, "{rows:?}");
    // A run too short to settle: not converged, on the position test.
    let short = run(&sims[..1], 60.0, &options(1), &Control::default()).unwrap();
    let row = short[0].as_ref().unwrap();
    assert!(!row.converged && row.failed == Failed::Position && row.settling_time_s.is_nan(), "{row:?}");
    assert_row_is(row, &by_hand(sims[0].clone(), 60.0), "short run");
}

#[test]
fn a_settling_time_needs_the_verdicts_window_inside_the_band() {
    // Where the paper's case (from 0 deg) enters the 0.5 m band for good: stepped by hand over
    // 600 s, the start of the last stretch of samples inside it.
    let dt = 0.05;
    let mut sim = paper(0.0, dt, Mode::Tracking);
    let mut inside = vec![true];
    for _ in 0..12_000 {
        let e = sim.step().unwrap().output.error_m;
        inside.push(e.x.abs() < SETTLING_TOLERANCE_M && e.y.abs() < SETTLING_TOLERANCE_M);
    }
    let enter = inside.iter().rposition(|i| !i).unwrap() + 1;
    assert!(enter > 100 && enter < 6_000, "enters the band at step {enter}");
    let t_enter = enter as f64 * dt;
    // A run that ends 5 % after that is inside for less than its window (10 % of the run):
    // no settling time. One that ends 50 % after it has been inside for longer: t_enter.
    for (steps, settles) in [(enter + enter / 20, false), (enter + enter / 2, true)] {
        let duration = steps as f64 * dt;
        let rows = run(&[paper(0.0, dt, Mode::Tracking)], duration, &options(1), &Control::default()).unwrap();
        let row = rows[0].as_ref().unwrap();
        assert!(row.final_cross_m.abs() < SETTLING_TOLERANCE_M, "ends inside the band: {row:?}");
        if settles {
            assert_eq!(row.settling_time_s, t_enter, "{duration} s run");
        } else {
            assert!(row.settling_time_s.is_nan(), "{duration} s run, in the band from {t_enter} s: {row:?}");
        }
    }
}

#[test]
fn waypoint_runs_are_judged_against_the_leg_active_at_the_end() {
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let mut sims: Vec<Simulator<f64>> = (1..=3).map(|seed| mission(seed, mode)).collect();
        if mode == Mode::PathFollowing {
            sims.push(ilos(4));
        }
        for duration in [40.0, 200.0] {
            let rows = run(&sims, duration, &options(2), &Control::default()).unwrap();
            for (i, (sim, row)) in sims.iter().zip(&rows).enumerate() {
                let row = row.as_ref().unwrap();
                let mut end = sim.clone();
                end.run(end.steps_for(duration).unwrap(), |_| {}).unwrap();
                assert_eq!(row.final_leg, end.sample().leg as u64);
                assert_eq!(row.final_leg > 0, duration > 100.0, "{mode:?}: the long runs end on a later leg");
                assert_row_is(row, &by_hand(sim.clone(), duration), &format!("{mode:?} {duration} s run {i}"));
            }
        }
    }
}

#[test]
fn one_two_and_three_threads_give_bit_identical_rows() {
    let sims: Vec<Simulator<f64>> = (0..6)
        .map(|i| if i % 2 == 0 { mission(i, Mode::PathFollowing) } else { paper(40.0 * i as f64, 0.05, Mode::Tracking) })
        .collect();
    let one = run(&sims, 120.0, &options(1), &Control::default()).unwrap();
    let two = run(&sims, 120.0, &options(2), &Control::default()).unwrap();
    let three = run(&sims, 120.0, &options(3), &Control::default()).unwrap();
    for ((a, b), c) in one.iter().zip(&two).zip(&three) {
        let (a, b, c) = (a.as_ref().unwrap(), b.as_ref().unwrap(), c.as_ref().unwrap());
        assert_eq!(bits(a), bits(b));
        assert_eq!(bits(a), bits(c));
    }
}

#[test]
fn a_diverging_run_is_diverged_and_not_converged_and_the_others_run_on() {
    // dt = 0.2 s with the paper's gains: the sampled loop is unstable (tests of the core).
    let sims = vec![paper(45.0, 0.05, Mode::Tracking), paper(45.0, 0.2, Mode::Tracking), paper(45.0, 0.05, Mode::Tracking)];
    let control = Control::default();
    let rows = run(&sims, 400.0, &options(2), &control).unwrap();
    let rows: Vec<Row> = rows.into_iter().map(Option::unwrap).collect();
    assert!(rows[1].diverged && !rows[1].converged, "{:?}", rows[1]);
    assert!(rows[1].steps_run < 2000 && matches!(rows[1].error, Some(handpos_core::Error::Diverged { .. })));
    assert_row_is(&rows[1], &by_hand(sims[1].clone(), 400.0), "diverging run");
    for r in [&rows[0], &rows[2]] {
        assert!(!r.diverged && r.converged && r.steps_run == 8000 && r.error.is_none(), "{r:?}");
    }
    assert_eq!(control.done.load(Ordering::Relaxed), 3);
}

#[test]
fn the_cancel_flag_stops_the_batch_and_drops_unfinished_runs() {
    let sims: Vec<Simulator<f64>> = (0..4).map(|i| paper(10.0 * i as f64, 0.05, Mode::Tracking)).collect();
    let control = Control::default();
    control.cancel.store(true, Ordering::Relaxed);
    let rows = run(&sims, 600.0, &options(2), &control).unwrap();
    assert!(rows.iter().all(Option::is_none));
    assert_eq!(control.done.load(Ordering::Relaxed), 0);

    // Cancelled from another thread once two runs are done: the rest are dropped, and the
    // rows that finished are whole runs.
    let many: Vec<Simulator<f64>> = (0..64).map(|i| paper(5.0 * i as f64, 0.05, Mode::Tracking)).collect();
    let control = Control::default();
    let rows = std::thread::scope(|s| {
        s.spawn(|| {
            while control.done.load(Ordering::Relaxed) < 2 {
                std::thread::yield_now();
            }
            control.cancel.store(true, Ordering::Relaxed);
        });
        run(&many, 600.0, &options(1), &control).unwrap()
    });
    let finished = rows.iter().flatten().count();
    assert!((2..many.len()).contains(&finished), "{finished}");
    assert_eq!(control.done.load(Ordering::Relaxed), finished as u64);
    assert!(rows.iter().flatten().all(|r| r.steps_run == 12000));
}

#[test]
fn bad_input_is_an_error_naming_the_run() {
    let sims = vec![paper(0.0, 0.05, Mode::Tracking)];
    let err = run(&sims, 0.01, &options(1), &Control::default()).unwrap_err();
    assert!(err.to_string().starts_with("simulator 0: duration"), "{err}");
    let bad = Options { criterion: ConvergenceCriterion { window_fraction: 0.0, ..Default::default() }, ..options(1) };
    assert!(run(&sims, 10.0, &bad, &Control::default()).unwrap_err().to_string().contains("window fraction"));
    assert!(run(&[], 10.0, &options(1), &Control::default()).unwrap().is_empty());
}

/// A paper-world run from heading `i * 29 deg`, at one of several steps, offsets, speeds and
/// gains; some spin fast at the start (the step's cold path), some have a step too long for
/// the sampled loop (they diverge), some start late (a simulator restored at step 40).
fn varied(i: usize) -> Simulator<f64> {
    let vessel = Vessel::lauv().unwrap();
    let mode = if i % 5 == 3 { Mode::PathFollowing } else { Mode::Tracking };
    let gains = if i % 3 == 1 { Gains::uniform(0.3, 6.0, 0.004) } else { Gains::uniform(0.5, 10.0, 0.007) };
    let line = Line::new(Vector2::new(0.0, 2.0 * (i % 4) as f64), 0.2 * (i % 3) as f64, [1.0, 0.8, 1.3][i % 3]).unwrap();
    let controller = Controller::new(&vessel, line, [1.0, 1.5][i % 2], gains, mode).unwrap();
    let psi = (29.0 * i as f64).to_radians();
    let r = if i % 9 == 4 { 12.0 } else { 0.0 };
    let start = VesselState {
        position_m: Vector2::new(-10.0 - psi.cos(), 30.0 * (0.7 * i as f64).sin()),
        heading_rad: psi,
        velocity: Vector3::new(0.0, 0.0, r),
    };
    let dt = match i % 7 {
        2 => 0.5,
        4 | 5 => 0.05,
        _ => 0.02,
    };
    let mut sim = Simulator::new(vessel, controller, Vector2::new(-0.05, 0.16 - 0.05 * (i % 3) as f64), start, dt, Sampling::Hold, 0.0).unwrap();
    if i % 8 == 6 && dt < 0.1 {
        sim.run(40, |_| ()).unwrap();
    }
    sim
}

#[test]
fn rows_in_lanes_are_the_scalar_rows_bit_for_bit() {
    // Paper-world runs in pairs, with runs of other worlds between them (stepped alone), and
    // an odd count.
    let sims: Vec<Simulator<f64>> =
        (0..41).map(|i| if i % 10 == 7 { mission(i as u64, Mode::Tracking) } else { varied(i) }).collect();
    let scalar = Options { lanes: false, ..options(2) };
    let expected = run(&sims, 400.0, &scalar, &Control::default()).unwrap();
    let (mut diverged, mut converged) = (0, 0);
    for workers in [1, 2] {
        let control = Control::default();
        let rows = run(&sims, 400.0, &options(workers), &control).unwrap();
        assert_eq!(control.done.load(Ordering::Relaxed), sims.len() as u64);
        for (i, (a, b)) in expected.iter().zip(&rows).enumerate() {
            let (a, b) = (a.as_ref().unwrap(), b.as_ref().unwrap());
            assert_eq!(bits(a), bits(b), "run {i}: {a:?} against {b:?}");
            assert_eq!(a.error, b.error, "run {i}");
            diverged += usize::from(a.diverged);
            converged += usize::from(a.converged);
        }
    }
    assert!(diverged >= 4 && converged >= 4, "diverged {diverged}, converged {converged}");
}

#[test]
fn an_ilos_run_in_a_cross_current_no_heading_can_hold_is_a_row_not_an_error() {
    // |V_perp| = 1.5 m/s >= u_d = 1 m/s: ILOS has no steady state. A single run's verdict
    // (judged against the report's heading, clamped to -90 deg) says "not converged"; the
    // batch must say the same for that run and still run the others.
    let vessel = Vessel::lauv().unwrap();
    let ilos = IlosController::new(&vessel, Line::along_x(1.0).unwrap(), IlosGains::lauv()).unwrap();
    let strong = Simulator::in_world(
        Plant::linear(vessel.clone()),
        ilos,
        World::paper(Vector2::new(0.0, 1.5)).unwrap(),
        None,
        initial(0.0),
        0.05,
        Sampling::Hold,
        0.0,
    )
    .unwrap();
    let sims = vec![paper(0.0, 0.05, Mode::Tracking), strong];
    let rows = run(&sims, 300.0, &options(1), &Control::default()).unwrap();
    let row = rows[1].as_ref().unwrap();
    assert!(!row.converged && row.steps_run == 6000, "{row:?}");
    assert!(rows[0].is_some());
}

/// The paper's world and controller with faster outer-loop poles (kp 2, kv 10, kI 0.2: Hurwitz,
/// kv kp = 20 > kI), in a current that drifts slowly and widely about the paper's (correlation
/// time 3000 s, 5 cm/s, 20 deg): the vessel follows the moving equilibrium closely, and the crab
/// angle moves by degrees over the run. `ilos`: the ILOS baseline in the same world.
fn drifting(seed: u64, ilos: bool) -> Simulator<f64> {
    let vessel = Vessel::lauv().unwrap();
    let gm = GaussMarkovCurrent::new(CURRENT, 3000.0, 0.05, 20f64.to_radians(), RandomStream::new(seed, 0)).unwrap();
    let world = World::paper(CURRENT).unwrap().with_current(Current::GaussMarkov(gm));
    let line = Line::along_x(1.0).unwrap();
    let plant = Plant::linear(vessel.clone());
    if ilos {
        let controller = IlosController::new(&vessel, line, IlosGains::lauv()).unwrap();
        return Simulator::in_world(plant, controller, world, None, initial(45.0), 0.05, Sampling::Hold, 0.0).unwrap();
    }
    let controller = Controller::new(&vessel, line, 1.0, Gains::uniform(2.0, 10.0, 0.2), Mode::Tracking).unwrap();
    Simulator::in_world(plant, controller, world, None, initial(45.0), 0.05, Sampling::Hold, 0.0).unwrap()
}

/// The worst wrapped heading error (deg) over the window `t >= window_start_s` of a run's
/// samples, against `reference(sample)`.
fn worst_heading_deg(samples: &[Sample<f64>], window_start_s: f64, reference: impl Fn(&Sample<f64>) -> f64) -> f64 {
    samples
        .iter()
        .filter(|s| s.t_s >= window_start_s)
        .map(|s| wrap_pi(s.state.heading_rad - reference(s)).abs().to_degrees())
        .fold(0.0, f64::max)
}

#[test]
fn a_drifting_current_is_judged_against_the_crab_angle_of_the_true_current_at_each_sample() {
    let duration = 600.0;
    for ilos in [false, true] {
        let sim = drifting(1, ilos);
        let rows = run(std::slice::from_ref(&sim), duration, &options(1), &Control::default()).unwrap();
        let row = rows[0].as_ref().unwrap();
        // Every sample, recorded.
        let mut samples = vec![*sim.sample()];
        let mut end = sim.clone();
        end.run(end.steps_for(duration).unwrap(), |s| samples.push(*s)).unwrap();
        // The steady heading of ERRATA.md for the line along x (course 0, u_d = 1 m/s: the
        // line frame is NED): atan2(-V_y, u_d - V_x) (Theorem 1); ILOS: -asin(V_y / u_d).
        let steady = |v: Vector2<f64>| if ilos { -v.y.asin() } else { (-v.y).atan2(1.0 - v.x) };
        let window_start = 0.9 * duration;
        let own = worst_heading_deg(&samples, window_start, |s| steady(s.current_m_s));
        let mean = worst_heading_deg(&samples, window_start, |_| steady(CURRENT));
        let (low, high) = samples.iter().map(|s| steady(s.current_m_s)).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        let what = if ilos { "ILOS" } else { "hand position" };
        assert!((high - low).to_degrees() > 2.0, "{what}: the crab angle moves by degrees: {low} to {high} rad");
        // Judged against each sample's true current: within 1 deg, and converged.
        assert!((row.worst_heading_error_deg - own).abs() < 1e-9, "{what}: row {} by hand {own}", row.worst_heading_error_deg);
        assert!(own < 1.0 && row.converged && row.failed == Failed::None, "{what}: {row:?}");
        let last = samples.last().unwrap();
        assert!((row.final_heading_error_deg - wrap_pi(last.state.heading_rad - steady(last.current_m_s)).to_degrees()).abs() < 1e-9);
        // The old reference, the mean current's crab angle: the same run fails on its heading.
        assert!(mean > 1.0, "{what}: against the mean current's heading {mean} deg");
        let old = by_mean_heading(&sim, &samples, duration);
        assert_eq!(old.failed, Some(handpos_core::verdict::test_names::HEADING), "{what}: {old:?}");
        // And the independent reduction agrees with the row.
        assert_row_is(row, &by_hand(sim.clone(), duration), what);
    }
}

/// The verdict before the heading followed the drift: every sample judged against the
/// steady heading of the mean current (the one the run starts in).
fn by_mean_heading(sim: &Simulator<f64>, samples: &[Sample<f64>], duration_s: f64) -> handpos_core::verdict::Verdict<f64> {
    let heading = sim.predicted_heading_rad(0, sim.world().current.mean_m_s()).unwrap();
    let mut monitor = ConvergenceMonitor::new(ConvergenceCriterion::default(), sim.autopilot().mode(), heading, 0.0, duration_s).unwrap();
    for s in samples {
        monitor.observe(s.t_s, s.error_m, s.state.heading_rad, s.state.velocity.z);
    }
    monitor.verdict()
}

/// A circle of radius `radius_m` at 1 m/s in the paper's current, from 5 m outside it.
fn on_circle(autopilot: impl Into<handpos_core::Autopilot<f64>>, radius_m: f64) -> Simulator<f64> {
    use handpos_core::{CurvePath, OwnedPath, PathSpec, Plant, Sampling, World};
    let spec = PathSpec::Circle { centre_m: Vector2::zeros(), radius_m, start_angle_rad: 0.0, clockwise: true };
    let curve = CurvePath::new(OwnedPath::new(spec).unwrap(), 1.0, 0.0, 0.0).unwrap();
    let start = VesselState { position_m: Vector2::new(radius_m + 5.0, -1.0), heading_rad: std::f64::consts::FRAC_PI_2, velocity: Default::default() };
    let world = World::paper(Vector2::new(-0.05, 0.16)).unwrap();
    Simulator::on_path(Plant::linear(Vessel::lauv().unwrap()), autopilot, world, curve, start, 0.01, Sampling::Hold, 0.0).unwrap()
}

#[test]
fn a_curved_run_is_judged_against_the_quasi_steady_state_along_the_path() {
    // Six laps: the verdict's window is the last 113 s, 0.6 of a lap, where the heading turns
    // by 3.8 rad and the yaw rate is near 1/30 rad/s (1.9 deg/s): judged against the line's
    // r = 0 and one heading it would fail; against the quasi-steady state at each sample's
    // point of the circle it converges.
    let duration = 6.0 * 2.0 * std::f64::consts::PI * 30.0;
    let rows = run(&[on_circle(controller(Mode::Tracking), 30.0)], duration, &options(1), &Control::default()).unwrap();
    let row = rows[0].as_ref().unwrap();
    assert!(row.converged, "{row:?}");
    assert!(row.final_heading_error_deg.abs() < 1.0, "{row:?}");
    assert!((row.final_yaw_rate_deg_s - (1.0f64 / 30.0).to_degrees()).abs() < 0.5, "{row:?}");
    // A 10 m circle in the same current: the crab angle turns against the current by up to
    // 0.14 kappa rad/s beside the course rate kappa u_d (0.8 deg/s here), which the
    // quasi-steady yaw rate includes: the converged run is judged converged, in both modes.
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let rows = run(&[on_circle(controller(mode), 10.0)], 2400.0, &options(1), &Control::default()).unwrap();
        let row = rows[0].as_ref().unwrap();
        assert!(row.converged, "{mode:?}: {row:?}");
    }
    // Too short a run is still turning in: not converged, by its position.
    let rows = run(&[on_circle(controller(Mode::Tracking), 30.0)], 60.0, &options(1), &Control::default()).unwrap();
    let row = rows[0].as_ref().unwrap();
    assert!(!row.converged && row.failed == Failed::Position, "{row:?}");
}
