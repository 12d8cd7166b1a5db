//! A fixed-rate autopilot loop that uses only the controller.
//!
//! The plant is not the autopilot's: here it is a stand-in "vehicle" integrated at 1 kHz with
//! its own model, which the autopilot can only read (pose and water-relative velocities, as a
//! navigation filter would give) and command (thrust, rudder). The autopilot runs at 50 Hz,
//! holds its command between samples, and never touches the plant's state. Nothing in the
//! loop allocates; the same code runs on a `no_std` target with `--features libm`.
//!
//! `cargo run --release -p handpos-core --example autopilot`

use handpos_core::nalgebra::{Vector2, Vector3, Vector6};
use handpos_core::rk4::rk4_step;
use handpos_core::{Controller, Error, Gains, Line, Mode, Vessel, VesselState};

/// The world (in f64, as physics is): a vehicle and a current the autopilot does not know.
struct Vehicle {
    model: Vessel<f64>,
    current_m_s: Vector2<f64>,
    state: Vector6<f64>,
    command: Vector2<f64>,
}

impl Vehicle {
    fn advance(&mut self, dt_s: f64) {
        let (m, f, v) = (&self.model, self.command, self.current_m_s);
        self.state = rk4_step(|_, y| m.derivative(y, &f, &v), 0.0, &self.state, dt_s);
    }
    /// What the navigation system reports, in the autopilot's f32.
    fn measure(&self) -> VesselState<f32> {
        VesselState::from_vector(&self.state.cast::<f32>())
    }
}

fn main() -> Result<(), Error> {
    let psi0 = 45f64.to_radians();
    let mut vehicle = Vehicle {
        model: Vessel::lauv()?,
        current_m_s: Vector2::new(-0.05, 0.16),
        state: Vector6::new(-10.0 - psi0.cos(), 50.0 - psi0.sin(), psi0, 0.0, 0.0, 0.0),
        command: Vector2::zeros(),
    };

    // The autopilot: f32, as on a small flight computer; a line 30 degrees east of north.
    let model = Vessel::<f32>::lauv()?;
    // Its clock counts seconds since boot (f64, as every handpos time); the mission starts an
    // hour after boot, so the line's reference point is at its start at t0 = 3600 s.
    const BOOT_TO_START_S: f64 = 3600.0;
    let line = Line::new(Vector2::new(0.0, 0.0), 30f32.to_radians(), 1.0)?.with_time_origin(BOOT_TO_START_S)?;
    let mut autopilot = Controller::new(&model, line, 1.0, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking)?;

    const PLANT_HZ: u32 = 1000;
    const AUTOPILOT_HZ: u32 = 50;
    let mut t_s = BOOT_TO_START_S;
    for tick in 0..(600 * PLANT_HZ) {
        if tick % (PLANT_HZ / AUTOPILOT_HZ) == 0 {
            let out = autopilot.update(t_s, &vehicle.measure())?;
            // No actuator limits yet: the first commands are far beyond a real fin's 25 deg.
            vehicle.command = out.f.cast::<f64>();
            if tick % (100 * PLANT_HZ) == 0 {
                let e = out.error_m;
                println!(
                    "t - t0 = {:5.0} s  along {:8.3} m  cross {:8.3} m  thrust {:6.3} N  rudder {:7.4} rad",
                    t_s - BOOT_TO_START_S, e.x, e.y, out.f.x, out.f.y
                );
            }
        }
        vehicle.advance(1.0 / PLANT_HZ as f64);
        t_s = BOOT_TO_START_S + f64::from(tick + 1) / f64::from(PLANT_HZ);
    }
    let est = autopilot.current_estimate_m_s().unwrap_or(Vector2::new(f32::NAN, f32::NAN));
    let s = vehicle.measure();
    println!("current estimate ({:.4}, {:.4}) m/s, true (-0.05, 0.16)", est.x, est.y);
    println!("heading {:.3} deg; velocities {:?}", s.heading_rad.to_degrees(), Vector3::from(s.velocity).as_slice());
    Ok(())
}
