//! Bad input gets a typed error naming the value, never a panic; a run that blows up stops
//! with the step and time and keeps its last good sample.

mod common;

use handpos_core::nalgebra::{Matrix3, Matrix3x2, Vector2, Vector3};
use handpos_core::{Controller, Error, Frame, Gains, Line, Mode, Sampling, Simulator, Vessel, VesselState};
use proptest::prelude::*;

fn lauv_matrices() -> (Matrix3<f64>, Matrix3<f64>, Matrix3x2<f64>) {
    (
        Matrix3::new(19.0, 0.0, 0.0, 0.0, 34.0, 0.0, 0.0, 0.0, 2.1),
        Matrix3::new(2.4, 0.0, 0.0, 0.0, 23.0, -11.5, 0.0, 3.1, 9.7),
        Matrix3x2::new(1.0, 0.0, 0.0, 19.2, 0.0, -7.68),
    )
}

#[test]
fn each_bad_vessel_gets_its_own_error() {
    let (m, d, b) = lauv_matrices();
    let mut asym = m;
    asym[(1, 2)] = 1.0;
    let mut not_pd = m;
    not_pd[(1, 2)] = 9.0;
    not_pd[(2, 1)] = 9.0; // m22 m33 - m23^2 = 71.4 - 81 < 0
    let mut coupled = m;
    coupled[(0, 1)] = 2.0;
    coupled[(1, 0)] = 2.0;
    let mut nan = d;
    nan[(2, 1)] = f64::NAN;
    let mut no_rudder_yaw = b;
    no_rudder_yaw[(1, 1)] = 0.0;
    no_rudder_yaw[(2, 1)] = 0.0;
    let mut no_thrust = b;
    no_thrust[(0, 0)] = 0.0;
    let cases: Vec<(Matrix3<f64>, Matrix3<f64>, Matrix3x2<f64>, &str)> = vec![
        (asym, d, b, "symmetric"),
        (not_pd, d, b, "positive definite"),
        (coupled, d, b, "port-starboard"),
        (m, nan, b, "damping matrix entry [2][1] must be finite"),
        (m, d, no_rudder_yaw, "no pivot point"),
        (m, d, no_thrust, "actuation[0][0]"),
    ];
    for (m, d, b, needle) in cases {
        let err = Vessel::from_matrices(m, d, b, Frame::Centre).unwrap_err();
        assert!(err.to_string().contains(needle), "{needle:?} not in {err}");
    }
}

#[test]
fn bad_parameters_are_refused_with_their_value() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let line = Line::along_x(1.0).unwrap();
    let gains = Gains::uniform(0.5, 10.0, 0.007);
    let msg = |e: Error| e.to_string();
    assert!(msg(Line::along_x(0.0).unwrap_err()).contains("line speed (m/s) must be > 0, got 0"));
    assert!(msg(Line::new(Vector2::new(f64::INFINITY, 0.0), 0.0, 1.0).unwrap_err()).contains("inf"));
    assert!(msg(Controller::new(&vessel, line, -1.0, gains, Mode::Tracking).unwrap_err()).contains("hand distance l (m) must be > 0, got -1"));
    let mut bad = gains;
    bad.ki.y = 0.0;
    assert!(msg(Controller::new(&vessel, line, 1.0, bad, Mode::Tracking).unwrap_err()).contains("ki y must be > 0, got 0"));
    let ctrl = Controller::new(&vessel, line, 1.0, gains, Mode::Tracking).unwrap();
    let s0 = common::paper_initial::<f64>();
    let sim = |dt: f64, s: VesselState<f64>| {
        Simulator::new(vessel.clone(), ctrl.clone(), Vector2::zeros(), s, dt, Sampling::Hold, 0.0)
    };
    assert!(msg(sim(0.0, s0).unwrap_err()).contains("dt (s) must be > 0, got 0"));
    assert!(msg(sim(f64::NAN, s0).unwrap_err()).contains("dt (s) must be finite, got NaN"));
    let mut nan_state = s0;
    nan_state.velocity.y = f64::NAN;
    assert!(msg(sim(0.01, nan_state).unwrap_err()).contains("initial state must be finite"));
    let s = sim(0.01, s0).unwrap();
    assert!(msg(s.steps_for(0.001).unwrap_err()).contains("at least one step"));
    assert!(msg(s.steps_for(-1.0).unwrap_err()).contains("duration (s) must be > 0"));
}

#[test]
fn controller_refuses_time_going_backwards_and_keeps_its_state() {
    let mut ctrl = common::paper_controller::<f64>(1.0, Mode::Tracking);
    let s = common::paper_initial::<f64>();
    ctrl.update(0.0, &s).unwrap();
    ctrl.update(1.0, &s).unwrap();
    let integral = ctrl.integral_m_s();
    let err = ctrl.update(0.5, &s).unwrap_err();
    assert_eq!(err, Error::TimeWentBackwards { t_s: 0.5, last_t_s: 1.0 });
    assert_eq!(ctrl.integral_m_s(), integral);
    // Trapezoid rule on a constant error from rest: after 1 s the integral is that error.
    let e = ctrl.evaluate(0.0, &s, &Vector2::zeros()).error_m;
    let e1 = ctrl.evaluate(1.0, &s, &Vector2::zeros()).error_m;
    assert!((integral - (e + e1) * 0.5).norm() < 1e-12);
    ctrl.reset();
    assert_eq!(ctrl.integral_m_s(), Vector2::zeros());
}

#[test]
fn a_run_that_blows_up_stops_naming_step_and_time_and_keeps_the_last_good_sample() {
    // dt = 0.5 s with kv = 10 makes the sampled loop unstable.
    let mut sim = common::paper_simulator::<f64>(0.5, Sampling::Hold, Mode::Tracking);
    let mut last_good = *sim.sample();
    let err = loop {
        match sim.step() {
            Ok(s) => last_good = *s,
            Err(e) => break e,
        }
    };
    match err {
        Error::Diverged { step, t_s, .. } => {
            assert_eq!(step, last_good.step + 1);
            assert!((t_s - 0.5 * step as f64).abs() < 1e-9);
        }
        other => panic!("expected Diverged, got {other}"),
    }
    assert_eq!(*sim.sample(), last_good, "the simulator keeps its last good sample");
    assert!(err.to_string().contains("diverged at step"));
}

proptest! {
    #![proptest_config(common::proptest_config(2000))]

    /// Any 21 numbers, hostile ones included, make a vessel or an error; never a panic. A
    /// vessel that is made has a pivot frame with no sway from the rudder.
    #[test]
    fn any_matrices_make_a_vessel_or_an_error(
        entries in proptest::collection::vec(
            prop_oneof![
                4 => -100.0..100.0f64,
                2 => Just(0.0),
                1 => Just(f64::NAN), 1 => Just(f64::INFINITY), 1 => Just(1e300), 1 => Just(1e-300),
            ], 21),
        symmetric in any::<bool>(), structured in any::<bool>(),
    ) {
        let mut m = Matrix3::from_iterator(entries[0..9].iter().copied());
        let mut d = Matrix3::from_iterator(entries[9..18].iter().copied());
        let mut b = Matrix3x2::new(entries[18], 0.0, 0.0, entries[19], 0.0, entries[20]);
        if structured {
            for (r, c) in [(0, 1), (0, 2), (1, 0), (2, 0)] { m[(r, c)] = 0.0; d[(r, c)] = 0.0; }
        } else {
            b[(1, 0)] = entries[0];
        }
        if symmetric { m[(2, 1)] = m[(1, 2)]; }
        if let Ok(v) = Vessel::from_matrices(m, d, b, Frame::Centre) {
            let g = v.mass().try_inverse().unwrap() * v.actuation();
            prop_assert!(g[(1, 1)].abs() <= 1e-9 * g[(2, 1)].abs().max(1.0), "sway row {}", g[(1, 1)]);
            let k = v.coefficients();
            prop_assert!(k.det > 0.0 && k.m11 > 0.0);
            prop_assert!([k.x1, k.x2, k.y1, k.y2, k.tau_u_per_thrust, k.tau_r_per_rudder].iter().all(|x| x.is_finite()));
        }
    }

    /// Any state and time give a control output or an error: never a panic; a finite state
    /// gives finite inputs.
    #[test]
    fn any_state_gives_an_output_or_an_error(
        v in proptest::collection::vec(prop_oneof![8 => -1e3..1e3f64, 1 => Just(f64::NAN), 1 => Just(f64::NEG_INFINITY)], 7),
    ) {
        let mut ctrl = common::paper_controller::<f64>(1.0, Mode::Tracking);
        let s = VesselState { position_m: Vector2::new(v[0], v[1]), heading_rad: v[2], velocity: Vector3::new(v[3], v[4], v[5]) };
        match ctrl.update(v[6], &s) {
            Ok(out) => prop_assert!(out.tau.iter().chain(out.f.iter()).all(|x| x.is_finite())),
            Err(Error::NonFinite { .. }) => prop_assert!(v.iter().any(|x| !x.is_finite())),
            Err(e) => prop_assert!(false, "unexpected {}", e),
        }
    }
}

/// Found by the Python property tests (tests/python/test_hostile.py).
#[test]
fn hostile_cases_found_by_the_property_tests() {
    let (m, d, mut b) = lauv_matrices();
    // A rudder with little yaw moment for its sway force: the pivot point 118 m ahead of a
    // 1 m vehicle, where the moved model loses its sway-yaw determinant to cancellation.
    b[(1, 1)] = 14717.0;
    match Vessel::from_matrices(m, d, b, Frame::Centre) {
        Err(Error::PivotTooFar { pivot_offset_m, limit_m }) => {
            assert!((pivot_offset_m - 118.35).abs() < 0.01, "{pivot_offset_m}");
            assert!((limit_m - 100.0 * (2.1f64 / 34.0).sqrt()).abs() < 1e-12, "{limit_m}");
        }
        other => panic!("expected PivotTooFar, got {other:?}"),
    }
    // l = f64::MAX: tau is finite, the thrust that makes it is not.
    let vessel = Vessel::<f64>::lauv().unwrap();
    let line = Line::along_x(1.0).unwrap();
    let gains = Gains::uniform(0.5, 10.0, 0.007);
    let mut ctrl = Controller::new(&vessel, line, f64::MAX, gains, Mode::Tracking).unwrap();
    let err = ctrl.update(0.0, &common::paper_initial()).unwrap_err();
    assert!(matches!(err, Error::Overflow { what: "controller output thrust", .. }), "{err}");
    // t0 so large that t0 + dt == t0: time would stand still.
    let ctrl = Controller::new(&vessel, line, 1.0, gains, Mode::Tracking).unwrap();
    let err = Simulator::new(vessel, ctrl, Vector2::zeros(), common::paper_initial(), 0.01, Sampling::Hold, 1e300)
        .unwrap_err();
    assert!(err.to_string().starts_with("t0 (s) must be small enough that t0 + dt > t0"), "{err}");
}
