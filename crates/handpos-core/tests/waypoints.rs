//! Waypoint paths and missions (the piecewise-linear trajectories of the paper's Sec. I/IV):
//! the geometry of the time-parametrised reference computed again here, and closed-loop runs
//! of a `Mission` against a plant integrated here (RK4 at 0.01 s, input held), LAUV, l = 1 m,
//! kp 0.5, kv 10, kI 0.007, current (-0.05, 0.16) m/s.

mod alloc_count;
mod common;

use alloc_count::allocations_during;
use common::HeldPlant as Plant;

use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::verdict::wrap_pi;
use handpos_core::{ControlOutput, Error, Gains, LegSpeeds, Mission, Mode, Vessel, VesselState, Waypoints};

const DT_S: f64 = Plant::DT_S;
const L_M: f64 = 1.0;
const CURRENT: [f64; 2] = [-0.05, 0.16];

fn current() -> Vector2<f64> {
    Vector2::new(CURRENT[0], CURRENT[1])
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

fn mission(waypoints: Waypoints<'_, f64>, mode: Mode, switch_distance_m: f64) -> Mission<'_, f64> {
    let vessel = Vessel::<f64>::lauv().unwrap();
    Mission::new(&vessel, waypoints, L_M, Gains::uniform(0.5, 10.0, 0.007), mode, switch_distance_m).unwrap()
}

/// One step of a run: the state the mission saw, its output and its leg.
struct Record {
    k: u64,
    t_s: f64,
    state: VesselState<f64>,
    leg: usize,
    out: ControlOutput<f64>,
}

/// Flies `mission` from `initial` at t = 0 for `steps` steps, handing each step to `observe`.
fn fly(mission: &mut Mission<'_, f64>, initial: VesselState<f64>, steps: u64, mut observe: impl FnMut(&Record)) -> Plant {
    let mut plant = Plant::new(initial);
    for k in 0..steps {
        let t_s = k as f64 * DT_S;
        let state = plant.state();
        let (out, leg) = mission.update(t_s, &state).unwrap();
        observe(&Record { k, t_s, state, leg, out });
        plant.advance(&out.f);
    }
    plant
}

/// Signed distance of `p` from the line through `a`, `b` (to starboard of a -> b, m).
fn cross_track(a: Vector2<f64>, b: Vector2<f64>, p: Vector2<f64>) -> f64 {
    let d = (b - a).normalize();
    let q = p - a;
    d.x * q.y - d.y * q.x
}

/// Along-track distance of `p` from `a` towards `b` (m).
fn along_track(a: Vector2<f64>, b: Vector2<f64>, p: Vector2<f64>) -> f64 {
    (p - a).dot(&(b - a).normalize())
}

/// A lawnmower: 4 legs of 200 m north/south joined by 3 of 40 m east, 90 deg turns.
fn lawnmower() -> [Vector2<f64>; 8] {
    [(0.0, 0.0), (200.0, 0.0), (200.0, 40.0), (0.0, 40.0), (0.0, 80.0), (200.0, 80.0), (200.0, 120.0), (0.0, 120.0)]
        .map(|(x, y)| Vector2::new(x, y))
}

/// A deterministic pseudo-random number in [0, 1) (64-bit LCG, top bits).
fn lcg(seed: &mut u64) -> f64 {
    *seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (*seed >> 11) as f64 / (1u64 << 53) as f64
}

// --- geometry -------------------------------------------------------------------------------

#[test]
fn leg_at_time_puts_the_reference_on_the_polyline_at_the_arc_length_flown() {
    let mut seed = 11;
    let mut points = [Vector2::zeros(); 12];
    let mut speeds = [0.0; 11];
    for i in 1..points.len() {
        let (len, course) = (5.0 + 75.0 * lcg(&mut seed), -3.2 + 6.4 * lcg(&mut seed));
        points[i] = points[i - 1] + Vector2::new(course.cos(), course.sin()) * len;
        speeds[i - 1] = 0.3 + 2.2 * lcg(&mut seed);
    }
    let t0_s = 3600.0;
    let path = Waypoints::new(&points, LegSpeeds::PerLeg(&speeds), t0_s).unwrap();
    // Recomputed here: lengths, the time each waypoint is passed, the total.
    let lengths: Vec<f64> = points.windows(2).map(|w| (w[1] - w[0]).norm()).collect();
    let mut passes = vec![t0_s];
    for i in 0..lengths.len() {
        passes.push(passes[i] + lengths[i] / speeds[i]);
    }
    for (i, pass) in passes.iter().take(lengths.len()).enumerate() {
        assert!((path.leg_start_s(i).unwrap() - pass).abs() < 1e-9, "leg {i}");
    }
    let end_s = passes[lengths.len()];
    let (mut worst, mut n) = (0.0f64, 0);
    for j in 0..=20_000 {
        let t_s = t0_s - 20.0 + (end_s + 50.0 - (t0_s - 20.0)) * j as f64 / 20_000.0;
        // Arc length flown: speed times the time spent on each leg (the first leg backwards
        // before t0, the last one on for ever).
        let last = lengths.len() - 1;
        let arc: f64 = (0..=last)
            .map(|i| {
                let spent = t_s - passes[i];
                let spent = if i == 0 { spent.min(lengths[0] / speeds[0]) } else { spent.max(0.0) };
                speeds[i] * if i == last { spent } else { spent.min(lengths[i] / speeds[i]) }
            })
            .sum();
        // The point at that arc length on the polyline (extended at both ends), and its leg.
        let (mut leg, mut s) = (0, arc);
        while leg < last && s >= lengths[leg] {
            s -= lengths[leg];
            leg += 1;
        }
        let expected = points[leg] + (points[leg + 1] - points[leg]) * (s / lengths[leg]);
        let (got_leg, line) = path.leg_at_time(t_s).unwrap();
        let got = line.point(t_s);
        // Away from the waypoint instants (where rounding may pick either side) the legs agree.
        if passes.iter().all(|p| (t_s - p).abs() > 1e-6) {
            assert_eq!(got_leg, leg, "t = {t_s}");
            n += 1;
        }
        worst = worst.max((got - expected).norm());
        assert_eq!(path.reference_m(t_s).unwrap(), got);
    }
    eprintln!("worst distance from the polyline point at the arc length flown: {worst:e} m ({n} legs checked)");
    assert!(worst < 1e-9, "{worst}");
    // Continuity: just before and after each waypoint the reference is at the waypoint, and
    // at the pass itself the new leg is active with its start there.
    for i in 1..lengths.len() {
        let t_i = path.leg_start_s(i).unwrap();
        let (before, after) = (path.reference_m(t_i - 1e-6).unwrap(), path.reference_m(t_i + 1e-6).unwrap());
        assert!((before - points[i]).norm() < 3e-6 && (after - points[i]).norm() < 3e-6, "waypoint {i}");
        let (leg, line) = path.leg_at_time(t_i).unwrap();
        assert_eq!(leg, i);
        assert_eq!((line.start_m(), line.t0_s(), line.speed_m_s()), (points[i], t_i, speeds[i]));
        let d = points[i + 1] - points[i];
        assert!((line.course_rad() - d.y.atan2(d.x)).abs() < 1e-15);
    }
}

#[test]
fn a_single_precision_path_has_the_same_schedule_and_points() {
    let points64 = lawnmower();
    let points32 = points64.map(|p| p.cast::<f32>());
    let (p64, p32) = (Waypoints::with_speed(&points64, 1.0, 1e5).unwrap(), Waypoints::with_speed(&points32, 1.0f32, 1e5).unwrap());
    for i in 0..p64.leg_count() {
        assert_eq!(p64.leg_start_s(i), p32.leg_start_s(i), "leg {i}");
    }
    // At a clock of 1e5 s, 10 ms apart: f32 resolves the step (only t - t0 of a leg is in T).
    let t_s = 1e5 + 777.01;
    let (a, b) = (p64.reference_m(t_s).unwrap(), p32.reference_m(t_s).unwrap().cast::<f64>());
    assert!((a - b).norm() < 1e-4, "{a:?} vs {b:?}");
    let b2 = p32.reference_m(t_s + 0.01).unwrap().cast::<f64>();
    assert!(((b2 - b).norm() - 0.01).abs() < 1e-4, "{}", (b2 - b).norm());
}

#[test]
fn construction_names_the_offending_index() {
    let p = lawnmower();
    let index_of = |e: Error| match e {
        Error::InvalidWaypoint { index, .. } => Some(index),
        _ => None,
    };
    let mut dup = p;
    dup[4] = dup[3];
    assert_eq!(index_of(Waypoints::with_speed(&dup, 1.0, 0.0).unwrap_err()), Some(4));
    let mut nan = p;
    nan[5].y = f64::NAN;
    assert_eq!(index_of(Waypoints::with_speed(&nan, 1.0, 0.0).unwrap_err()), Some(5));
    let speeds = [1.0, 1.0, 0.5, -1.0, 1.0, 1.0, 1.0];
    let e = Waypoints::new(&p, LegSpeeds::PerLeg(&speeds), 0.0).unwrap_err();
    assert_eq!(index_of(e.clone()), Some(3));
    assert!(e.to_string().contains("leg speed (m/s) at index 3"), "{e}");
    let zero = [1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0];
    assert_eq!(index_of(Waypoints::new(&p, LegSpeeds::PerLeg(&zero), 0.0).unwrap_err()), Some(2));
    assert!(matches!(Waypoints::with_speed(&p, 0.0, 0.0), Err(Error::InvalidWaypoint { .. })));
    assert!(matches!(
        Waypoints::new(&p, LegSpeeds::PerLeg(&speeds[..5]), 0.0),
        Err(Error::InvalidParameter { name: "number of leg speeds", .. })
    ));
    assert!(matches!(Waypoints::with_speed(&p[..1], 1.0, 0.0), Err(Error::InvalidParameter { name: "number of waypoints", .. })));
    assert!(matches!(Waypoints::with_speed(&p, 1.0, f64::INFINITY), Err(Error::NonFinite { .. })));
    // A leg too long for its speed to be scheduled.
    let far = [Vector2::zeros(), Vector2::new(1e150, 0.0)];
    assert!(matches!(Waypoints::with_speed(&far, 1e-200, 0.0), Err(Error::InvalidWaypoint { index: 0, .. })));
    // The mission refuses a switch distance that would swallow a leg (leg 1 is 40 m).
    let path = Waypoints::with_speed(&p, 1.0, 0.0).unwrap();
    let vessel = Vessel::<f64>::lauv().unwrap();
    let g = Gains::uniform(0.5, 10.0, 0.007);
    let e = Mission::new(&vessel, path, 1.0, g, Mode::PathFollowing, 40.0).unwrap_err();
    assert_eq!(index_of(e), Some(1));
    assert!(Mission::new(&vessel, path, 1.0, g, Mode::PathFollowing, -1.0).is_err());
    assert!(Mission::new(&vessel, path, 1.0, g, Mode::PathFollowing, 39.0).is_ok());
    assert!(path.leg_line(7).is_err() && path.leg_line(6).is_ok());
}

// --- closed loop ----------------------------------------------------------------------------

/// Where a run changed legs: the step, the leg before and after, and the states of the step
/// before and of the step itself.
struct Switch {
    k: u64,
    t_s: f64,
    from: usize,
    to: usize,
    before: VesselState<f64>,
    at: VesselState<f64>,
    estimate_before: Option<Vector2<f64>>,
    estimate_at: Option<Vector2<f64>>,
}

/// What a lawnmower run showed, per leg and at the end.
struct Run {
    switches: Vec<Switch>,
    /// Cross-track error of h from each leg at the last step it was active (computed here).
    leg_end_cross_m: Vec<f64>,
    /// The last time h was 0.05 m or more off the last leg.
    last_off_s: f64,
    /// The cross-track error of h from the last leg at the end (computed here).
    end_cross_m: f64,
    /// Largest |current estimate - current| from `converged_s` on (tracking).
    worst_estimate_m_s: f64,
}

fn run(points: &[Vector2<f64>], mode: Mode, switch_distance_m: f64, initial: VesselState<f64>, duration_s: f64, converged_s: f64) -> Run {
    let path = Waypoints::with_speed(points, 1.0, 0.0).unwrap();
    let mut m = mission(path, mode, switch_distance_m);
    let mut switches = Vec::new();
    let mut leg_end_cross_m = vec![f64::NAN; points.len() - 1];
    let mut last_off_s = f64::NAN;
    let (mut prev, mut prev_leg, mut prev_estimate) = (initial, 0, None);
    let mut worst_estimate_m_s = 0.0f64;
    let plant = fly(&mut m, initial, (duration_s / DT_S).round() as u64, |r| {
        if r.leg != prev_leg {
            switches.push(Switch {
                k: r.k,
                t_s: r.t_s,
                from: prev_leg,
                to: r.leg,
                before: prev,
                at: r.state,
                estimate_before: prev_estimate,
                estimate_at: r.out.current_estimate_m_s,
            });
        }
        let h = hand(&r.state);
        let cross = cross_track(points[r.leg], points[r.leg + 1], h);
        leg_end_cross_m[r.leg] = cross;
        if r.leg == points.len() - 2 && cross.abs() >= 0.05 {
            last_off_s = r.t_s;
        }
        // The controller's cross-track error is that of h from the active leg.
        assert!((r.out.error_m.y - cross).abs() < 1e-9, "t = {}", r.t_s);
        if let Some(e) = r.out.current_estimate_m_s
            && r.t_s >= converged_s
        {
            worst_estimate_m_s = worst_estimate_m_s.max((e - current()).norm());
        }
        (prev, prev_leg, prev_estimate) = (r.state, r.leg, r.out.current_estimate_m_s);
    });
    let n = points.len();
    let end_cross_m = cross_track(points[n - 2], points[n - 1], hand(&plant.state()));
    Run { switches, leg_end_cross_m, last_off_s, end_cross_m, worst_estimate_m_s }
}

/// The time the reference passes each waypoint at 1 m/s, computed here.
fn passes_s(points: &[Vector2<f64>]) -> Vec<f64> {
    let mut t = vec![0.0];
    for w in points.windows(2) {
        t.push(t[t.len() - 1] + (w[1] - w[0]).norm());
    }
    t
}

#[test]
fn lawnmower_tracking_reaches_every_leg_at_its_time_and_settles_on_the_last() {
    let p = lawnmower();
    let passes = passes_s(&p);
    // Until the reference reaches the last waypoint, at 920 s.
    let r = run(&p, Mode::Tracking, 0.0, state_with_hand_at(p[0], 0.0, 1.0), passes[7], 200.0);
    let legs: Vec<(usize, usize)> = r.switches.iter().map(|s| (s.from, s.to)).collect();
    assert_eq!(legs, (0..6).map(|i| (i, i + 1)).collect::<Vec<_>>());
    // Each switch at the first step at or after the time the reference passes the waypoint.
    for s in &r.switches {
        assert!(s.t_s >= passes[s.to] - 1e-9 && s.t_s - DT_S < passes[s.to] - 1e-9, "leg {} at {} s", s.to, s.t_s);
    }
    eprintln!(
        "tracking: cross-track at the end of each leg {:?} m, at the last waypoint {:e} m, last 0.05 m off at {} s",
        r.leg_end_cross_m, r.end_cross_m, r.last_off_s
    );
    // Every leg reached: h on it by the time it ends (the first leg starts with no estimate of
    // the current, the others with the carried one).
    for (i, d) in r.leg_end_cross_m.iter().enumerate() {
        assert!(d.abs() < if i == 0 { 0.2 } else { 0.02 }, "leg {i}: {d}");
    }
    assert!(r.end_cross_m.abs() < 0.05, "{}", r.end_cross_m);
}

#[test]
fn lawnmower_path_following_switches_at_the_finish_lines_and_settles_on_the_last() {
    let p = lawnmower();
    let switch_distance_m = 5.0;
    // Path following's cross-track integral relearns the current across each new leg (set_line
    // keeps only the part of the old cross current the new leg sees: none after a 90 deg
    // turn), so the run goes on 300 s past the last waypoint's schedule.
    let r = run(&p, Mode::PathFollowing, switch_distance_m, state_with_hand_at(p[0], 0.0, 1.0), passes_s(&p)[7] + 300.0, 0.0);
    let legs: Vec<(usize, usize)> = r.switches.iter().map(|s| (s.from, s.to)).collect();
    assert_eq!(legs, (0..6).map(|i| (i, i + 1)).collect::<Vec<_>>());
    // The rule, from the states the mission saw: h's along-track distance on the old leg
    // reached L - R at the switching step and not at the step before.
    for s in &r.switches {
        let (a, b) = (p[s.from], p[s.from + 1]);
        let finish = (b - a).norm() - switch_distance_m;
        let (at, before) = (along_track(a, b, hand(&s.at)), along_track(a, b, hand(&s.before)));
        eprintln!("switch {} -> {} at step {} (t = {:.2} s): along {before:.4} -> {at:.4} m, finish line at {finish} m", s.from, s.to, s.k, s.t_s);
        assert!(at >= finish && before < finish, "{before} -> {at} vs {finish}");
    }
    eprintln!(
        "path following: cross-track at the end of each leg {:?} m, at the end {:e} m, last 0.05 m off at {} s",
        r.leg_end_cross_m, r.end_cross_m, r.last_off_s
    );
    // The long legs are reached; the 40 m legs, left 5 m before their end while h is still
    // coming round the corner, to within a metre and a half.
    for (i, d) in r.leg_end_cross_m.iter().enumerate() {
        assert!(d.abs() < if i % 2 == 0 { 0.5 } else { 1.5 }, "leg {i}: {d}");
    }
    assert!(r.end_cross_m.abs() < 0.05, "{}", r.end_cross_m);
}

#[test]
fn a_vessel_far_off_a_short_first_leg_still_switches_where_a_circle_of_acceptance_never_fires() {
    // LSTS DUNE issue 93: a 20 m first leg, the vessel 100 m to its side. h gets past the
    // leg's end long before it gets near the path; with R = 0 the finish line is the line
    // across the leg through its end waypoint (ArduPilot's).
    let p = [(0.0, 0.0), (20.0, 0.0), (150.0, -60.0), (350.0, -60.0)].map(|(x, y)| Vector2::new(x, y));
    let r = run(&p, Mode::PathFollowing, 0.0, state_with_hand_at(Vector2::new(0.0, 100.0), 0.0, 1.0), 800.0, 0.0);
    let legs: Vec<(usize, usize)> = r.switches.iter().map(|s| (s.from, s.to)).collect();
    assert_eq!(legs, vec![(0, 1), (1, 2)]);
    let first = &r.switches[0];
    let (at, before) = (along_track(p[0], p[1], hand(&first.at)), along_track(p[0], p[1], hand(&first.before)));
    let off = cross_track(p[0], p[1], hand(&first.at));
    eprintln!("switch 0 -> 1 at t = {:.2} s: along {before:.4} -> {at:.4} m, {off:.2} m off the leg", first.t_s);
    assert!(at >= 20.0 && before < 20.0);
    assert!(off.abs() > 25.0, "{off}");
    // A mission waiting for h to enter a circle of acceptance of 10 m round the first leg's
    // end would follow the first leg on (the path of that leg alone) and never enter it.
    let path = Waypoints::with_speed(&p[..2], 1.0, 0.0).unwrap();
    let mut m = mission(path, Mode::PathFollowing, 0.0);
    let mut nearest = f64::INFINITY;
    fly(&mut m, state_with_hand_at(Vector2::new(0.0, 100.0), 0.0, 1.0), 80_000, |rec| {
        nearest = nearest.min((hand(&rec.state) - p[1]).norm());
    });
    eprintln!("nearest approach of h to waypoint 1 on the first leg alone: {nearest:.2} m; cross-track at the end {:e} m", r.end_cross_m);
    assert!(nearest > 10.0, "{nearest}");
    assert!(r.end_cross_m.abs() < 0.05, "{}", r.end_cross_m);
}

/// The reverse leg: out 200 m north, back 300 m south (a 180 deg turn at waypoint 1).
fn reverse() -> [Vector2<f64>; 3] {
    [Vector2::new(0.0, 0.0), Vector2::new(200.0, 0.0), Vector2::new(-100.0, 0.0)]
}

#[test]
fn a_reverse_leg_settles_to_the_wrapped_heading_without_a_spin() {
    let p = reverse();
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let path = Waypoints::with_speed(&p, 1.0, 0.0).unwrap();
        assert_eq!(path.leg_course_rad(1), Some(core::f64::consts::PI));
        let mut m = mission(path, mode, 0.0);
        let (mut switch, mut total_turn, mut prev_psi) = (None, 0.0f64, 0.0);
        let plant = fly(&mut m, state_with_hand_at(p[0], 0.0, 1.0), 60_000, |r| {
            if r.leg == 1 {
                let psi = r.state.heading_rad;
                match switch {
                    None => switch = Some(psi),
                    Some(_) => total_turn += (psi - prev_psi).abs(),
                }
                prev_psi = psi;
            }
        });
        let end = plant.state();
        let psi_switch = switch.unwrap();
        // Independently: at steady state v_r = r = 0, so the vessel heads along its velocity
        // through the water. Tracking: h moves at u_d over ground; path following: at u_d
        // through the water along the leg, and still across it over ground.
        let (along, cross) = (Vector2::new(-1.0, 0.0), Vector2::new(0.0, -1.0));
        let water = match mode {
            Mode::Tracking => along * 1.0 - current(),
            _ => along * 1.0 - cross * cross.dot(&current()),
        };
        let expected = water.y.atan2(water.x);
        let predicted = m.predicted_steady_heading_rad(current()).unwrap();
        let unwrapped = path.leg_course_rad(1).unwrap() + m.heading_error_rad(expected);
        eprintln!(
            "{mode:?}: heading at the switch {psi_switch:.4}, at the end {:.4} rad (r = {:e}); expected {expected:.4}, predicted {predicted:.4}; total turn {total_turn:.4} rad",
            end.heading_rad, end.velocity.z
        );
        // The prediction is wrapped: course pi plus a positive crab angle would be beyond pi.
        assert!(unwrapped > core::f64::consts::PI, "{unwrapped}");
        assert!((predicted - expected).abs() < 1e-9, "{predicted} vs {expected}");
        assert!(wrap_pi(end.heading_rad - expected).abs() < 1e-3, "{} vs {expected}", end.heading_rad);
        // The heading error of the mission is the crab angle, small, not a turn off.
        assert!((m.heading_error_rad(end.heading_rad) - m.heading_error_rad(expected)).abs() < 1e-3);
        // No spin: one half turn, not more, and no back and forth.
        assert!((end.heading_rad - psi_switch).abs() < core::f64::consts::PI + 0.5, "{}", end.heading_rad - psi_switch);
        assert!(total_turn < core::f64::consts::PI + 1.0, "{total_turn}");
        assert!(end.velocity.z.abs() < 1e-4);
    }
}

#[test]
fn the_current_estimate_survives_the_leg_changes() {
    let p = lawnmower();
    let r = run(&p, Mode::Tracking, 0.0, state_with_hand_at(p[0], 0.0, 1.0), passes_s(&p)[7], 200.0);
    assert_eq!(r.switches.len(), 6);
    for s in &r.switches {
        let (before, at) = (s.estimate_before.unwrap(), s.estimate_at.unwrap());
        // What the switch kept, against the integral states left as they were in the old
        // leg's frame (read in the new one): that would turn the estimate with the leg.
        let (chi_old, chi_new) = [s.from, s.to].map(|i| (p[i + 1] - p[i]).y.atan2((p[i + 1] - p[i]).x)).into();
        let rot = |a: f64, v: Vector2<f64>| Vector2::new(a.cos() * v.x - a.sin() * v.y, a.sin() * v.x + a.cos() * v.y);
        let unkept = rot(chi_new - chi_old, before);
        eprintln!(
            "switch {} -> {} at {:.2} s: estimate {before:.5?} -> {at:.5?} m/s (off by {:.2e}); unrotated it would be off by {:.3}",
            s.from, s.to, s.t_s, (at - current()).norm(), (unkept - current()).norm()
        );
        assert!((at - before).norm() < 1e-12);
        assert!((before - current()).norm() < 0.01 && (at - current()).norm() < 0.01);
        assert!((unkept - current()).norm() > 0.1);
    }
    eprintln!("worst |estimate - current| from 200 s on: {:.2e} m/s", r.worst_estimate_m_s);
    assert!(r.worst_estimate_m_s < 0.01, "{}", r.worst_estimate_m_s);
}

#[test]
fn flying_a_mission_allocates_nothing() {
    let p = lawnmower();
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let path = Waypoints::with_speed(&p, 1.0, 0.0).unwrap();
        let mut m = mission(path, mode, 5.0);
        // From just before the first corner, so that the measured steps change legs.
        let mut plant = Plant::new(state_with_hand_at(Vector2::new(190.0, 0.0), 0.0, 1.0));
        m.update(189.0, &plant.state()).unwrap();
        let (allocations, ()) = allocations_during(|| {
            for k in 0..6_000 {
                let (out, _) = m.update(190.0 + k as f64 * DT_S, &plant.state()).unwrap();
                plant.advance(&out.f);
            }
            let _ = m.predicted_steady_heading_rad(current()).unwrap();
            let _ = path.leg_at_time(500.0).unwrap();
        });
        assert!(m.leg() >= 1, "{mode:?}: no switch in the measured steps");
        assert_eq!(allocations, 0, "{mode:?}");
    }
}
