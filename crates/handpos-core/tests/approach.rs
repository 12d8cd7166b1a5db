//! Getting under way (crate::approach): the shaped outer loop is the paper's where it is not
//! active, turns a demand astern into a turn, bounds the closing speed, holds the integral
//! states while active, and a tracking reference waits for a vehicle that cannot keep up.

mod common;

use common::{c, paper_controller, CURRENT};
use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{
    ActuatorLimits, Actuators, Approach, Mode, Plant, QuadraticDamping, RudderLift, Sampling, Simulator, Vessel,
    VesselState, World,
};

fn approach(wait_m: Option<f64>) -> Approach<f64> {
    Approach::new(0.5, 1.0, wait_m).unwrap()
}

fn at(x: f64, y: f64, psi_deg: f64, u: f64) -> VesselState<f64> {
    VesselState { position_m: Vector2::new(x, y), heading_rad: psi_deg.to_radians(), velocity: Vector3::new(u, 0.0, 0.0) }
}

/// Near the steady state nothing is shaped, and the law is eq. (12)'s: the velocity-loop
/// form `-k_v (xi_34 - [u_d, 0] + (k_p e + k_I int e) / k_v)` is the same expression
/// rearranged, so the outputs agree to rounding.
#[test]
fn inactive_shaping_is_the_papers_law() {
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let paper = paper_controller::<f64>(1.0, mode);
        let shaped = paper.clone().with_approach(Some(approach(Some(10.0))));
        // Heading at the crab angle, 0.4 m off the line, 0.3 m behind, a current estimate's
        // worth of integral state: inside every bound.
        let state = at(-1.3, 0.4, -9.0, 1.0);
        let integral = Vector2::new(-5.0, 20.0);
        let t_s = 0.0;
        let a = paper.evaluate(t_s, &state, &integral);
        let b = shaped.evaluate(t_s, &state, &integral);
        assert!(!b.approach_active, "{mode:?}: shaping active near the steady state");
        for (x, y) in [(a.mu.x, b.mu.x), (a.mu.y, b.mu.y), (a.f.x, b.f.x), (a.f.y, b.f.y)] {
            assert!((x - y).abs() <= 1e-12 * (1.0 + x.abs()), "{mode:?}: {x} vs {y}");
        }
    }
}

/// The shaped demand keeps at least the steerage speed along the heading, and a demand dead
/// astern becomes one of the same size to the side (the derivation in crate::approach).
#[test]
fn demand_astern_becomes_a_turn_at_steerage_speed() {
    let shaped = paper_controller::<f64>(1.0, Mode::Tracking).with_approach(Some(approach(None)));
    // At rest on the line facing north, 51 m ahead of the reference (at the origin at t = 0):
    // eq. (12) wants h back south, astern of the vehicle.
    let state = at(50.0, 0.0, 0.0, 0.0);
    let out = shaped.evaluate(0.0, &state, &Vector2::zeros());
    assert!(out.approach_active);
    let paper = paper_controller::<f64>(1.0, Mode::Tracking).evaluate(0.0, &state, &Vector2::zeros());
    assert!(paper.f.x < 0.0, "the paper's law asks for thrust astern here: {}", paper.f.x);
    // The demanded water velocity of h is w = xi_34 + mu / k_v (mu = -k_v (xi_34 - w)); at
    // rest with psi = 0, xi_34 = [0, l r] = 0, so w = mu / k_v.
    let w = out.mu / 10.0;
    // [u_d, 0] - c with c bounded to 1 m/s pointing at +x (h 51 m ahead of the reference):
    // w = [1 - 1, 0] = [0, 0]: along = 0 < 0.5 => w' = [0.5, 0] (side 0 kept as it is).
    assert!((w.x - 0.5).abs() < 1e-12 && w.y.abs() < 1e-12, "{w:?}");
    // Now 50 m ahead with the line's speed 0.2 m/s: w = [0.2 - 1, 0] = [-0.8, 0], dead astern:
    // turned to starboard (sgn(0) = +1) with its size, 0.8 m/s, at 0.5 m/s ahead.
    let slow = common::paper_controller::<f64>(0.2, Mode::Tracking).with_approach(Some(approach(None)));
    let w = slow.evaluate(0.0, &state, &Vector2::zeros()).mu / 10.0;
    assert!((w.x - 0.5).abs() < 1e-12 && (w.y - 0.8).abs() < 1e-12, "{w:?}");
    // The forward part makes the law ask for thrust ahead.
    assert!(slow.evaluate(0.0, &state, &Vector2::zeros()).f.x > 0.0);
}

/// The closing speed is bounded: 100 m off the line the correction is 1 m/s, not
/// k_p |e| / k_v = 5 m/s.
#[test]
fn closing_speed_is_bounded() {
    let shaped = paper_controller::<f64>(1.0, Mode::PathFollowing).with_approach(Some(approach(None)));
    // Heading across the line towards it (psi = -90 deg: h must go to -y), at 1 m/s.
    let state = at(0.0, 100.0, -90.0, 1.0);
    let out = shaped.evaluate(0.0, &state, &Vector2::zeros());
    let w = out.mu / 10.0 + Vector2::new(0.0, -1.0); // + xi_34 = R(psi) [u, 0] = [0, -1]
    // w = [u_d, 0] - c, c = [0, 1] (bounded from k_p 100 / k_v = 5): [1, -1].
    assert!((w.x - 1.0).abs() < 1e-9 && (w.y + 1.0).abs() < 1e-9, "{w:?}");
    assert!(out.approach_active);
}

/// The reference's speed factor g = clamp(2 - d / D, 0, 1) of the distance behind it.
#[test]
fn reference_speed_scale() {
    let a = approach(Some(10.0));
    for (e, g) in [([0.0, 0.0], 1.0), ([-10.0, 0.0], 1.0), ([-15.0, 0.0], 0.5), ([0.0, -20.0], 0.0), ([30.0, 0.0], 1.0), ([5.0, 12.0], 0.8)]
    {
        let got = a.reference_speed_scale(&Vector2::new(e[0], e[1]));
        assert!((got - g).abs() < 1e-15, "{e:?}: {got} != {g}");
    }
    assert_eq!(approach(None).reference_speed_scale(&Vector2::new(-1e3, 0.0)), 1.0);
}

/// A vehicle that does not move, 100 m from the line: the reference stops (g = 0 beyond
/// 2 D = 20 m), so the delay grows with the clock and the reference point stays put.
#[test]
fn reference_waits_for_a_vehicle_that_cannot_keep_up() {
    let mut ctl = paper_controller::<f64>(1.0, Mode::Tracking).with_approach(Some(approach(Some(10.0))));
    let state = at(0.0, 100.0, 0.0, 0.0);
    let first = ctl.update(0.0, &state).unwrap();
    let mut last = first;
    for k in 1..=100 {
        last = ctl.update(0.1 * k as f64, &state).unwrap();
    }
    assert!((ctl.schedule_delay_s() - 10.0).abs() < 1e-9, "{}", ctl.schedule_delay_s());
    assert!((last.schedule_delay_s - 10.0).abs() < 1e-9);
    assert!((last.reference_m - first.reference_m).norm() < 1e-9, "{:?}", last.reference_m);
    // Shaped all the while, so the integral states were held at zero.
    assert_eq!(ctl.integral_m_s(), Vector2::zeros());
    // A reset forgets the delay and puts the line back on its schedule.
    ctl.reset();
    assert_eq!(ctl.schedule_delay_s(), 0.0);
    assert_eq!(ctl.line().t0_s(), 0.0);
}

/// The LAUV with its real actuators (0..10 N ahead only, +-25 deg of fins whose lift grows
/// with u_r |u_r|, quadratic drag) at 10 Hz, starting at rest facing away from the line's
/// reference: the paper's law asks for thrust astern, gets none and never reaches the line;
/// the shaped law turns, gets there and converges, the reference having waited for it.
#[test]
fn lauv_with_real_actuators_gets_under_way_from_a_start_facing_away() {
    let run = |shaping: Option<Approach<f64>>, mode: Mode| {
        let vessel = Vessel::<f64>::lauv().unwrap();
        let plant = Plant::new(vessel.clone(), Some(QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 }), RudderLift::SpeedSquared)
            .unwrap();
        let limits = ActuatorLimits::new([0.0, 10.0], [-(25f64.to_radians()), 25f64.to_radians()]).unwrap();
        let world = World::paper(Vector2::new(c(CURRENT[0]), c(CURRENT[1]))).unwrap().with_actuators(Actuators::Limited(limits), true);
        let controller = paper_controller::<f64>(1.0, mode).with_approach(shaping);
        // 60 m east of the line (which runs north from the origin), facing south: the
        // reference moves north, away from the bow.
        let start = at(0.0, 60.0, 180.0, 0.0);
        let mut sim = Simulator::in_world(plant, controller, world, None, start, 0.1, Sampling::Hold, 0.0).unwrap();
        let steps = 9000; // 900 s
        let mut worst_tail = 0.0f64;
        for k in 0..steps {
            let s = sim.step().unwrap();
            // Path following has no schedule, so its along-track error is not judged.
            let e = if mode == Mode::Tracking { s.error_m.norm() } else { s.error_m.y.abs() };
            if k >= steps - 900 {
                worst_tail = worst_tail.max(e);
            }
        }
        (worst_tail, sim.autopilot().schedule_delay_s())
    };
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let wait = if mode == Mode::Tracking { Some(10.0) } else { None };
        let (paper_tail, _) = run(None, mode);
        let (shaped_tail, delay) = run(Some(approach(wait)), mode);
        assert!(shaped_tail < 0.05, "{mode:?}: the shaped run is still {shaped_tail} m off over the last 90 s");
        assert!(paper_tail > 10.0, "{mode:?}: the paper's law reached the line too ({paper_tail} m)");
        if mode == Mode::Tracking {
            assert!(delay > 0.0, "the reference did not wait");
        }
    }
}

/// A mission whose reference waits changes legs by its delayed schedule: with the vehicle held
/// 50 m off the first leg (g = 0), the reference never reaches the leg's end, so the mission
/// stays on leg 0 and is not complete long after the schedule says it should have finished.
#[test]
fn a_waiting_mission_changes_legs_by_its_delayed_schedule() {
    use handpos_core::{Gains, LegSpeeds, Mission, Waypoints};
    let points = [Vector2::new(0.0, 0.0), Vector2::new(20.0, 0.0), Vector2::new(20.0, 20.0)];
    let waypoints = Waypoints::new(&points, LegSpeeds::Uniform(1.0), 0.0).unwrap();
    let gains = Gains::uniform(0.5, 10.0, 0.007);
    let mut waiting = Mission::new(&Vessel::lauv().unwrap(), waypoints, 1.0, gains, Mode::Tracking, 0.0).unwrap();
    waiting.set_approach(Some(approach(Some(10.0))));
    let mut scheduled = Mission::new(&Vessel::lauv().unwrap(), waypoints, 1.0, gains, Mode::Tracking, 0.0).unwrap();
    let far = at(0.0, 50.0, 0.0, 0.0);
    for k in 0..=600 {
        let t_s = 0.1 * k as f64;
        waiting.update(t_s, &far).unwrap();
        scheduled.update(t_s, &far).unwrap();
    }
    // 60 s: the schedule (20 m + 20 m at 1 m/s) has ended; the waiting reference has not moved.
    assert!(scheduled.is_complete() && scheduled.leg() == 1);
    assert!(!waiting.is_complete() && waiting.leg() == 0);
    assert!((waiting.controller().schedule_delay_s() - 60.0).abs() < 1e-9);
}
