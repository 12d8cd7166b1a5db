//! The telemetry record of one update (issue 18, part 4): built from a mission's update with
//! the leg, the mode and the saturation it was flown with; with `--features serde`,
//! serialised to JSON and read back equal, in f64 and f32.

mod common;

use common::HeldPlant as Plant;

use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{ActuatorLimits, Gains, Mission, Mode, Side, Telemetry, Vessel, VesselState, Waypoints};

/// Records of a mission flown through the LAUV's limits (0 to 10 N, +-25 deg) from rest,
/// 40 m behind a two-leg path's start and heading away from it, one per 10 s.
fn records(mode: Mode) -> Vec<Telemetry<f64>> {
    let pts = [Vector2::new(0.0, 0.0), Vector2::new(100.0, 0.0), Vector2::new(100.0, 100.0)];
    let vessel = Vessel::lauv().unwrap();
    let mut mission = Mission::new(&vessel, Waypoints::with_speed(&pts, 1.0, 0.0).unwrap(), 1.0, Gains::uniform(0.5, 10.0, 0.007), mode, 5.0).unwrap();
    let limits = ActuatorLimits::new([0.0, 10.0], [-25f64.to_radians(), 25f64.to_radians()]).unwrap();
    let mut plant = Plant::new(VesselState { position_m: Vector2::new(-40.0, 0.0), heading_rad: 3.0, velocity: Vector3::zeros() });
    let mut out = Vec::new();
    for k in 0..30_000u64 {
        let t_s = k as f64 * Plant::DT_S;
        let (update, leg) = mission.update(t_s, &plant.state()).unwrap();
        let (applied, saturation) = limits.apply(&update.f);
        mission.set_saturation(saturation);
        let record = mission.telemetry(t_s, &update, applied);
        // What the record holds, from the update and the limits, not from the record's code.
        assert_eq!((record.t_s, record.leg, record.mode), (t_s, leg, mode));
        assert_eq!(record.saturation, saturation);
        assert_eq!((record.commanded_f, record.applied_f), (update.f, applied));
        assert_eq!((record.error_m, record.velocity_error_m_s, record.integral_m_s), (update.error_m, update.velocity_error_m_s, update.integral_m_s));
        assert_eq!(record.current_estimate_m_s, update.current_estimate_m_s);
        assert_eq!(record.gap_s, None);
        if k % 1000 == 0 {
            out.push(record);
        }
        plant.advance(&applied);
    }
    out
}

#[test]
fn a_record_holds_the_update_the_leg_and_the_saturation() {
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        let log = records(mode);
        assert!(log.iter().any(|r| r.saturation.thrust != Side::Free || r.saturation.rudder != Side::Free), "{mode:?}: some record at a limit");
        assert!(log.iter().any(|r| r.leg == 1), "{mode:?}: some record on the second leg");
        assert_eq!(log.iter().all(|r| r.current_estimate_m_s.is_none()), mode == Mode::PathFollowing);
    }
}

#[cfg(feature = "serde")]
#[test]
fn a_record_serialised_and_read_back_is_equal() {
    for mode in [Mode::Tracking, Mode::PathFollowing] {
        for record in records(mode) {
            let json = serde_json::to_string(&record).unwrap();
            let back: Telemetry<f64> = serde_json::from_str(&json).unwrap();
            assert_eq!(back, record, "{json}");
            // f32, as an f32 autopilot logs.
            let small = Telemetry::<f32> {
                error_m: record.error_m.cast(),
                velocity_error_m_s: record.velocity_error_m_s.cast(),
                integral_m_s: record.integral_m_s.cast(),
                current_estimate_m_s: record.current_estimate_m_s.map(|v| v.cast()),
                cross_current_estimate_m_s: record.cross_current_estimate_m_s as f32,
                commanded_f: record.commanded_f.cast(),
                applied_f: record.applied_f.cast(),
                ..non_float_fields(&record)
            };
            let back: Telemetry<f32> = serde_json::from_str(&serde_json::to_string(&small).unwrap()).unwrap();
            assert_eq!(back, small);
        }
    }
    // Readable by a log tool: named fields, the enums by name, None as null.
    let record = records(Mode::PathFollowing).pop().unwrap();
    let value: serde_json::Value = serde_json::to_value(record).unwrap();
    assert_eq!(value["mode"], "PathFollowing");
    assert_eq!(value["leg"], 1);
    assert!(value["current_estimate_m_s"].is_null());
    assert_eq!(value["applied_f"].as_array().map(Vec::len), Some(2));
    assert!(value["saturation"]["thrust"].is_string());
}

/// The f32 record's non-float fields from an f64 record.
#[cfg(feature = "serde")]
fn non_float_fields(r: &Telemetry<f64>) -> Telemetry<f32> {
    Telemetry {
        t_s: r.t_s,
        mode: r.mode,
        leg: r.leg,
        error_m: Vector2::zeros(),
        velocity_error_m_s: Vector2::zeros(),
        integral_m_s: Vector2::zeros(),
        current_estimate_m_s: None,
        cross_current_estimate_m_s: 0.0,
        saturation: r.saturation,
        gap_s: r.gap_s,
        schedule_delay_s: r.schedule_delay_s,
        approach_active: r.approach_active,
        commanded_f: Vector2::zeros(),
        applied_f: Vector2::zeros(),
    }
}
