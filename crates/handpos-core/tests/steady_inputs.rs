//! The steady inputs against the actuator limits: the thrust and rudder the steady state of
//! Theorem 1 needs, checked against runs flown to that steady state without limits (the
//! plant's own equilibrium, not the formula), and the conditions failing by name when a limit
//! is in the way.

mod common;

use common::{paper_controller, paper_initial};
use handpos_core::nalgebra::Vector2;
use handpos_core::{
    check_conditions, steady_input_conditions, ActuatorLimits, Mode, Plant, QuadraticDamping, Relation, RudderLift,
    Sampling, Simulator, Vessel, World,
};

/// A head current of 0.3 m/s on a line along north at 1 m/s: U_d = 1.3 m/s.
const HEAD: Vector2<f64> = Vector2::new(-0.3, 0.05);
/// data/vessels/lauv.toml [quadratic_damping].
const LAUV_QUADRATIC: QuadraticDamping<f64> = QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 };

/// The applied thrust and rudder averaged over the last 50 s of a 1500 s run of the paper's
/// controller in `current` with ideal actuators, flying `plant`.
fn flown_steady_inputs(plant: Plant<f64>, current: Vector2<f64>) -> Vector2<f64> {
    let world = World::paper(current).unwrap();
    let mut sim = Simulator::in_world(plant, paper_controller(1.0, Mode::Tracking), world, None, paper_initial(), 0.05, Sampling::Hold, 0.0)
        .unwrap();
    let (mut sum, mut n) = (Vector2::zeros(), 0.0);
    sim.run(sim.steps_for(1500.0).unwrap(), |s| {
        if s.t_s > 1450.0 {
            sum += s.applied_f;
            n += 1.0;
        }
    })
    .unwrap();
    sum / n
}

fn limits(thrust: [f64; 2], rudder_deg: [f64; 2]) -> ActuatorLimits<f64> {
    ActuatorLimits::new(thrust, [rudder_deg[0].to_radians(), rudder_deg[1].to_radians()]).unwrap()
}

#[test]
fn the_steady_thrust_is_the_flown_one_for_the_model_and_for_a_plant_with_quadratic_drag() {
    let controller = paper_controller::<f64>(1.0, Mode::Tracking);
    let steady = check_conditions(&controller, HEAD).unwrap().steady_state;
    let wide = limits([-1e3, 1e3], [-30.0, 30.0]);
    let lauv = Vessel::lauv().unwrap();
    let quadratic = Plant::new(lauv.clone(), Some(LAUV_QUADRATIC), RudderLift::Constant).unwrap();
    for (plant, given) in [(Plant::linear(lauv.clone()), false), (Plant::linear(lauv.clone()), true), (quadratic.clone(), true)] {
        let [thrust, rudder] = steady_input_conditions(&steady, &wide, given.then_some(&plant));
        let flown = flown_steady_inputs(plant.clone(), HEAD);
        assert!((thrust.value - flown.x).abs() < 1e-3 * flown.x.abs(), "thrust {} vs flown {}", thrust.value, flown.x);
        assert!((rudder.value - flown.y).abs() < 1e-4, "rudder {} vs flown {}", rudder.value, flown.y);
        assert!(thrust.holds && rudder.holds);
    }
    // The quadratic drag is not small: the model alone misses it.
    let model = steady_input_conditions(&steady, &wide, None)[0].value;
    let plant = steady_input_conditions(&steady, &wide, Some(&quadratic))[0].value;
    assert!(plant > 1.2 * model, "plant {plant} vs model {model}");
    assert!(steady_input_conditions(&steady, &wide, Some(&quadratic))[0].description.contains("X_uu"));
    assert!(steady_input_conditions(&steady, &wide, None)[0].description.contains("linear model"));
}

#[test]
fn a_steady_input_beyond_a_limit_fails_by_name_with_the_limit_crossed_as_its_bound() {
    let controller = paper_controller::<f64>(1.0, Mode::Tracking);
    let steady = check_conditions(&controller, HEAD).unwrap().steady_state;
    let lauv = Vessel::lauv().unwrap();
    let quadratic = Plant::new(lauv, Some(LAUV_QUADRATIC), RudderLift::Constant).unwrap();
    let model = steady.thrust_n;
    let with_drag = steady_input_conditions(&steady, &limits([-1e3, 1e3], [-30.0, 30.0]), Some(&quadratic))[0].value;
    // A maximum below the model's thrust: fails against the maximum.
    let [thrust, rudder] = steady_input_conditions(&steady, &limits([0.0, 0.9 * model], [-25.0, 25.0]), None);
    assert_eq!(thrust.name, "steady_thrust_within_limits");
    assert!(!thrust.holds && thrust.relation == Relation::Less && thrust.bound == 0.9 * model);
    assert!(rudder.holds && rudder.name == "steady_rudder_within_limits");
    // Between the model's thrust and the plant's: only the plant's fails.
    let between = limits([0.0, 0.5 * (model + with_drag)], [-25.0, 25.0]);
    assert!(steady_input_conditions(&steady, &between, None)[0].holds);
    assert!(!steady_input_conditions(&steady, &between, Some(&quadratic))[0].holds);
    // A minimum above it: fails against the minimum.
    let [thrust, _] = steady_input_conditions(&steady, &limits([1.1 * with_drag, 10.0 * with_drag], [-25.0, 25.0]), Some(&quadratic));
    assert!(!thrust.holds && thrust.relation == Relation::Greater && thrust.bound == 1.1 * with_drag);
    // A rudder range without 0 (the steady rudder): fails against its nearer end.
    let [_, rudder] = steady_input_conditions(&steady, &limits([0.0, 100.0], [2.0, 20.0]), None);
    assert!(!rudder.holds && rudder.relation == Relation::Greater && rudder.bound == 2f64.to_radians());
    // A steady input at a limit has no authority left: it does not hold.
    let [thrust, _] = steady_input_conditions(&steady, &limits([0.0, model], [-25.0, 25.0]), None);
    assert!(!thrust.holds);
}
