//! The whole sampled loop (`handpos_core::sampled`): its equilibrium against the steady state
//! of Theorem 1 / Corollary 1, its spectral radius against the simulator stepping a small
//! deviation from that equilibrium, and the check (local condition plus pre-flight) against
//! full runs over hand distances, two vessels, speeds, currents, modes and steps.
mod common;

use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{
    add_preflight, check_conditions, check_sampled, preflight, sampled_loop, ActuatorLimits, Actuators, Autopilot, Controller, Gains,
    IlosController, IlosGains, Line, Mode, Plant, Sampling, Simulator, Vessel, VesselState, World,
};

fn controller(vessel: &Vessel<f64>, l: f64, u_d: f64, mode: Mode) -> Controller<f64> {
    Controller::new(vessel, Line::along_x(u_d).unwrap(), l, Gains::uniform(0.5, 10.0, 0.007), mode).unwrap()
}

#[test]
fn the_equilibrium_is_the_steady_state_of_theorem_1_in_both_samplings_and_modes() {
    // At the steady state the inputs are constant, so holding them over a step changes
    // nothing: the sampled loop's equilibrium is the continuous one, psi at the crab angle,
    // u_r = U_d, v_r = r = 0, h on the reference (pivot l behind it), integral states
    // kv V / kI (docs/ERRATA.md items 5 and the steady state of Theorem 1).
    let current = Vector2::new(-0.05f64, 0.16);
    for vessel in [Vessel::lauv().unwrap(), common::usv()] {
        for mode in [Mode::Tracking, Mode::PathFollowing] {
            for sampling in [Sampling::Hold, Sampling::Continuous] {
                let c = controller(&vessel, 1.0, 1.0, mode);
                let u_d = 1.0f64;
                let along = if mode == Mode::Tracking { u_d - current.x } else { u_d };
                let phi = (-current.y).atan2(along);
                let u_rel = (along * along + current.y * current.y).sqrt();
                let s = sampled_loop(&Plant::linear(vessel.clone()), &c.into(), current, 0.05, sampling).unwrap();
                assert!(s.equilibrium_found, "{mode:?} {sampling:?}");
                assert!((s.heading_rad - phi).abs() < 1e-9, "{mode:?} {sampling:?}: {} vs {phi}", s.heading_rad);
                assert!((s.velocity - Vector3::new(u_rel, 0.0, 0.0)).amax() < 1e-9, "{mode:?} {sampling:?}: {:?}", s.velocity);
                assert!((s.pivot_from_reference_m.y + phi.sin()).abs() < 1e-9);
                let integral_y = 10.0 * current.y / 0.007;
                assert!((s.integral.y - integral_y).abs() < 1e-6 * integral_y, "{} vs {integral_y}", s.integral.y);
                if mode == Mode::Tracking {
                    assert!((s.pivot_from_reference_m.x + phi.cos()).abs() < 1e-9);
                    assert!((s.integral.x - 10.0 * current.x / 0.007).abs() < 1e-6);
                } else {
                    assert_eq!((s.pivot_from_reference_m.x, s.integral.x), (0.0, 0.0), "free coordinates");
                }
            }
        }
    }
}

/// `z` of the module documentation for the simulator's present sample (free coordinates 0).
fn coordinates(sim: &Simulator<f64>) -> handpos_core::nalgebra::SVector<f64, 8> {
    let s = sim.sample();
    let line = *sim.autopilot().line();
    let p = line.to_line_frame(&s.state.position_m);
    let along = if sim.autopilot().mode() == Mode::PathFollowing { 0.0 } else { p.x - line.speed_m_s() * s.t_s };
    let i = sim.autopilot().integral();
    let v = s.state.velocity;
    handpos_core::nalgebra::SVector::<f64, 8>::from([along, p.y, s.state.heading_rad, v.x, v.y, v.z, i.x, i.y])
}

#[test]
fn the_linearisation_predicts_what_the_simulator_does_near_the_equilibrium() {
    // A small deviation from the equilibrium, stepped by the simulator itself, against
    // jacobian^n times it; stable steps and one past the fast pole's crossing of -1, three
    // controllers, two vessels.
    let current = Vector2::new(-0.05, 0.16);
    let lauv = Vessel::lauv().unwrap();
    let ilos: Autopilot<f64> = IlosController::new(&lauv, Line::along_x(1.0).unwrap(), IlosGains::lauv()).unwrap().into();
    let cases: [(Vessel<f64>, Autopilot<f64>, f64, u64); 5] = [
        (lauv.clone(), controller(&lauv, 1.0, 1.0, Mode::Tracking).into(), 0.1, 100),
        (lauv.clone(), controller(&lauv, 1.0, 1.0, Mode::PathFollowing).into(), 0.1, 100),
        (common::usv(), controller(&common::usv(), 0.5, 0.5, Mode::Tracking).into(), 0.05, 200),
        (lauv.clone(), controller(&lauv, 1.0, 1.0, Mode::Tracking).into(), 0.22, 30),
        (lauv.clone(), ilos, 0.1, 100),
    ];
    for (vessel, autopilot, dt, steps) in cases {
        let plant = Plant::linear(vessel);
        let eq = sampled_loop(&plant, &autopilot, current, dt, Sampling::Hold).unwrap();
        assert!(eq.equilibrium_found);
        let free = autopilot.mode() == Mode::PathFollowing;
        let z_eq = handpos_core::nalgebra::SVector::<f64, 8>::from([
            if free { 0.0 } else { eq.pivot_from_reference_m.x },
            eq.pivot_from_reference_m.y,
            eq.heading_rad,
            eq.velocity.x,
            eq.velocity.y,
            eq.velocity.z,
            eq.integral.x,
            eq.integral.y,
        ]);
        let d0 = handpos_core::nalgebra::SVector::<f64, 8>::from([
            if free { 0.0 } else { 1e-6 },
            -2e-6,
            1e-6,
            1e-6,
            -1e-6,
            1e-6,
            if matches!(autopilot, Autopilot::HandPosition(_)) && !free { 1e-4 } else { 0.0 },
            2e-4,
        ]);
        let z0 = z_eq + d0;
        let mut a = autopilot.clone();
        a.set_integral_states(Vector2::new(z0[6], z0[7])).unwrap();
        let line = *a.line();
        let state = VesselState {
            position_m: line.start_m() + line.vector_to_ned(&Vector2::new(z0[0], z0[1])),
            heading_rad: z0[2],
            velocity: Vector3::new(z0[3], z0[4], z0[5]),
        };
        let mut sim = Simulator::in_world(plant, a, World::paper(current).unwrap(), None, state, dt, Sampling::Hold, 0.0).unwrap();
        sim.run(steps, |_| {}).unwrap();
        let simulated = coordinates(&sim) - z_eq;
        let predicted = eq.jacobian.pow(steps as u32) * d0;
        let error = (simulated - predicted).norm() / predicted.norm();
        assert!(error < 1e-3, "{:?} dt {dt}: simulated {simulated:?}, predicted {predicted:?} (relative error {error})", autopilot.mode());
        // The radius (from the Schur form) against Gelfand's formula, ||J^k||^(1/k) -> rho,
        // with k = 2^16 by repeated squaring, normalised at each squaring.
        let mut m = eq.jacobian;
        let mut log_norm = 0.0;
        for _ in 0..16 {
            m = m * m;
            let n = m.norm();
            m /= n;
            log_norm = 2.0 * log_norm + n.ln();
        }
        let gelfand = (log_norm / 65536.0).exp();
        assert!((gelfand - eq.spectral_radius).abs() < 2e-4, "radius {} vs Gelfand {gelfand}", eq.spectral_radius);
    }
}

#[test]
fn a_plant_with_quadratic_drag_has_its_equilibrium_elsewhere_and_newton_finds_it() {
    // With drag X_uu u|u| the steady thrust is larger than the model's, so the integral
    // states (the current estimate) take up the difference: the equilibrium is not the
    // predicted one, and it is a fixed point of the simulator's own step.
    let vessel = Vessel::lauv().unwrap();
    let q = handpos_core::QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 };
    let plant = Plant::new(vessel.clone(), Some(q), handpos_core::RudderLift::Constant).unwrap();
    let current = Vector2::new(-0.05, 0.16);
    let c = controller(&vessel, 1.0, 1.0, Mode::Tracking);
    let s = sampled_loop(&plant, &c.clone().into(), current, 0.1, Sampling::Hold).unwrap();
    assert!(s.equilibrium_found && s.spectral_radius < 1.0);
    assert!((s.integral.x - 10.0 * current.x / 0.007).abs() > 1.0, "the drag shows in the integral: {:?}", s.integral);
    // The simulator started there stays there (to rounding) for 100 steps.
    let mut a = c.clone();
    a.set_integral_m_s(s.integral).unwrap();
    let line = *c.line();
    let state = VesselState {
        position_m: line.start_m() + line.vector_to_ned(&s.pivot_from_reference_m),
        heading_rad: s.heading_rad,
        velocity: s.velocity,
    };
    let mut sim = Simulator::in_world(plant, a, World::paper(current).unwrap(), None, state, 0.1, Sampling::Hold, 0.0).unwrap();
    sim.run(100, |_| {}).unwrap();
    let end = sim.sample();
    assert!((end.state.velocity - s.velocity).amax() < 1e-9 && (end.state.heading_rad - s.heading_rad).abs() < 1e-9);
    assert!((sim.autopilot().integral() - s.integral).amax() < 1e-7);
}

/// A simulator of one case of the grid: `vessel` from rest at the paper's start geometry.
fn case(vessel: &Vessel<f64>, l: f64, u_d: f64, mode: Mode, current: Vector2<f64>, dt: f64, limited: bool) -> Simulator<f64> {
    let c = controller(vessel, l, u_d, mode);
    let mut world = World::paper(current).unwrap();
    if limited {
        let r = common::USV_RUDDER_DEG.to_radians();
        world = world.with_actuators(Actuators::Limited(ActuatorLimits::new(common::USV_THRUST_N, [-r, r]).unwrap()), true);
    }
    let psi = 45f64.to_radians();
    let initial = VesselState {
        position_m: Vector2::new(-10.0 - l * psi.cos(), 50.0 - l * psi.sin()),
        heading_rad: psi,
        velocity: Vector3::zeros(),
    };
    Simulator::in_world(Plant::linear(vessel.clone()), c, world, None, initial, dt, Sampling::Hold, 0.0).unwrap()
}

/// Whether the check accepts `sim` at its step: every sampled condition and both pre-flight
/// conditions (60 s flown) hold.
fn accepted(sim: &Simulator<f64>, current: Vector2<f64>) -> bool {
    let mut report = check_sampled(sim.plant(), sim.autopilot(), current, sim.dt_s(), sim.sampling()).unwrap();
    let mut copy = sim.clone();
    let steps = copy.steps_for(60.0).unwrap();
    add_preflight(&mut report, &preflight(&mut copy, steps));
    report.conditions().iter().filter(|c| c.name.starts_with("sampled") || c.name.starts_with("preflight")).all(|c| c.holds)
}

/// Flies `sim` for `duration` s: `Err` if it diverges, else how often in the last third an
/// applied input went from one limit to the other within 5 steps (a limit cycle of the
/// sampled loop keeps doing it; a turn from one side to the other takes seconds).
fn fly(mut sim: Simulator<f64>, duration: f64) -> Result<u32, String> {
    let steps = sim.steps_for(duration).unwrap();
    let from = steps * 2 / 3;
    let mut last = [(0i8, 0u64); 2];
    let mut flips = 0u32;
    sim.run(steps, |s| {
        for (i, side) in [s.saturation.thrust.sign(), s.saturation.rudder.sign()].into_iter().enumerate() {
            if side == 0 {
                continue;
            }
            if s.step > from && side == -last[i].0 && s.step - last[i].1 <= 5 {
                flips += 1;
            }
            last[i] = (side, s.step);
        }
    })
    .map_err(|e| e.to_string())?;
    Ok(flips)
}

#[test]
fn no_step_the_check_accepts_diverges_or_limit_cycles_and_it_accepts_50_hz_everywhere() {
    // Hand distances 0.2 to 3 m, the LAUV and a USV given about its centre, two speeds, two
    // currents, both modes, at 50, 10 and 6.7 and 5 Hz, inputs unlimited (the paper's world:
    // what the sampling alone does). The check must not accept a step whose run diverges or
    // limit-cycles, and must accept 50 Hz (dt = 0.02 s) in every case, where the runs work.
    let vessels = [("LAUV", Vessel::lauv().unwrap()), ("USV", common::usv())];
    let mut accepted_bad = Vec::new();
    let mut refused_good = Vec::new();
    let mut counts = [0u32; 2];
    for (name, vessel) in &vessels {
        for l in [0.2, 0.3, 0.6, 1.0, 3.0] {
            for (u_d, current) in [(0.5, Vector2::new(0.0, 0.1)), (1.0, Vector2::new(-0.05, 0.16))] {
                for mode in [Mode::Tracking, Mode::PathFollowing] {
                    for dt in [0.02, 0.1, 0.15, 0.2] {
                        let sim = case(vessel, l, u_d, mode, current, dt, false);
                        let ok = accepted(&sim, current);
                        counts[usize::from(ok)] += 1;
                        let label = format!("{name} l {l} u_d {u_d} {mode:?} dt {dt}");
                        if ok {
                            match fly(sim, 300.0) {
                                Err(e) => accepted_bad.push(format!("{label}: {e}")),
                                Ok(flips) if flips > 2 => accepted_bad.push(format!("{label}: an input limit to limit {flips} times at the end")),
                                Ok(_) => {}
                            }
                        } else if dt == 0.02 {
                            refused_good.push(label);
                        }
                    }
                }
            }
        }
    }
    assert!(accepted_bad.is_empty(), "accepted, but the run fails:\n{}", accepted_bad.join("\n"));
    assert!(refused_good.is_empty(), "refused at dt = 0.02 s:\n{}", refused_good.join("\n"));
    // The check is not vacuous: it refuses some of the longer steps.
    assert!(counts[0] > 0 && counts[1] > 0, "refused {}, accepted {}", counts[0], counts[1]);
}

#[test]
fn with_limits_the_preflight_refuses_an_input_switching_between_its_limits() {
    // The USV with its limits (0 to 60 N, +-30 deg), l = 1 m: at 0.25 s the sampled loop,
    // unstable, is held by the limits in a limit cycle, the rudder going from one limit to
    // the other every few steps for the whole run; at 0.02 s it turns once and settles. The
    // 60-s pre-flight tells the two apart, and the full runs, over their last third, agree.
    let usv = common::usv();
    let current = Vector2::new(0.0, 0.1);
    let at = |dt: f64| case(&usv, 1.0, 0.5, Mode::Tracking, current, dt, true);
    let preflight_of = |dt: f64| {
        let mut sim = at(dt);
        let steps = sim.steps_for(60.0).unwrap();
        preflight(&mut sim, steps)
    };
    let chattering = preflight_of(0.25);
    assert!(chattering.stayed_inside() && !chattering.inputs_settled(), "{chattering:?}");
    assert!(fly(at(0.25), 300.0).unwrap() > 50, "the limit cycle goes on to the end");
    let settled = preflight_of(0.02);
    assert!(settled.stayed_inside() && settled.inputs_settled(), "{settled:?}");
    assert_eq!(fly(at(0.02), 300.0), Ok(0));
}

#[test]
fn ilos_has_the_same_check_and_it_refuses_the_step_that_diverges() {
    // The paper's case flown by ILOS at dt = 0.8 s diverges within a few steps; the whole
    // loop's condition refuses it, and accepts 0.05 s.
    let vessel = Vessel::lauv().unwrap();
    let current = Vector2::new(-0.05, 0.16);
    let ilos: Autopilot<f64> = IlosController::new(&vessel, Line::along_x(1.0).unwrap(), IlosGains::lauv()).unwrap().into();
    let plant = Plant::linear(vessel.clone());
    let at = |dt: f64| check_sampled(&plant, &ilos, current, dt, Sampling::Hold).unwrap();
    assert!(at(0.05).get("sampled_loop").unwrap().holds);
    assert!(!at(0.8).get("sampled_loop").unwrap().holds);
    let largest = at(0.05).largest_stable_dt_s.unwrap();
    assert!(largest > 0.05 && largest < 0.8, "{largest}");
    let mut sim = Simulator::in_world(plant, ilos, World::paper(current).unwrap(), None, common::paper_initial(), 0.8, Sampling::Hold, 0.0).unwrap();
    assert!(sim.run(750, |_| {}).is_err(), "the ILOS run at 0.8 s diverges");
}

#[test]
fn the_continuous_report_is_unchanged_and_the_sampled_one_adds_the_whole_loop() {
    let vessel = Vessel::lauv().unwrap();
    let current = Vector2::new(-0.05, 0.16);
    let c = controller(&vessel, 1.0, 1.0, Mode::Tracking);
    let plant = Plant::linear(vessel);
    let report = check_sampled(&plant, &c.clone().into(), current, 0.01, Sampling::Hold).unwrap();
    let continuous = check_conditions(&c, current).unwrap();
    assert_eq!(&report.conditions()[..12], continuous.conditions());
    let names: Vec<_> = report.conditions()[12..].iter().map(|c| c.name).collect();
    assert_eq!(names, ["sampled_x", "sampled_y", "sampled_loop"]);
    // Continuous sampling: no outer-loop model of the hold, the whole loop (RK4) still.
    let report = check_sampled(&plant, &c.into(), current, 0.01, Sampling::Continuous).unwrap();
    let names: Vec<_> = report.conditions()[12..].iter().map(|c| c.name).collect();
    assert_eq!(names, ["sampled_loop"]);
    assert!(report.ok() || report.failures().all(|f| f.name == "eq13_speed"));
}

#[test]
fn a_loop_without_an_equilibrium_is_reported_as_such_not_as_an_error() {
    // ILOS across a current faster than the vessel (|V_perp| > u_d): no heading holds the
    // line, Newton's iterates wander off, and the condition fails instead of the check.
    let vessel = Vessel::lauv().unwrap();
    let ilos: Autopilot<f64> = IlosController::new(&vessel, Line::along_x(0.5).unwrap(), IlosGains::lauv()).unwrap().into();
    let plant = Plant::linear(vessel);
    let current = Vector2::new(0.0, 0.8);
    let s = sampled_loop(&plant, &ilos, current, 0.05, Sampling::Hold).unwrap();
    assert!(!s.equilibrium_found, "{s:?}");
    let report = check_sampled(&plant, &ilos, current, 0.05, Sampling::Hold).unwrap();
    assert!(!report.get("sampled_loop").unwrap().holds);
}
