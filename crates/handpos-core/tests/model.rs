//! The vessel model and the linearization, against the paper's equations derived again.

mod common;

use handpos_core::nalgebra::{Matrix3, Matrix3x2, Vector2, Vector3, Vector6};
use handpos_core::{Frame, Mode, Vessel, VesselState};
use proptest::prelude::*;

fn lauv() -> Vessel<f64> {
    Vessel::lauv().unwrap()
}

/// d/dt of xi_34 = R(psi) [u_r, v_r + l r] (eq. 6e-f) by the chain rule, from a state
/// derivative computed by the plant from the matrices of eq. (1).
fn xi34_rate(y: &Vector6<f64>, ydot: &Vector6<f64>, l: f64) -> Vector2<f64> {
    let (psi, u, v, r) = (y[2], y[3], y[4], y[5]);
    let (s, c) = psi.sin_cos();
    let (du, dv, dr) = (ydot[3], ydot[4], ydot[5]);
    let side = v + l * r;
    let dside = dv + l * dr;
    // d/dt [u c - side s, u s + side c], psi' = r.
    Vector2::new(
        du * c - u * s * r - dside * s - side * c * r,
        du * s + u * c * r + dside * c - side * s * r,
    )
}

fn xi34(y: &Vector6<f64>, l: f64) -> Vector2<f64> {
    let (s, c) = y[2].sin_cos();
    let side = y[4] + l * y[5];
    Vector2::new(y[3] * c - side * s, y[3] * s + side * c)
}

#[test]
fn lauv_pivot_point_matches_reference_values() {
    // data/vessels/lauv.toml [reference_values]: offset 0.1544 m, m23 = -5.250, X1 = 0.3885,
    // X2 = -0.2353, Y1 = 1.1029, Y2 = 0.9044.
    let v = lauv();
    let k = v.coefficients();
    assert!((v.pivot_offset_m() - 0.1544).abs() < 1e-3, "offset {}", v.pivot_offset_m());
    assert!((k.m23 - (-5.25)).abs() < 1e-3, "m23 {}", k.m23);
    assert!((k.y2 / k.y1 - 0.82).abs() < 1e-3, "Y2/Y1 {}", k.y2 / k.y1);
    for (name, got, want) in [("X1", k.x1, 0.3885), ("X2", k.x2, -0.2353), ("Y1", k.y1, 1.1029), ("Y2", k.y2, 0.9044)] {
        assert!((got - want).abs() < 1e-4, "{name}: {got} vs {want}");
    }
}

#[test]
fn pivot_frame_has_no_sway_from_rudder() {
    let v = lauv();
    let g = v.mass().try_inverse().unwrap() * v.actuation();
    assert!(g[(1, 0)].abs() < 1e-15 && g[(1, 1)].abs() < 1e-12, "sway row {:?}", g.row(1));
    assert!(g[(2, 1)].abs() > 1.0, "the rudder still makes yaw");
}

#[test]
fn pivot_point_is_where_a_rudder_step_makes_no_sway_acceleration() {
    // Independent of the T' M T transform: at the original origin, the sway acceleration of a
    // point at x is v' + x r'; at x = x_P it must vanish for a pure rudder input from rest.
    let v = lauv();
    let m = Matrix3::new(19.0, 0.0, 0.0, 0.0, 34.0, 0.0, 0.0, 0.0, 2.1);
    let b = Matrix3x2::new(1.0, 0.0, 0.0, 19.2, 0.0, -7.68);
    let acc = m.try_inverse().unwrap() * b * Vector2::new(0.0, 1.0);
    let at_pivot = acc[1] + v.pivot_offset_m() * acc[2];
    assert!(at_pivot.abs() < 1e-12, "{at_pivot}");
}

#[test]
fn vessel_given_at_its_pivot_is_taken_as_is() {
    let v = lauv();
    let again = Vessel::from_matrices(*v.mass(), *v.damping(), *v.actuation(), Frame::Pivot).unwrap();
    assert_eq!(again.pivot_offset_m(), 0.0);
    assert!((again.mass() - v.mass()).abs().max() < 1e-12);
    let moved_twice = Vessel::from_matrices(*v.mass(), *v.damping(), *v.actuation(), Frame::Centre).unwrap();
    assert!(moved_twice.pivot_offset_m().abs() < 1e-12);
    // Given at the centre but declared pivot: refused, naming where the pivot is.
    let m = Matrix3::new(19.0, 0.0, 0.0, 0.0, 34.0, 0.0, 0.0, 0.0, 2.1);
    let d = Matrix3::new(2.4, 0.0, 0.0, 0.0, 23.0, -11.5, 0.0, 3.1, 9.7);
    let b = Matrix3x2::new(1.0, 0.0, 0.0, 19.2, 0.0, -7.68);
    let err = Vessel::from_matrices(m, d, b, Frame::Pivot).unwrap_err();
    assert!(err.to_string().contains("0.154"), "{err}");
}

#[test]
fn tau_and_f_maps_invert_each_other_and_match_m_inverse_b() {
    let v = lauv();
    let f = Vector2::new(3.0, -0.2);
    let tau = v.tau_from_f(&f);
    let full = v.mass().try_inverse().unwrap() * v.actuation() * f;
    assert!((full[0] - tau.x).abs() < 1e-12 && (full[2] - tau.y).abs() < 1e-12);
    assert!((v.f_from_tau(&tau) - f).abs().max() < 1e-12);
}

proptest! {
    #![proptest_config(common::proptest_config(512))]

    /// eq. (3d-f) with the coefficients of eq. (39)-(43) (as corrected) equal the matrix
    /// form M^-1 (B f - C nu - D nu) of eq. (1b), for any state and input.
    #[test]
    fn coefficients_of_eq3_equal_the_matrix_model(
        u in -3.0..3.0f64, v in -1.0..1.0f64, r in -1.0..1.0f64,
        thrust in -20.0..20.0f64, rudder in -0.5..0.5f64, psi in -7.0..7.0f64,
    ) {
        let vessel = lauv();
        let k = vessel.coefficients();
        let y = Vector6::new(0.0, 0.0, psi, u, v, r);
        let f = Vector2::new(thrust, rudder);
        let d = vessel.derivative(&y, &f, &Vector2::zeros());
        let tau = vessel.tau_from_f(&f);
        let du = k.f_ur(u, v, r) + tau.x;
        let dv = k.x_of(u) * r + k.y_of(u) * v;
        let dr = k.f_r(u, v, r) + tau.y;
        prop_assert!((d[3] - du).abs() < 1e-12, "u': {} vs {}", d[3], du);
        prop_assert!((d[4] - dv).abs() < 1e-12, "v': {} vs {}", d[4], dv);
        prop_assert!((d[5] - dr).abs() < 1e-12, "r': {} vs {}", d[5], dr);
    }

    /// The linearization is exact: the closed loop of eq. (9) through the full model gives
    /// (xi_3', xi_4') = mu, for random states, random lines and random hand distances.
    #[test]
    fn closed_loop_gives_double_integrator(
        x in -100.0..100.0f64, yy in -100.0..100.0f64, psi in -7.0..7.0f64,
        u in -2.0..3.0f64, v in -1.0..1.0f64, r in -1.0..1.0f64,
        t in 0.0..600.0f64, ix in -500.0..500.0f64, iy in -500.0..500.0f64,
        course in -4.0..4.0f64, l in 0.2..5.0f64,
        vx in -0.5..0.5f64, vy in -0.5..0.5f64,
    ) {
        let vessel = lauv();
        let line = handpos_core::Line::new(Vector2::new(3.0, -2.0), course, 1.2).unwrap();
        let ctrl = handpos_core::Controller::new(
            &vessel, line, l, handpos_core::Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
        let y = Vector6::new(x, yy, psi, u, v, r);
        let state = VesselState::from_vector(&y);
        let out = ctrl.evaluate(t, &state, &Vector2::new(ix, iy));
        let ydot = vessel.derivative(&y, &out.f, &Vector2::new(vx, vy));
        // xi_34 is in NED; mu is in the line frame.
        let rate_ned = xi34_rate(&y, &ydot, l);
        let mu_ned = line.vector_to_ned(&out.mu);
        let scale = 1.0 + out.mu.norm();
        prop_assert!((rate_ned - mu_ned).norm() < 1e-9 * scale, "xi34' {:?} vs mu {:?}", rate_ned, mu_ned);
    }
}

#[test]
fn linearization_holds_by_finite_differences_too() {
    // Same property, without the chain rule: central differences of xi_34 along the flow.
    let vessel = lauv();
    let ctrl = common::paper_controller::<f64>(1.0, Mode::Tracking);
    let l = 1.0;
    for (i, y) in [
        Vector6::new(-10.7, 49.3, 0.785, 0.0, 0.0, 0.0),
        Vector6::new(3.1, 31.2, -0.92, 2.27, -0.004, 0.012),
        Vector6::new(0.0, 0.0, 2.5, 0.5, 0.3, -0.4),
    ]
    .iter()
    .enumerate()
    {
        let out = ctrl.evaluate(10.0 * i as f64, &VesselState::from_vector(y), &Vector2::new(-80.0, 400.0));
        let ydot = vessel.derivative(y, &out.f, &Vector2::new(-0.05, 0.16));
        let h = 1e-5;
        let fd = (xi34(&(y + ydot * h), l) - xi34(&(y - ydot * h), l)) / (2.0 * h);
        assert!((fd - out.mu).norm() < 1e-6 * (1.0 + out.mu.norm()), "{fd:?} vs {:?}", out.mu);
    }
}

#[test]
fn first_control_of_the_case_study_matches_the_reference_run() {
    // tests/data/case-study-reference.csv row t = 0: tau_u = -7.0711, tau_r = -28.284.
    let ctrl = common::paper_controller::<f64>(1.0, Mode::Tracking);
    let out = ctrl.evaluate(0.0, &common::paper_initial(), &Vector2::zeros());
    let row = common::reference_rows()[0];
    assert!((out.tau.x - row[11]).abs() < 1e-9 && (out.tau.y - row[12]).abs() < 1e-9, "{:?}", out.tau);
    assert!((out.hand_position_m - Vector2::new(row[7], row[8])).norm() < 1e-9);
}

#[test]
fn hand_position_is_l_ahead_of_the_pivot() {
    let ctrl = common::paper_controller::<f64>(1.0, Mode::Tracking);
    let s = VesselState { position_m: Vector2::new(1.0, 2.0), heading_rad: 1.0, velocity: Vector3::zeros() };
    let out = ctrl.evaluate(0.0, &s, &Vector2::zeros());
    assert!((out.hand_position_m - Vector2::new(1.0 + 1f64.cos(), 2.0 + 1f64.sin())).norm() < 1e-14);
}

#[test]
fn a_pivot_frame_model_rounded_to_four_decimals_is_accepted_and_moved_exactly() {
    // A user copying the LAUV at its pivot point from a table (4 decimals) leaves a residual
    // offset of a few micrometres; it is accepted and removed.
    let v = lauv();
    let round = |x: f64| (x * 1e4).round() / 1e4;
    let again = Vessel::from_matrices(v.mass().map(round), v.damping().map(round), v.actuation().map(round), Frame::Pivot)
        .unwrap();
    assert!(again.pivot_offset_m().abs() < 1e-5, "{}", again.pivot_offset_m());
    let g = again.mass().try_inverse().unwrap() * again.actuation();
    assert!(g[(1, 1)].abs() < 1e-12, "sway row {}", g[(1, 1)]);
}
