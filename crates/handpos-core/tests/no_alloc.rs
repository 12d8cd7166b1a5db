//! A counting global allocator (tests/alloc_count) shows that stepping allocates nothing: in
//! the paper's world, and in one with every part beyond it.

mod alloc_count;
mod common;

use alloc_count::allocations_during;
use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{
    ActuatorLimits, Actuators, Current, GaussMarkovCurrent, KalmanSettings, LegSpeeds, Mode, Navigation, NavigationNoise, Plant,
    QuadraticDamping, RandomStream, RudderLift, Sampling, Sensors, Simulator, Vessel, VesselState, WaypointPath, World,
};

#[test]
fn stepping_and_updating_allocate_nothing() {
    for sampling in [Sampling::Hold, Sampling::Continuous] {
        for mode in [Mode::Tracking, Mode::PathFollowing] {
            let mut sim = common::paper_simulator::<f64>(0.01, sampling, mode);
            let mut ctrl = common::paper_controller::<f32>(1.0, mode);
            let state = common::paper_initial::<f32>();
            // One warm-up step each, so that any one-time lazy set-up of the platform (none is
            // known) is not taken for a per-step allocation.
            sim.step().unwrap();
            ctrl.update(-1.0, &state).unwrap();
            let (allocations, (sum, sampled, monitor)) = allocations_during(|| {
                let mut sum = 0.0;
                for i in 0..1000 {
                    sum += sim.step().unwrap().output.tau.x;
                    sum += ctrl.update(i as f64 * 0.01, &state).unwrap().tau.x as f64;
                }
                let _ = handpos_core::check_conditions(&ctrl, Vector2::new(-0.05, 0.16)).unwrap();
                let sampled = handpos_core::check_conditions_sampled(&ctrl, Vector2::new(-0.05, 0.16), 0.01).unwrap();
                let mut monitor = handpos_core::verdict::ConvergenceMonitor::new(
                    Default::default(), mode, sampled.steady_state.heading_rad, 0.0, 1.0).unwrap();
                monitor.observe(0.95, Vector2::zeros(), 0.0, 0.0);
                (sum, sampled, monitor)
            });
            assert!(sampled.conditions().len() == 14 && monitor.verdict().samples_judged == 1);
            assert!(sum.is_finite());
            assert_eq!(allocations, 0, "{sampling:?} {mode:?}: {allocations} allocations in 1000 steps");
        }
    }
}

#[test]
fn a_step_in_a_world_beyond_the_papers_allocates_nothing() {
    // Limits with anti-windup, quadratic drag and fin lift, a drifting current, noise, the
    // navigation filter and a lawnmower path: every part the step can take, in tracking and path following.
    let points = [(0.0, 0.0), (100.0, 0.0), (100.0, 40.0), (0.0, 40.0)].map(|(x, y)| Vector2::new(x, y));
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let vessel = Vessel::<f64>::lauv().unwrap();
        let plant =
            Plant::new(vessel, Some(QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 }), RudderLift::SpeedSquared).unwrap();
        let current = Vector2::new(-0.05, 0.16);
        let drift = GaussMarkovCurrent::new(current, 300.0, 0.02, 0.17, RandomStream::new(1, 0)).unwrap();
        let noise = NavigationNoise::new(0.1, 0.002, 0.005, 0.001, RandomStream::new(1, 1)).unwrap();
        let limits = ActuatorLimits::new([0.0, 10.0], [-0.4363, 0.4363]).unwrap();
        let world = World::paper(current)
            .unwrap()
            .with_current(Current::GaussMarkov(drift))
            .with_actuators(Actuators::Limited(limits), true)
            .with_sensors(Sensors::Noisy(noise))
            .with_navigation(Navigation::Kalman(
                KalmanSettings::new(0.002, 0.001, 0.02, 0.001, 0.001, 0.1, 0.002, 0.005, 0.001, 0.3).unwrap(),
            ));
        let path = WaypointPath::new(&points, LegSpeeds::Uniform(1.0), 0.0, 5.0).unwrap();
        let mut sim = Simulator::in_world(
            plant,
            common::paper_controller::<f64>(1.0, mode),
            world,
            Some(path),
            // Under way near the path: from rest 50 m off it (the case study's start), path
            // following with fins that lift with u_r |u_r| and no reverse thrust asks for
            // thrust below 0 and never gets going.
            VesselState { position_m: Vector2::new(-1.0, 5.0), heading_rad: 0.0, velocity: Vector3::new(1.0, 0.0, 0.0) },
            0.01,
            Sampling::Hold,
            0.0,
        )
        .unwrap();
        sim.step().unwrap();
        // Each step judged as a drifting current's verdict judges it: against the steady
        // heading of that step's current, from a controller on the leg made beforehand.
        let on_leg = sim.autopilot_on_leg(1).unwrap();
        let mut monitor = handpos_core::verdict::ConvergenceMonitor::new(Default::default(), mode, 0.0, 0.0, 300.0).unwrap();
        // 30,000 steps: past the first corner in both modes.
        let (allocations, leg) = allocations_during(|| {
            for _ in 0..30_000 {
                let s = sim.step().unwrap();
                let reference = on_leg.predicted_heading_rad(s.current_m_s).unwrap();
                monitor.observe_against(s.t_s, s.error_m, s.state.heading_rad, s.state.velocity.z, reference);
            }
            sim.sample().leg
        });
        assert!(leg >= 1, "{mode:?}: no leg change in the measured steps");
        assert!(monitor.verdict().samples_judged > 0);
        assert_eq!(allocations, 0, "{mode:?}: {allocations} allocations in 30,000 steps");
    }
}

#[test]
fn an_ilos_step_and_update_allocate_nothing() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let line = handpos_core::Line::along_x(1.0).unwrap();
    let ilos = handpos_core::IlosController::new(&vessel, line, handpos_core::IlosGains::lauv()).unwrap();
    let mut alone = ilos.clone();
    let mut t_s = 0.0;
    let initial = VesselState { position_m: Vector2::new(0.0, 20.0), heading_rad: 0.5, velocity: Vector3::zeros() };
    for sampling in [Sampling::Hold, Sampling::Continuous] {
        let world = World::paper(Vector2::new(-0.05, 0.16)).unwrap();
        let mut sim = Simulator::in_world(Plant::linear(vessel.clone()), ilos.clone(), world, None, initial, 0.05, sampling, 0.0).unwrap();
        sim.step().unwrap();
        let (allocations, sum) = allocations_during(|| {
            let mut sum = 0.0;
            for _ in 0..1000 {
                sum += sim.step().unwrap().output.tau.y;
                t_s += 0.05;
                sum += alone.update(t_s, &initial).unwrap().tau.y;
            }
            sum += handpos_core::check_ilos_conditions(&alone, Vector2::new(-0.05, 0.16)).unwrap().steady_state.heading_rad;
            sum
        });
        assert!(sum.is_finite());
        assert_eq!(allocations, 0, "{sampling:?}: {allocations} allocations in 1000 ILOS steps");
    }
}
