//! The navigation filter (`handpos_core::navigation`) against what its derivation predicts:
//! a noiseless run it follows exactly, the scalar Riccati solution of a channel decoupled from
//! the others, no position bias in a constant current, and its settings refused by name.

mod common;

use common::{paper_controller, paper_initial, CURRENT};
use handpos_core::nalgebra::{Vector2, Vector3};
use handpos_core::{
    Error, KalmanFilter, KalmanSettings, Mode, Navigation, NavigationNoise, Plant, RandomStream, Sampling, Sensors,
    Simulator, Vessel, VesselState, World,
};

fn settings(q_u: f64, q_r: f64, q_v: f64, sigmas: [f64; 4]) -> KalmanSettings<f64> {
    KalmanSettings::new(q_u, q_r, q_v, 0.0, 0.0, sigmas[0], sigmas[1], sigmas[2], sigmas[3], 0.3).unwrap()
}

fn case_study(world: World<f64>) -> Simulator<f64> {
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

/// With exact measurements, the plant the model and the estimate started at the truth (the
/// current included), the prediction is the plant's own RK4 step: every innovation is zero to
/// rounding, and the estimate the controller flies on is the truth.
#[test]
fn a_noiseless_run_is_followed_exactly() {
    let current = Vector2::new(CURRENT[0], CURRENT[1]);
    let nav = Navigation::Kalman(settings(0.02, 0.002, 0.0005, [0.1, 0.002, 0.005, 0.001]));
    let world = World::paper(current).unwrap().with_navigation(nav);
    let mut sim = case_study(world);
    let filter = sim.navigation_filter_mut().unwrap();
    let mut x = *filter.estimate();
    x[6] = current.x;
    x[7] = current.y;
    let p = *filter.covariance();
    filter.set_estimate(x, p).unwrap();
    let mut worst = 0.0f64;
    sim.run(60_000, |s| {
        let d = s.measured.to_vector() - s.state.to_vector();
        worst = worst.max(d.amax());
    })
    .unwrap();
    assert!(worst < 1e-9, "largest |estimate - truth| {worst:e}");
    // And the run converged as the paper's does (the filter changed nothing).
    assert!(sim.sample().error_m.norm() < 0.05, "{:?}", sim.sample().error_m);
}

/// Steady-state scalar Riccati: the vessel runs straight at constant thrust (v = r = 0 exactly,
/// so the Jacobian's surge row decouples from sway and yaw), the position noise is so large that
/// position fixes carry no information on u_r, and u_r is measured with sigma. The surge
/// channel is then the scalar filter `u+ = phi u + ..., P- = phi^2 P+ + q^2 dt`,
/// `K = P- / (P- + sigma^2)`, with `phi = 1 - a dt + (a dt)^2/2` (the filter's second-order
/// transition, `a = d11/m11`) for `u' = -a u`; the truth's own factor (RK4's) differs from it
/// by `(a dt)^3/6` = 3e-7, far inside the tolerances. Its steady
/// state solves `M^2 + (R (1 - phi^2) - Q) M - Q R = 0` (M = P-, R = sigma^2, Q = q^2 dt), and
/// with a noiseless truth the error obeys `e+ = (1 - K) phi e+ + K n`, of variance
/// `K^2 R / (1 - ((1 - K) phi)^2)`: the factor by which the filter shrinks the raw variance.
#[test]
fn the_surge_channel_matches_the_scalar_riccati_solution() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let k = *vessel.coefficients();
    let (dt, q, sigma, thrust) = (0.01, 0.02, 0.005, 5.0);
    let u_ss = k.b11 * thrust / k.d11;
    let truth = |t: f64| VesselState { position_m: Vector2::new(u_ss * t, 0.0), heading_rad: 0.0, velocity: Vector3::new(u_ss, 0.0, 0.0) };
    // Position 1 km (no information on u_r over the run), heading and yaw rate fine.
    let mut noise = NavigationNoise::new(1000.0, 1e-4, sigma, 1e-5, RandomStream::new(7, 0)).unwrap();
    let s = settings(q, 1e-4, 1e-6, [1000.0, 1e-4, sigma, 1e-5]);
    let mut filter = KalmanFilter::new(s, &k, &noise.measure(&truth(0.0))).unwrap();
    // The acceleration errors held at 0 (no variance, no walk): the filter of the derivation.
    let mut p0 = *filter.covariance();
    for i in 8..11 {
        p0[(i, i)] = 0.0;
    }
    filter.set_estimate(*filter.estimate(), p0).unwrap();
    let f = Vector2::new(thrust, 0.0);

    let adt = k.d11 / k.m11 * dt;
    let phi = 1.0 - adt + adt * adt / 2.0;
    let (r, qd) = (sigma * sigma, q * q * dt);
    let b = r * (1.0 - phi * phi) - qd;
    let m = (-b + (b * b + 4.0 * qd * r).sqrt()) / 2.0;
    let gain = m / (m + r);
    let p_plus = gain * r;
    let predicted_var = gain * gain * r / (1.0 - ((1.0 - gain) * phi).powi(2));

    let (burn_in, n) = (2_000, 40_000);
    let (mut sum, mut sum2) = (0.0, 0.0);
    for step in 1..=burn_in + n {
        let t = step as f64 * dt;
        let est = filter.step(&noise.measure(&truth(t)), &f, dt).unwrap();
        if step > burn_in {
            let e = est.velocity.x - u_ss;
            sum += e;
            sum2 += e * e;
        }
    }
    let p_filter = filter.covariance()[(3, 3)];
    assert!((p_filter / p_plus - 1.0).abs() < 0.01, "P_uu {p_filter:e}, Riccati {p_plus:e}");
    let mean = sum / n as f64;
    let var = sum2 / n as f64 - mean * mean;
    assert!((var / predicted_var - 1.0).abs() < 0.1, "error variance {var:e}, predicted {predicted_var:e}");
    // Well below the raw noise's (the factor is about 0.13 here).
    assert!(var < 0.2 * r, "variance ratio {}", var / r);
    assert!(mean.abs() < 3.0 * (predicted_var / 1000.0).sqrt(), "bias {mean:e}");
}

/// In a constant current the current state takes it up: the estimated current converges to the
/// true one and the position estimate has no bias (a filter without that state would lag the
/// measured position by the current times its time constant, a bias the controller flies).
#[test]
fn a_constant_current_leaves_no_position_bias() {
    let current = Vector2::new(CURRENT[0], CURRENT[1]);
    let sigmas = [0.5, 0.5f64.to_radians(), 0.02, 0.2f64.to_radians()];
    let noise = NavigationNoise::new(sigmas[0], sigmas[1], sigmas[2], sigmas[3], RandomStream::new(3, 1)).unwrap();
    let nav = Navigation::Kalman(settings(0.02, 0.002, 0.0005, sigmas));
    let world = World::paper(current).unwrap().with_sensors(Sensors::Noisy(noise)).with_navigation(nav);
    let mut sim = case_study(world);
    let (mut n, mut bias, mut raw_var, mut est_var) = (0.0, Vector2::zeros(), 0.0, 0.0);
    sim.run(60_000, |s| {
        if s.t_s > 300.0 {
            let e = s.measured.position_m - s.state.position_m;
            bias += e;
            est_var += e.norm_squared() / 2.0;
            raw_var += sigmas[0] * sigmas[0];
            n += 1.0;
        }
    })
    .unwrap();
    let bias = bias / n;
    assert!(bias.norm() < 0.02, "mean position error {bias:?} m");
    let v = sim.navigation_filter().unwrap().current_m_s();
    assert!((v - current).norm() < 0.01, "current estimate {v:?}, true {current:?}");
    assert!(est_var < 0.1 * raw_var, "position error variance {} of the raw {}", est_var / n, raw_var / n);
    // The true hand position still converges (RMS over the last 100 s).
    assert!(sim.sample().error_m.norm() < 0.2, "{:?}", sim.sample().error_m);
}

/// A plant with the LAUV's quadratic drag, which the model misses: the surge acceleration
/// error state takes it up, `b_u = X_uu u_r |u_r| / m11` at the speed run (the plant's surge
/// row is the model's plus that term, the pivot point not being moved in surge), and the speed
/// estimate has no bias from it.
#[test]
fn the_acceleration_error_state_takes_up_the_unmodelled_drag() {
    let current = Vector2::new(CURRENT[0], CURRENT[1]);
    let vessel = Vessel::<f64>::lauv().unwrap();
    let x_uu = -2.4;
    let plant = Plant::new(vessel.clone(), Some(handpos_core::QuadraticDamping { x_uu, y_vv: 0.0, n_rr: 0.0 }), handpos_core::RudderLift::Constant)
        .unwrap();
    let sigmas = [0.1, 0.1f64.to_radians(), 0.005, 0.05f64.to_radians()];
    let noise = NavigationNoise::new(sigmas[0], sigmas[1], sigmas[2], sigmas[3], RandomStream::new(5, 1)).unwrap();
    let s = KalmanSettings::new(0.003, 0.001, 0.005, 0.001, 0.001, sigmas[0], sigmas[1], sigmas[2], sigmas[3], 0.3).unwrap();
    let world = World::paper(current).unwrap().with_sensors(Sensors::Noisy(noise)).with_navigation(Navigation::Kalman(s));
    let mut sim =
        Simulator::in_world(plant, paper_controller(1.0, Mode::Tracking), world, None, paper_initial(), 0.01, Sampling::Hold, 0.0)
            .unwrap();
    let (mut n, mut speed_bias, mut b_u, mut b_true) = (0.0, 0.0, 0.0, 0.0);
    sim.run(60_000, |s| {
        if s.t_s > 400.0 {
            let u = s.state.velocity.x;
            speed_bias += s.measured.velocity.x - u;
            b_true += x_uu * u * u.abs() / vessel.coefficients().m11;
            n += 1.0;
        }
    })
    .unwrap();
    let filter = sim.navigation_filter().unwrap();
    b_u += filter.acceleration_error().x;
    let b_true = b_true / n;
    assert!((b_u / b_true - 1.0).abs() < 0.1, "b_u {b_u}, X_uu u|u|/m11 {b_true}");
    assert!((speed_bias / n).abs() < 1e-3, "mean speed error {} m/s", speed_bias / n);
}

/// Bad settings are refused by name; the filter needs hold sampling.
#[test]
fn bad_settings_are_refused_by_name() {
    let name_of = |r: Result<KalmanSettings<f64>, Error>| match r {
        Err(Error::InvalidParameter { name, .. } | Error::NonFinite { what: name, .. }) => name,
        other => panic!("expected InvalidParameter or NonFinite, got {other:?}"),
    };
    assert!(name_of(KalmanSettings::new(-1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0)).contains("speed walk"));
    assert!(name_of(KalmanSettings::new(0.0, f64::NAN, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0)).contains("yaw rate walk"));
    assert!(name_of(KalmanSettings::new(0.0, 0.0, -0.1, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0)).contains("current walk"));
    assert!(name_of(KalmanSettings::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0)).contains("position sigma"));
    assert!(name_of(KalmanSettings::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, -1.0, 1.0, 1.0, 1.0)).contains("heading sigma"));
    assert!(name_of(KalmanSettings::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0)).contains("speed sigma"));
    assert!(name_of(KalmanSettings::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, f64::INFINITY, 1.0)).contains("yaw rate sigma"));
    assert!(name_of(KalmanSettings::new(0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0)).contains("initial current"));
    assert!(name_of(KalmanSettings::new(0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0)).contains("acceleration walk"));
    assert!(name_of(KalmanSettings::new(0.0, 0.0, 0.0, 0.0, -1.0, 1.0, 1.0, 1.0, 1.0, 1.0)).contains("yaw acceleration walk"));
    let nav = Navigation::Kalman(settings(0.02, 0.002, 0.0005, [0.1, 0.002, 0.005, 0.001]));
    let world = World::paper(Vector2::new(CURRENT[0], CURRENT[1])).unwrap().with_navigation(nav);
    let err = Simulator::in_world(
        Plant::linear(Vessel::lauv().unwrap()),
        paper_controller(1.0, Mode::Tracking),
        world,
        None,
        paper_initial(),
        0.01,
        Sampling::Continuous,
        0.0,
    )
    .unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { name, .. } if name.contains("navigation filter")), "{err:?}");
}
