//! ILOS (src/ilos.rs) against the model, not against its code. The steady state on a straight
//! line of course chi in a constant current is derived here: with y_e = 0 and u_r = u_d, r = 0,
//! the sway equation of eq. (3), v_r' = X(u_r) r + Y(u_r) v_r with Y(u_d) < 0, leaves v_r = 0,
//! and the ground velocity across the line, u_d sin(psi - chi) + V_perp, must vanish:
//! psi = chi - asin(V_perp / u_d).

mod common;

use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::verdict::wrap_pi;
use handpos_core::{
    ActuatorLimits, Actuators, Error, IlosController, IlosGains, LegSpeeds, Line, Plant, QuadraticDamping, RudderLift, Sampling, Simulator, Vessel,
    VesselState, WaypointPath, World,
};

/// The current across a line of course chi (to starboard), from the NED current.
fn cross_current(chi: f64, current: [f64; 2]) -> f64 {
    -current[0] * chi.sin() + current[1] * chi.cos()
}

fn ilos(course_deg: f64, speed_m_s: f64) -> IlosController<f64> {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let line = Line::new(Vector2::new(0.0, 0.0), course_deg.to_radians(), speed_m_s).unwrap();
    IlosController::new(&vessel, line, IlosGains::lauv()).unwrap()
}

/// A start `offset_m` to starboard of the line's start, heading `heading_deg`, from rest.
fn start(course_deg: f64, offset_m: f64, heading_deg: f64) -> VesselState<f64> {
    let chi = course_deg.to_radians();
    VesselState {
        position_m: Vector2::new(-offset_m * chi.sin(), offset_m * chi.cos()),
        heading_rad: heading_deg.to_radians(),
        velocity: Vector3::zeros(),
    }
}

fn simulator(
    controller: IlosController<f64>,
    plant: Plant<f64>,
    world: World<f64>,
    initial: VesselState<f64>,
    sampling: Sampling,
) -> Simulator<f64> {
    Simulator::in_world(plant, controller, world, None, initial, 0.05, sampling, 0.0).unwrap()
}

fn lauv() -> Plant<f64> {
    Plant::linear(Vessel::lauv().unwrap())
}

#[test]
fn ilos_settles_at_the_heading_that_cancels_the_cross_current_on_three_courses_and_currents() {
    // (course deg, u_d m/s, NED current m/s): the paper's current on its line, a current with
    // along and cross parts on a line to the north-east, and a strong cross current at 1.5 m/s
    // on a line to the south-west.
    for (course, u_d, current) in [(0.0, 1.0, [-0.05, 0.16]), (60.0, 1.0, [0.2, -0.1]), (-120.0, 1.5, [0.0, 0.5])] {
        for sampling in [Sampling::Hold, Sampling::Continuous] {
            let world = World::paper(Vector2::new(current[0], current[1])).unwrap();
            let mut sim = simulator(ilos(course, u_d), lauv(), world, start(course, 20.0, course + 30.0), sampling);
            sim.run(12_000, |_| {}).unwrap();
            let s = sim.sample();
            let chi = f64::to_radians(course);
            let v_perp = cross_current(chi, current);
            let heading = chi - (v_perp / u_d).asin();
            let what = format!("course {course} deg, u_d {u_d}, current {current:?}, {sampling:?}");
            assert!(wrap_pi(s.state.heading_rad - heading).abs() < 1e-9, "{what}: psi {} vs {heading}", s.state.heading_rad);
            assert!((s.state.velocity.x - u_d).abs() < 1e-9, "{what}: u_r {}", s.state.velocity.x);
            assert!(s.state.velocity.y.abs() < 1e-9, "{what}: v_r {}", s.state.velocity.y);
            assert!(s.state.velocity.z.abs() < 1e-9, "{what}: r {}", s.state.velocity.z);
            // The cross-track error of the pivot, from the state (not the controller's output).
            let line = Line::new(Vector2::new(0.0, 0.0), chi, u_d).unwrap();
            let cross = line.to_line_frame(&s.state.position_m).y;
            assert!(cross.abs() < 1e-8, "{what}: y_e {cross}");
            assert!((s.output.error_m.y - cross).abs() < 1e-12, "{what}: reported y_e");
            // What the integral learnt is the cross current.
            assert!((s.output.cross_current_estimate_m_s - v_perp).abs() < 1e-9, "{what}: estimate");
            // The prediction the verdict uses is the same formula.
            let predicted = sim.predicted_heading_rad(0, Vector2::new(current[0], current[1])).unwrap();
            assert!(wrap_pi(predicted - heading).abs() < 1e-12, "{what}");
        }
    }
}

#[test]
fn the_prediction_refuses_a_cross_current_no_heading_can_hold() {
    let c = ilos(0.0, 1.0);
    assert!(matches!(c.predicted_heading_rad(Vector2::new(0.0, 1.0)), Err(Error::InvalidParameter { .. })));
    assert!(c.predicted_heading_rad(Vector2::new(0.0, 0.99)).is_ok());
}

#[test]
fn with_the_lauvs_limits_ilos_stays_inside_them_and_still_converges() {
    // The LAUV's limits (thrust 0..10 N, rudder +-25 deg), quadratic drag and fin lift in the
    // plant, from rest 50 m off the line heading across it: the commands saturate at first.
    let vessel = Vessel::<f64>::lauv().unwrap();
    let plant = Plant::new(vessel.clone(), Some(QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 }), RudderLift::SpeedSquared).unwrap();
    let limits = ActuatorLimits::new([0.0, 10.0], [-25f64.to_radians(), 25f64.to_radians()]).unwrap();
    let current = [-0.05, 0.16];
    for anti_windup in [true, false] {
        let world = World::paper(Vector2::new(current[0], current[1])).unwrap().with_actuators(Actuators::Limited(limits), anti_windup);
        let mut initial = start(0.0, 50.0, 90.0);
        initial.velocity.x = 0.5; // fins need way on to steer (u_r |u_r| lift)
        let mut sim = simulator(ilos(0.0, 1.0), plant.clone(), world, initial, Sampling::Hold);
        let (mut saturated, mut worst_thrust, mut worst_rudder) = (0u32, (f64::MAX, f64::MIN), 0f64);
        sim.run(24_000, |s| {
            saturated += u32::from(s.saturation.any());
            worst_thrust = (worst_thrust.0.min(s.applied_f.x), worst_thrust.1.max(s.applied_f.x));
            worst_rudder = worst_rudder.max(s.applied_f.y.abs());
        })
        .unwrap();
        assert!(saturated > 0, "the test must saturate an input");
        assert!(worst_thrust.0 >= 0.0 && worst_thrust.1 <= 10.0, "{worst_thrust:?}");
        assert!(worst_rudder <= 25f64.to_radians() * (1.0 + 1e-15), "{worst_rudder}");
        let s = sim.sample();
        // The plant's drag differs from the model, so u_r settles off u_d; the line is held,
        // and the heading is the one whose ground velocity across the line is zero at the
        // u_r (and v_r) actually reached.
        assert!(s.output.error_m.y.abs() < 1e-3, "anti-windup {anti_windup}: y_e {}", s.output.error_m.y);
        assert!(s.state.velocity.z.abs() < 1e-4, "r {}", s.state.velocity.z);
        let (u, v) = (s.state.velocity.x, s.state.velocity.y);
        let ground_cross = u * s.state.heading_rad.sin() + v * s.state.heading_rad.cos() + current[1];
        assert!(ground_cross.abs() < 1e-4, "ground velocity across the line {ground_cross}");
    }
}

#[test]
fn conditional_integration_holds_the_integral_while_the_rudder_is_saturated() {
    // A tiny rudder range saturates it during the approach. An increment of y_int lowers
    // psi_d, raises the heading error and lowers tau_r: it moves the rudder by
    // -increment * (rudder per unit tau_r) times a positive factor. With anti-windup no
    // increment may push the rudder further into its limit; without, some do.
    let vessel = Vessel::<f64>::lauv().unwrap();
    let rudder_per_tau_r = 1.0 / vessel.coefficients().tau_r_per_rudder;
    let limits = ActuatorLimits::new([-1e3, 1e3], [-0.02, 0.02]).unwrap();
    for anti_windup in [true, false] {
        let world = World::paper(Vector2::new(0.0, 0.0)).unwrap().with_actuators(Actuators::Limited(limits), anti_windup);
        let mut sim = simulator(ilos(0.0, 1.0), lauv(), world, start(0.0, 30.0, 0.0), Sampling::Hold);
        let (mut winding, mut held) = (0, 0);
        for _ in 0..2_000 {
            let before = *sim.sample();
            let s = *sim.step().unwrap();
            let increment = s.output.integral_m_s.y - before.output.integral_m_s.y;
            let side = f64::from(before.saturation.rudder.sign());
            if side != 0.0 {
                if side * (-increment * rudder_per_tau_r) > 0.0 {
                    winding += 1;
                } else if increment == 0.0 {
                    held += 1;
                }
            }
        }
        if anti_windup {
            assert_eq!(winding, 0);
            assert!(held > 100, "the rudder must be saturated while the integral would wind ({held} steps held)");
        } else {
            assert!(winding > 100, "without anti-windup the integral winds ({winding} steps)");
        }
    }
}

#[test]
fn on_the_line_without_current_every_error_stays_zero() {
    let initial = start(30.0, 0.0, 30.0);
    let mut initial = initial;
    initial.velocity.x = 1.0;
    let world = World::paper(Vector2::new(0.0, 0.0)).unwrap();
    let mut sim = simulator(ilos(30.0, 1.0), lauv(), world, initial, Sampling::Hold);
    let mut worst = 0f64;
    sim.run(6_000, |s| worst = worst.max(s.output.error_m.y.abs()).max(wrap_pi(s.state.heading_rad - 30f64.to_radians()).abs()))
        .unwrap();
    assert!(worst < 1e-9, "{worst}");
}

#[test]
fn ilos_flies_a_waypoint_path_leg_by_leg_and_switches_on_the_pivots_finish_line() {
    let points = [Vector2::new(0.0, 0.0), Vector2::new(150.0, 0.0), Vector2::new(150.0, 100.0)];
    let path = WaypointPath::new(&points, LegSpeeds::Uniform(1.0), 0.0, 0.0).unwrap();
    let current = [-0.05, 0.16];
    let world = World::paper(Vector2::new(current[0], current[1])).unwrap();
    let mut initial = start(0.0, 10.0, 0.0);
    initial.velocity.x = 1.0;
    let mut sim =
        Simulator::in_world(lauv(), ilos(0.0, 1.0), world, Some(path), initial, 0.05, Sampling::Hold, 0.0).unwrap();
    let mut switched_at = None;
    sim.run(8_000, |s| {
        if s.leg == 1 && switched_at.is_none() {
            switched_at = Some(s.state.position_m);
        }
    })
    .unwrap();
    let p = switched_at.expect("the second leg was reached");
    // The pivot crossed the first leg's finish line (x = 150 m) at that step, to within a step.
    assert!(p.x >= 150.0 && p.x < 150.0 + 0.06, "{p:?}");
    // On the second leg (course 90 deg) the cross current is -V_x = 0.05 m/s.
    let s = sim.sample();
    let chi = 90f64.to_radians();
    let heading = chi - (cross_current(chi, current) / 1.0).asin();
    assert!(wrap_pi(s.state.heading_rad - heading).abs() < 1e-6, "{} vs {heading}", s.state.heading_rad);
    assert!((sim.predicted_heading_rad(1, Vector2::new(current[0], current[1])).unwrap() - heading).abs() < 1e-12);
}

#[test]
fn a_known_current_gives_a_bumpless_start_and_a_new_leg_keeps_it() {
    let current = [-0.05, 0.16];
    let mut c = ilos(0.0, 1.0);
    c.set_current_estimate_m_s(Vector2::new(current[0], current[1])).unwrap();
    assert!((c.cross_current_estimate_m_s() - 0.16).abs() < 1e-12);
    // Start at the steady state itself: nothing moves.
    let heading = -(0.16f64).asin();
    let initial = VesselState { position_m: Vector2::zeros(), heading_rad: heading, velocity: Vector3::new(1.0, 0.0, 0.0) };
    let world = World::paper(Vector2::new(current[0], current[1])).unwrap();
    let mut sim = simulator(c.clone(), lauv(), world, initial, Sampling::Hold);
    let mut worst = 0f64;
    sim.run(4_000, |s| worst = worst.max(s.output.error_m.y.abs())).unwrap();
    assert!(worst < 1e-9, "{worst}");
    // A leg at 90 deg: the old cross current (0.16 across north = east) projects to 0 on it.
    let line = Line::new(Vector2::new(0.0, 0.0), 90f64.to_radians(), 1.0).unwrap();
    c.set_line(line, 0.0).unwrap();
    assert!(c.cross_current_estimate_m_s().abs() < 1e-12);
}

/// The lookahead bound's constants are as recalled from the papers and could not be checked
/// against the printed theorem (docs/ERRATA.md), so its formula is not restated here. What is
/// checked is what the bound means: a bound on Delta (the same whatever Delta is), which the
/// condition compares Delta with; above it the theorem promises convergence from any start,
/// to the steady state derived in this file's header; it grows with the current and with
/// sigma, and there is none once sigma reaches u_d - V_max.
#[test]
fn the_ilos_lookahead_condition_is_a_bound_above_which_ilos_converges() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let line = Line::new(Vector2::new(0.0, 0.0), 0.0, 1.0).unwrap();
    let with = |gains: IlosGains<f64>| IlosController::new(&vessel, line, gains).unwrap();
    let current = Vector2::new(-0.05, 0.16);
    let lookahead = |c: &IlosController<f64>, v: Vector2<f64>| {
        let report = handpos_core::check_ilos_conditions(c, v).unwrap();
        let condition = *report.get("ilos_lookahead").unwrap();
        (condition.bound, condition.holds)
    };
    let (bound, _) = lookahead(&with(IlosGains::lauv()), current);
    assert!(bound.is_finite() && bound > 0.0, "{bound}");
    for (factor, holds) in [(1.0 + 1e-9, true), (1.0 - 1e-9, false)] {
        let c = with(IlosGains { lookahead_m: bound * factor, ..IlosGains::lauv() });
        assert_eq!(lookahead(&c, current), (bound, holds), "Delta = {factor} * bound");
    }
    // Just above the bound, from three starts: on the line at the derived heading.
    let above = with(IlosGains { lookahead_m: bound * 1.01, ..IlosGains::lauv() });
    let heading = -(cross_current(0.0, [current.x, current.y]) / 1.0).asin();
    for (offset, psi0) in [(20.0, 30.0), (-40.0, 90.0), (5.0, -120.0)] {
        let mut sim = simulator(above.clone(), lauv(), World::paper(current).unwrap(), start(0.0, offset, psi0), Sampling::Hold);
        sim.run(12_000, |_| {}).unwrap();
        let s = sim.sample();
        assert!(line.to_line_frame(&s.state.position_m).y.abs() < 1e-6, "from {offset} m, {psi0} deg: {s:?}");
        assert!(wrap_pi(s.state.heading_rad - heading).abs() < 1e-6, "from {offset} m, {psi0} deg: {s:?}");
    }
    // More current or more sigma asks for a longer lookahead; sigma at u_d - V_max, for none.
    assert!(lookahead(&with(IlosGains::lauv()), current * 2.0).0 > bound);
    assert!(lookahead(&with(IlosGains { sigma_m_s: 0.6, ..IlosGains::lauv() }), current).0 > bound);
    let strong = with(IlosGains { sigma_m_s: 0.9, ..IlosGains::lauv() });
    let report = handpos_core::check_ilos_conditions(&strong, current).unwrap();
    assert!(!report.get("ilos_sigma").unwrap().holds && !report.get("ilos_lookahead").unwrap().holds);
    let report = handpos_core::check_ilos_conditions(&with(IlosGains::lauv()), current).unwrap();
    assert!(report.get("ilos_sigma").unwrap().holds && report.get("ilos_speed").unwrap().holds);
    assert!(report.get("ilos_sway_damped").unwrap().holds);
}
