//! What an autopilot author needs from a `Mission` (issue 18, part 4): saturation feedback
//! passed through to the controller (anti-windup on a waypoint flight) and the completion of
//! the path. Plant: the LAUV integrated here (RK4 at 0.01 s, input held) in the case study's
//! current (-0.05, 0.16) m/s; l = 1 m, kp 0.5, kv 10, kI 0.007.

mod common;

use common::HeldPlant as Plant;
use common::CURRENT;

use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{ActuatorLimits, Gains, Mission, Mode, OwnedMission, Saturation, Vessel, VesselState, WaypointPath, Waypoints, LegSpeeds};

const DT_S: f64 = Plant::DT_S;
const L_M: f64 = 1.0;

fn gains() -> Gains<f64> {
    Gains::uniform(0.5, 10.0, 0.007)
}

fn mission(waypoints: Waypoints<'_, f64>, mode: Mode, switch_distance_m: f64) -> Mission<'_, f64> {
    Mission::new(&Vessel::lauv().unwrap(), waypoints, L_M, gains(), mode, switch_distance_m).unwrap()
}

/// The vessel with its hand position at `hand_m`, heading `heading_rad`, surging at `u_m_s`.
fn state_with_hand_at(hand_m: Vector2<f64>, heading_rad: f64, u_m_s: f64) -> VesselState<f64> {
    let (s, c) = heading_rad.sin_cos();
    VesselState { position_m: hand_m - Vector2::new(c, s) * L_M, heading_rad, velocity: Vector3::new(u_m_s, 0.0, 0.0) }
}

/// The hand position, computed here from the state (eq. 6c-d).
fn hand(state: &VesselState<f64>) -> Vector2<f64> {
    let (s, c) = state.heading_rad.sin_cos();
    state.position_m + Vector2::new(c, s) * L_M
}

fn points(xy: &[(f64, f64)]) -> Vec<Vector2<f64>> {
    xy.iter().map(|&(x, y)| Vector2::new(x, y)).collect()
}

/// The LAUV's actuators: 0 to 10 N of thrust, +-25 deg of fin.
fn limits() -> ActuatorLimits<f64> {
    ActuatorLimits::new([0.0, 10.0], [-25f64.to_radians(), 25f64.to_radians()]).unwrap()
}

/// Flies `mission` from `initial` for `duration_s` through `limits`, feeding the saturation
/// back when `anti_windup`; returns the largest |current estimate| seen (m/s), the final
/// estimate and the seconds spent at a limit.
fn fly_limited(mission: &mut Mission<'_, f64>, initial: VesselState<f64>, duration_s: f64, anti_windup: bool, limits: Option<ActuatorLimits<f64>>) -> (f64, Vector2<f64>, f64) {
    let mut plant = Plant::new(initial);
    let (mut peak, mut at_limit_s) = (0.0f64, 0.0);
    let steps = (duration_s / DT_S).round() as u64;
    for k in 0..steps {
        let (out, _) = mission.update(k as f64 * DT_S, &plant.state()).unwrap();
        let (applied, saturation) = limits.map_or((out.f, Saturation::NONE), |l| l.apply(&out.f));
        if anti_windup {
            mission.set_saturation(saturation);
        }
        if saturation.any() {
            at_limit_s += DT_S;
        }
        peak = peak.max(out.current_estimate_m_s.unwrap().norm());
        plant.advance(&applied);
    }
    (peak, mission.current_estimate_m_s().unwrap(), at_limit_s)
}

/// Flies `mission` with ideal actuators from `initial` for `duration_s`, handing each update's
/// time, the state it saw and the mission after it to `observe`.
fn fly(mission: &mut Mission<'_, f64>, initial: VesselState<f64>, duration_s: f64, mut observe: impl FnMut(f64, &VesselState<f64>, &Mission<'_, f64>)) {
    let mut plant = Plant::new(initial);
    for k in 0..(duration_s / DT_S).round() as u64 {
        let t_s = k as f64 * DT_S;
        let state = plant.state();
        let (out, _) = mission.update(t_s, &state).unwrap();
        observe(t_s, &state, mission);
        plant.advance(&out.f);
    }
}

#[test]
fn anti_windup_passes_through_a_mission_and_keeps_the_integral_inside_the_unlimited_loops() {
    // A two-leg tracking mission whose reference runs away from a vehicle at rest behind it
    // (100 m astern; 40 m astern and heading the wrong way): the thrust sits at 10 N (and the
    // fin at 25 deg) for tens of seconds. The reference for the integral is the same flight
    // with unlimited actuators (the linear loop of Theorem 1 and its transient): without the
    // saturation fed back the current estimate winds up well past anything that loop reaches;
    // with it, it does not. Both end on the true current (eq. 23 corrected), so anti-windup
    // changes the transient only.
    let pts = points(&[(0.0, 0.0), (150.0, 0.0), (150.0, 150.0)]);
    let current = Vector2::new(CURRENT[0], CURRENT[1]);
    for (hand_x_m, heading_deg) in [(-100.0, 0.0), (-40.0, 180.0)] {
        let initial = state_with_hand_at(Vector2::new(hand_x_m, 0.0), f64::to_radians(heading_deg), 0.0);
        let run = |limits, anti_windup| {
            let mut m = mission(Waypoints::with_speed(&pts, 1.0, 0.0).unwrap(), Mode::Tracking, 0.0);
            fly_limited(&mut m, initial, 600.0, anti_windup, limits)
        };
        let (ideal_peak, ideal_end, ideal_at_limit_s) = run(None, false);
        let (wound_peak, wound_end, at_limit_s) = run(Some(limits()), false);
        let (held_peak, held_end, _) = run(Some(limits()), true);
        eprintln!("start {hand_x_m} m, {heading_deg} deg: peak |V_est| unlimited {ideal_peak:.3}, limited {wound_peak:.3}, anti-windup {held_peak:.3} m/s; {at_limit_s:.1} s at a limit");
        assert_eq!(ideal_at_limit_s, 0.0);
        assert!(at_limit_s > 10.0, "the limits must matter here: {at_limit_s} s at a limit");
        assert!(wound_peak > 1.5 * ideal_peak, "without anti-windup the estimate winds up: {wound_peak} vs {ideal_peak}");
        assert!(held_peak < 1.1 * ideal_peak, "with anti-windup it does not: {held_peak} vs {ideal_peak}");
        for end in [ideal_end, wound_end, held_end] {
            assert!((end - current).norm() < 1e-3, "estimate {end:?} vs the true current {current:?}");
        }
    }
}

#[test]
fn the_saturation_is_kept_across_a_leg_change() {
    let pts = points(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]);
    let mut m = mission(Waypoints::with_speed(&pts, 1.0, 0.0).unwrap(), Mode::Tracking, 0.0);
    let held = Saturation { thrust: handpos_core::Side::Upper, rudder: handpos_core::Side::Lower };
    m.set_saturation(held);
    let state = state_with_hand_at(Vector2::new(0.0, 0.0), 0.0, 1.0);
    m.update(0.0, &state).unwrap();
    let (_, leg) = m.update(15.0, &state).unwrap();
    assert_eq!(leg, 1);
    assert_eq!(m.saturation(), held);
    assert_eq!(m.controller().saturation(), held);
}

#[test]
fn a_tracking_mission_completes_when_the_reference_reaches_the_last_waypoint() {
    // Two legs, 120 m north at 1 m/s, then 150 m (a 3-4-5 triangle: 90 m north, 120 m east)
    // at 1.25 m/s: the reference reaches the last waypoint at 120 / 1 + 150 / 1.25 = 240 s
    // after t0, whatever the vehicle does.
    let pts = points(&[(0.0, 0.0), (120.0, 0.0), (210.0, 120.0)]);
    let speeds = [1.0, 1.25];
    let t0_s = 7.0;
    let end_s = t0_s + 120.0 / 1.0 + ((90.0f64).powi(2) + 120.0f64.powi(2)).sqrt() / 1.25;
    let mut m = mission(Waypoints::new(&pts, LegSpeeds::PerLeg(&speeds), t0_s).unwrap(), Mode::Tracking, 0.0);
    let mut plant = Plant::new(state_with_hand_at(Vector2::new(0.0, 0.0), 0.0, 1.0));
    let (mut first_complete, mut flips) = (None, 0);
    let mut was = false;
    for k in 0..30_000u64 {
        let t_s = t0_s + k as f64 * DT_S;
        let (out, _) = m.update(t_s, &plant.state()).unwrap();
        assert_eq!(m.is_complete(), t_s >= end_s, "at t = {t_s}");
        if m.is_complete() && !was {
            first_complete = Some(t_s);
            flips += 1;
        }
        was = m.is_complete();
        plant.advance(&out.f);
    }
    let first = first_complete.expect("the mission completes");
    assert!(first >= end_s && first < end_s + DT_S, "completed at {first}, predicted {end_s}");
    assert_eq!(flips, 1);
}

#[test]
fn a_path_following_mission_completes_when_h_crosses_the_last_finish_line() {
    // Two legs, 200 m north then 300 m east, switch distance 10 m. Path following drives the
    // hand position's along-line velocity relative to the water to u_d (eq. 34a, at kv = 10
    // 1/s), so on the last leg h moves along it over the ground at u_d + V . t = 1 + 0.16 m/s.
    // Measured 30 s after the switch onto the last leg, the rest of the way to its finish line
    // (300 - 10 m from its first waypoint) then takes (290 - along) / 1.16 s.
    let pts = points(&[(0.0, 0.0), (200.0, 0.0), (200.0, 300.0)]);
    let switch_m = 10.0;
    let ground_speed_m_s = 1.0 + CURRENT[1];
    let mut m = mission(Waypoints::with_speed(&pts, 1.0, 0.0).unwrap(), Mode::PathFollowing, switch_m);
    let (mut switch_s, mut predicted_s, mut completed_s) = (None, None, None);
    fly(&mut m, state_with_hand_at(Vector2::new(0.0, 0.0), 0.0, 1.0), 600.0, |t_s, state, m| {
        let along_last = (hand(state) - pts[1]).dot(&(pts[2] - pts[1]).normalize());
        // The rule, computed here from the state: complete from the first update at which h
        // has reached the last finish line (and latched after it).
        let crossed = along_last >= 300.0 - switch_m;
        if completed_s.is_none() {
            assert_eq!(m.is_complete(), crossed && m.leg() == 1, "at t = {t_s}");
            if m.is_complete() {
                completed_s = Some(t_s);
            }
        } else {
            assert!(m.is_complete(), "latched");
        }
        if m.leg() == 1 && switch_s.is_none() {
            switch_s = Some(t_s);
        }
        if let Some(s) = switch_s
            && predicted_s.is_none()
            && t_s >= s + 30.0
        {
            predicted_s = Some(t_s + (300.0 - switch_m - along_last) / ground_speed_m_s);
        }
    });
    let (predicted, completed) = (predicted_s.unwrap(), completed_s.expect("the mission completes"));
    eprintln!("completed at {completed} s, predicted {predicted} s");
    assert!((completed - predicted).abs() < 0.1, "completed at {completed} s, predicted {predicted} s");
}

#[test]
fn an_owned_mission_flies_as_the_mission_over_the_same_points() {
    let pts = points(&[(0.0, 0.0), (60.0, 0.0), (60.0, 60.0), (0.0, 60.0)]);
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let mut borrowed = mission(Waypoints::with_speed(&pts, 1.0, 0.0).unwrap(), mode, 5.0);
        let path = WaypointPath::new(&pts, LegSpeeds::Uniform(1.0), 0.0, 5.0).unwrap();
        let mut owned = OwnedMission::new(&Vessel::lauv().unwrap(), path, L_M, gains(), mode).unwrap();
        let mut plant = Plant::new(state_with_hand_at(Vector2::new(-5.0, 10.0), 1.0, 0.0));
        for k in 0..30_000u64 {
            let t_s = k as f64 * DT_S;
            let a = borrowed.update(t_s, &plant.state()).unwrap();
            let b = owned.update(t_s, &plant.state()).unwrap();
            assert_eq!(a, b, "{mode:?} at t = {t_s}");
            assert_eq!(borrowed.is_complete(), owned.is_complete());
            plant.advance(&a.0.f);
        }
        assert!(owned.is_complete() && owned.leg() == 2, "{mode:?}");
    }
}

#[test]
fn a_time_going_backwards_leaves_the_mission_unchanged() {
    // On the last leg (h past leg 0's finish line, heading east), then an update earlier than
    // that one with h past the last finish line: refused, and not counted as the completion.
    let pts = points(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]);
    let mut m = mission(Waypoints::with_speed(&pts, 1.0, 0.0).unwrap(), Mode::PathFollowing, 0.0);
    let (_, leg) = m.update(15.0, &state_with_hand_at(Vector2::new(10.0, 5.0), 1.5, 1.0)).unwrap();
    assert_eq!(leg, 1);
    let before = m.clone();
    assert!(m.update(14.0, &state_with_hand_at(Vector2::new(10.0, 20.0), 1.5, 1.0)).is_err());
    assert_eq!(m, before);
    assert!(!m.is_complete());
    m.update(16.0, &state_with_hand_at(Vector2::new(10.0, 20.0), 1.5, 1.0)).unwrap();
    assert!(m.is_complete());
}
