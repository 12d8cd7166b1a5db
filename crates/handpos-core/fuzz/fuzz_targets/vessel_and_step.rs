//! Bytes -> vessel matrices, line, gains, hand distance, current, initial state, dt, t0 ->
//! `Vessel::from_matrices`, `Controller::new`, `check_conditions`, `Controller::update`,
//! `Simulator::new` and 100 steps, in f64 and in f32. Whatever the bytes, nothing may panic;
//! what is built must be sane, and a run may only stop with `Error::Diverged`.
//!
//! Each number takes a selector byte: the LAUV case-study value for that slot, a special value
//! (NaN, inf, 1e300, 1e-300, subnormal, ...), a raw f64 from the next 8 bytes, or the case-study
//! value scaled by a factor in (0, 3). Missing bytes read as 0, so the empty input is the case
//! study itself and short inputs perturb it a little: most inputs get past validation and run.
#![no_main]

use handpos_core::nalgebra::{self, Matrix3, Matrix3x2, Vector2, Vector3};
use handpos_core::{
    Controller, Error, Frame, Gains, Line, Mode, Real, Sampling, Simulator, Vessel, VesselState,
    check_conditions,
};
use libfuzzer_sys::fuzz_target;

/// The case study: LAUV at its centre (M, D row-major, then B row-major), line, gains, l,
/// current, initial state, dt, t0.
const BASELINE: [f64; 46] = [
    // mass (9)
    19.0, 0.0, 0.0, 0.0, 34.0, 0.0, 0.0, 0.0, 2.1,
    // damping (9)
    2.4, 0.0, 0.0, 0.0, 23.0, -11.5, 0.0, 3.1, 9.7,
    // actuation 3x2 (6)
    1.0, 0.0, 0.0, 19.2, 0.0, -7.68,
    // line: start x, start y, course, speed (4)
    0.0, 0.0, 0.0, 1.0,
    // gains kp, kv, ki (6), hand distance (1)
    0.5, 0.5, 10.0, 10.0, 0.007, 0.007, 1.0,
    // current (2)
    -0.05, 0.16,
    // initial state x, y, psi, u_r, v_r, r (6)
    -10.707, 49.293, 0.785, 0.0, 0.0, 0.0,
    // dt, t0, duration for steps_for (3)
    0.01, 0.0, 1.0,
];

const SPECIAL: [f64; 16] = [
    0.0, -0.0, 1.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300, -1e300, 1e-300,
    f64::MIN_POSITIVE, 5e-324, f64::MAX, 1e-9, 1e9, 3.0e38,
];

struct Input<'a>(&'a [u8]);

impl Input<'_> {
    fn byte(&mut self) -> u8 {
        match self.0.split_first() {
            Some((&b, rest)) => {
                self.0 = rest;
                b
            }
            None => 0,
        }
    }

    fn number(&mut self, baseline: f64) -> f64 {
        match self.byte() % 4 {
            0 => baseline,
            1 => SPECIAL[usize::from(self.byte()) % SPECIAL.len()],
            2 => {
                let mut bytes = [0u8; 8];
                for b in &mut bytes {
                    *b = self.byte();
                }
                f64::from_le_bytes(bytes)
            }
            _ => baseline * (f64::from(self.byte()) + 1.0) / 86.0,
        }
    }
}

fn finite<T: Real>(xs: &[T]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

fn exercise<T: Real>(v: &[f64; 46], flags: u8) {
    let n = |i: usize| -> T { nalgebra::convert(v[i]) };
    let frame = if flags & 1 == 0 { Frame::Centre } else { Frame::Pivot };
    let mode = if flags & 2 == 0 { Mode::Tracking } else { Mode::PathFollowing };
    let sampling = if flags & 4 == 0 { Sampling::Hold } else { Sampling::Continuous };

    let mass = Matrix3::from_fn(|r, c| n(3 * r + c));
    let damping = Matrix3::from_fn(|r, c| n(9 + 3 * r + c));
    let actuation = Matrix3x2::from_fn(|r, c| n(18 + 2 * r + c));
    let vessel = match Vessel::from_matrices(mass, damping, actuation, frame) {
        Ok(vessel) => vessel,
        Err(e) => return drop(e.to_string()),
    };
    let k = vessel.coefficients();
    assert!(k.det > T::zero() && k.m11 > T::zero(), "accepted a vessel with det {:?}", k.det);
    assert!(finite(&[k.x1, k.x2, k.y1, k.y2, k.tau_u_per_thrust, k.tau_r_per_rudder]));
    assert!(k.tau_u_per_thrust != T::zero() && k.tau_r_per_rudder != T::zero());
    assert!(vessel.pivot_offset_m().is_finite());
    // Moving the model to the pivot point (T' M T, det T = 1) leaves the sway-yaw determinant
    // m22 m33 - m23^2 as it was, up to the rounding of the terms it is the difference of; and
    // it makes those terms at most 1 + 2 R^2 + 4 R times larger (R = MAX_PIVOT_RADII = 100).
    // Far pivot points used to inflate them until the determinant was lost to cancellation.
    let cvt = |x: f64| -> T { nalgebra::convert(x) };
    let m23 = (mass[(1, 2)] + mass[(2, 1)]) * cvt(0.5);
    let det_given = mass[(1, 1)] * mass[(2, 2)] - m23 * m23;
    let terms_given = (mass[(1, 1)] * mass[(2, 2)]).abs() + m23 * m23;
    let terms_pivot = (k.m22 * k.m33).abs() + k.m23 * k.m23;
    let rounding = cvt(16.0) * T::default_epsilon() * (terms_given + terms_pivot);
    assert!((k.det - det_given).abs() <= rounding, "det {:?} at the pivot, {:?} given", k.det, det_given);
    assert!(terms_pivot <= cvt(3e4) * terms_given, "terms {terms_pivot:?} at the pivot, {terms_given:?} given");

    let line = match Line::new(Vector2::new(n(24), n(25)), n(26), n(27)) {
        Ok(line) => line,
        Err(e) => return drop(e.to_string()),
    };
    let gains = Gains {
        kp: Vector2::new(n(28), n(29)),
        kv: Vector2::new(n(30), n(31)),
        ki: Vector2::new(n(32), n(33)),
    };
    let controller = match Controller::new(&vessel, line, n(34), gains, mode) {
        Ok(controller) => controller,
        Err(e) => return drop(e.to_string()),
    };
    let current = Vector2::new(n(35), n(36));
    if let Ok(report) = check_conditions(&controller, current) {
        let _ = (report.ok(), report.failures().count());
    }

    let state = VesselState {
        position_m: Vector2::new(n(37), n(38)),
        heading_rad: n(39),
        velocity: Vector3::new(n(40), n(41), n(42)),
    };
    // Times are f64 whatever T (the controller's clock).
    let (dt, t0) = (n(43), v[44]);
    let mut sampled = controller.clone();
    match sampled.update(t0, &state) {
        Ok(out) => assert!(finite(out.tau.as_slice()) && finite(out.f.as_slice()), "update returned {out:?}"),
        Err(e) => drop(e.to_string()),
    }
    let f = Vector2::new(n(35), n(36));
    let _ = (vessel.tau_from_f(&f), vessel.f_from_tau(&f), vessel.derivative(&state.to_vector(), &f, &current));

    let mut sim = match Simulator::new(vessel, controller, current, state, dt, sampling, t0) {
        Ok(sim) => sim,
        Err(e) => return drop(e.to_string()),
    };
    let _ = sim.steps_for(n(45)).map_err(|e| e.to_string());
    for _ in 0..100 {
        let before = sim.sample().step;
        match sim.step() {
            Ok(s) => {
                assert_eq!(s.step, before + 1);
                assert!(finite(s.state.to_vector().as_slice()), "a step returned a non-finite state");
            }
            Err(Error::Diverged { step, .. }) => {
                assert_eq!(step, before + 1, "divergence names the step that failed");
                assert_eq!(sim.sample().step, before, "the simulator keeps its last good sample");
                break;
            }
            Err(other) => panic!("a step failed with {other}, not a divergence"),
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let mut input = Input(data);
    let flags = input.byte();
    let mut values = [0.0; 46];
    for (value, baseline) in values.iter_mut().zip(BASELINE) {
        *value = input.number(baseline);
    }
    exercise::<f64>(&values, flags);
    exercise::<f32>(&values, flags);
});
