//! The turn and curvature conditions (`handpos_core::check_turns`, issue 20) against
//! simulations of the vessel's own equations (`Vessel::derivative`, the matrices of eq. 1, not
//! the coefficients of eq. 3 the conditions are written in) and against plane geometry:
//! - the steady turn with the rudder held, by RK4 until the yaw rate settles;
//! - the circle the hand position runs on, flown closed loop by the paper's controller;
//! - a rounded lauv-survey lawnmower at 1 m/s with the LAUV's limits, a circle, ideal
//!   actuators, and the path-following tube.

use handpos_core::nalgebra::{Vector2, Vector6};
use handpos_core::rk4::rk4_step;
use handpos_core::{
    check_turns, min_turn_radius_m, steady_turn, turn_condition_count, Circle, Controller, CurveTracker, Error, Gains, Line, Mode,
    OwnedPath, Path, PathReference, PathSpec, PieceKind, TurnCheck, TurnCondition, Vessel, VesselState, TURN_RUDDER_MARGIN,
};

/// data/vessels/lauv.toml [limits]: 25 deg.
const RUDDER_LIMIT_RAD: f64 = 0.4363;
const HAND_DISTANCE_M: f64 = 1.0;

/// The steady turn of the plant at surge `speed` with the rudder held at `rudder`, simulated:
/// RK4 of `Vessel::derivative` from a straight run, with the thrust holding the surge at
/// `speed` (the surge row's own balance `b11 T = d11 u - (m22 v + m23 r) r` plus a
/// proportional term), until the yaw rate no longer changes. Returns `(u, v, r)` at the pivot.
fn simulated_turn(vessel: &Vessel<f64>, speed: f64, rudder: f64) -> (f64, f64, f64) {
    let (m, d, b) = (vessel.mass(), vessel.damping(), vessel.actuation());
    let dt = 0.01;
    let mut y = Vector6::new(0.0, 0.0, 0.0, speed, 0.0, 0.0);
    let mut last_r = f64::NAN;
    for step in 0..200_000 {
        let (u, v, r) = (y[3], y[4], y[5]);
        let thrust = (d[(0, 0)] * u - (m[(1, 1)] * v + m[(1, 2)] * r) * r + 5.0 * m[(0, 0)] * (speed - u)) / b[(0, 0)];
        let f = Vector2::new(thrust, rudder);
        y = rk4_step(|_, s| vessel.derivative(s, &f, &Vector2::zeros()), step as f64 * dt, &y, dt);
        if step > 1000 && (y[5] - last_r).abs() < 1e-14 * (1.0 + y[5].abs()) {
            return (y[3], y[4], y[5]);
        }
        last_r = y[5];
    }
    panic!("the turn at {speed} m/s, rudder {rudder} rad, did not settle");
}

fn survey_points() -> Vec<Vector2<f64>> {
    // python/handpos/scenarios/lauv-survey.toml
    [
        [0.0, 0.0], [200.0, 0.0], [200.0, 40.0], [0.0, 40.0], [0.0, 80.0], [200.0, 80.0],
        [200.0, 120.0], [0.0, 120.0], [0.0, 160.0], [200.0, 160.0], [200.0, 200.0], [0.0, 200.0],
    ]
    .iter()
    .map(|p| Vector2::new(p[0], p[1]))
    .collect()
}

/// data/vessels/lauv.toml [limits].
const THRUST: Option<[f64; 2]> = Some([0.0, 10.0]);

fn lauv_check(rudder: Option<[f64; 2]>, mode: Mode, start_m: Option<Vector2<f64>>) -> TurnCheck<f64> {
    TurnCheck { speed_m_s: 1.0, hand_distance_m: HAND_DISTANCE_M, rudder_rad: rudder, thrust_n: None, mode, start_m }
}

const LIMITS: Option<[f64; 2]> = Some([-RUDDER_LIMIT_RAD, RUDDER_LIMIT_RAD]);

fn turns(path: &OwnedPath<f64>, check: &TurnCheck<f64>) -> Vec<TurnCondition<f64>> {
    let vessel = Vessel::lauv().unwrap();
    let n = turn_condition_count(path, check);
    let mut out = vec![TurnCondition::default(); n];
    let written = check_turns(vessel.coefficients(), path, check, &mut out).unwrap();
    out.truncate(written);
    out
}

#[test]
fn the_steady_turn_is_the_simulated_one_with_the_rudder_held() {
    let vessel = Vessel::lauv().unwrap();
    let k = vessel.coefficients();
    for speed in [0.5, 1.0] {
        for rudder in [RUDDER_LIMIT_RAD, -RUDDER_LIMIT_RAD, 0.1] {
            let (u, v, r) = simulated_turn(&vessel, speed, rudder);
            assert!((u - speed).abs() < 1e-9, "surge {u} held at {speed}");
            let turn = steady_turn(k, speed, rudder);
            assert!((turn.yaw_rate_rad_s - r).abs() < 1e-9 * r.abs(), "{speed} m/s, {rudder} rad: r {} vs simulated {r}", turn.yaw_rate_rad_s);
            assert!((turn.sway_m_s - v).abs() < 1e-9 * (1.0 + v.abs()), "sway {} vs {v}", turn.sway_m_s);
            // The point that does not sway, and the pivot's circle, from the simulated velocities.
            assert!((turn.centre_abeam_m - (-v / r)).abs() < 1e-9, "x_c {} vs {}", turn.centre_abeam_m, -v / r);
            assert!((turn.pivot_radius_m - (u * u + v * v).sqrt() / r.abs()).abs() < 1e-9 * turn.pivot_radius_m);
        }
        // The smallest radius the check passes: the simulated turn at full rudder, 20 % held back.
        let (_, _, r_max) = simulated_turn(&vessel, speed, RUDDER_LIMIT_RAD);
        let expected = speed / ((1.0 - TURN_RUDDER_MARGIN) * r_max.abs());
        let bound = min_turn_radius_m(k, speed, RUDDER_LIMIT_RAD).unwrap();
        assert!((bound - expected).abs() < 1e-9 * expected, "{speed} m/s: {bound} m vs {expected} m");
    }
}

#[test]
fn the_hand_runs_on_the_circle_the_turn_condition_derives() {
    // The paper's controller tracks a circle of radius R = 3 m at 0.5 m/s in still water
    // (curve tracking, ideal actuators); at steady state the pivot point's surge, sway and
    // circle must be those of a rigid turn whose centre is abeam of x_c = -v/r:
    // u = u_d sqrt(1 - ((l - x_c)/R)^2), pivot radius sqrt(R^2 - (l - x_c)^2 + x_c^2).
    let vessel = Vessel::lauv().unwrap();
    let (radius, speed, l) = (3.0, 0.5, HAND_DISTANCE_M);
    let circle = Circle::new(Vector2::zeros(), radius, 0.0, true).unwrap();
    let reference = PathReference::new(circle, speed, 0.0, 0.0).unwrap();
    let line = Line::new(Vector2::zeros(), 0.0, speed).unwrap();
    let controller = Controller::new(&vessel, line, l, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
    let mut tracker = CurveTracker::new(controller).unwrap();
    let dt = 0.01;
    let mut y = Vector6::new(radius - l, -0.5, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0);
    let mut error = f64::NAN;
    let mut thrust_commanded = f64::NAN;
    for step in 0..100_000 {
        let t = step as f64 * dt;
        let out = tracker.update(t, &VesselState::from_vector(&y), &reference.reference_at(t)).unwrap();
        error = out.error_m.norm();
        thrust_commanded = out.f.x;
        y = rk4_step(|_, s| vessel.derivative(s, &out.f, &Vector2::zeros()), t, &y, dt);
    }
    assert!(error < 1e-4, "h on the circle: error {error} m");
    let (u, v, r) = (y[3], y[4], y[5]);
    assert!((r - speed / radius).abs() < 1e-4, "yaw rate {r} vs u_d / R");
    let x_c = -v / r;
    let derived_u = speed * (1.0 - ((l - x_c) / radius).powi(2)).sqrt();
    assert!((u - derived_u).abs() < 1e-4, "surge {u} vs derived {derived_u}");
    let pivot_radius = Vector2::new(y[0], y[1]).norm();
    let derived = (radius * radius - (l - x_c).powi(2) + x_c * x_c).sqrt();
    assert!((pivot_radius - derived).abs() < 1e-3, "pivot on {pivot_radius} m vs {derived} m");
    // And the check's x_c is this one (its surge found by its own iteration).
    let path = OwnedPath::new(PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: radius, start_angle_rad: 0.0, clockwise: true }).unwrap();
    let check = TurnCheck { speed_m_s: speed, hand_distance_m: l, rudder_rad: None, thrust_n: THRUST, mode: Mode::Tracking, start_m: None };
    let report = turns(&path, &check);
    let hand = report.iter().find(|t| t.condition.name == "turn_hand_distance").unwrap();
    // The thrust the closed loop commands on the turn is the condition's.
    let thrust = report.iter().find(|t| t.condition.name == "turn_thrust").unwrap();
    assert!((thrust.condition.value - thrust_commanded).abs() < 1e-4, "thrust {} vs commanded {thrust_commanded} N", thrust.condition.value);
    assert!(thrust.condition.holds);
    assert!((hand.condition.bound - (l - x_c).abs()).abs() < 1e-4, "bound {} vs |l - x_c| {}", hand.condition.bound, (l - x_c).abs());
    assert!(hand.condition.holds);
}

#[test]
fn a_rounded_lawnmower_passes_or_fails_its_corners_by_radius() {
    let vessel = Vessel::lauv().unwrap();
    // The bounds from simulations, not from the check: the yaw rate at full rudder at 1 m/s,
    // and the point abeam of the turn's centre.
    let (_, v, r_max) = simulated_turn(&vessel, 1.0, RUDDER_LIMIT_RAD);
    let yaw_bound_m = 1.0 / ((1.0 - TURN_RUDDER_MARGIN) * r_max.abs());
    let hand_bound_m = (HAND_DISTANCE_M - (-v / r_max)).abs();
    let points = survey_points();
    let check = lauv_check(LIMITS, Mode::Tracking, None);
    for (radius, yaw_ok, hand_ok) in [
        (0.6 * yaw_bound_m.min(hand_bound_m), false, false),
        (0.5 * (yaw_bound_m + hand_bound_m), yaw_bound_m < hand_bound_m, yaw_bound_m > hand_bound_m),
        (5.0, true, true),
        (15.0, true, true),
    ] {
        let path = OwnedPath::new(PathSpec::Rounded { points_m: &points, turn_radius_m: radius }).unwrap();
        let report = turns(&path, &check);
        assert_eq!(report.len(), 4 * path.piece_count());
        for t in report.iter().filter(|t| t.condition.name == "turn_yaw_rate" || t.condition.name == "turn_hand_distance") {
            assert!(t.condition.name.contains("turn"), "{}", t.condition.name);
            let corner = matches!(t.piece.kind, PieceKind::Corner { .. });
            let expected = !corner || if t.condition.name == "turn_yaw_rate" { yaw_ok } else { hand_ok };
            assert_eq!(t.condition.holds, expected, "radius {radius} m, piece {} {:?}: {:?}", t.piece_index, t.piece.kind, t.condition);
        }
    }
}

#[test]
fn a_circle_below_the_smallest_radius_fails_by_name_and_ideal_actuators_hold() {
    let vessel = Vessel::lauv().unwrap();
    let (_, _, r_max) = simulated_turn(&vessel, 1.0, -RUDDER_LIMIT_RAD);
    let yaw_bound_m = 1.0 / ((1.0 - TURN_RUDDER_MARGIN) * r_max.abs());
    for clockwise in [true, false] {
        let circle = |radius_m| OwnedPath::new(PathSpec::Circle { centre_m: Vector2::new(5.0, 5.0), radius_m, start_angle_rad: 0.3, clockwise }).unwrap();
        // Just either side of the bound (both below the hand-distance bound, where the check
        // takes the surge as u_d: the simulated turn's).
        for (factor, holds) in [(0.98, false), (1.02, true)] {
            let report = turns(&circle(factor * yaw_bound_m), &lauv_check(LIMITS, Mode::Tracking, None));
            let yaw = report.iter().find(|t| t.condition.name == "turn_yaw_rate").unwrap();
            assert_eq!(yaw.condition.holds, holds, "{factor} x the bound: {yaw:?}");
        }
        let small = circle(0.8 * yaw_bound_m);
        let report = turns(&small, &lauv_check(LIMITS, Mode::Tracking, None));
        let failed: Vec<&str> = report.iter().filter(|t| !t.condition.holds).map(|t| t.condition.name).collect();
        assert!(failed.contains(&"turn_yaw_rate"), "{failed:?}");
        // With ideal actuators the yaw rate holds on the same circle (the hand distance is
        // geometry, and still fails there).
        let ideal = turns(&small, &lauv_check(None, Mode::Tracking, None));
        let yaw = ideal.iter().find(|t| t.condition.name == "turn_yaw_rate").unwrap();
        assert!(yaw.condition.holds && yaw.condition.bound.is_infinite(), "{yaw:?}");
        assert!(yaw.condition.description.contains("ideal actuators"));
        // A wide circle holds everything, limited or not.
        for rudder in [LIMITS, None] {
            assert!(turns(&circle(20.0), &lauv_check(rudder, Mode::Tracking, None)).iter().all(|t| t.condition.holds));
        }
    }
}

#[test]
fn a_one_sided_rudder_cannot_turn_the_other_way() {
    // r per unit rudder is negative at 1 m/s (the fins are aft): a starboard turn needs the
    // rudder's negative side. With only [0, 0.4363] a clockwise circle fails, a
    // counter-clockwise one holds.
    let circle = |clockwise| OwnedPath::new(PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: 20.0, start_angle_rad: 0.0, clockwise }).unwrap();
    let one_sided = lauv_check(Some([0.0, RUDDER_LIMIT_RAD]), Mode::Tracking, None);
    let holds = |path: &OwnedPath<f64>| turns(path, &one_sided).iter().find(|t| t.condition.name == "turn_yaw_rate").unwrap().condition.holds;
    assert!(!holds(&circle(true)));
    assert!(holds(&circle(false)));
}

#[test]
fn path_following_starts_inside_the_tube_or_fails_by_name() {
    // A circle of radius 10 m about (0, 0): a start at distance d from the centre is
    // |d - 10| m from the circle; inside the tube only within 10 m of it.
    let path = OwnedPath::new(PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: 10.0, start_angle_rad: 0.0, clockwise: true }).unwrap();
    for (start, expected_e, inside) in [
        (Vector2::new(3.0, 4.0), 5.0, true),    // 5 m inside the circle
        (Vector2::new(12.0, 9.0), 5.0, true),   // 15 m from the centre
        (Vector2::new(15.0, 20.0), 15.0, false), // 25 m from the centre
    ] {
        let report = turns(&path, &lauv_check(None, Mode::PathFollowing, Some(start)));
        let tube = report.iter().find(|t| t.condition.name == "curvature_tube").unwrap();
        assert!((tube.condition.value - expected_e).abs() < 1e-9, "{start:?}: |e0| {}", tube.condition.value);
        assert!((tube.condition.bound - 10.0).abs() < 1e-12);
        assert_eq!(tube.condition.holds, inside, "{start:?}");
    }
    // Tracking has no projection, hence no tube.
    let report = turns(&path, &lauv_check(None, Mode::Tracking, Some(Vector2::new(15.0, 20.0))));
    assert!(report.iter().all(|t| t.condition.name != "curvature_tube"));
    // On the lawnmower the start projects on the piece it is nearest: 5 m beside the first leg.
    let points = survey_points();
    let rounded = OwnedPath::new(PathSpec::Rounded { points_m: &points, turn_radius_m: 10.0 }).unwrap();
    let report = turns(&rounded, &lauv_check(LIMITS, Mode::PathFollowing, Some(Vector2::new(100.0, -5.0))));
    let tube = report.last().unwrap();
    assert_eq!((tube.condition.name, tube.piece_index, tube.condition.holds), ("curvature_tube", 0, true));
    assert!((tube.condition.value - 5.0).abs() < 1e-9);
}

#[test]
fn bad_inputs_are_errors_naming_the_value() {
    let vessel = Vessel::lauv().unwrap();
    let k = vessel.coefficients();
    let path = OwnedPath::new(PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: 10.0, start_angle_rad: 0.0, clockwise: true }).unwrap();
    let good = lauv_check(LIMITS, Mode::Tracking, None);
    let mut out = turns(&path, &good);
    let name = |r: Result<usize, Error>| match r {
        Err(Error::InvalidParameter { name, .. } | Error::NonFinite { what: name, .. }) => name,
        other => panic!("expected a refusal, got {other:?}"),
    };
    assert!(name(check_turns(k, &path, &TurnCheck { speed_m_s: 0.0, ..good }, &mut out)).contains("speed"));
    assert!(name(check_turns(k, &path, &TurnCheck { hand_distance_m: -1.0, ..good }, &mut out)).contains("hand distance"));
    assert!(name(check_turns(k, &path, &TurnCheck { rudder_rad: Some([0.4, -0.4]), ..good }, &mut out)).contains("rudder"));
    assert!(name(check_turns(k, &path, &TurnCheck { rudder_rad: Some([f64::NAN, 0.4]), ..good }, &mut out)).contains("rudder"));
    assert!(name(check_turns(k, &path, &good, &mut out[..1])).contains("output length"));
    assert!(min_turn_radius_m(k, 1.0, -0.1).is_err());
    assert!(min_turn_radius_m(k, f64::NAN, 0.1).is_err());
}

/// The closed loop flown from the steady turn on a circle of `radius` at 1 m/s in `current`,
/// the inputs clamped to the LAUV's limits; returns the largest error over the last 100 s of
/// 600 s.
fn clamped_circle_error(radius: f64, current: Vector2<f64>) -> f64 {
    let vessel = Vessel::lauv().unwrap();
    let k = vessel.coefficients();
    let (speed, l) = (1.0_f64, HAND_DISTANCE_M);
    let circle = Circle::new(Vector2::zeros(), radius, 0.0, true).unwrap();
    let reference = PathReference::new(circle, speed, 0.0, 0.0).unwrap();
    let line = Line::new(Vector2::zeros(), 0.0, speed).unwrap();
    let controller = Controller::new(&vessel, line, l, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
    let mut tracker = CurveTracker::new(controller).unwrap();
    // The steady turn (the start only): h at the reference, heading east less the angle
    // beta = asin((l - x_c) / R) of h's velocity in the body, u = u_d cos beta, v = -x_c r.
    let mut u = speed;
    let mut x_c = 0.0;
    for _ in 0..50 {
        x_c = k.x_of(u) / k.y_of(u);
        u = speed * (1.0 - ((l - x_c) / radius).powi(2)).sqrt();
    }
    let beta = ((l - x_c) / radius).asin();
    let psi = std::f64::consts::FRAC_PI_2 - beta;
    let r = speed / radius;
    let pivot = Vector2::new(radius, 0.0) - Vector2::new(psi.cos(), psi.sin()) * l;
    let mut y = Vector6::new(pivot.x, pivot.y, psi, u, -x_c * r, r);
    let dt = 0.01;
    let mut worst = 0.0_f64;
    for step in 0..60_000 {
        let t = step as f64 * dt;
        let out = tracker.update(t, &VesselState::from_vector(&y), &reference.reference_at(t)).unwrap();
        if step >= 50_000 {
            worst = worst.max(out.error_m.norm());
        }
        let f = Vector2::new(out.f.x.clamp(0.0, 10.0), out.f.y.clamp(-RUDDER_LIMIT_RAD, RUDDER_LIMIT_RAD));
        y = rk4_step(|_, s| vessel.derivative(s, &f, &current), t, &y, dt);
    }
    worst
}

#[test]
fn the_thrust_limits_the_lauv_s_tight_turns_as_turn_thrust_says() {
    // At 1 m/s a 1.2 m circle needs a rudder inside 80 % of its range and R > |l - x_c|, but
    // 12.8 N of thrust against the LAUV's 10 N: flown from its exact steady turn with the
    // inputs clamped, the loop leaves the circle; a 2 m circle (6.2 N) stays on it. In the
    // paper's current a 1.5 m circle (9.1 N, inside the 10 N but not the 8 N the margin
    // leaves) is left too: what the margin is for.
    let mut check = lauv_check(LIMITS, Mode::Tracking, None);
    check.thrust_n = THRUST;
    let still = Vector2::zeros();
    let paper = Vector2::new(-0.05, 0.16);
    for (radius, current, flies) in [(1.2, still, false), (2.0, still, true), (1.5, paper, false), (2.0, paper, true)] {
        let worst = clamped_circle_error(radius, current);
        // (Flown: on the circle to 1e-3 m; left: metres off, the thrust at its limit.)
        assert_eq!(worst < 1e-3, flies, "radius {radius} m, current {current:?}: worst error {worst} m over the last 100 s");
        assert!(flies || worst > 0.5, "radius {radius} m: {worst} m");
        let path = OwnedPath::new(PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: radius, start_angle_rad: 0.0, clockwise: true }).unwrap();
        let report = turns(&path, &check);
        let by_name = |name| report.iter().find(|t| t.condition.name == name).unwrap().condition.holds;
        assert!(by_name("turn_yaw_rate") && by_name("turn_hand_distance"), "radius {radius}: {report:?}");
        assert_eq!(by_name("turn_thrust"), flies, "radius {radius}: {report:?}");
    }
    // Without thrust limits it holds.
    let path = OwnedPath::new(PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: 1.2, start_angle_rad: 0.0, clockwise: true }).unwrap();
    check.thrust_n = None;
    assert!(turns(&path, &check).iter().find(|t| t.condition.name == "turn_thrust").unwrap().condition.holds);
}

#[test]
fn the_heading_left_free_on_a_turn_moves_as_turn_zero_dynamics_predicts() {
    // h held exactly on a 1.2 m circle at 1 m/s (still water, no input limits) with the heading
    // turned by delta from its steady value, the velocities chosen so that h's velocity is the
    // reference's: e = e' = 0, so the outer loop stays at rest (eq. 9 is exact) and only the
    // heading moves, as l beta'' = A beta' + g' beta with the eigenvalues sigma +- i omega:
    // delta (cos wt - sigma/omega sin wt) e^(sigma t).
    let vessel = Vessel::lauv().unwrap();
    let k = vessel.coefficients();
    let (radius, speed, l, delta) = (1.2_f64, 1.0_f64, HAND_DISTANCE_M, 1e-4_f64);
    let circle = Circle::new(Vector2::zeros(), radius, 0.0, true).unwrap();
    let reference = PathReference::new(circle, speed, 0.0, 0.0).unwrap();
    let line = Line::new(Vector2::zeros(), 0.0, speed).unwrap();
    let controller = Controller::new(&vessel, line, l, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
    let mut tracker = CurveTracker::new(controller).unwrap();
    let mut u = speed;
    let mut x_c = 0.0;
    for _ in 0..50 {
        x_c = k.x_of(u) / k.y_of(u);
        u = speed * (1.0 - ((l - x_c) / radius).powi(2)).sqrt();
    }
    let beta = ((l - x_c) / radius).asin() + delta;
    let psi = std::f64::consts::FRAC_PI_2 - beta;
    let r = speed / radius;
    let pivot = Vector2::new(radius, 0.0) - Vector2::new(psi.cos(), psi.sin()) * l;
    let mut y = Vector6::new(pivot.x, pivot.y, psi, speed * beta.cos(), speed * beta.sin() - l * r, r);
    // The condition's eigenvalues (sigma from its value; omega from the same A and g', derived
    // here again from the simulated steady turn's x_c).
    let a = l * k.y_of(u) - k.x_of(u) - u;
    let g = speed * (speed / radius.powi(2) * (l - x_c) * (k.x1 - k.y1 * x_c) + k.y_of(u) * (u / speed));
    let disc = a * a + 4.0 * l * g;
    assert!(disc < 0.0, "oscillatory: {disc}");
    let (sigma, omega) = (a / (2.0 * l), (-disc).sqrt() / (2.0 * l));
    let path = OwnedPath::new(PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: radius, start_angle_rad: 0.0, clockwise: true }).unwrap();
    let report = turns(&path, &lauv_check(None, Mode::Tracking, None));
    let zero = report.iter().find(|t| t.condition.name == "turn_zero_dynamics").unwrap();
    assert!(zero.condition.holds && (zero.condition.value - sigma).abs() < 1e-9, "{zero:?} vs sigma {sigma}");
    let dt = 0.001;
    let steady_beta = beta - delta;
    let mut worst = 0.0_f64;
    for step in 0..=5000 {
        let t = step as f64 * dt;
        let out = tracker.update(t, &VesselState::from_vector(&y), &reference.reference_at(t)).unwrap();
        if step % 500 == 0 {
            let moved = reference.reference_at(t).point.course_rad - y[2] - steady_beta;
            let predicted = delta * (sigma * t).exp() * ((omega * t).cos() - sigma / omega * (omega * t).sin());
            worst = worst.max((moved - predicted).abs());
        }
        y = rk4_step(|_, s| vessel.derivative(s, &out.f, &Vector2::zeros()), t, &y, dt);
    }
    // Linear in delta: the rest is of order delta^2 (1e-8).
    assert!(worst < 2e-3 * delta, "largest difference from the prediction {worst} rad (delta {delta})");
}

#[test]
fn the_smallest_turn_radius_is_where_the_binding_limit_is_reached() {
    // The LAUV at 1 m/s, l = 1 m, with its limits: the thrust binds (the rudder alone would
    // allow 0.48 m). At the radius returned, the thrust that balances the surge row of
    // Vessel::derivative on the steady turn is the 8 N the margin leaves of 10 N; it lies
    // between the circles the clamped closed loop leaves (1.5 m in the paper's current) and
    // keeps (2 m).
    let vessel = Vessel::lauv().unwrap();
    let k = vessel.coefficients();
    let mut check = lauv_check(LIMITS, Mode::Tracking, None);
    check.thrust_n = THRUST;
    let radius = handpos_core::smallest_turn_radius_m(k, &check).unwrap().unwrap();
    assert!(radius > 1.5 && radius < 2.0, "{radius} m");
    let (speed, l) = (1.0_f64, HAND_DISTANCE_M);
    let mut u = speed;
    let mut x_c = 0.0;
    for _ in 0..50 {
        x_c = k.x_of(u) / k.y_of(u);
        u = speed * (1.0 - ((l - x_c) / radius).powi(2)).sqrt();
    }
    let r = speed / radius;
    let y = Vector6::new(0.0, 0.0, 0.0, u, -x_c * r, r);
    let coast = vessel.derivative(&y, &Vector2::new(0.0, 0.0), &Vector2::zeros())[3];
    let per_newton = vessel.derivative(&y, &Vector2::new(1.0, 0.0), &Vector2::zeros())[3] - coast;
    let thrust = -coast / per_newton;
    assert!((thrust - 8.0).abs() < 1e-6, "thrust at the smallest radius {thrust} N");
    // Ideal actuators: the geometry binds (no forward steady turn of h below about
    // |l - x_c| = 0.69-0.74 m, x_c between its values at u = u_d and u -> 0); check_turns on
    // circles just either side agrees.
    check.rudder_rad = None;
    check.thrust_n = None;
    let ideal = handpos_core::smallest_turn_radius_m(k, &check).unwrap().unwrap();
    assert!(ideal > 0.68 && ideal < 0.75, "{ideal} m");
    for (factor, all_hold) in [(0.99, false), (1.01, true)] {
        let path = OwnedPath::new(PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: factor * ideal, start_angle_rad: 0.0, clockwise: false }).unwrap();
        let report = turns(&path, &check);
        assert_eq!(report.iter().all(|t| t.condition.holds), all_hold, "{factor} x {ideal} m: {report:?}");
        assert!(all_hold || !report.iter().find(|t| t.condition.name == "turn_hand_distance").unwrap().condition.holds || !report[3].condition.holds);
    }
    // Bad values are refused as check_turns refuses them.
    assert!(handpos_core::smallest_turn_radius_m(k, &TurnCheck { speed_m_s: -1.0, ..check }).is_err());
}

#[test]
fn in_f32_the_conditions_are_those_of_f64() {
    let path64 = OwnedPath::new(PathSpec::Rounded { points_m: &survey_points(), turn_radius_m: 1.2 }).unwrap();
    let points32: Vec<Vector2<f32>> = survey_points().iter().map(|p| p.cast::<f32>()).collect();
    let path32 = OwnedPath::new(PathSpec::Rounded { points_m: &points32, turn_radius_m: 1.2_f32 }).unwrap();
    let check64 = TurnCheck { thrust_n: THRUST, ..lauv_check(LIMITS, Mode::Tracking, None) };
    let check32 = TurnCheck::<f32> {
        speed_m_s: 1.0,
        hand_distance_m: 1.0,
        rudder_rad: Some([-RUDDER_LIMIT_RAD as f32, RUDDER_LIMIT_RAD as f32]),
        thrust_n: Some([0.0, 10.0]),
        mode: Mode::Tracking,
        start_m: None,
    };
    let k32 = Vessel::<f32>::lauv().unwrap();
    let mut out32 = vec![TurnCondition::<f32>::default(); turn_condition_count(&path32, &check32)];
    let n = check_turns(k32.coefficients(), &path32, &check32, &mut out32).unwrap();
    let report64 = turns(&path64, &check64);
    assert_eq!(n, report64.len());
    for (a, b) in out32.iter().zip(&report64) {
        assert_eq!((a.condition.name, a.condition.holds), (b.condition.name, b.condition.holds));
        let scale = 1.0 + b.condition.value.abs();
        assert!(((a.condition.value as f64) - b.condition.value).abs() < 1e-4 * scale || b.condition.value.is_infinite());
    }
}

#[test]
fn the_simulator_on_a_circle_with_the_lauv_s_limits_agrees_with_turn_thrust() {
    // The product's own loop (Simulator::on_path, the LAUV's limits with anti-windup, hold
    // sampling) in the paper's current, from the still-water steady turn: a 1.2 m circle,
    // whose thrust check fails, is left; a 2 m one, which passes every condition, is kept.
    use handpos_core::{ActuatorLimits, Actuators, CurvePath, Plant, Sampling, Simulator, World};
    let vessel = Vessel::lauv().unwrap();
    let k = *vessel.coefficients();
    let mut check = lauv_check(LIMITS, Mode::Tracking, None);
    check.thrust_n = THRUST;
    for (radius, flies) in [(1.2_f64, false), (2.0, true)] {
        let spec = PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: radius, start_angle_rad: 0.0, clockwise: true };
        let report = turns(&OwnedPath::new(spec).unwrap(), &check);
        assert_eq!(report.iter().all(|t| t.condition.holds), flies, "{report:?}");
        let curve = CurvePath::new(OwnedPath::new(spec).unwrap(), 1.0, 0.0, 0.0).unwrap();
        let mut world = World::paper(Vector2::new(-0.05, 0.16)).unwrap();
        world.actuators = Actuators::Limited(ActuatorLimits::new([0.0, 10.0], [-RUDDER_LIMIT_RAD, RUDDER_LIMIT_RAD]).unwrap());
        world.anti_windup = true;
        let (speed, l) = (1.0_f64, HAND_DISTANCE_M);
        let mut u = speed;
        let mut x_c = 0.0;
        for _ in 0..50 {
            x_c = k.x_of(u) / k.y_of(u);
            u = speed * (1.0 - ((l - x_c) / radius).powi(2)).sqrt();
        }
        let beta = ((l - x_c) / radius).asin();
        let psi = std::f64::consts::FRAC_PI_2 - beta;
        let r = speed / radius;
        let initial = VesselState {
            position_m: Vector2::new(radius, 0.0) - Vector2::new(psi.cos(), psi.sin()) * l,
            heading_rad: psi,
            velocity: handpos_core::nalgebra::Vector3::new(u, -x_c * r, r),
        };
        let controller = Controller::new(&vessel, Line::along_x(1.0).unwrap(), l, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
        let mut sim = Simulator::on_path(Plant::linear(vessel.clone()), controller, world, curve, initial, 0.01, Sampling::Hold, 0.0).unwrap();
        let mut worst = 0.0_f64;
        sim.run(60_000, |s| {
            if s.step >= 50_000 {
                worst = worst.max(s.error_m.norm());
            }
        })
        .unwrap();
        assert_eq!(worst < 1e-3, flies, "radius {radius} m: worst error {worst} m over the last 100 s");
        assert!(flies || worst > 0.5, "radius {radius} m: {worst} m");
    }
}
