//! Actuator dynamics (issue 18, part 1): the fin servo's and the thruster's lags and rate
//! limits between the controller and the plant, each checked against something computed apart
//! from the simulator: the lag's exponential, the rate limit's ramp, the world without them,
//! and a hand-written loop of controller, actuator and plant.

mod common;

use common::{paper_controller, paper_initial, HeldPlant, CURRENT};
use handpos_core::nalgebra::Vector2;
use handpos_core::{
    preflight, ActuatorDynamics, ActuatorLimits, Actuators, Error, Mode, Plant, Sampling, Side, Simulator, Vessel, World,
};

fn current() -> Vector2<f64> {
    Vector2::new(CURRENT[0], CURRENT[1])
}

/// The LAUV's limits (data/vessels/lauv.toml [limits]): thrust 0 to 10 N, rudder +-25 deg.
fn lauv_limits() -> Actuators<f64> {
    Actuators::Limited(ActuatorLimits::new([0.0, 10.0], [-25f64.to_radians(), 25f64.to_radians()]).unwrap())
}

/// The case study (LAUV, paper gains, tracking, from the paper's start) in `world` at `dt_s`.
fn case_study_in(world: World<f64>, dt_s: f64) -> Result<Simulator<f64>, Error> {
    Simulator::in_world(
        Plant::linear(Vessel::lauv().unwrap()),
        paper_controller(1.0, Mode::Tracking),
        world,
        None,
        paper_initial(),
        dt_s,
        Sampling::Hold,
        0.0,
    )
}

#[test]
fn a_held_command_through_the_lag_gives_the_exponential_at_every_sample() {
    // T a' = u - a from a(0) = 0 with u held: a(t) = u (1 - exp(-t/T)).
    let (t_thrust, t_rudder, dt) = (0.5, 0.2, 0.1);
    let step = ActuatorDynamics::new(None, None, Some(t_thrust), Some(t_rudder)).unwrap().discretized(dt).unwrap();
    let u = Vector2::new(6.0, 0.3);
    let mut a = Vector2::zeros();
    for k in 1..=40 {
        let (next, saturation) = step.apply(&lauv_limits(), &a, &u);
        a = next;
        let t = k as f64 * dt;
        let expected = Vector2::new(u.x * (1.0 - (-t / t_thrust).exp()), u.y * (1.0 - (-t / t_rudder).exp()));
        assert!((a - expected).amax() < 1e-12, "t {t}: {a:?} vs {expected:?}");
        // A lag is linear: it never counts as saturated (the command is inside the limits).
        assert_eq!((saturation.thrust, saturation.rudder), (Side::Free, Side::Free));
    }
}

#[test]
fn the_rate_limit_ramps_the_fin_at_its_rate_and_no_applied_input_moves_faster() {
    // From rest, fin centred, thruster off; the case study's first rudder command is far past
    // the stop (7.7 rad), so the fin slews at its rate to the stop, 25 deg in 25/30 s.
    let (rudder_rate, thrust_rate) = (30f64.to_radians(), 2.0);
    let dynamics = ActuatorDynamics::new(Some(thrust_rate), Some(rudder_rate), None, None)
        .unwrap()
        .starting_at(Vector2::zeros())
        .unwrap();
    let world = World::paper(current()).unwrap().with_actuators(lauv_limits(), true).with_actuator_dynamics(Some(dynamics));
    let dt = 0.01;
    let mut sim = case_study_in(world, dt).unwrap();
    let stop = 25f64.to_radians();
    let mut log = vec![*sim.sample()];
    sim.run(sim.steps_for(300.0).unwrap(), |s| log.push(*s)).unwrap();
    // The ramp: sample k (applied over the step after it) is k + 1 steps of slewing.
    let mut ramp_steps = 0;
    for s in &log {
        let expected = (rudder_rate * dt * (s.step + 1) as f64).min(stop);
        if s.output.f.y < expected || expected == stop {
            break;
        }
        assert!((s.applied_f.y - expected).abs() < 1e-12, "step {}: rudder {} vs ramp {expected}", s.step, s.applied_f.y);
        assert_eq!(s.saturation.rudder, Side::Upper, "step {}: the rate limit holds the fin short of the command", s.step);
        ramp_steps += 1;
    }
    assert!(ramp_steps > 50, "the fin slewed for only {ramp_steps} steps");
    // Over the whole run the applied inputs never change faster than the rates, and both
    // rates bind somewhere.
    let (mut fastest_thrust, mut fastest_rudder) = (0f64, 0f64);
    for w in log.windows(2) {
        let change = w[1].applied_f - w[0].applied_f;
        fastest_thrust = fastest_thrust.max(change.x.abs() / dt);
        fastest_rudder = fastest_rudder.max(change.y.abs() / dt);
    }
    assert!(fastest_thrust <= thrust_rate * (1.0 + 1e-9), "thrust moved at {fastest_thrust} N/s");
    assert!(fastest_rudder <= rudder_rate * (1.0 + 1e-9), "rudder moved at {fastest_rudder} rad/s");
    assert!(fastest_thrust > thrust_rate * (1.0 - 1e-9) && fastest_rudder > rudder_rate * (1.0 - 1e-9));
}

#[test]
fn dynamics_without_rate_or_lag_fly_bit_for_bit_as_the_world_without_them() {
    // The arithmetic of the dynamics' branch reduces to the clamp exactly: a world with
    // dynamics that have neither lag nor rate limit flies the same bits as one without.
    let none = ActuatorDynamics::new(None, None, None, None).unwrap();
    let plain = World::paper(current()).unwrap().with_actuators(lauv_limits(), true);
    let (mut a, mut b) =
        (case_study_in(plain.clone(), 0.01).unwrap(), case_study_in(plain.with_actuator_dynamics(Some(none)), 0.01).unwrap());
    for _ in 0..60_000 {
        let (sa, sb) = (*a.step().unwrap(), *b.step().unwrap());
        assert_eq!(sa, sb);
    }
    // And the paper's world carries none.
    assert!(case_study_in(World::paper(current()).unwrap(), 0.01).unwrap().is_paper_world());
    let with = World::paper(current()).unwrap().with_actuator_dynamics(Some(none));
    assert!(!case_study_in(with, 0.01).unwrap().is_paper_world());
}

/// The case study flown by hand: the controller updated at each instant, its command through
/// `step` from the actuator's output, the output held over the plant's RK4 step (an
/// integrator of its own, tests/common), and the controller told the saturation `rate_aware`
/// (rate and magnitude, as the simulator does) or of the magnitude limits alone. Returns the
/// largest |integral state| and the final cross-track and current estimate.
fn flown_by_hand(actuators: &Actuators<f64>, dynamics: &ActuatorDynamics<f64>, rate_aware: bool, seconds: f64) -> (f64, f64, Vector2<f64>) {
    let dt = HeldPlant::DT_S;
    let step = dynamics.discretized(dt).unwrap();
    let mut controller = paper_controller::<f64>(1.0, Mode::Tracking);
    let mut plant = HeldPlant::new(paper_initial());
    let mut a: Option<Vector2<f64>> = None;
    let mut largest = 0f64;
    let mut last = None;
    for k in 0..(seconds / dt).round() as u64 {
        let out = controller.update(k as f64 * dt, &plant.state()).unwrap();
        let from = a.unwrap_or_else(|| actuators.apply(&out.f).0);
        let (next, saturation) = step.apply(actuators, &from, &out.f);
        controller.set_saturation(if rate_aware { saturation } else { actuators.apply(&out.f).1 });
        a = Some(next);
        plant.advance(&next);
        largest = largest.max(out.integral_m_s.amax());
        last = Some(out);
    }
    let out = last.unwrap();
    (largest, out.error_m.y, out.current_estimate_m_s.unwrap())
}

#[test]
fn anti_windup_that_knows_the_rate_limit_does_not_wind_up_where_magnitude_only_does() {
    // A thruster slewing at 20 N/s under a controller that asks for a hundred newtons at once;
    // thrust limits wide enough that the thrust never reaches them (+-1000 N; the rudder's
    // +-90 deg keep the fin physical), so only the rate limit holds the thrust back. Windup is
    // integral state beyond what the same start needs with the thrust at once (no rate limit).
    let actuators = Actuators::Limited(ActuatorLimits::new([-1000.0, 1000.0], [-90f64.to_radians(), 90f64.to_radians()]).unwrap());
    let instant = ActuatorDynamics::new(None, None, None, None).unwrap();
    let (needed, _, _) = flown_by_hand(&actuators, &instant, true, 1200.0);
    let dynamics = ActuatorDynamics::new(Some(20.0), None, None, None).unwrap();
    let (bounded, cross, estimate) = flown_by_hand(&actuators, &dynamics, true, 1200.0);
    let (wound, _, _) = flown_by_hand(&actuators, &dynamics, false, 1200.0);
    eprintln!("largest |integral|: {needed:.1} m s with instant thrust; with 20 N/s {bounded:.1} m s rate-aware, {wound:.1} m s magnitude-only");
    // Rate-aware: no more than the instant thrust's, converged, and the estimate is the
    // current (eq. 23 corrected).
    assert!(bounded <= needed, "{bounded} vs {needed}");
    assert!(cross.abs() < 1e-6, "{cross}");
    assert!((estimate - current()).norm() < 1e-6, "{estimate:?}");
    // Magnitude-only: the integral runs on while the rate holds the thrust back.
    assert!(wound > 1.3 * needed, "{wound} vs {needed}");

    // The simulator's own run in that world is the hand-flown rate-aware loop.
    let world = World::paper(current()).unwrap().with_actuators(actuators, true).with_actuator_dynamics(Some(dynamics));
    let mut sim = case_study_in(world, HeldPlant::DT_S).unwrap();
    let mut largest = sim.sample().output.integral_m_s.amax();
    sim.run(sim.steps_for(1200.0).unwrap(), |s| largest = largest.max(s.output.integral_m_s.amax())).unwrap();
    assert!((largest - bounded).abs() < 1e-6 * bounded, "simulator {largest} vs by hand {bounded}");
    assert!(sim.sample().output.error_m.y.abs() < 1e-6);
}

#[test]
fn bad_dynamics_are_refused_by_name() {
    for (which, value) in [(0, 0.0), (1, -1.0), (2, f64::NAN), (3, f64::INFINITY)] {
        let mut args = [None; 4];
        args[which] = Some(value);
        let err = ActuatorDynamics::new(args[0], args[1], args[2], args[3]).unwrap_err();
        let name = ["thrust rate limit (N/s)", "rudder rate limit (rad/s)", "thrust time constant (s)", "rudder time constant (s)"][which];
        assert!(err.to_string().contains(name), "{err}");
    }
    let lagged = ActuatorDynamics::new(None, None, Some(0.5), None).unwrap();
    let world = World::paper(current()).unwrap().with_actuators(lauv_limits(), true);
    // Continuous sampling has no instants to step the actuator at.
    let err = Simulator::in_world(
        Plant::linear(Vessel::lauv().unwrap()),
        paper_controller(1.0, Mode::Tracking),
        world.clone().with_actuator_dynamics(Some(lagged)),
        None,
        paper_initial(),
        0.01,
        Sampling::Continuous,
        0.0,
    )
    .unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name: "actuator dynamics with continuous sampling", .. }), "{err}");
    // A start past the stops.
    let outside = lagged.starting_at(Vector2::new(0.0, 1.0)).unwrap();
    let err = case_study_in(world.with_actuator_dynamics(Some(outside)), 0.01).unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name: "initial rudder (rad)", .. }), "{err}");
    assert!(lagged.starting_at(Vector2::new(f64::NAN, 0.0)).is_err());
}

#[test]
fn a_preflight_flies_the_dynamics() {
    // A slow fin at 10 Hz: the pre-flight flies it (the sampled condition does not see it).
    let dynamics = ActuatorDynamics::new(Some(5.0), Some(60f64.to_radians()), Some(0.3), Some(0.1)).unwrap();
    let world = World::paper(current()).unwrap().with_actuators(lauv_limits(), true).with_actuator_dynamics(Some(dynamics));
    let mut sim = case_study_in(world, 0.1).unwrap();
    let outcome = preflight(&mut sim, 3000);
    assert_eq!(outcome.steps_flown, outcome.steps_planned.min(outcome.steps_flown));
    assert!(outcome.steps_flown > 0);
}
