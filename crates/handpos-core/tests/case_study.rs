//! The paper's case study (Section VII) and path following (Corollary 1), against the
//! steady state of Theorem 1 derived again and against the independent reference run.

mod common;

use common::{paper_simulator, CURRENT};
use handpos_core::nalgebra::Vector2;
use handpos_core::{check_conditions, Mode, Sampling, Simulator, Vessel};

/// Steady state of Theorem 1 from its definition: phi = atan2(-V_y, u_d - V_x),
/// U_d = |(u_d - V_x, V_y)| (docs/ERRATA.md, "The steady state of Theorem 1").
fn predicted(u_d: f64) -> (f64, f64) {
    let (vx, vy) = (CURRENT[0], CURRENT[1]);
    ((-vy).atan2(u_d - vx), ((u_d - vx).powi(2) + vy * vy).sqrt())
}

fn run_600s(sampling: Sampling) -> Simulator<f64> {
    let mut sim = paper_simulator::<f64>(0.01, sampling, Mode::Tracking);
    let steps = sim.steps_for(600.0).unwrap();
    assert_eq!(steps, 60_000);
    sim.run(steps, |_| {}).unwrap();
    sim
}

#[test]
fn case_study_reaches_the_predicted_steady_state() {
    let (crab, u_rel) = predicted(1.0);
    assert!((crab.to_degrees() - (-8.664)).abs() < 1e-3, "the paper's -8.66 deg: {}", crab.to_degrees());
    let vessel = Vessel::<f64>::lauv().unwrap();
    let k = *vessel.coefficients();
    for sampling in [Sampling::Hold, Sampling::Continuous] {
        let sim = run_600s(sampling);
        let s = sim.sample();
        let psi_deg = s.state.heading_rad.to_degrees();
        assert!((psi_deg - crab.to_degrees()).abs() < 0.01, "{sampling:?}: psi {psi_deg} deg");
        let est = s.output.current_estimate_m_s.unwrap();
        assert!((est - Vector2::new(CURRENT[0], CURRENT[1])).norm() < 1e-3, "{sampling:?}: estimate {est:?}");
        assert!((s.output.hand_position_m - s.output.reference_m).norm() < 1e-3, "{sampling:?}: {:?}", s.output.error_m);
        assert!(s.output.tau.y.abs() < 1e-4, "{sampling:?}: tau_r {}", s.output.tau.y);
        let tau_u = k.d11 * u_rel / k.m11;
        assert!((s.output.tau.x - tau_u).abs() < 1e-4, "{sampling:?}: tau_u {} vs {tau_u}", s.output.tau.x);
        assert!((s.state.velocity.x - u_rel).abs() < 1e-3 && s.state.velocity.y.abs() < 1e-5);
    }
}

#[test]
fn continuous_sampling_matches_the_independent_reference_run() {
    // tests/data/case-study-reference.csv: DOP853 at 1e-12 on the same closed loop, every
    // 10 s. RK4 at dt = 0.01 s has a global error far below the tolerances here.
    let rows = common::reference_rows();
    let mut sim = paper_simulator::<f64>(0.01, Sampling::Continuous, Mode::Tracking);
    let mut worst = [0.0f64; 5];
    for row in &rows {
        let target = (row[0] / 0.01).round() as u64;
        while sim.sample().step < target {
            sim.step().unwrap();
        }
        let s = sim.sample();
        let errs = [
            (s.state.position_m - Vector2::new(row[1], row[2])).norm(),
            (s.state.heading_rad - row[3]).abs(),
            (s.state.velocity - handpos_core::nalgebra::Vector3::new(row[4], row[5], row[6])).norm(),
            (s.output.integral_m_s - Vector2::new(row[9], row[10])).norm() / 1000.0,
            (s.output.tau - Vector2::new(row[11], row[12])).norm(),
        ];
        for (w, e) in worst.iter_mut().zip(errs) {
            *w = w.max(e);
        }
    }
    assert!(worst.iter().all(|&w| w < 1e-6), "worst deviations [pos, psi, nu, integral/1000, tau]: {worst:?}");
}

#[test]
fn hold_and_continuous_agree_to_first_order_in_dt() {
    // Zero-order hold differs from the continuous loop by O(dt): halving dt halves the gap.
    let gap = |dt: f64| {
        let mut a = paper_simulator::<f64>(dt, Sampling::Hold, Mode::Tracking);
        let mut b = paper_simulator::<f64>(dt, Sampling::Continuous, Mode::Tracking);
        let n = a.steps_for(60.0).unwrap();
        a.run(n, |_| {}).unwrap();
        b.run(n, |_| {}).unwrap();
        (a.sample().state.to_vector() - b.sample().state.to_vector()).norm()
    };
    let (g1, g2, g3) = (gap(0.04), gap(0.02), gap(0.01));
    assert!(g1 > 1e-6, "the two samplings should differ measurably: {g1}");
    for (big, small) in [(g1, g2), (g2, g3)] {
        let ratio = big / small;
        assert!((1.7..2.3).contains(&ratio), "gap ratio {ratio} (gaps {g1}, {g2}, {g3})");
    }
}

#[test]
fn rk4_is_fourth_order_on_the_closed_loop() {
    // Continuous sampling makes the closed loop one smooth ODE; its RK4 error must fall 16-fold
    // when dt halves. Reference: the same integrator at a much smaller step.
    let end = |dt: f64| {
        let mut s = paper_simulator::<f64>(dt, Sampling::Continuous, Mode::Tracking);
        let n = s.steps_for(20.0).unwrap();
        s.run(n, |_| {}).unwrap();
        s.sample().state.to_vector()
    };
    let reference = end(0.00125);
    let (e1, e2, e3) = ((end(0.04) - reference).norm(), (end(0.02) - reference).norm(), (end(0.01) - reference).norm());
    for (big, small) in [(e1, e2), (e2, e3)] {
        let ratio = big / small;
        assert!((13.0..19.0).contains(&ratio), "error ratio {ratio} (errors {e1:e}, {e2:e}, {e3:e})");
    }
}

#[test]
fn rk4_step_is_fourth_order_on_a_known_solution() {
    // y' = [y1, -y0] (a rotation): exact solution (cos t, -sin t) from (1, 0).
    use handpos_core::nalgebra::Vector2 as V2;
    let err = |n: u32| {
        let dt = 1.0 / n as f64;
        let mut y = V2::new(1.0, 0.0);
        for i in 0..n {
            y = handpos_core::rk4::rk4_step(|_, y: &V2<f64>| V2::new(y.y, -y.x), i as f64 * dt, &y, dt);
        }
        (y - V2::new(1f64.cos(), -1f64.sin())).norm()
    };
    let ratio = err(10) / err(20);
    assert!((15.0..17.0).contains(&ratio), "{ratio}");
}

#[test]
fn conditions_report_13_violated_for_the_case_study_and_met_at_half_speed() {
    let current = Vector2::new(CURRENT[0], CURRENT[1]);
    let report = check_conditions(&common::paper_controller::<f64>(1.0, Mode::Tracking), current).unwrap();
    let eq13 = report.conditions().iter().find(|c| c.name == "eq13_speed").unwrap();
    assert!(!eq13.holds && (eq13.value - 1.062).abs() < 1e-3 && (eq13.bound - 0.82).abs() < 1e-3, "{eq13:?}");
    assert!(!report.ok());
    // Everything else holds for the case study.
    let failed: Vec<_> = report.failures().map(|c| c.name).collect();
    assert_eq!(failed, ["eq13_speed"]);
    let (crab, _) = predicted(1.0);
    assert!((report.steady_state.crab_angle_rad - crab).abs() < 1e-12);

    let slow = check_conditions(&common::paper_controller::<f64>(0.5, Mode::Tracking), current).unwrap();
    assert!(slow.ok(), "{:?}", slow.failures().collect::<Vec<_>>());
}

#[test]
fn conditions_catch_bad_gains_and_a_short_hand_distance() {
    use handpos_core::{Controller, Gains, Line};
    let vessel = Vessel::<f64>::lauv().unwrap();
    let line = Line::along_x(0.5).unwrap();
    let k = *vessel.coefficients();
    // kv kp = 0.1 < kI = 0.2: the outer loop s^3 + s^2 + 0.1 s + 0.2 is not Hurwitz.
    let c = Controller::new(&vessel, line, 1.0, Gains::uniform(0.1, 1.0, 0.2), Mode::Tracking).unwrap();
    let r = check_conditions(&c, Vector2::zeros()).unwrap();
    let failed: Vec<_> = r.failures().map(|c| c.name).collect();
    assert_eq!(failed, ["hurwitz_x", "hurwitz_y"]);
    // l below -X2/Y2 makes b = Y2 + X2/l negative.
    let l_min = -k.x2 / k.y2;
    let c = Controller::new(&vessel, line, 0.9 * l_min, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
    let failed: Vec<_> = check_conditions(&c, Vector2::zeros()).unwrap().failures().map(|c| c.name).collect();
    assert!(failed.contains(&"b_positive"), "{failed:?}");
}

#[test]
fn path_following_converges_to_the_path_at_the_desired_relative_speed() {
    // Corollary 1: (psi, r, xi_2, xi_3, xi_4) -> (phi_bar, 0, 0, u_d, -V_y), phi_bar =
    // atan2(-V_y, u_d); Remark 9: u_r -> |(u_d, V_y)|. Along-track position is free.
    let mut sim = paper_simulator::<f64>(0.01, Sampling::Hold, Mode::PathFollowing);
    let n = sim.steps_for(800.0).unwrap();
    sim.run(n, |_| {}).unwrap();
    let s = sim.sample();
    let (vy, u_d) = (CURRENT[1], 1.0);
    let crab = (-vy).atan2(u_d);
    assert!(s.output.error_m.y.abs() < 1e-3, "cross-track {}", s.output.error_m.y);
    assert!(s.output.velocity_error_m_s.x.abs() < 1e-6, "xi3 - u_d {}", s.output.velocity_error_m_s.x);
    assert!((s.output.velocity_error_m_s.y + vy).abs() < 1e-4, "xi4 {}", s.output.velocity_error_m_s.y);
    assert!((s.state.heading_rad - crab).abs() < 1e-4, "psi {} vs {crab}", s.state.heading_rad);
    assert!((s.state.velocity.x - (u_d * u_d + vy * vy).sqrt()).abs() < 1e-4, "u_r {}", s.state.velocity.x);
    assert!(s.output.current_estimate_m_s.is_none());
    // The cross-path current is estimated from the one integral state (the line is along x,
    // so across it is NED y).
    assert!((s.output.cross_current_estimate_m_s - vy).abs() < 1e-3, "{}", s.output.cross_current_estimate_m_s);
}

#[test]
fn condition_a_binds_at_l_equal_m33_over_m23_not_at_the_printed_m22_over_m23() {
    // docs/ERRATA.md item 4: a = (Y1 - (X1 - 1)/l) U_d = (m11 - m22)(m23 - m33/l) U_d / det, so with
    // m11 > m22 and m23 > 0 at the pivot point, a > 0 exactly when l > m33/m23. The printed
    // (16) asks l > m22/m23 instead. A vessel with its rudder ahead of the centre has its
    // pivot point behind it (x_P < 0), hence m23 = -x_P m22 > 0 there.
    use handpos_core::nalgebra::{Matrix3, Matrix3x2};
    use handpos_core::{Controller, Frame, Gains, Line};
    let m = Matrix3::<f64>::new(40.0, 0.0, 0.0, 0.0, 30.0, 0.0, 0.0, 0.0, 3.0);
    let d = Matrix3::new(2.0, 0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 5.0);
    let b = Matrix3x2::new(1.0, 0.0, 0.0, 10.0, 0.0, 5.0);
    let vessel = Vessel::<f64>::from_matrices(m, d, b, Frame::Centre).unwrap();
    let k = *vessel.coefficients();
    // x_P = -(10/30)/(5/3) = -0.2 m: m23 = 6, m33 = 3 + 0.04 * 30 = 4.2 at the pivot point.
    assert!((vessel.pivot_offset_m() + 0.2).abs() < 1e-12 && (k.m23 - 6.0).abs() < 1e-12);
    let (binding, printed) = (k.m33 / k.m23, k.m22 / k.m23); // 0.7 m and 5 m
    let a_holds = |l: f64| {
        let c = Controller::new(&vessel, Line::along_x(0.5).unwrap(), l, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking)
            .unwrap();
        let r = check_conditions(&c, Vector2::zeros()).unwrap();
        r.conditions().iter().find(|c| c.name == "a_positive").unwrap().holds
    };
    assert!(!a_holds(0.99 * binding) && a_holds(1.01 * binding), "a must change sign at l = m33/m23 = {binding}");
    assert!(a_holds(0.5 * printed), "l = {} < m22/m23 = {printed} already gives a > 0", 0.5 * printed);
}

#[test]
fn conditions_refuse_a_non_finite_current() {
    let c = common::paper_controller::<f64>(1.0, Mode::Tracking);
    let err = check_conditions(&c, Vector2::new(f64::NAN, 0.0)).unwrap_err();
    assert!(err.to_string().contains("current x (m/s) must be finite"), "{err}");
}
