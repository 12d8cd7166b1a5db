//! A waypoint mission flown as an autopilot flies it: navigation reported at an antenna, the
//! pivot-point state from it, the LAUV's actuator limits with their saturation fed back to the
//! controller (anti-windup), one telemetry record per sample, and the mission's end.
//!
//! The plant is the example's own (RK4 at 1 kHz, in a current the autopilot does not know);
//! the autopilot runs in f32 at 10 Hz and only reads the antenna's state and sets the inputs.
//!
//! `cargo run --release -p handpos-core --example mission`

use handpos_core::nalgebra::{Vector2, Vector6};
use handpos_core::rk4::rk4_step;
use handpos_core::{ActuatorLimits, Error, Gains, Mission, Mode, Side, Telemetry, Vessel, VesselState, Waypoints};

/// Where the navigation system's antenna sits, ahead of the LAUV's centre (m).
const ANTENNA_AHEAD_OF_CENTRE_M: f64 = 0.3;

fn main() -> Result<(), Error> {
    let world = Vessel::<f64>::lauv()?;
    let current = Vector2::new(-0.05, 0.16);
    // At rest, 40 m short of the first waypoint and heading away from the path.
    let mut y = Vector6::new(-40.0, 5.0, 3.0, 0.0, 0.0, 0.0);
    let mut applied = Vector2::<f64>::zeros();

    let model = Vessel::<f32>::lauv()?;
    let points = [Vector2::new(0.0f32, 0.0), Vector2::new(150.0, 0.0), Vector2::new(150.0, 150.0), Vector2::new(0.0, 150.0)];
    let path = Waypoints::with_speed(&points, 1.0, 0.0)?;
    let mut mission = Mission::new(&model, path, 1.0, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking, 0.0)?;
    let limits = ActuatorLimits::new([0.0, 10.0], [-25f32.to_radians(), 25f32.to_radians()])?;
    let antenna_m = model.offset_from_pivot_m(ANTENNA_AHEAD_OF_CENTRE_M as f32);
    let antenna_f64 = world.offset_from_pivot_m(ANTENNA_AHEAD_OF_CENTRE_M);

    const PLANT_HZ: u32 = 1000;
    const AUTOPILOT_HZ: u32 = 10;
    let (mut at_limit, mut samples) = (0u32, 0u32);
    let mut last: Option<Telemetry<f32>> = None;
    println!("t_s,leg,along_m,cross_m,thrust_cmd_n,thrust_n,rudder_rad,thrust_side,V_x,V_y");
    for tick in 0u32.. {
        let t_s = f64::from(tick) / f64::from(PLANT_HZ);
        if tick % (PLANT_HZ / AUTOPILOT_HZ) == 0 {
            // What the navigation system reports: the antenna's state, in f32.
            let reported = VesselState::from_vector(&y).at_point(antenna_f64);
            let at_antenna = VesselState::from_vector(&reported.to_vector().cast::<f32>());
            // The autopilot: back to the pivot point, one update, limits, feedback, log.
            let state = VesselState::pivot_from_point(&at_antenna, antenna_m);
            let (out, _) = mission.update(t_s, &state)?;
            let (f, saturation) = limits.apply(&out.f);
            mission.set_saturation(saturation);
            let record = mission.telemetry(t_s, &out, f);
            applied = f.cast::<f64>();
            samples += 1;
            at_limit += u32::from(saturation.any());
            if tick % (60 * PLANT_HZ) == 0 {
                print_record(&record);
            }
            last = Some(record);
            if mission.is_complete() {
                break;
            }
        }
        y = rk4_step(|_, s| world.derivative(s, &applied, &current), 0.0, &y, 1.0 / f64::from(PLANT_HZ));
    }
    if let Some(record) = last {
        print_record(&record);
    }
    println!("complete on leg {} of {}; {at_limit} of {samples} samples at a limit", mission.leg(), path.leg_count());
    Ok(())
}

fn print_record(r: &Telemetry<f32>) {
    let side = match r.saturation.thrust {
        Side::Upper => "upper",
        Side::Lower => "lower",
        _ => "free",
    };
    let v = r.current_estimate_m_s.unwrap_or(Vector2::new(f32::NAN, f32::NAN));
    println!(
        "{:.1},{},{:.3},{:.3},{:.3},{:.3},{:.4},{side},{:.4},{:.4}",
        r.t_s, r.leg, r.error_m.x, r.error_m.y, r.commanded_f.x, r.applied_f.x, r.applied_f.y, v.x, v.y
    );
}
