//! The paper's controller on a curved reference (`handpos_core::curve_tracking`): a circle of
//! radius 30 m at 1 m/s in the paper's current (issue 20's first demand), flown by RK4 of the
//! vessel's own equations (`Vessel::derivative`, the matrices of eq. 1, not the controller's
//! coefficients) with the inputs held over each step; and on a straight segment, against the
//! paper's controller on the same line.

use handpos_core::nalgebra::{Vector2, Vector6};
use handpos_core::rk4::rk4_step;
use handpos_core::{Circle, Controller, CurveTracker, Error, Gains, Line, Mode, PathReference, Segment, Vessel, VesselState};

const DT_S: f64 = 0.01;
const CURRENT: [f64; 2] = [-0.05, 0.16]; // the paper's, NED (m/s)

fn paper_controller(vessel: &Vessel<f64>, line: Line<f64>) -> Controller<f64> {
    Controller::new(vessel, line, 1.0, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).expect("controller")
}

/// Flies `steps` steps from `y0`, calling `inputs(t, state)` at each sample; returns the
/// states at every step (step 0 first).
fn fly(vessel: &Vessel<f64>, y0: Vector6<f64>, steps: usize, mut inputs: impl FnMut(f64, &VesselState<f64>) -> Vector2<f64>) -> Vec<Vector6<f64>> {
    let current = Vector2::new(CURRENT[0], CURRENT[1]);
    let mut y = y0;
    let mut out = Vec::with_capacity(steps + 1);
    out.push(y);
    for k in 0..steps {
        let t = k as f64 * DT_S;
        let f = inputs(t, &VesselState::from_vector(&y));
        y = rk4_step(|_, s| vessel.derivative(s, &f, &current), t, &y, DT_S);
        out.push(y);
    }
    out
}

#[test]
fn a_circle_is_tracked_to_a_millimetre_and_turned_once_per_lap() {
    let vessel = Vessel::lauv().expect("lauv");
    let radius = 30.0;
    let circle = Circle::new(Vector2::new(0.0, 0.0), radius, 0.0, true).expect("circle");
    let reference = PathReference::new(circle, 1.0, 0.0, 0.0).expect("reference");
    let line = Line::new(Vector2::zeros(), 0.0, 1.0).expect("line");
    let mut tracker = CurveTracker::new(paper_controller(&vessel, line)).expect("tracker");
    // Start 5 m outside the circle's first point (north, heading east along it), at rest.
    let y0 = Vector6::new(35.0, -1.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0);
    let lap_s = 2.0 * std::f64::consts::PI * radius;
    let steps = (6.0 * lap_s / DT_S) as usize; // six laps, the slow poles settle in about four
    let mut errors = Vec::with_capacity(steps);
    let mut estimates = Vec::with_capacity(steps);
    let states = fly(&vessel, y0, steps, |t, state| {
        let out = tracker.update(t, state, &reference.reference_at(t)).expect("update");
        errors.push(out.error_m.norm());
        estimates.push(out.current_estimate_m_s);
        out.f
    });
    // The last lap: h on the reference to 1e-3 m, the current estimate on the current.
    let last_lap = (lap_s / DT_S) as usize;
    let worst = errors[errors.len() - last_lap..].iter().cloned().fold(0.0, f64::max);
    assert!(worst < 1e-3, "worst error over the last lap {worst} m");
    let estimate = estimates[estimates.len() - 1];
    assert!((estimate - Vector2::new(CURRENT[0], CURRENT[1])).norm() < 1e-3, "current estimate {estimate:?}");
    // One turn per lap: over the last lap the heading (unwrapped, as integrated) gains 2 pi.
    let end = states.len() - 1;
    let turned = states[end][2] - states[end - last_lap][2];
    let lap_fraction = last_lap as f64 * DT_S / lap_s; // the whole steps of one lap
    assert!((turned - 2.0 * std::f64::consts::PI * lap_fraction).abs() < 0.02, "turned {turned} rad over a lap");
    // And no extra spin on the way there: the total turn is the laps' (plus the start's part).
    let total = states[end][2] - y0[2];
    let laps = steps as f64 * DT_S / lap_s;
    assert!((total / (2.0 * std::f64::consts::PI) - laps).abs() < 0.5, "turned {total} rad in {laps} laps");
}

#[test]
fn on_a_straight_segment_it_flies_as_the_paper_s_controller_on_its_line() {
    // The same law written in NED (curve tracking) and in the line's frame (eq. 12): with the
    // same gains on both axes the two are the same inputs, to rounding, over a whole run.
    let vessel = Vessel::lauv().expect("lauv");
    let course = 0.3_f64;
    let start = Vector2::new(0.0, 0.0);
    let far = start + Vector2::new(course.cos(), course.sin()) * 10_000.0;
    let reference = PathReference::new(Segment::new(start, far).expect("segment"), 1.0, 0.0, 0.0).expect("reference");
    let line = Line::new(start, course, 1.0).expect("line");
    let mut paper = paper_controller(&vessel, line);
    let mut tracker = CurveTracker::new(paper_controller(&vessel, line)).expect("tracker");
    let y0 = Vector6::new(-10.0, 50.0, 0.8, 0.0, 0.0, 0.0);
    let mut worst = 0.0_f64;
    fly(&vessel, y0, 30_000, |t, state| {
        let a = paper.update(t, state).expect("paper").f;
        let b = tracker.update(t, state, &reference.reference_at(t)).expect("curve").f;
        worst = worst.max((a - b).abs().max() / (1.0 + a.abs().max()));
        a
    });
    assert!(worst < 1e-9, "largest relative difference of the inputs {worst}");
}

#[test]
fn different_gains_per_axis_and_path_following_are_refused_by_name() {
    let vessel = Vessel::lauv().expect("lauv");
    let line = Line::new(Vector2::zeros(), 0.0, 1.0).expect("line");
    let mut gains = Gains::uniform(0.5, 10.0, 0.007);
    gains.kv.y = 5.0;
    let c = Controller::new(&vessel, line, 1.0, gains, Mode::Tracking).expect("controller");
    match CurveTracker::new(c) {
        Err(Error::InvalidParameter { name, value, .. }) => {
            assert!(name.contains("k_vy - k_vx"), "{name}");
            assert_eq!(value, -5.0);
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    let c = Controller::new(&vessel, line, 1.0, Gains::uniform(0.5, 10.0, 0.007), Mode::PathFollowing).expect("controller");
    assert!(matches!(CurveTracker::new(c), Err(Error::InvalidParameter { name, .. }) if name.contains("mode")));
}

#[test]
fn time_going_backwards_and_a_non_finite_reference_are_errors() {
    let vessel = Vessel::lauv().expect("lauv");
    let line = Line::new(Vector2::zeros(), 0.0, 1.0).expect("line");
    let mut tracker = CurveTracker::new(paper_controller(&vessel, line)).expect("tracker");
    let circle = Circle::new(Vector2::new(0.0, 0.0), 30.0, 0.0, true).expect("circle");
    let reference = PathReference::new(circle, 1.0, 0.0, 0.0).expect("reference");
    let state = VesselState::from_vector(&Vector6::new(30.0, 0.0, 1.5, 1.0, 0.0, 0.0));
    tracker.update(1.0, &state, &reference.reference_at(1.0)).expect("first");
    assert!(matches!(tracker.update(0.5, &state, &reference.reference_at(0.5)), Err(Error::TimeWentBackwards { .. })));
    let mut bad = reference.reference_at(2.0);
    bad.acceleration_m_s2.x = f64::NAN;
    assert!(tracker.update(2.0, &state, &bad).is_err());
    // Refused updates leave the integral as it was.
    let kept = tracker.integral_m_s();
    assert!(tracker.update(2.0, &state, &bad).is_err());
    assert_eq!(tracker.integral_m_s(), kept);
}
