//! The simulator in a world beyond the paper's: actuator limits with anti-windup, a plant that
//! is not the model, a drifting current, navigation noise, a waypoint path; each against
//! something computed apart from the simulator.

mod common;

use common::{paper_controller, paper_initial, CURRENT};
use handpos_core::nalgebra::{Vector2, Vector3, Vector6};
use handpos_core::rk4::rk4_step;
use handpos_core::{
    check_conditions, ActuatorLimits, Actuators, Current, GaussMarkovCurrent, LegSpeeds, Mission, Mode,
    NavigationNoise, Plant, QuadraticDamping, RandomStream, RudderLift, Sampling, Sensors, Simulator, Vessel,
    VesselState, WaypointPath, Waypoints, World,
};

fn current() -> Vector2<f64> {
    Vector2::new(CURRENT[0], CURRENT[1])
}

/// The LAUV's limits (data/vessels/lauv.toml [limits]): thrust 0 to 10 N, rudder +-25 deg.
fn lauv_limits() -> Actuators<f64> {
    Actuators::Limited(ActuatorLimits::new([0.0, 10.0], [-25f64.to_radians(), 25f64.to_radians()]).unwrap())
}

/// The case study (LAUV, paper gains, tracking, hold at 0.01 s, from the paper's start) in
/// `world`.
fn case_study_in(world: World<f64>) -> Simulator<f64> {
    Simulator::in_world(
        Plant::linear(Vessel::lauv().unwrap()),
        paper_controller(1.0, Mode::Tracking),
        world,
        None,
        paper_initial(),
        0.01,
        Sampling::Hold,
        0.0,
    )
    .unwrap()
}

fn limited_run(anti_windup: bool, seconds: f64) -> (Simulator<f64>, Vec<(f64, Vector2<f64>, Vector2<f64>, f64)>) {
    let world = World::paper(current()).unwrap().with_actuators(lauv_limits(), anti_windup);
    let mut sim = case_study_in(world);
    let mut log = Vec::new();
    sim.run(sim.steps_for(seconds).unwrap(), |s| log.push((s.t_s, s.output.f, s.applied_f, s.output.error_m.y)))
        .unwrap();
    (sim, log)
}

#[test]
fn applied_inputs_stay_inside_the_limits_while_the_commands_go_past() {
    let (_, log) = limited_run(true, 600.0);
    let [rmin, rmax] = [-25f64.to_radians(), 25f64.to_radians()];
    let mut past = 0;
    for (t, cmd, applied, _) in &log {
        assert!((0.0..=10.0).contains(&applied.x), "t {t}: thrust {}", applied.x);
        assert!((rmin..=rmax).contains(&applied.y), "t {t}: rudder {}", applied.y);
        // The applied input is the command clamped, computed again here.
        assert_eq!(applied.x, cmd.x.clamp(0.0, 10.0));
        assert_eq!(applied.y, cmd.y.clamp(rmin, rmax));
        if cmd.x > 10.0 || cmd.x < 0.0 || cmd.y.abs() > rmax {
            past += 1;
        }
    }
    assert!(past > 100, "the case study must command past the limits: {past} samples");
}

#[test]
fn anti_windup_keeps_the_estimate_and_cuts_the_overshoot() {
    let (with, log_with) = limited_run(true, 1200.0);
    let (without, log_without) = limited_run(false, 1200.0);
    let est = with.sample().output.current_estimate_m_s.unwrap();
    // Within 5 % of the true current's size.
    assert!((est - current()).norm() < 0.05 * current().norm(), "with anti-windup: {est:?}");
    // The overshoot: how far h goes past the line (cross error of the other sign) after it
    // first crosses it. The vessel starts 50 m to starboard (positive cross error).
    let overshoot = |log: &[(f64, Vector2<f64>, Vector2<f64>, f64)]| {
        let first = log.iter().position(|s| s.3 < 0.0).unwrap_or(log.len());
        log[first..].iter().map(|s| -s.3).fold(0.0, f64::max)
    };
    let (a, b) = (overshoot(&log_with), overshoot(&log_without));
    eprintln!("overshoot past the line: {a} m with anti-windup, {b} m without; estimate {est:?}, without {:?}",
        without.sample().output.current_estimate_m_s.unwrap());
    assert!(a < b, "anti-windup overshoot {a} m, without {b} m");
}

fn mismatched_run(lift: RudderLift, actuators: Actuators<f64>) -> (Simulator<f64>, f64) {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let plant = Plant::new(vessel, Some(QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 }), lift).unwrap();
    let ctrl = paper_controller(1.0, Mode::Tracking);
    let crab = check_conditions(&ctrl, current()).unwrap().steady_state.heading_rad;
    let world = World::paper(current()).unwrap().with_actuators(actuators, true);
    let mut sim = Simulator::in_world(plant, ctrl, world, None, paper_initial(), 0.01, Sampling::Hold, 0.0).unwrap();
    sim.run(sim.steps_for(1200.0).unwrap(), |_| {}).unwrap();
    (sim, crab)
}

#[test]
fn fins_losing_lift_at_low_speed_need_the_thrust_limit_to_keep_going_forward() {
    // With lift u_r |u_r| and no limits, the first command (-134 N) drives the LAUV astern,
    // where its fins act backwards, and it settles heading backwards; with the LAUV's thrust
    // of 0 to 10 N it cannot go astern, and settles at the crab angle.
    let (sim, crab) = mismatched_run(RudderLift::SpeedSquared, lauv_limits());
    let s = sim.sample();
    assert!((s.state.heading_rad - crab).abs() < 1e-3, "psi {} vs crab {crab}", s.state.heading_rad);
    assert!(s.output.error_m.norm() < 1e-3, "{:?}", s.output.error_m);
    let (astern, _) = mismatched_run(RudderLift::SpeedSquared, Actuators::Ideal);
    let psi = astern.sample().state.heading_rad;
    eprintln!("without limits the heading settles at {} deg", psi.to_degrees());
    assert!(handpos_core::verdict::wrap_pi(psi - crab).abs() > 1.0, "psi {psi}");
}

#[test]
fn a_plant_with_quadratic_damping_still_settles_at_the_crab_angle() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let plant = Plant::new(vessel.clone(), Some(QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 }), RudderLift::Constant).unwrap();
    let ctrl = paper_controller(1.0, Mode::Tracking);
    let crab = check_conditions(&ctrl, current()).unwrap().steady_state.heading_rad;
    let mut sim =
        Simulator::in_world(plant, ctrl, World::paper(current()).unwrap(), None, paper_initial(), 0.01, Sampling::Hold, 0.0).unwrap();
    sim.run(sim.steps_for(1200.0).unwrap(), |_| {}).unwrap();
    let s = sim.sample();
    // Theorem 1's heading holds for the plant as well: v_r -> 0 is an equilibrium of the
    // plant's sway (the quadratic term vanishes with v), so psi -> phi.
    assert!((s.state.heading_rad - crab).abs() < 1e-3, "psi {} vs crab {crab}", s.state.heading_rad);
    assert!(s.output.error_m.norm() < 1e-3, "{:?}", s.output.error_m);
    assert!(s.state.velocity.y.abs() < 1e-4 && s.state.velocity.z.abs() < 1e-5);
    // The integral states absorb the surge drag the model lacks. At steady state the outer
    // loop's input must cancel the acceleration the model misses, Delta = X_uu U |U| / m11
    // along the body's x axis (v_r = r = 0, so the sway and yaw terms vanish), and per axis
    // of the line k_I int e = k_v V + Delta_i: the estimate is off by Delta (cos psi, sin psi)
    // / k_v, in NED for a line along x.
    let est = s.output.current_estimate_m_s.unwrap();
    let (u, psi) = (s.state.velocity.x, s.state.heading_rad);
    let delta = -2.4 * u * u.abs() / vessel.coefficients().m11;
    let predicted = Vector2::new(psi.cos(), psi.sin()) * (delta / 10.0);
    let bias = est - current();
    eprintln!("estimate {est:?}: bias {bias:?}, predicted {predicted:?}");
    assert!((bias - predicted).norm() < 1e-5, "bias {bias:?} vs predicted {predicted:?}");
}

#[test]
fn a_drifting_current_is_reproducible_from_its_seed() {
    let run = |seed: u64| {
        let gm = GaussMarkovCurrent::new(current(), 60.0, 0.03, 10f64.to_radians(), RandomStream::new(seed, 0)).unwrap();
        let noise = NavigationNoise::new(0.5, 0.5f64.to_radians(), 0.02, 0.2f64.to_radians(), RandomStream::new(seed, 1)).unwrap();
        let world = World::paper(current()).unwrap().with_current(Current::GaussMarkov(gm)).with_sensors(Sensors::Noisy(noise));
        let mut sim = case_study_in(world);
        let mut states = Vec::new();
        sim.run(60_000, |s| {
            if s.step % 1000 == 0 {
                states.push((s.state.to_vector(), s.current_m_s, s.measured.to_vector()))
            }
        })
        .unwrap();
        (sim, states)
    };
    let (a, sa) = run(7);
    let (_, sb) = run(7);
    let (_, sc) = run(8);
    assert_eq!(sa, sb, "the same seed gives the same run, bit for bit");
    assert_ne!(sa, sc);
    // It still holds the line: the errors stay at the noise's scale.
    let e = a.sample().output.error_m;
    assert!(e.norm() < 3.0, "{e:?}");
    // The current drifted (its spread is 0.03 m/s, its direction 10 deg).
    assert!(sa.iter().any(|(_, c, _)| (c - current()).norm() > 0.005));
    // Noise with continuous sampling is refused.
    let noise = NavigationNoise::new(0.5, 0.0, 0.0, 0.0, RandomStream::new(1, 1)).unwrap();
    let world = World::paper(current()).unwrap().with_sensors(Sensors::Noisy(noise));
    assert!(Simulator::in_world(
        Plant::linear(Vessel::lauv().unwrap()),
        paper_controller(1.0, Mode::Tracking),
        world,
        None,
        paper_initial(),
        0.01,
        Sampling::Continuous,
        0.0
    )
    .is_err());
}

#[test]
fn a_waypoint_path_in_the_simulator_flies_as_a_mission_does() {
    // A three-leg path; the simulator against a Mission flown by hand against RK4 of the model
    // (library sin/cos in every stage, unlike the simulator's hold step).
    let points = [Vector2::new(0.0, 0.0), Vector2::new(150.0, 0.0), Vector2::new(150.0, 60.0), Vector2::new(0.0, 60.0)];
    let vessel = Vessel::<f64>::lauv().unwrap();
    let gains = handpos_core::Gains::uniform(0.5, 10.0, 0.007);
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let path = WaypointPath::new(&points, LegSpeeds::Uniform(1.0), 0.0, 5.0).unwrap();
        let start = VesselState { position_m: Vector2::new(-11.0, 5.0), heading_rad: 0.2, velocity: Vector3::zeros() };
        let ctrl = handpos_core::Controller::new(&vessel, path.waypoints().leg_line(0).unwrap(), 1.0, gains, mode).unwrap();
        let mut sim =
            Simulator::in_world(Plant::linear(vessel.clone()), ctrl, World::paper(current()).unwrap(), Some(path), start, 0.01, Sampling::Hold, 0.0)
                .unwrap();
        let waypoints = Waypoints::new(&points, LegSpeeds::Uniform(1.0), 0.0).unwrap();
        let mut mission = Mission::new(&vessel, waypoints, 1.0, gains, mode, 5.0).unwrap();
        let mut y: Vector6<f64> = start.to_vector();
        let mut worst = 0.0f64;
        let mut legs = [0usize; 2];
        for k in 0..60_000u64 {
            let t = k as f64 * 0.01;
            let (out, leg) = mission.update(t, &VesselState::from_vector(&y)).unwrap();
            let s = sim.sample();
            worst = worst.max((s.state.to_vector() - y).amax());
            assert_eq!(s.leg, leg, "{mode:?} t {t}");
            legs = [legs[0].max(leg), legs[1].max(s.leg)];
            let f = out.f;
            let c = current();
            y = rk4_step(|_, y| vessel.derivative(y, &f, &c), 0.0, &y, 0.01);
            sim.step().unwrap();
        }
        eprintln!("{mode:?}: worst state gap to the hand-flown mission {worst}");
        assert_eq!(legs, [2, 2], "both reached the last leg");
        assert!(worst < 1e-6, "{mode:?}: {worst}");
    }
}
