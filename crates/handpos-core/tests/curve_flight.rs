//! The simulator flying curved paths (`Simulator::on_path`, `handpos_core::curve`): tracking,
//! path following and ILOS on a circle of radius 30 m at 1 m/s in the paper's current (issue
//! 20's demand), checked against the circle's own equation, the current, the laps turned and a
//! second implementation of the tracking law (`CurveTracker`, written in NED); on a straight
//! segment against the paper's controller on its line; the quasi-steady state against its
//! closed forms.

use handpos_core::nalgebra::Vector2;
use handpos_core::{
    steady_on_path, Circle, Controller, CurvePath, CurveTracker, Gains, IlosController, IlosGains, Line, Mode, OwnedPath, PathReference,
    PathSpec, Plant, Sampling, Simulator, Steering, Vessel, VesselState, World,
};
use std::f64::consts::{FRAC_PI_2, PI};

const DT_S: f64 = 0.01;
const CURRENT: [f64; 2] = [-0.05, 0.16]; // the paper's, NED (m/s)
const RADIUS_M: f64 = 30.0;

fn current() -> Vector2<f64> {
    Vector2::new(CURRENT[0], CURRENT[1])
}

fn circle() -> CurvePath<f64> {
    let spec = PathSpec::Circle { centre_m: Vector2::zeros(), radius_m: RADIUS_M, start_angle_rad: 0.0, clockwise: true };
    CurvePath::new(OwnedPath::new(spec).expect("circle"), 1.0, 0.0, 0.0).expect("curve")
}

fn paper_controller(vessel: &Vessel<f64>, mode: Mode) -> Controller<f64> {
    let line = Line::new(Vector2::zeros(), 0.0, 1.0).expect("line");
    Controller::new(vessel, line, 1.0, Gains::uniform(0.5, 10.0, 0.007), mode).expect("controller")
}

/// Start 5 m outside the circle's first point (north of the centre, heading east along it).
fn start() -> VesselState<f64> {
    VesselState { position_m: Vector2::new(35.0, -1.0), heading_rad: FRAC_PI_2, velocity: Default::default() }
}

fn simulator(autopilot: impl Into<handpos_core::Autopilot<f64>>) -> Simulator<f64> {
    let vessel = Vessel::lauv().expect("lauv");
    let world = World::paper(current()).expect("world");
    Simulator::on_path(Plant::linear(vessel), autopilot, world, circle(), start(), DT_S, Sampling::Hold, 0.0).expect("simulator")
}

struct Laps {
    /// |distance of the steered point from the centre| - R over the last lap (m).
    worst_radial_m: f64,
    /// The heading gained over the last lap (rad) and over the whole run.
    last_lap_turn_rad: f64,
    total_turn_rad: f64,
    laps: f64,
    worst_heading_vs_steady_rad: f64,
    worst_yaw_rate_vs_steady_rad_s: f64,
    last: handpos_core::Sample<f64>,
}

fn fly_laps(sim: &mut Simulator<f64>, laps: f64, hand_distance_m: f64) -> Laps {
    let lap_s = 2.0 * PI * RADIUS_M; // at 1 m/s
    let steps = (laps * lap_s / DT_S) as u64;
    let last_lap = (lap_s / DT_S) as u64;
    let psi0 = sim.sample().state.heading_rad;
    let mut worst_radial = 0.0_f64;
    let mut worst_heading = 0.0_f64;
    let mut worst_rate = 0.0_f64;
    // (arc length, heading) over the last lap and a half, to find one lap of arc back.
    let mut tail: Vec<(f64, f64)> = Vec::new();
    sim.run(steps, |s| {
        if s.step + 3 * last_lap / 2 >= steps {
            tail.push((s.path_s_m, s.state.heading_rad));
        }
        if s.step > steps - last_lap {
            let p = s.state.position_m + Vector2::new(s.state.heading_rad.cos(), s.state.heading_rad.sin()) * hand_distance_m;
            worst_radial = worst_radial.max((p.norm() - RADIUS_M).abs());
            let steady = s.path_steady.expect("steady state on the circle");
            let d = s.state.heading_rad - steady.heading_rad;
            worst_heading = worst_heading.max((d - (d / (2.0 * PI)).round() * 2.0 * PI).abs());
            worst_rate = worst_rate.max((s.state.velocity.z - steady.yaw_rate_rad_s).abs());
        }
    })
    .expect("run");
    let last = *sim.sample();
    // One lap of arc back from the end: there the path's point, and so the steady crab angle,
    // is the same as at the end, and a vessel that turns once per lap has turned 2 pi.
    let lap_back = last.path_s_m - lap_s;
    let psi_lap_start = tail.iter().min_by(|a, b| (a.0 - lap_back).abs().total_cmp(&(b.0 - lap_back).abs())).expect("tail").1;
    Laps {
        worst_radial_m: worst_radial,
        last_lap_turn_rad: last.state.heading_rad - psi_lap_start,
        total_turn_rad: last.state.heading_rad - psi0,
        laps: steps as f64 * DT_S / lap_s,
        worst_heading_vs_steady_rad: worst_heading,
        worst_yaw_rate_vs_steady_rad_s: worst_rate,
        last,
    }
}

fn assert_one_turn_per_lap(l: &Laps) {
    // To the arc a step moves (1 cm of 188 m: 3e-4 rad) and the ripple of the crab angle.
    assert!((l.last_lap_turn_rad - 2.0 * PI).abs() < 0.01, "turned {} rad over the last lap", l.last_lap_turn_rad);
    assert!((l.total_turn_rad / (2.0 * PI) - l.laps).abs() < 0.5, "turned {} rad in {} laps", l.total_turn_rad, l.laps);
}

#[test]
fn tracking_settles_on_the_circle_to_a_millimetre_with_one_turn_per_lap() {
    let vessel = Vessel::lauv().expect("lauv");
    let mut sim = simulator(paper_controller(&vessel, Mode::Tracking));
    let laps = fly_laps(&mut sim, 6.0, 1.0);
    assert!(laps.worst_radial_m < 1e-3, "h off the circle by {} m", laps.worst_radial_m);
    assert!(laps.last.error_m.norm() < 1e-3, "error {:?}", laps.last.error_m);
    // The reference point is on the circle at the schedule's arc length s = u_d t.
    let t = laps.last.t_s;
    let theta = t / RADIUS_M;
    let expected = Vector2::new(theta.cos(), theta.sin()) * RADIUS_M;
    assert!((laps.last.output.reference_m - expected).norm() < 1e-9, "reference {:?}", laps.last.output.reference_m);
    // The integral states estimate the constant current (eq. 23), as on a line.
    let estimate = laps.last.output.current_estimate_m_s.expect("tracking estimates the current");
    assert!((estimate - current()).norm() < 1e-3, "current estimate {estimate:?}");
    assert_one_turn_per_lap(&laps);
    // The quasi-steady heading and yaw rate are what the verdict judges against: within its
    // default tolerances (1 deg, 0.5 deg/s) at the end of a run in the paper's current.
    assert!(laps.worst_heading_vs_steady_rad < 1f64.to_radians(), "heading off the quasi-steady one by {} deg", laps.worst_heading_vs_steady_rad.to_degrees());
    // The yaw rate with the crab angle's turning (curve.rs): to 0.02 deg/s, where the course
    // rate alone misses it by 0.14 kappa rad/s, 0.27 deg/s on this circle.
    assert!(laps.worst_yaw_rate_vs_steady_rad_s < 0.02f64.to_radians(), "yaw rate off by {} deg/s", laps.worst_yaw_rate_vs_steady_rad_s.to_degrees());
}

#[test]
fn tracking_in_the_simulator_gives_the_inputs_of_the_ned_law() {
    // The simulator flies the line-frame law in the moving tangent frame; CurveTracker writes
    // the same law in NED. Flown from the same start, their inputs agree to rounding.
    let vessel = Vessel::lauv().expect("lauv");
    let controller = paper_controller(&vessel, Mode::Tracking);
    let mut sim = simulator(controller.clone());
    let mut tracker = CurveTracker::new(controller).expect("tracker");
    let circle = Circle::new(Vector2::zeros(), RADIUS_M, 0.0, true).expect("circle");
    let reference = PathReference::new(circle, 1.0, 0.0, 0.0).expect("reference");
    let mut worst = 0.0_f64;
    for _ in 0..20_000 {
        let s = *sim.sample();
        let out = tracker.update(s.t_s, &s.measured, &reference.reference_at(s.t_s)).expect("update");
        worst = worst.max((out.f - s.output.f).abs().max() / (1.0 + out.f.abs().max()));
        sim.step().expect("step");
    }
    assert!(worst < 1e-9, "relative input difference {worst}");
}

#[test]
fn path_following_settles_on_the_circle_and_learns_the_current() {
    let vessel = Vessel::lauv().expect("lauv");
    let mut sim = simulator(paper_controller(&vessel, Mode::PathFollowing));
    let laps = fly_laps(&mut sim, 16.0, 1.0);
    assert!(laps.worst_radial_m < 1e-3, "h off the circle by {} m", laps.worst_radial_m);
    assert_one_turn_per_lap(&laps);
    // The integral of the cross-track error along the turning normal, a vector in NED,
    // reaches k_v V / k_I: both components of the current, seen from every direction.
    let c = sim.controller().expect("hand position");
    let integral_ned = c.line().vector_to_ned(&c.integral_m_s());
    let estimate = integral_ned * (0.007 / 10.0);
    assert!((estimate - current()).norm() < 2e-3, "current from the integral {estimate:?}");
    // h moves at u_d through the water along the path (eq. 34a): its ground speed along the
    // tangent is u_d plus the current's part along it.
    let s = laps.last;
    let t = c.line().vector_to_ned(&Vector2::new(1.0, 0.0));
    let (sin, cos) = s.state.heading_rad.sin_cos();
    let (u, v, r) = (s.state.velocity.x, s.state.velocity.y, s.state.velocity.z);
    let xi = Vector2::new(u * cos - (v + r) * sin, u * sin + (v + r) * cos);
    assert!((xi.dot(&t) - 1.0).abs() < 1e-3, "water-relative speed along {}", xi.dot(&t));
    assert!(laps.worst_heading_vs_steady_rad < 1f64.to_radians(), "heading off by {} deg", laps.worst_heading_vs_steady_rad.to_degrees());
    // What is recorded: the projection on the circle as the reference, no along-track error.
    assert!((s.output.reference_m.norm() - RADIUS_M).abs() < 1e-9, "reference {:?}", s.output.reference_m);
    assert!(s.error_m.x.abs() < 1e-9, "along-track error {}", s.error_m.x);
}

#[test]
fn a_controller_taken_from_a_curve_flies_a_line_as_the_paper_s_law() {
    // The copy carries the curve's last frame (its feed-forward): a simulator on a line
    // drops it, so that its first output is that of a controller fresh from new().
    let vessel = Vessel::lauv().expect("lauv");
    let mut sim = simulator(paper_controller(&vessel, Mode::Tracking));
    for _ in 0..500 {
        sim.step().expect("step");
    }
    let carried = sim.controller().expect("hand position").clone();
    // The same line (the curve's last tangent), integral states and last update, no curve.
    let mut fresh = Controller::new(&vessel, *carried.line(), 1.0, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).expect("fresh");
    fresh.restore(carried.integral_m_s(), carried.last_update()).expect("restore");
    let t0 = sim.sample().t_s;
    let world = World::paper(current()).expect("world");
    let a = Simulator::in_world(Plant::linear(vessel.clone()), carried, world.clone(), None, start(), DT_S, Sampling::Hold, t0).expect("a");
    let b = Simulator::in_world(Plant::linear(vessel.clone()), fresh, world, None, start(), DT_S, Sampling::Hold, t0).expect("b");
    assert_eq!(format!("{:?}", a.sample().output), format!("{:?}", b.sample().output));
}

#[test]
fn ilos_follows_the_circle_with_one_turn_per_lap() {
    let vessel = Vessel::lauv().expect("lauv");
    let line = Line::new(Vector2::zeros(), 0.0, 1.0).expect("line");
    let ilos = IlosController::new(&vessel, line, IlosGains::lauv()).expect("ilos");
    let mut sim = simulator(ilos);
    let laps = fly_laps(&mut sim, 6.0, 0.0);
    // The pivot (what ILOS steers) near the circle: ILOS's integral absorbs the turning cross
    // current only in part, so this is decimetres, not the hand position's millimetres.
    assert!(laps.worst_radial_m < 0.5, "pivot off the circle by {} m", laps.worst_radial_m);
    assert_one_turn_per_lap(&laps);
}

#[test]
fn on_a_segment_both_modes_fly_as_the_paper_s_controller_on_its_line() {
    let vessel = Vessel::lauv().expect("lauv");
    let course = 0.3_f64;
    let start_m = Vector2::new(0.0, 0.0);
    let end_m = start_m + Vector2::new(course.cos(), course.sin()) * 10_000.0;
    let spec = PathSpec::Segment { start_m, end_m };
    let initial = VesselState { position_m: Vector2::new(-10.0, 50.0), heading_rad: 45f64.to_radians(), velocity: Default::default() };
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let line = Line::new(start_m, course, 1.0).expect("line");
        let controller = Controller::new(&vessel, line, 1.0, Gains::uniform(0.5, 10.0, 0.007), mode).expect("controller");
        let world = World::paper(current()).expect("world");
        let curve = CurvePath::new(OwnedPath::new(spec).expect("segment"), 1.0, 0.0, 0.0).expect("curve");
        let mut on_path = Simulator::on_path(Plant::linear(vessel.clone()), controller.clone(), world.clone(), curve, initial, DT_S, Sampling::Hold, 0.0)
            .expect("on path");
        let mut on_line = Simulator::in_world(Plant::linear(vessel.clone()), controller, world, None, initial, DT_S, Sampling::Hold, 0.0).expect("on line");
        let mut worst = 0.0_f64;
        for _ in 0..30_000 {
            let (a, b) = (on_path.step().expect("step").state, on_line.step().expect("step").state);
            worst = worst.max((a.position_m - b.position_m).norm()).max((a.heading_rad - b.heading_rad).abs());
        }
        assert!(worst < 1e-7, "{mode:?}: the segment's run differs from the line's by {worst}");
    }
}

#[test]
fn the_quasi_steady_state_is_the_crab_angle_on_a_line_and_the_steady_turn_in_still_water() {
    let vessel = Vessel::lauv().expect("lauv");
    let k = *vessel.coefficients();
    let course = 0.4_f64;
    let tangent = Vector2::new(course.cos(), course.sin());
    let straight = handpos_core::PathPoint { position_m: Vector2::zeros(), tangent, course_rad: course, curvature_1_m: 0.0, s_m: 0.0 };
    let v = current();
    let (v_t, v_n) = (v.dot(&tangent), v.dot(&Vector2::new(-tangent.y, tangent.x)));
    let tracking = Steering::HandPosition { mode: Mode::Tracking, hand_distance_m: 1.0 };
    let s = steady_on_path(&k, tracking, &straight, 1.0, v).expect("steady");
    assert!((s.heading_rad - (course + (-v_n).atan2(1.0 - v_t))).abs() < 1e-12, "tracking crab {}", s.heading_rad);
    assert_eq!(s.yaw_rate_rad_s, 0.0);
    let following = Steering::HandPosition { mode: Mode::PathFollowing, hand_distance_m: 1.0 };
    let s = steady_on_path(&k, following, &straight, 1.0, v).expect("steady");
    assert!((s.heading_rad - (course + (-v_n).atan2(1.0))).abs() < 1e-12, "path-following crab {}", s.heading_rad);
    let s = steady_on_path(&k, Steering::Ilos, &straight, 1.0, v).expect("steady");
    assert!((s.heading_rad - (course - (v_n / 1.0).asin())).abs() < 1e-12, "ILOS heading {}", s.heading_rad);
    // A steady turn in still water: r = kappa u_d, and the sway of eq. (3e) with v_r' = 0; the
    // body-frame velocity of h, [u_r, v_r + l r], has length u_d and the heading is the course
    // less its angle. Checked against the model's own derivative: at that state it is zero in
    // u_r' ... no, in v_r' (the sway is steady) and h moves along the tangent.
    let kappa = 1.0 / RADIUS_M;
    let turning = handpos_core::PathPoint { curvature_1_m: kappa, ..straight };
    let s = steady_on_path(&k, tracking, &turning, 1.0, Vector2::zeros()).expect("steady");
    assert!((s.yaw_rate_rad_s - kappa).abs() < 1e-15);
    let beta = course - s.heading_rad; // the angle of [u_r, v_r + l r] in the body frame
    let (u_r, side) = (beta.cos(), beta.sin()); // |xi| = u_d = 1
    let v_r = side - s.yaw_rate_rad_s;
    let state = VesselState { position_m: Vector2::zeros(), heading_rad: s.heading_rad, velocity: handpos_core::nalgebra::Vector3::new(u_r, v_r, kappa) };
    // v_r' = X(u_r) r + Y(u_r) v_r (eq. 3e) vanishes.
    let sway_rate = k.x_of(u_r) * kappa + k.y_of(u_r) * v_r;
    assert!(sway_rate.abs() < 1e-9, "sway rate {sway_rate} at {state:?}");
}

#[test]
fn refusals_name_what_is_refused() {
    let vessel = Vessel::lauv().expect("lauv");
    let world = World::paper(current()).expect("world");
    let line = Line::new(Vector2::zeros(), 0.0, 1.0).expect("line");
    let anisotropic = Controller::new(&vessel, line, 1.0, Gains { kp: Vector2::new(0.5, 0.6), kv: Vector2::new(10.0, 10.0), ki: Vector2::new(0.007, 0.007) }, Mode::Tracking)
        .expect("controller");
    let e = Simulator::on_path(Plant::linear(vessel.clone()), anisotropic, world.clone(), circle(), start(), DT_S, Sampling::Hold, 0.0).expect_err("refused");
    assert!(e.to_string().contains("k_py - k_px"), "{e}");
    let e = Simulator::on_path(Plant::linear(vessel.clone()), paper_controller(&vessel, Mode::Tracking), world, circle(), start(), DT_S, Sampling::Continuous, 0.0)
        .expect_err("refused");
    assert!(e.to_string().contains("continuous sampling"), "{e}");
}
