//! The conditions against runs of the simulator and against formulas derived again here:
//! the forward-motion condition per mode (Assumption 7), the sampled outer loop, the largest
//! speed for (13), and the report's layout.

mod common;

use handpos_core::nalgebra::{Matrix3, Vector2, Vector3};
use handpos_core::verdict::{wrap_pi, ConvergenceCriterion, ConvergenceMonitor};
use handpos_core::{
    check_conditions, check_conditions_sampled, largest_stable_dt_s, sampled_spectral_radii, Controller, Gains, Line,
    Mode, Sampling, Simulator, Vessel, VesselState, SAMPLED_STEP_MARGIN,
};

const PAPER_CURRENT: Vector2<f64> = Vector2::new(common::CURRENT[0], common::CURRENT[1]);

fn holds(controller: &Controller<f64>, current: Vector2<f64>, name: &str) -> bool {
    let report = check_conditions(controller, current).unwrap();
    report.get(name).unwrap_or_else(|| panic!("no condition {name}")).holds
}

fn simulator(controller: Controller<f64>, current: Vector2<f64>, dt_s: f64) -> Simulator<f64> {
    Simulator::new(Vessel::lauv().unwrap(), controller, current, common::paper_initial(), dt_s, Sampling::Hold, 0.0).unwrap()
}

/// The along-line ground velocity of h over the last `window_s` of a `duration_s` run (line
/// along NED x, so the hand position's x).
fn along_ground_velocity(controller: Controller<f64>, current: Vector2<f64>, duration_s: f64, window_s: f64) -> f64 {
    let mut sim = simulator(controller, current, 0.02);
    let n = sim.steps_for(duration_s).unwrap();
    let mut first: Option<(f64, f64)> = None;
    sim.run(n, |s| {
        if first.is_none() && s.t_s >= duration_s - window_s {
            first = Some((s.t_s, s.output.hand_position_m.x));
        }
    })
    .unwrap();
    let (t0, x0) = first.unwrap();
    let s = sim.sample();
    (s.output.hand_position_m.x - x0) / (s.t_s - t0)
}

#[test]
fn path_following_forward_condition_is_u_d_plus_v_x_and_matches_the_run() {
    // eq. (34a) regulates the water-relative along-line velocity of h to u_d, so over ground h
    // moves at u_d + V_x: backwards at -0.5 m/s in (-1, 0.1), forwards at 1.1 m/s in (0.6, 0.1).
    let c = common::paper_controller::<f64>(0.5, Mode::PathFollowing);
    for (current, expected) in [(Vector2::new(-1.0, 0.1), -0.5), (Vector2::new(0.6, 0.1), 1.1)] {
        let forward = holds(&c, current, "assumption7_path_following");
        let v = along_ground_velocity(c.clone(), current, 400.0, 100.0);
        assert!((v - expected).abs() < 0.02, "current {current:?}: along-track ground velocity {v}, expected {expected}");
        assert_eq!(forward, v > 0.0, "current {current:?}: condition says forward = {forward}, run moves at {v} m/s");
        // The tracking form u_d > V_x would have said the opposite in both currents.
        assert_ne!(0.5 > current.x, v > 0.0);
    }
    let report = check_conditions(&c, Vector2::new(-1.0, 0.1)).unwrap();
    assert!(report.get("assumption7_tracking").is_none());
    assert_eq!(report.failures().map(|c| c.name).collect::<Vec<_>>(), ["assumption7_path_following"]);
}

#[test]
fn tracking_forward_condition_fails_when_the_current_outruns_the_reference_and_the_vessel_heads_backwards() {
    // u_d = 0.5 < V_x = 0.8: h must move at 0.5 over ground, i.e. at -0.3 m/s through the
    // water, so the crab angle atan2(-V_y, u_d - V_x) points backwards along the line.
    let c = common::paper_controller::<f64>(0.5, Mode::Tracking);
    let current = Vector2::new(0.8, 0.1);
    let report = check_conditions(&c, current).unwrap();
    assert!(!report.get("assumption7_tracking").unwrap().holds);
    assert!(report.get("assumption7_path_following").is_none());
    let mut sim = simulator(c, current, 0.02);
    let n = sim.steps_for(600.0).unwrap();
    match sim.run(n, |_| {}) {
        Err(e) => println!("run did not finish: {e}"), // no convergence: the verdict is right too
        Ok(()) => {
            let s = sim.sample();
            let off_line = wrap_pi(s.state.heading_rad).abs(); // line course 0
            assert!(
                off_line > std::f64::consts::FRAC_PI_2,
                "the settled heading {} deg points forward along the line",
                s.state.heading_rad.to_degrees()
            );
        }
    }
    // In the same current u_d = 1 > V_x is fine, and the run heads forward.
    let c = common::paper_controller::<f64>(1.0, Mode::Tracking);
    assert!(holds(&c, current, "assumption7_tracking"));
    let mut sim = simulator(c, current, 0.02);
    sim.run(sim.steps_for(600.0).unwrap(), |_| {}).unwrap();
    assert!(wrap_pi(sim.sample().state.heading_rad).abs() < std::f64::consts::FRAC_PI_2);
}

/// One step of the sampled outer loop of one axis, written out as the controller and the
/// hold simulator do it: the law, mu held, then the trapezoid rule on the position error.
fn literal_step(kv: f64, kp: f64, ki: f64, h: f64, x: [f64; 3]) -> [f64; 3] {
    let [w, e, s] = x;
    let mu = -kv * w - kp * e - ki * s;
    let w1 = w + h * mu;
    let e1 = e + h * w + h * h / 2.0 * mu;
    let s1 = s + h / 2.0 * (e + e1);
    [w1, e1, s1]
}

fn literal_radius(kv: f64, kp: f64, ki: f64, h: f64) -> f64 {
    let mut a = Matrix3::zeros();
    for j in 0..3 {
        let mut x = [0.0; 3];
        x[j] = 1.0;
        let y = literal_step(kv, kp, ki, h, x);
        for i in 0..3 {
            a[(i, j)] = y[i];
        }
    }
    a.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
}

#[test]
fn sampled_radii_match_the_eigenvalues_of_the_literal_recursion() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let line = Line::along_x(0.5).unwrap();
    for &(kp, kv, ki) in &[(0.5, 10.0, 0.007), (1.0, 2.0, 0.3), (4.0, 3.0, 2.0), (0.2, 0.5, 0.05)] {
        let gains = Gains { kp: Vector2::new(kp, 2.0 * kp), kv: Vector2::new(kv, 1.5 * kv), ki: Vector2::new(ki, ki) };
        for mode in [Mode::Tracking, Mode::PathFollowing] {
            let c = Controller::new(&vessel, line, 1.0, gains, mode).unwrap();
            for &h in &[1e-3, 0.01, 0.05, 0.1, 0.15, 0.2, 0.3, 0.6, 1.0] {
                let r = sampled_spectral_radii(&c, h).unwrap();
                let along = match mode {
                    Mode::Tracking => literal_radius(kv, kp, ki, h),
                    Mode::PathFollowing => (1.0 - h * kv).abs(),
                    _ => unreachable!(),
                };
                let across = literal_radius(1.5 * kv, 2.0 * kp, ki, h);
                assert!((r.x - along).abs() < 1e-9 * along.max(1.0), "{mode:?} gains {kp},{kv},{ki} h {h}: {} vs {along}", r.x);
                assert!((r.y - across).abs() < 1e-9 * across.max(1.0), "{mode:?} gains {kp},{kv},{ki} h {h}: {} vs {across}", r.y);
            }
        }
    }
}

#[test]
fn the_sampled_step_limit_is_where_the_condition_changes_and_the_margin_times_the_linear_limit() {
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let c = common::paper_controller::<f64>(0.5, mode);
        let dt_max = largest_stable_dt_s(&c).unwrap();
        let ok = |dt: f64| check_conditions_sampled(&c, PAPER_CURRENT, dt).unwrap().ok();
        assert!(ok(dt_max * (1.0 - 1e-5)) && !ok(dt_max * (1.0 + 1e-5)), "{mode:?}: dt_max {dt_max}");
        // Without the margin the linear loop's limit: the spectral radius crosses 1 there.
        let linear = dt_max * (1.0 + SAMPLED_STEP_MARGIN);
        let radius = |dt: f64| {
            let r = sampled_spectral_radii(&c, dt).unwrap();
            r.x.max(r.y)
        };
        assert!(radius(linear * (1.0 - 1e-4)) < 1.0 && radius(linear * (1.0 + 1e-4)) > 1.0, "{mode:?}: {linear}");
        assert!((linear - 0.2).abs() < 1e-3, "{mode:?}: the fast pole reaches -1 near dt = 2/kv, got {linear}");
        // The steps that hold are one interval (0, dt_max), as the bisection assumes.
        for i in 1..=400 {
            let dt = dt_max * i as f64 / 401.0;
            assert!(ok(dt), "{mode:?}: fails at dt = {dt} below dt_max = {dt_max}");
        }
        let report = check_conditions_sampled(&c, PAPER_CURRENT, 0.1).unwrap();
        assert_eq!(report.largest_stable_dt_s, Some(dt_max));
        assert_eq!(check_conditions(&c, PAPER_CURRENT).unwrap().largest_stable_dt_s, None);
    }
}

fn hold_run_converges(u_d: f64, mode: Mode, dt_s: f64) -> Result<bool, String> {
    let c = common::paper_controller::<f64>(u_d, mode);
    let predicted = check_conditions(&c, PAPER_CURRENT).unwrap().steady_state.heading_rad;
    let mut sim = Simulator::new(Vessel::lauv().unwrap(), c, PAPER_CURRENT, common::paper_initial(), dt_s, Sampling::Hold, 0.0)
        .unwrap();
    let duration = 600.0;
    let mut monitor = ConvergenceMonitor::new(ConvergenceCriterion::default(), mode, predicted, 0.0, duration).unwrap();
    sim.run(sim.steps_for(duration).unwrap(), |s| {
        monitor.observe(s.t_s, s.output.error_m, s.state.heading_rad, s.state.velocity.z)
    })
    .map_err(|e| e.to_string())?;
    Ok(monitor.verdict().converged)
}

#[test]
fn the_sampled_conditions_hold_at_0_15_s_where_runs_converge_and_fail_at_0_2_s_where_they_diverge() {
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        for u_d in [0.5, 1.0] {
            let c = common::paper_controller::<f64>(u_d, mode);
            let at = |dt: f64| check_conditions_sampled(&c, PAPER_CURRENT, dt).unwrap();
            let good = at(0.15);
            assert!(good.get("sampled_x").unwrap().holds && good.get("sampled_y").unwrap().holds, "{mode:?} {u_d}");
            assert_eq!(hold_run_converges(u_d, mode, 0.15), Ok(true), "{mode:?} u_d {u_d} at dt 0.15");
            let bad = at(0.2);
            let failed: Vec<_> = bad.failures().map(|c| c.name).filter(|n| n.starts_with("sampled")).collect();
            assert_eq!(failed, ["sampled_x", "sampled_y"], "{mode:?} {u_d}");
            let run = hold_run_converges(u_d, mode, 0.2);
            assert!(run.as_ref().is_err_and(|e| e.contains("diverged")), "{mode:?} u_d {u_d} at dt 0.2: {run:?}");
        }
    }
    // At u_d = 0.5 in tracking every condition holds at 0.15 s, continuous and sampled.
    let c = common::paper_controller::<f64>(0.5, Mode::Tracking);
    assert!(check_conditions_sampled(&c, PAPER_CURRENT, 0.15).unwrap().ok());
    assert!(check_conditions(&c, PAPER_CURRENT).unwrap().ok());
}

#[test]
fn the_steps_between_the_condition_and_the_linear_limit_are_where_the_nonlinear_loop_starts_to_fail() {
    // The margin is there because the nonlinear hold loop diverges below the linear limit:
    // tracking at u_d = 1 from the paper's start diverges at 0.18 s (0.9 of the limit) and
    // converges at 0.17 s; the condition refuses both (it accepts below 0.16 s).
    let c = common::paper_controller::<f64>(1.0, Mode::Tracking);
    let dt_max = largest_stable_dt_s(&c).unwrap();
    assert!((0.15..0.17).contains(&dt_max), "{dt_max}");
    assert!(hold_run_converges(1.0, Mode::Tracking, 0.18).is_err());
    assert!(sampled_spectral_radii(&c, 0.18).unwrap().max() < 1.0, "the linear loop is stable at 0.18 s");
}

#[test]
fn eq13_max_speed_is_where_13_changes_in_both_modes() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let k = *vessel.coefficients();
    let bound = k.y2 / k.y1;
    assert!((bound - 0.82).abs() < 5e-3, "{bound}");
    let controller = |u_d: f64, mode| {
        Controller::new(&vessel, Line::along_x(u_d).unwrap(), 1.0, Gains::uniform(0.5, 10.0, 0.007), mode).unwrap()
    };
    for (mode, name) in [(Mode::Tracking, "eq13_speed"), (Mode::PathFollowing, "eq35_speed")] {
        for current in [PAPER_CURRENT, Vector2::new(0.3, -0.4), Vector2::new(-0.2, 0.0), Vector2::new(0.0, 0.7)] {
            let report = check_conditions(&controller(1.0, mode), current).unwrap();
            assert_eq!(report.eq13_max_cross_current_m_s(), Some(bound));
            let top = report.eq13_max_speed_m_s.unwrap_or_else(|| panic!("{mode:?} {current:?}"));
            // Derived again: U_d(u_d) = bound at the top.
            let along = match mode {
                Mode::Tracking => top - current.x,
                Mode::PathFollowing => top,
                _ => unreachable!(),
            };
            assert!(((along * along + current.y * current.y).sqrt() - bound).abs() < 1e-12);
            let just = |u: f64| holds(&controller(u, mode), current, name);
            assert!(just(top * (1.0 - 1e-6)), "{mode:?} {current:?}: (13) fails just below {top}");
            assert!(!just(top * (1.0 + 1e-6)), "{mode:?} {current:?}: (13) holds just above {top}");
            // The report's value does not depend on the u_d it was made at.
            assert_eq!(check_conditions(&controller(0.3, mode), current).unwrap().eq13_max_speed_m_s, Some(top));
        }
    }
    // The paper's case: U_d = 1.062 m/s breaks (13); the largest speed is
    // V_x + sqrt((Y2/Y1)^2 - V_y^2).
    let report = check_conditions(&common::paper_controller::<f64>(1.0, Mode::Tracking), PAPER_CURRENT).unwrap();
    let eq13 = report.get("eq13_speed").unwrap();
    assert!(!eq13.holds && (eq13.value - 1.062).abs() < 1e-3);
    let expected = -0.05 + (bound * bound - 0.16f64 * 0.16).sqrt();
    assert!((report.eq13_max_speed_m_s.unwrap() - expected).abs() < 1e-12 && expected < 1.0);
}

#[test]
fn eq13_max_speed_is_none_when_no_speed_satisfies_13() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let k = *vessel.coefficients();
    let bound = k.y2 / k.y1;
    let speeds: Vec<f64> = (1..=400).map(|i| i as f64 * 0.01).collect();
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let name = if mode == Mode::Tracking { "eq13_speed" } else { "eq35_speed" };
        let some_speed_holds = |current: Vector2<f64>| {
            speeds.iter().any(|&u| {
                let c = Controller::new(&vessel, Line::along_x(u).unwrap(), 1.0, Gains::uniform(0.5, 10.0, 0.007), mode).unwrap();
                holds(&c, current, name)
            })
        };
        let c = common::paper_controller::<f64>(1.0, mode);
        // Across the line: just below Y2/Y1 some speed holds, just above none.
        let below = Vector2::new(0.0, bound * 0.99);
        let above = Vector2::new(0.0, bound * 1.001);
        assert!(check_conditions(&c, below).unwrap().eq13_max_speed_m_s.is_some() && some_speed_holds(below));
        assert!(check_conditions(&c, above).unwrap().eq13_max_speed_m_s.is_none() && !some_speed_holds(above));
    }
    // Tracking against a current so strong that even u_d -> 0 is too fast through the water.
    let against = Vector2::new(-1.0, 0.0);
    let c = common::paper_controller::<f64>(1.0, Mode::Tracking);
    assert_eq!(check_conditions(&c, against).unwrap().eq13_max_speed_m_s, None);
    assert!(speeds.iter().all(|&u| !holds(&common::paper_controller(u, Mode::Tracking), against, "eq13_speed")));
}

#[test]
fn the_report_is_a_slice_of_12_continuous_or_14_sampled_conditions() {
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let c = common::paper_controller::<f32>(0.5, mode);
        let current = Vector2::new(-0.05f32, 0.16);
        let continuous = check_conditions(&c, current).unwrap();
        let sampled = check_conditions_sampled(&c, current, 0.1).unwrap();
        assert_eq!(continuous.conditions().len(), 12);
        assert_eq!(sampled.conditions().len(), 14);
        // Room for the whole loop's and the pre-flight's conditions too.
        assert!(handpos_core::ConditionReport::<f32>::CAPACITY >= 14 + 1 + 2);
        assert_eq!(&sampled.conditions()[..12], continuous.conditions());
        let names: Vec<_> = sampled.conditions()[12..].iter().map(|c| c.name).collect();
        assert_eq!(names, ["sampled_x", "sampled_y"]);
        assert!(sampled.conditions()[12..].iter().all(|c| c.relation == handpos_core::Relation::Less && c.bound == 1.0));
        assert!(sampled.ok() && continuous.ok());
        // f32: the step limit agrees with f64.
        let dt32 = largest_stable_dt_s(&c).unwrap() as f64;
        let dt64 = largest_stable_dt_s(&common::paper_controller::<f64>(0.5, mode)).unwrap();
        assert!((dt32 - dt64).abs() < 1e-4, "{dt32} vs {dt64}");
    }
    assert!(check_conditions_sampled(&common::paper_controller::<f64>(0.5, Mode::Tracking), PAPER_CURRENT, 0.0).is_err());
    assert!(sampled_spectral_radii(&common::paper_controller::<f64>(0.5, Mode::Tracking), f64::NAN).is_err());
}

#[test]
fn a_loop_that_is_not_hurwitz_has_no_stable_step() {
    // kv kp = 0.1 < kI = 0.2: unstable in continuous time, so for every small step too.
    let vessel = Vessel::<f64>::lauv().unwrap();
    let c = Controller::new(&vessel, Line::along_x(0.5).unwrap(), 1.0, Gains::uniform(0.1, 1.0, 0.2), Mode::Tracking).unwrap();
    assert_eq!(largest_stable_dt_s(&c), None);
    let r = check_conditions_sampled(&c, Vector2::zeros(), 0.01).unwrap();
    assert!(!r.get("sampled_x").unwrap().holds && r.get("sampled_x").unwrap().value > 1.0);
    let _ = VesselState::<f64> { position_m: Vector2::zeros(), heading_rad: 0.0, velocity: Vector3::zeros() };
}
