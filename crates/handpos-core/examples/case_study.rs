//! The paper's case study (Section VII) from Rust: 600 s at dt = 0.01 s, `hold` sampling.
//!
//! `cargo run --release -p handpos-core --example case_study`

use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{check_conditions, Controller, Error, Gains, Line, Mode, Sampling, Simulator, Vessel, VesselState};

fn main() -> Result<(), Error> {
    let vessel = Vessel::<f64>::lauv()?;
    let line = Line::along_x(1.0)?;
    let controller = Controller::new(&vessel, line, 1.0, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking)?;
    let current = Vector2::new(-0.05, 0.16);
    let report = check_conditions(&controller, current)?;
    for c in report.failures() {
        println!("condition {} {} fails: {} {} {} does not hold", c.name, c.equation, c.value, c.relation.symbol(), c.bound);
    }
    // h(0) = (-10, 50) m, psi(0) = 45 deg, from rest: pivot point p = h - l (cos psi, sin psi).
    let psi0 = 45f64.to_radians();
    let initial = VesselState {
        position_m: Vector2::new(-10.0 - psi0.cos(), 50.0 - psi0.sin()),
        heading_rad: psi0,
        velocity: Vector3::zeros(),
    };
    let mut sim = Simulator::new(vessel, controller, current, initial, 0.01, Sampling::Hold, 0.0)?;
    let steps = sim.steps_for(600.0)?;
    sim.run(steps, |_| {})?;
    let s = sim.sample();
    let est = s.output.current_estimate_m_s.unwrap_or(Vector2::new(f64::NAN, f64::NAN));
    println!("t = {} s after {} steps", s.t_s, s.step);
    println!(
        "heading {:.4} deg (predicted crab angle {:.4} deg)",
        s.state.heading_rad.to_degrees(),
        report.steady_state.heading_rad.to_degrees()
    );
    println!("current estimate ({:.5}, {:.5}) m/s (true {}, {})", est.x, est.y, current.x, current.y);
    println!("hand position error (along, cross) = ({:.2e}, {:.2e}) m", s.output.error_m.x, s.output.error_m.y);
    Ok(())
}
