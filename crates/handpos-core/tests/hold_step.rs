//! The simulator's `hold` step, which is written for speed (the plant in scalars, the
//! stage headings' sin/cos by angle addition from one library call), against the same step
//! composed from the general public pieces: `Controller::update`, `Vessel::derivative` (the
//! library's sin/cos in every stage) and the generic `rk4_step`.

mod common;

use handpos_core::nalgebra::{Matrix3, Matrix3x2, Vector2, Vector3, Vector6};
use handpos_core::rk4::rk4_step;
use handpos_core::{Controller, Frame, Gains, Line, Mode, Sampling, Simulator, Vessel, VesselState};
use proptest::prelude::*;

/// Runs `steps` hold steps both ways from `initial` and returns the largest difference of
/// any state component or control input, relative to `max(1, |value|)`.
fn worst_gap(vessel: Vessel<f64>, controller: Controller<f64>, initial: VesselState<f64>, current: Vector2<f64>, dt_s: f64, steps: u64) -> f64 {
    let mut sim = Simulator::new(vessel.clone(), controller.clone(), current, initial, dt_s, Sampling::Hold, 0.0).unwrap();
    let mut ctrl = controller;
    ctrl.reset();
    let mut y = initial.to_vector();
    let mut out = ctrl.update(0.0, &initial).unwrap();
    let mut worst = 0.0f64;
    for n in 1..=steps {
        let f = out.f;
        y = rk4_step(|_, y: &Vector6<f64>| vessel.derivative(y, &f, &current), 0.0, &y, dt_s);
        out = ctrl.update(dt_s * n as f64, &VesselState::from_vector(&y)).unwrap();
        let s = sim.step().unwrap_or_else(|e| panic!("step {n}: {e}"));
        let fast = s.state.to_vector();
        for i in 0..6 {
            worst = worst.max((fast[i] - y[i]).abs() / y[i].abs().max(1.0));
        }
        for (a, b) in [(s.output.f.x, out.f.x), (s.output.f.y, out.f.y)] {
            worst = worst.max((a - b).abs() / b.abs().max(1.0));
        }
    }
    worst
}

fn state(x: f64, y: f64, psi: f64, u: f64, v: f64, r: f64) -> VesselState<f64> {
    VesselState { position_m: Vector2::new(x, y), heading_rad: psi, velocity: Vector3::new(u, v, r) }
}

#[test]
fn the_case_study_steps_as_the_general_composition_does() {
    let gap = worst_gap(
        Vessel::lauv().unwrap(),
        common::paper_controller(1.0, Mode::Tracking),
        common::paper_initial(),
        Vector2::new(common::CURRENT[0], common::CURRENT[1]),
        0.01,
        6_000,
    );
    // Rounding only: the two differ in the last bits of each stage's sin/cos and in the
    // order of a few products, and the loop is stable, so that does not grow.
    assert!(gap < 1e-12, "worst relative gap over 60 s: {gap:e}");
}

#[test]
fn a_fast_turn_takes_the_library_path_and_matches_too() {
    // Steps that turn 0.4 to 0.6 rad, beyond the 1/16 rad the series is used for and far
    // enough beyond it that the series would be off by 1e-12 or more: this fails if the
    // simulator used the series there (checked by making it always claim to be in range).
    for (r, dt_s) in [(40.0, 0.01), (-60.0, 0.01), (5.0, 0.1)] {
        let gap = worst_gap(
            Vessel::lauv().unwrap(),
            common::paper_controller(1.0, Mode::Tracking),
            state(1.0, -2.0, 0.4, 1.2, 0.1, r),
            Vector2::new(0.1, -0.2),
            dt_s,
            // (Two steps: from such a turn the controller's answer blows the run up in five.)
            2,
        );
        assert!(gap < 1e-13, "r = {r}, dt = {dt_s}: worst relative gap {gap:e}");
    }
}

proptest! {
    #![proptest_config(common::proptest_config(256))]

    /// Any state, heading (wound up over several turns), line, current, hand distance and step
    /// size, on either side of the series' range. (Within tens of metres of the line: from
    /// hundreds, a short hand distance asks for forces that blow the run up in a few steps, as
    /// they should, and the envelope stops it.)
    #[test]
    fn any_hold_step_matches_the_general_composition(
        x in -30.0..30.0f64, y in -30.0..30.0f64, psi in -40.0..40.0f64,
        u in -1.0..3.0f64, v in -1.0..1.0f64, r in -2.0..2.0f64,
        course in -4.0..4.0f64, speed in 0.2..2.0f64, l in 0.5..4.0f64,
        vx in -0.5..0.5f64, vy in -0.5..0.5f64, dt_s in 0.001..0.05f64,
    ) {
        let vessel = Vessel::lauv().unwrap();
        let line = Line::new(Vector2::new(2.0, -3.0), course, speed).unwrap();
        let controller = Controller::new(&vessel, line, l, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
        let gap = worst_gap(vessel, controller, state(x, y, psi, u, v, r), Vector2::new(vx, vy), dt_s, 3);
        prop_assert!(gap < 1e-11, "worst relative gap {:e}", gap);
    }
}

/// A vessel with every entry of eq. (2) in use and off-pattern entries just inside the
/// tolerance of `from_matrices`: the model it keeps has those entries exactly zero, and its
/// plant is the dense product `M^-1 (B f - C(nu) nu - D nu)` of the matrices it reports.
#[test]
fn a_vessel_keeps_exact_structural_zeros_and_its_plant_is_the_dense_product() {
    let mut m = Matrix3::new(25.0, 0.0, 0.0, 0.0, 40.0, 3.0, 0.0, 3.0, 6.0);
    let mut d = Matrix3::new(4.0, 0.0, 0.0, 0.0, 30.0, -8.0, 0.0, 2.5, 12.0);
    let mut b = Matrix3x2::new(1.5, 0.0, 0.0, 20.0, 0.0, -9.0);
    for &(row, col) in &[(0, 1), (0, 2), (1, 0), (2, 0)] {
        m[(row, col)] = 3e-13;
        d[(row, col)] = -2e-12;
    }
    b[(1, 0)] = 1e-13;
    let vessel = Vessel::from_matrices(m, d, b, Frame::Centre).unwrap();
    let inv = vessel.mass().try_inverse().unwrap();
    for &(row, col) in &[(0, 1), (0, 2), (1, 0), (2, 0)] {
        assert_eq!(vessel.mass()[(row, col)], 0.0, "M[{row}][{col}]");
        assert_eq!(vessel.damping()[(row, col)], 0.0, "D[{row}][{col}]");
    }
    for &(row, col) in &[(0, 1), (1, 0), (2, 0)] {
        assert_eq!(vessel.actuation()[(row, col)], 0.0, "B[{row}][{col}]");
    }
    let (mp, dp, bp) = (vessel.mass(), vessel.damping(), vessel.actuation());
    for (i, &(psi, u, vv, r, thrust, rudder)) in
        [(0.3f64, 1.5, -0.2, 0.1, 8.0, 0.2), (-2.0, -0.5, 0.7, -0.9, -3.0, -0.4), (5.0, 2.5, 0.0, 0.02, 0.0, 0.05)].iter().enumerate()
    {
        let y = Vector6::new(10.0, -4.0, psi, u, vv, r);
        let f = Vector2::new(thrust, rudder);
        let current = Vector2::new(0.2, -0.1);
        let nu = Vector3::new(u, vv, r);
        let a = mp[(1, 1)] * vv + mp[(1, 2)] * r;
        let coriolis = Matrix3::new(0.0, 0.0, -a, 0.0, 0.0, mp[(0, 0)] * u, a, -mp[(0, 0)] * u, 0.0);
        let accel = inv * (bp * f - coriolis * nu - dp * nu);
        let (s, co) = psi.sin_cos();
        let expected = Vector6::new(u * co - vv * s + 0.2, u * s + vv * co - 0.1, r, accel.x, accel.y, accel.z);
        let got = vessel.derivative(&y, &f, &current);
        let gap = (got - expected).amax() / expected.amax();
        assert!(gap < 1e-14, "case {i}: {got:?} vs {expected:?}");
    }
}
