//! The convergence verdict on real runs: the paper's case study converges; a vessel without
//! sway damping, whose hand position tracks the line while its heading spins, does not; a
//! run stopped early does not; a heading settled a whole turn away does.

mod common;

use handpos_core::nalgebra::{Matrix3, Matrix3x2, Vector2};
use handpos_core::verdict::{test_names, ConvergenceCriterion, ConvergenceMonitor, Verdict};
use handpos_core::{check_conditions, Controller, Frame, Gains, Line, Mode, Sampling, Simulator, Vessel};

const PAPER_CURRENT: Vector2<f64> = Vector2::new(common::CURRENT[0], common::CURRENT[1]);

/// Runs `sim` for `duration_s` (or until it stops after `stop_s`), judging it as a run of
/// `duration_s` against the steady state predicted for its controller.
fn judge(mut sim: Simulator<f64>, duration_s: f64, stop_s: f64, predicted_heading_rad: f64) -> (Verdict<f64>, Simulator<f64>) {
    let mode = sim.controller().unwrap().mode();
    let mut monitor =
        ConvergenceMonitor::new(ConvergenceCriterion::default(), mode, predicted_heading_rad, 0.0, duration_s).unwrap();
    let steps = sim.steps_for(stop_s).unwrap();
    sim.run(steps, |s| monitor.observe(s.t_s, s.output.error_m, s.state.heading_rad, s.state.velocity.z)).unwrap();
    (monitor.verdict(), sim)
}

fn predicted_heading(controller: &Controller<f64>) -> f64 {
    check_conditions(controller, PAPER_CURRENT).unwrap().steady_state.heading_rad
}

#[test]
fn the_paper_case_study_converges() {
    let sim = common::paper_simulator::<f64>(0.01, Sampling::Hold, Mode::Tracking);
    let predicted = predicted_heading(sim.controller().unwrap());
    let (v, _) = judge(sim, 600.0, 600.0, predicted);
    assert!(v.converged, "{v:?}");
    assert_eq!(v.failed, None);
    assert_eq!(v.samples_judged, 6001, "t = 540 ... 600 s at 0.01 s"); // the window includes its start
    assert!(v.worst_position_error_m < 0.1 && v.worst_heading_error_rad < 1f64.to_radians(), "{v:?}");
}

/// A vessel with no sway damping at its pivot point: the LAUV's masses with `m23 = 0` (so
/// `Y1 = (m11 - m22) m23 / det = 0`), no sway damping and no sway-yaw coupling in `D`
/// (`d22 = d32 = d23 = 0`, so `Y2 = 0`): Assumption 6 broken. The rudder makes yaw only
/// (`b22 = 0`), so the origin is the pivot point. (With the LAUV's `d23 = -11.5` the same
/// vessel settles at a wrong heading instead; with `m22 = m11` and the LAUV's rudder the run
/// diverges.)
fn undamped_vessel() -> Vessel<f64> {
    let m = Matrix3::new(19.0, 0.0, 0.0, 0.0, 34.0, 0.0, 0.0, 0.0, 2.1);
    let d = Matrix3::new(2.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 9.7);
    let b = Matrix3x2::new(1.0, 0.0, 0.0, 0.0, 0.0, -7.68);
    Vessel::from_matrices(m, d, b, Frame::Pivot).unwrap()
}

#[test]
fn a_vessel_without_sway_damping_tracks_with_h_but_spins_and_is_not_converged() {
    let vessel = undamped_vessel();
    let k = *vessel.coefficients();
    assert!(k.y1 == 0.0 && k.y2 == 0.0);
    let controller =
        Controller::new(&vessel, Line::along_x(1.0).unwrap(), 1.0, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
    let report = check_conditions(&controller, PAPER_CURRENT).unwrap();
    assert!(!report.get("assumption6_y1").unwrap().holds && !report.get("assumption6_y2").unwrap().holds);
    let predicted = report.steady_state.heading_rad;
    let sim = Simulator::new(vessel, controller, PAPER_CURRENT, common::paper_initial(), 0.01, Sampling::Hold, 0.0).unwrap();
    let (v, sim) = judge(sim, 600.0, 600.0, predicted);
    println!("{v:?}; final psi {} turns", sim.sample().state.heading_rad / std::f64::consts::TAU);
    assert!(!v.converged, "{v:?}");
    assert!(matches!(v.failed, Some(test_names::HEADING | test_names::YAW_RATE)), "{v:?}");
    // The yaw rate alone would fail it too: |r| reaches tens of deg/s.
    assert!(v.worst_yaw_rate_rad_s > 20f64.to_radians(), "{v:?}");
    // And the hand position did track the line: a position test alone would pass the run.
    assert!(v.worst_position_error_m < 0.1, "{v:?}");
    assert!(sim.sample().state.heading_rad.abs() > 4.0 * std::f64::consts::TAU, "the heading spun many turns");
}

#[test]
fn a_run_stopped_at_30_s_is_not_converged() {
    let sim = common::paper_simulator::<f64>(0.01, Sampling::Hold, Mode::Tracking);
    let predicted = predicted_heading(sim.controller().unwrap());
    let (v, _) = judge(sim, 600.0, 30.0, predicted);
    assert!(!v.converged && v.samples_judged == 0 && v.failed == Some(test_names::NO_SAMPLES), "{v:?}");
}

#[test]
fn a_heading_settled_a_whole_turn_away_is_converged() {
    // The dynamics and the law see psi only through sin/cos: from psi(0) = 45 deg + 2 pi the
    // run is the case study turned by a whole turn, and settles at the crab angle + 2 pi.
    let mut initial = common::paper_initial::<f64>();
    initial.heading_rad += std::f64::consts::TAU;
    let controller = common::paper_controller::<f64>(1.0, Mode::Tracking);
    let predicted = predicted_heading(&controller);
    let sim = Simulator::new(Vessel::lauv().unwrap(), controller, PAPER_CURRENT, initial, 0.01, Sampling::Hold, 0.0).unwrap();
    let (v, sim) = judge(sim, 600.0, 600.0, predicted);
    let psi = sim.sample().state.heading_rad;
    assert!((psi - predicted - std::f64::consts::TAU).abs() < 1e-3, "psi {psi} predicted {predicted}");
    assert!(v.converged, "{v:?}");
    assert!(v.worst_heading_error_rad < 1f64.to_radians());
}

fn monitor(mode: Mode) -> ConvergenceMonitor<f64> {
    ConvergenceMonitor::new(ConvergenceCriterion::default(), mode, 0.3, 0.0, 100.0).unwrap()
}

#[test]
fn the_window_and_the_tests_follow_the_documented_criterion() {
    // Window: t >= 100 - 0.1 * 100 = 90 s; samples before it are not judged.
    let mut m = monitor(Mode::Tracking);
    assert_eq!(m.window_start_s(), 90.0);
    m.observe(89.99, Vector2::new(50.0, 50.0), 3.0, 1.0);
    m.observe(90.0, Vector2::new(0.06, 0.06), 0.3 + 2.0 * std::f64::consts::TAU - 0.01, 0.008);
    let v = m.verdict();
    assert!(v.converged && v.samples_judged == 1, "{v:?}");
    assert!((v.worst_position_error_m - 0.06 * 2f64.sqrt()).abs() < 1e-12);
    assert!((v.worst_heading_error_rad - 0.01).abs() < 1e-9);
    // Along-track error counts in tracking only.
    let mut t = monitor(Mode::Tracking);
    let mut p = monitor(Mode::PathFollowing);
    for m in [&mut t, &mut p] {
        m.observe(95.0, Vector2::new(30.0, 0.05), 0.3, 0.0);
    }
    assert_eq!(t.verdict().failed, Some(test_names::POSITION));
    assert!(p.verdict().converged, "{:?}", p.verdict());
    // Each test, and the first failure in time is the one reported.
    let mut m = monitor(Mode::PathFollowing);
    m.observe(91.0, Vector2::zeros(), 0.3, 0.01); // 0.57 deg/s
    m.observe(92.0, Vector2::zeros(), 0.4, 0.0);
    assert_eq!(m.verdict().failed, Some(test_names::YAW_RATE));
    let mut m = monitor(Mode::PathFollowing);
    m.observe(91.0, Vector2::zeros(), 0.3 - 0.02, 0.0);
    assert_eq!(m.verdict().failed, Some(test_names::HEADING));
    // Non-finite values, even before the window.
    let mut m = monitor(Mode::Tracking);
    m.observe(10.0, Vector2::new(f64::NAN, 0.0), 0.3, 0.0);
    m.observe(95.0, Vector2::zeros(), 0.3, 0.0);
    assert_eq!(m.verdict().failed, Some(test_names::NON_FINITE));
    // Bad criteria are refused.
    let bad = ConvergenceCriterion { window_fraction: 0.0, ..ConvergenceCriterion::default() };
    assert!(ConvergenceMonitor::new(bad, Mode::Tracking, 0.0, 0.0, 1.0).is_err());
    assert!(ConvergenceMonitor::new(ConvergenceCriterion::<f64>::default(), Mode::Tracking, 0.0, 5.0, 5.0).is_err());
}

#[test]
fn f64_times_resolve_a_20_ms_step_late_in_a_long_run_in_f32_precision() {
    // The window of a run from 0 to 1e5 s with a window fraction of 2e-7 is 20 ms long: two
    // samples 20 ms apart must land on either side of its start, which f32 times could not.
    let criterion = ConvergenceCriterion::<f32> { window_fraction: 2e-7, ..ConvergenceCriterion::default() };
    let mut m = ConvergenceMonitor::new(criterion, Mode::Tracking, 0.0f32, 0.0, 1e5).unwrap();
    m.observe(1e5 - 0.04, Vector2::new(5.0f32, 0.0), 0.0, 0.0);
    m.observe(1e5 - 0.01, Vector2::new(0.0f32, 0.0), 0.0, 0.0);
    let v = m.verdict();
    assert!(v.converged && v.samples_judged == 1, "{v:?}");
}

#[test]
fn the_rms_position_error_is_over_the_windows_samples_only() {
    // Window from 90 s: the sample at 89 s is not counted; in tracking the error is the length
    // of [along, cross], so the samples give 5 m and 0 m: RMS = sqrt((25 + 0) / 2).
    let mut m = monitor(Mode::Tracking);
    assert_eq!(m.verdict().rms_position_error_m, 0.0);
    m.observe(89.0, Vector2::new(100.0, 0.0), 0.3, 0.0);
    m.observe(90.0, Vector2::new(3.0, 4.0), 0.3, 0.0);
    m.observe(95.0, Vector2::zeros(), 0.3, 0.0);
    let v = m.verdict();
    assert_eq!(v.samples_judged, 2);
    assert!((v.rms_position_error_m - 12.5f64.sqrt()).abs() < 1e-12, "{v:?}");
    assert_eq!(v.worst_position_error_m, 5.0);
    // Path following measures |cross| only: 4 m and 0 m.
    let mut p = monitor(Mode::PathFollowing);
    p.observe(90.0, Vector2::new(3.0, 4.0), 0.3, 0.0);
    p.observe(95.0, Vector2::zeros(), 0.3, 0.0);
    assert!((p.verdict().rms_position_error_m - 8f64.sqrt()).abs() < 1e-12);
}

/// The steady heading of ERRATA.md ("Steady state of Theorem 1"), written out here: the
/// current in the frame of a line of course `chi` (`V_along = V_x cos chi + V_y sin chi`,
/// `V_cross = -V_x sin chi + V_y cos chi`), then `chi + atan2(-V_cross, u_d - V_along)` in
/// tracking (Theorem 1), `chi + atan2(-V_cross, u_d)` in path following (Corollary 1).
fn crab_heading(mode: Mode, chi: f64, u_d: f64, v: Vector2<f64>) -> f64 {
    let along = v.x * chi.cos() + v.y * chi.sin();
    let cross = -v.x * chi.sin() + v.y * chi.cos();
    match mode {
        Mode::Tracking => chi + (-cross).atan2(u_d - along),
        _ => chi + (-cross).atan2(u_d),
    }
}

#[test]
fn in_a_drifting_current_each_sample_is_judged_against_the_crab_angle_of_its_own_current() {
    // A vessel that sits exactly at the moving equilibrium: every sample's heading is the crab
    // angle of that sample's current, 0.4 deg off (so the test measures the error, not a
    // zero), no position error, no yaw rate. The current turns from 0.10 to 0.22 m/s across
    // a line of course 30 deg over the window, which moves the crab angle by about 6 deg.
    let (chi, u_d) = (30f64.to_radians(), 1.0);
    let vessel = Vessel::lauv().unwrap();
    let line = Line::new(Vector2::new(3.0, -2.0), chi, u_d).unwrap();
    let offset = 0.4f64.to_radians();
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let controller = Controller::new(&vessel, line, 1.0, Gains::uniform(0.5, 10.0, 0.007), mode).unwrap();
        let current_at = |t: f64| {
            let across = 0.10 + 0.12 * ((t - 90.0) / 10.0).clamp(0.0, 1.0);
            // -0.05 m/s along the line, `across` to its right (line frame), in NED.
            Vector2::new(-0.05 * chi.cos() - across * chi.sin(), -0.05 * chi.sin() + across * chi.cos())
        };
        let mean = current_at(95.0);
        let mean_heading = check_conditions(&controller, mean).unwrap().steady_state.heading_rad;
        assert!((mean_heading - crab_heading(mode, chi, u_d, mean)).abs() < 1e-12);
        let mut against_own = ConvergenceMonitor::new(ConvergenceCriterion::default(), mode, mean_heading, 0.0, 100.0).unwrap();
        let mut against_mean = against_own;
        let mut spread = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..=1000 {
            let t = i as f64 * 0.1;
            let v = current_at(t);
            let psi = crab_heading(mode, chi, u_d, v) + offset;
            spread = (spread.0.min(psi), spread.1.max(psi));
            // The reference the caller gives: the code's predicted heading for this current.
            let reference = check_conditions(&controller, v).unwrap().steady_state.heading_rad;
            against_own.observe_against(t, Vector2::zeros(), psi, 0.0, reference);
            against_mean.observe(t, Vector2::zeros(), psi, 0.0);
        }
        assert!(spread.1 - spread.0 > 5f64.to_radians(), "{mode:?}: the crab angle moves by degrees");
        let own = against_own.verdict();
        assert!(own.converged, "{mode:?}: {own:?}");
        assert!((own.worst_heading_error_rad - offset).abs() < 1e-9, "{mode:?}: {own:?}");
        // The old reference, the mean current's crab angle: the same samples fail.
        let mean = against_mean.verdict();
        assert_eq!(mean.failed, Some(test_names::HEADING), "{mode:?}: {mean:?}");
        assert!(mean.worst_heading_error_rad > 2f64.to_radians(), "{mode:?}: {mean:?}");
    }
}

#[test]
fn a_constant_reference_judges_as_observe_does_and_a_non_finite_one_fails() {
    // `observe` is `observe_against` with the monitor's heading: the same verdict, bit for bit.
    let mut a = monitor(Mode::Tracking);
    let mut b = monitor(Mode::Tracking);
    for i in 0..=200 {
        let t = i as f64 * 0.5;
        let (e, psi, r) = (Vector2::new(0.03 * (t * 0.7).sin(), 0.05 * (t * 0.3).cos()), 0.3 + 0.01 * (t * 0.2).sin(), 0.001 * t.cos());
        a.observe(t, e, psi, r);
        b.observe_against(t, e, psi, r, 0.3);
    }
    assert_eq!(a, b);
    assert!(a.verdict().converged && a.verdict().worst_heading_error_rad > 0.0);
    let mut m = monitor(Mode::Tracking);
    m.observe_against(95.0, Vector2::zeros(), 0.3, 0.0, f64::NAN);
    m.observe_against(96.0, Vector2::zeros(), 0.3, 0.0, 0.3);
    assert_eq!(m.verdict().failed, Some(test_names::NON_FINITE));
}
