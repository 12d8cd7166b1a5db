//! A navigation state at another point of the centre line (an antenna, an IMU, the centre of
//! gravity) and the pivot-point state the controller works with (issue 18, part 4):
//! `VesselState::at_point` / `pivot_from_point` checked by a round trip, against a finite
//! difference of the point's position along a simulated trajectory, and against the transform
//! `Vessel::from_matrices` moves the model by.

mod common;

use common::HeldPlant as Plant;
use common::CURRENT;

use handpos_core::nalgebra::{Matrix3, Vector2, Vector3};
use handpos_core::{Vessel, VesselState};

/// The point `offset_m` ahead of the pivot, computed here from its definition: the pivot
/// point plus `offset_m` along the body x axis (NED, m).
fn point_position(state: &VesselState<f64>, offset_m: f64) -> Vector2<f64> {
    let (s, c) = state.heading_rad.sin_cos();
    state.position_m + Vector2::new(c, s) * offset_m
}

/// Body-frame velocity relative to the water rotated to NED, plus the current: the velocity
/// over the ground (m/s).
fn ground_velocity(heading_rad: f64, u: f64, v: f64) -> Vector2<f64> {
    let (s, c) = heading_rad.sin_cos();
    Vector2::new(c * u - s * v, s * u + c * v) + Vector2::new(CURRENT[0], CURRENT[1])
}

#[test]
fn the_point_state_and_back_is_the_pivot_state() {
    let mut seed = 0x2545_f491_4f6c_dd1du64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    for _ in 0..1000 {
        let state = VesselState {
            position_m: Vector2::new(1000.0 * next(), 1000.0 * next()),
            heading_rad: 10.0 * next(),
            velocity: Vector3::new(2.0 * next(), next(), 0.5 * next()),
        };
        let offset_m = 5.0 * next();
        let point = state.at_point(offset_m);
        assert_eq!(point.heading_rad, state.heading_rad);
        assert_eq!(point.velocity.x, state.velocity.x, "surge is the same at every point");
        assert_eq!(point.velocity.z, state.velocity.z, "so is the yaw rate");
        assert!((point.position_m - point_position(&state, offset_m)).norm() < 1e-12);
        let back = VesselState::pivot_from_point(&point, offset_m);
        assert!((back.position_m - state.position_m).norm() < 1e-9, "{back:?} vs {state:?}");
        assert!((back.velocity - state.velocity).norm() < 1e-12, "{back:?} vs {state:?}");
        assert_eq!(back.heading_rad, state.heading_rad);
    }
    let state = VesselState { position_m: Vector2::new(3.0, -4.0), heading_rad: 0.7, velocity: Vector3::new(1.0, 0.2, 0.1) };
    assert_eq!(state.at_point(0.0), state, "the pivot point itself");
}

#[test]
fn the_point_velocity_is_the_time_derivative_of_its_position_along_a_trajectory() {
    // The LAUV turning hard (10 N, 20 deg of fin) from a straight run, in the current: the
    // velocity over the ground of a point 1.5 m ahead of the pivot and of one 2 m behind it,
    // R(psi) [u, v_A] + V from the point's state, against the central difference of the
    // point's position (from its definition, p + d (cos psi, sin psi)) over two steps. The
    // sway term d r is of the order of 0.1 m/s here; the difference's error is O(dt^2), under 1e-4 m/s here.
    let mut plant = Plant::new(VesselState { position_m: Vector2::zeros(), heading_rad: 0.3, velocity: Vector3::new(1.0, 0.0, 0.0) });
    let f = Vector2::new(10.0, 20f64.to_radians());
    let mut states = Vec::new();
    for _ in 0..6000 {
        states.push(plant.state());
        plant.advance(&f);
    }
    let dt = Plant::DT_S;
    let mut largest_sway_term = 0.0f64;
    for offset_m in [1.5, -2.0] {
        for k in 1..states.len() - 1 {
            let fd = (point_position(&states[k + 1], offset_m) - point_position(&states[k - 1], offset_m)) / (2.0 * dt);
            let point = states[k].at_point(offset_m);
            let v = ground_velocity(point.heading_rad, point.velocity.x, point.velocity.y);
            assert!((fd - v).norm() < 3e-4, "offset {offset_m} m, step {k}: finite difference {fd:?}, state {v:?}");
            largest_sway_term = largest_sway_term.max((offset_m * states[k].velocity.z).abs());
        }
    }
    assert!(largest_sway_term > 0.05, "the trajectory must turn: largest d r {largest_sway_term} m/s");
}

#[test]
fn a_state_at_the_model_origin_moves_as_the_model_does() {
    // Vessel::from_matrices moves the model from its origin O (the LAUV's centre) to the pivot
    // point P with nu_O = T nu_P, T = [[1, 0, 0], [0, 1, -x_P], [0, 0, 1]] (its doc), x_P the
    // pivot offset: the origin's state from the pivot's must carry that velocity, and sit
    // x_P behind it.
    let vessel = Vessel::<f64>::lauv().unwrap();
    let x_p = vessel.pivot_offset_m();
    assert!(x_p > 0.1, "the LAUV's pivot point is ahead of its centre: {x_p}");
    let offset = vessel.offset_from_pivot_m(0.0);
    assert_eq!(offset, -x_p);
    let pivot = VesselState { position_m: Vector2::new(10.0, 20.0), heading_rad: -2.0, velocity: Vector3::new(1.2, -0.1, 0.3) };
    let origin = pivot.at_point(offset);
    let t = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, -x_p, 0.0, 0.0, 1.0);
    assert!((origin.velocity - t * pivot.velocity).norm() < 1e-15);
    let (s, c) = pivot.heading_rad.sin_cos();
    assert!((origin.position_m - (pivot.position_m - Vector2::new(c, s) * x_p)).norm() < 1e-12);
    // An antenna 0.5 m ahead of the centre is 0.5 - x_P ahead of the pivot.
    assert!((vessel.offset_from_pivot_m(0.5) - (0.5 - x_p)).abs() < 1e-15);
    assert_eq!(VesselState::pivot_from_point(&origin, offset).heading_rad, pivot.heading_rad);
}
