//! A simulator in any world saved and restored with serde (the bindings pickle through this):
//! the restored one continues bit for bit as the original, random streams and waypoint flight
//! included; altered data is refused with an error naming the value, never a panic or a run
//! from a broken state. The format here is CBOR (ciborium), as in the bindings.
//!
//! Run with `cargo test -p handpos-core --features serde --test serde`.
#![cfg(feature = "serde")]

mod common;

use ciborium::Value;
use common::{paper_controller, paper_initial, CURRENT};
use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{
    ActuatorDynamics, ActuatorLimits, Approach, Actuators, Current, GaussMarkovCurrent, IlosController, IlosGains, KalmanSettings, LegSpeeds, Line, Mode, Navigation,
    NavigationNoise, Plant, QuadraticDamping, RandomStream, Real, RudderLift, Sampling, Sensors, Simulator, Vessel,
    VesselState, WaypointPath, World,
};

fn current() -> Vector2<f64> {
    Vector2::new(CURRENT[0], CURRENT[1])
}

fn bytes<T: Real + serde::Serialize>(sim: &Simulator<T>) -> Vec<u8> {
    let mut out = Vec::new();
    ciborium::into_writer(sim, &mut out).unwrap();
    out
}

fn restored<T: Real + serde::de::DeserializeOwned>(data: &[u8]) -> Simulator<T> {
    ciborium::from_reader(data).unwrap()
}

fn lauv_limits() -> Actuators<f64> {
    Actuators::Limited(ActuatorLimits::new([0.0, 10.0], [-25f64.to_radians(), 25f64.to_radians()]).unwrap())
}

fn gauss_markov(seed: u64) -> Current<f64> {
    Current::GaussMarkov(GaussMarkovCurrent::new(current(), 60.0, 0.03, 10f64.to_radians(), RandomStream::new(seed, 0)).unwrap())
}

fn noise(seed: u64) -> Sensors<f64> {
    Sensors::Noisy(NavigationNoise::new(0.5, 0.5f64.to_radians(), 0.02, 0.2f64.to_radians(), RandomStream::new(seed, 1)).unwrap())
}

fn path() -> WaypointPath<f64> {
    let points = [Vector2::new(0.0, 0.0), Vector2::new(40.0, 0.0), Vector2::new(40.0, 30.0), Vector2::new(0.0, 30.0)];
    WaypointPath::new(&points, LegSpeeds::PerLeg(&[1.0, 0.8, 1.2]), 0.0, 5.0).unwrap()
}

/// A simulator of the LAUV from the paper's start, hold sampling at 0.01 s, tracking.
fn lauv_in(world: World<f64>, path: Option<WaypointPath<f64>>, sampling: Sampling, mode: Mode) -> Simulator<f64> {
    let plant = Plant::linear(Vessel::lauv().unwrap());
    Simulator::in_world(plant, paper_controller(1.0, mode), world, path, paper_initial(), 0.01, sampling, 0.0).unwrap()
}

/// Every kind of world and controller a simulator flies, by name: each part of the world on
/// its own, all of them at once, ILOS, and waypoint flights. A new part of the state (a
/// filter, actuator dynamics) adds its line here.
fn worlds() -> Vec<(&'static str, Simulator<f64>)> {
    let paper = || World::paper(current()).unwrap();
    let hold = Sampling::Hold;
    let plant_terms = Plant::new(
        Vessel::lauv().unwrap(),
        Some(QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 }),
        RudderLift::SpeedSquared,
    )
    .unwrap();
    let ilos_line = Line::new(Vector2::new(0.0, 0.0), 0.3, 1.0).unwrap();
    let ilos = IlosController::new(&Vessel::lauv().unwrap(), ilos_line, IlosGains::lauv()).unwrap();
    let everything = paper().with_current(gauss_markov(7)).with_actuators(lauv_limits(), true).with_sensors(noise(7));
    vec![
        ("paper", lauv_in(paper(), None, hold, Mode::Tracking)),
        ("paper continuous", lauv_in(paper(), None, Sampling::Continuous, Mode::PathFollowing)),
        ("limits with anti-windup", lauv_in(paper().with_actuators(lauv_limits(), true), None, hold, Mode::Tracking)),
        ("limits, continuous", lauv_in(paper().with_actuators(lauv_limits(), true), None, Sampling::Continuous, Mode::Tracking)),
        (
            "plant terms",
            Simulator::in_world(plant_terms, paper_controller(1.0, Mode::Tracking), paper(), None, paper_initial(), 0.01, hold, 0.0)
                .unwrap(),
        ),
        ("Gauss-Markov drift", lauv_in(paper().with_current(gauss_markov(3)), None, hold, Mode::Tracking)),
        ("navigation noise", lauv_in(paper().with_sensors(noise(5)), None, hold, Mode::PathFollowing)),
        ("all of the world", lauv_in(everything.clone(), None, hold, Mode::Tracking)),
        ("waypoints, tracking", lauv_in(paper(), Some(path()), hold, Mode::Tracking)),
        ("waypoints, path following", lauv_in(paper(), Some(path()), hold, Mode::PathFollowing)),
        ("waypoints in all of the world", lauv_in(everything.clone(), Some(path()), hold, Mode::PathFollowing)),
        (
            "navigation filter",
            lauv_in(
                paper().with_sensors(noise(13)).with_navigation(Navigation::Kalman(
                    KalmanSettings::new(0.002, 0.001, 0.02, 0.001, 0.001, 0.1, 0.002, 0.005, 0.001, 0.3).unwrap(),
                )),
                None,
                hold,
                Mode::Tracking,
            ),
        ),
        (
            "actuator dynamics",
            lauv_in(
                paper().with_actuators(lauv_limits(), true).with_actuator_dynamics(Some(
                    ActuatorDynamics::new(Some(5.0), Some(0.5), Some(0.5), Some(0.1)).unwrap().starting_at(Vector2::zeros()).unwrap(),
                )),
                None,
                hold,
                Mode::Tracking,
            ),
        ),
        (
            // The shaping for getting under way with a reference that waits: a start 60 m off
            // the line facing away, so that the delay grows and the demand is shaped.
            "approach shaping, waiting reference",
            Simulator::in_world(
                Plant::linear(Vessel::lauv().unwrap()),
                paper_controller(1.0, Mode::Tracking).with_approach(Some(Approach::new(0.5, 1.0, Some(10.0)).unwrap())),
                everything,
                Some(path()),
                VesselState { position_m: Vector2::new(0.0, 60.0), heading_rad: core::f64::consts::PI, velocity: Vector3::zeros() },
                0.01,
                hold,
                0.0,
            )
            .unwrap(),
        ),
        (
            "ILOS in drift and noise",
            Simulator::in_world(
                Plant::linear(Vessel::lauv().unwrap()),
                ilos,
                paper().with_current(gauss_markov(11)).with_sensors(noise(11)),
                None,
                VesselState { position_m: Vector2::new(-5.0, 20.0), heading_rad: 0.5, velocity: Vector3::zeros() },
                0.01,
                hold,
                0.0,
            )
            .unwrap(),
        ),
        (
            "path following of a rounded lawnmower with limits",
            Simulator::on_path(
                Plant::linear(Vessel::lauv().unwrap()),
                paper_controller(1.0, Mode::PathFollowing),
                paper().with_actuators(lauv_limits(), true),
                rounded(),
                VesselState { position_m: Vector2::new(-5.0, -5.0), heading_rad: 0.0, velocity: Vector3::zeros() },
                0.01,
                hold,
                0.0,
            )
            .unwrap(),
        ),
        (
            "ILOS on a spline",
            Simulator::on_path(
                Plant::linear(Vessel::lauv().unwrap()),
                IlosController::new(&Vessel::lauv().unwrap(), Line::along_x(1.0).unwrap(), IlosGains::lauv()).unwrap(),
                paper(),
                spline(),
                VesselState { position_m: Vector2::new(-5.0, 8.0), heading_rad: 0.2, velocity: Vector3::zeros() },
                0.01,
                hold,
                0.0,
            )
            .unwrap(),
        ),
    ]
}

fn rounded() -> handpos_core::CurvePath<f64> {
    let points = [Vector2::new(0.0, 0.0), Vector2::new(60.0, 0.0), Vector2::new(60.0, 30.0), Vector2::new(0.0, 30.0)];
    let spec = handpos_core::PathSpec::Rounded { points_m: &points, turn_radius_m: 10.0 };
    handpos_core::CurvePath::new(handpos_core::OwnedPath::new(spec).unwrap(), 1.0, 0.0, 0.0).unwrap()
}

fn spline() -> handpos_core::CurvePath<f64> {
    let points = [Vector2::new(0.0, 0.0), Vector2::new(40.0, 10.0), Vector2::new(70.0, 45.0), Vector2::new(60.0, 90.0)];
    let spec = handpos_core::PathSpec::Spline { points_m: &points, kind: handpos_core::CatmullRom::Centripetal };
    handpos_core::CurvePath::new(handpos_core::OwnedPath::new(spec).unwrap(), 1.0, 0.0, 0.0).unwrap()
}

/// `a` and its restored copy `b`, stepped `steps` more times: every sample the same to the bit
/// (Debug prints each float exactly, -0.0 apart from 0.0) and the whole state too (the
/// serialised bytes: random streams, integral states, the leg).
fn assert_continue_alike<T: Real + serde::Serialize + serde::de::DeserializeOwned>(name: &str, a: &mut Simulator<T>, steps: u64) {
    let saved = bytes(a);
    let mut b: Simulator<T> = restored(&saved);
    assert_eq!(bytes(&b), saved, "{name}: restoring changed the state");
    for k in 0..steps {
        let (sa, sb) = (format!("{:?}", a.step().unwrap()), format!("{:?}", b.step().unwrap()));
        assert_eq!(sa, sb, "{name}: step {k} after restoring");
    }
    assert_eq!(bytes(a), bytes(&b), "{name}: the states after {steps} steps");
}

#[test]
fn a_restored_simulator_continues_bit_for_bit_in_every_world() {
    for (name, mut sim) in worlds() {
        // Restored at step 0, then again in the middle of the run.
        assert_continue_alike(name, &mut sim, 500);
        for _ in 0..2_000 {
            sim.step().unwrap();
        }
        assert_continue_alike(name, &mut sim, 3_000);
    }
}

#[test]
fn a_simulator_restored_in_the_middle_of_a_waypoint_flight_switches_legs_as_the_original() {
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let mut sim = lauv_in(World::paper(current()).unwrap(), Some(path()), Sampling::Hold, mode);
        while sim.sample().leg == 0 {
            sim.step().unwrap();
        }
        for _ in 0..1_000 {
            sim.step().unwrap();
        }
        let leg = sim.sample().leg;
        assert_eq!(leg, 1, "{mode:?}: saved on the second leg");
        // Flown on to the last leg after restoring: the switch happens at the same step.
        let mut b: Simulator<f64> = restored(&bytes(&sim));
        let mut switched = None;
        for k in 0..40_000u64 {
            let (sa, sb) = (*sim.step().unwrap(), *b.step().unwrap());
            assert_eq!(format!("{sa:?}"), format!("{sb:?}"), "{mode:?} step {k}");
            if switched.is_none() && sa.leg == 2 {
                switched = Some(k);
            }
        }
        assert!(switched.is_some(), "{mode:?}: the run reached the last leg");
    }
}

#[test]
fn f32_restores_with_its_position_carry() {
    // f32 sums positions with compensation: the carry is part of the saved state.
    let mut sim = common::paper_simulator::<f32>(0.01, Sampling::Hold, Mode::Tracking);
    for _ in 0..3_000 {
        sim.step().unwrap();
    }
    assert_ne!(sim.position_carry(), Vector2::zeros(), "a carry to save");
    assert_continue_alike("f32", &mut sim, 3_000);
}

/// The field `key` of a CBOR map.
fn field<'a>(v: &'a mut Value, key: &str) -> &'a mut Value {
    let Value::Map(entries) = v else { panic!("not a map looking for {key}: {v:?}") };
    &mut entries.iter_mut().find(|(k, _)| k.as_text() == Some(key)).unwrap_or_else(|| panic!("no field {key}")).1
}

/// Element `i` of a CBOR array.
fn item(v: &mut Value, i: usize) -> &mut Value {
    let Value::Array(items) = v else { panic!("not an array: {v:?}") };
    &mut items[i]
}

/// The error restoring `sim` with `alter` applied to its saved form gives.
fn refused(sim: &Simulator<f64>, alter: impl FnOnce(&mut Value)) -> String {
    let mut value = Value::serialized(sim).unwrap();
    // Unaltered, it restores.
    value.deserialized::<Simulator<f64>>().unwrap();
    alter(&mut value);
    match value.deserialized::<Simulator<f64>>() {
        Ok(_) => String::from("altered data was restored"),
        Err(e) => e.to_string(),
    }
}

/// A change made to a saved simulator.
type Alteration = Box<dyn FnOnce(&mut Value)>;

#[test]
fn altered_data_is_refused_with_the_value_it_names() {
    let everything = World::paper(current())
        .unwrap()
        .with_current(gauss_markov(7))
        .with_actuators(lauv_limits(), true)
        .with_sensors(noise(7));
    let mut sim = lauv_in(everything, Some(path()), Sampling::Hold, Mode::Tracking);
    for _ in 0..100 {
        sim.step().unwrap();
    }
    let nan = || Value::Float(f64::NAN);
    let cases: Vec<(&str, Alteration)> = vec![
        ("dt (s)", Box::new(|v| *field(v, "dt_s") = Value::Float(-0.01))),
        ("sample time t (s)", Box::new(|v| *field(field(v, "sample"), "t_s") = Value::Float(1.5))),
        ("sample state", Box::new(move |v| *field(field(field(v, "sample"), "state"), "heading_rad") = nan())),
        ("sample output f", Box::new(move |v| *item(field(field(field(v, "sample"), "output"), "f"), 1) = nan())),
        ("position carry", Box::new(move |v| *item(field(v, "position_carry"), 0) = nan())),
        ("envelope max speed", Box::new(|v| *field(field(v, "envelope"), "max_speed_m_s") = Value::Float(0.0))),
        ("kp x", Box::new(|v| {
            let c = field(field(v, "controller"), "HandPosition");
            *item(field(field(c, "gains"), "kp"), 0) = Value::Float(-0.5);
        })),
        ("controller reciprocals", Box::new(|v| {
            *field(field(field(v, "controller"), "HandPosition"), "hand_distance_m") = Value::Float(2.0);
        })),
        ("controller integral x", Box::new(move |v| {
            *item(field(field(field(v, "controller"), "HandPosition"), "integral_m_s"), 0) = nan();
        })),
        ("line rotation", Box::new(|v| {
            *field(field(field(field(v, "controller"), "HandPosition"), "line"), "course_rad") = Value::Float(0.1);
        })),
        ("vessel inverse mass or coefficients", Box::new(|v| {
            let mass = field(field(field(v, "plant"), "vessel"), "mass");
            *item(mass, 0) = Value::Float(40.0);
        })),
        ("thrust limits (N)", Box::new(|v| {
            let limits = field(field(field(v, "world"), "actuators"), "Limited");
            *field(limits, "thrust_n") = Value::Array(vec![Value::Float(10.0), Value::Float(0.0)]);
        })),
        ("position noise sigma (m)", Box::new(|v| {
            *field(field(field(field(v, "world"), "sensors"), "Noisy"), "position_m") = Value::Float(-1.0);
        })),
        ("random stream state", Box::new(|v| {
            let rng = field(field(field(field(v, "world"), "current"), "GaussMarkov"), "rng");
            *field(rng, "state") = Value::Array(vec![Value::Integer(0.into()); 4]);
        })),
        ("current time constant (s)", Box::new(|v| {
            *field(field(field(field(v, "world"), "current"), "GaussMarkov"), "time_constant_s") = Value::Float(0.0);
        })),
        ("current x (m/s)", Box::new(move |v| {
            *item(field(field(field(field(v, "world"), "current"), "GaussMarkov"), "velocity_m_s"), 0) = nan();
        })),
        ("waypoint leg", Box::new(|v| *field(field(v, "flight"), "leg") = Value::Integer(3.into()))),
        ("waypoint north x (m)", Box::new(move |v| {
            let points = field(field(field(v, "flight"), "path"), "points_m");
            *item(item(points, 1), 0) = nan();
        })),
        ("number of waypoints", Box::new(|v| {
            let points = field(field(field(v, "flight"), "path"), "points_m");
            let Value::Array(p) = points else { panic!() };
            p.truncate(1);
        })),
    ];
    for (name, alter) in cases {
        let message = refused(&sim, alter);
        eprintln!("{name}: {message}");
        assert!(message.contains(name), "altering {name}: {message}");
    }
}

#[test]
fn a_path_longer_than_max_waypoints_is_refused_without_a_panic() {
    let mut sim = lauv_in(World::paper(current()).unwrap(), Some(path()), Sampling::Hold, Mode::Tracking);
    sim.step().unwrap();
    let message = refused(&sim, |v| {
        let points = field(field(field(v, "flight"), "path"), "points_m");
        let Value::Array(p) = points else { panic!() };
        let first = p[0].clone();
        p.resize(handpos_core::MAX_WAYPOINTS + 1, first);
    });
    assert!(message.contains("at most 64"), "{message}");
}
