//! The parts a run is made of beyond the paper's: seeded random streams, a drifting current,
//! navigation noise, actuator limits with anti-windup, and a plant with quadratic damping and
//! speed-dependent fin lift; each against its definition, computed again here.

mod common;

use handpos_core::nalgebra::{Matrix3, Vector2, Vector3, Vector6};
use handpos_core::{
    ActuatorLimits, Controller, GaussMarkovCurrent, Gains, Line, Mode, NavigationNoise, Plant, QuadraticDamping,
    RandomStream, RudderLift, Saturation, Side, Vessel, VesselState,
};

fn mean_and_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn a_stream_is_fixed_by_its_seed_and_index_and_its_normals_are_standard() {
    let draw = |seed, stream| {
        let mut r = RandomStream::new(seed, stream);
        (0..4).map(|_| r.next_u64()).collect::<Vec<_>>()
    };
    assert_eq!(draw(1, 0), draw(1, 0));
    assert_ne!(draw(1, 0), draw(1, 1));
    assert_ne!(draw(1, 0), draw(2, 0));
    // N(0, 1): mean and standard deviation within 5 standard errors over 200,000 draws; the
    // fraction beyond 1.96 is 5 %.
    let mut r = RandomStream::new(7, 3);
    let x: Vec<f64> = (0..200_000).map(|_| r.standard_normal()).collect();
    let (mean, std) = mean_and_std(&x);
    let se = 1.0 / (x.len() as f64).sqrt();
    assert!(mean.abs() < 5.0 * se, "mean {mean}");
    assert!((std - 1.0).abs() < 5.0 * se * 0.71, "std {std}");
    let tail = x.iter().filter(|v| v.abs() > 1.959_964).count() as f64 / x.len() as f64;
    assert!((tail - 0.05).abs() < 0.003, "tail {tail}");
}

const GM_MEAN: Vector2<f64> = Vector2::new(-0.05, 0.16);

/// Samples of the deviations along and across the mean every `dt_s`, after ten time constants.
fn gauss_markov_samples(dt_s: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut g = GaussMarkovCurrent::new(GM_MEAN, 20.0, 0.03, 0.2, RandomStream::new(11, 0)).unwrap();
    for _ in 0..(200.0 / dt_s) as usize {
        g.advance(dt_s);
    }
    let (mut along, mut across) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        g.advance(dt_s);
        let (a, c) = g.deviations_m_s();
        along.push(a);
        across.push(c);
    }
    (along, across)
}

#[test]
fn the_gauss_markov_current_has_its_stationary_spread_and_correlation_at_any_step() {
    // Stationary: std sigma, autocorrelation e^(-h/T), whatever h (exact discretisation).
    // Along the mean sigma = the speed's (0.03 m/s); across it |m| sigma_theta.
    let across_sigma = GM_MEAN.norm() * 0.2;
    for dt_s in [0.1, 2.0] {
        let (along, across) = gauss_markov_samples(dt_s, 400_000);
        // Correlated samples: about n h / (2 T) independent ones.
        let independent = (along.len() as f64 * dt_s / 40.0).min(along.len() as f64);
        let rel = 5.0 / (2.0 * independent).sqrt();
        let (m, s) = mean_and_std(&along);
        assert!((s / 0.03 - 1.0).abs() < rel, "dt {dt_s}: along std {s}");
        assert!(m.abs() < 5.0 * 0.03 / independent.sqrt(), "dt {dt_s}: along mean {m}");
        let (_, sc) = mean_and_std(&across);
        assert!((sc / across_sigma - 1.0).abs() < rel, "dt {dt_s}: across std {sc}");
        let lag1 = along.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / (along.len() - 1) as f64 / (s * s);
        let expected = (-dt_s / 20.0f64).exp();
        assert!((lag1 - expected).abs() < 0.02, "dt {dt_s}: lag-1 correlation {lag1} vs {expected}");
    }
    // The velocity is the mean plus the deviations along it and 90 deg clockwise of it.
    let mut g = GaussMarkovCurrent::new(GM_MEAN, 20.0, 0.03, 0.2, RandomStream::new(5, 0)).unwrap();
    assert_eq!(g.velocity_m_s(), GM_MEAN);
    g.advance(1.0);
    let (a, c) = g.deviations_m_s();
    let theta = GM_MEAN.y.atan2(GM_MEAN.x);
    let expected = GM_MEAN + a * Vector2::new(theta.cos(), theta.sin()) + c * Vector2::new(-theta.sin(), theta.cos());
    assert!((g.velocity_m_s() - expected).norm() < 1e-15);
    assert!(GaussMarkovCurrent::new(Vector2::new(0.0, 0.1), 0.0, 0.03, 0.2, RandomStream::new(1, 0)).is_err());
    assert!(GaussMarkovCurrent::new(Vector2::new(0.0, 0.1), 1.0, -0.03, 0.2, RandomStream::new(1, 0)).is_err());
}

/// The sample mean of a drifting current over `steps` steps of `dt_s`, from the start (the
/// mean must hold from the start, not only once stationary), its speeds' minimum, the
/// standard deviations of its speed and direction, and how many samples flowed against the
/// mean.
fn long_run(mean: Vector2<f64>, t: f64, speed_sigma: f64, direction_sigma: f64, dt_s: f64, steps: usize, seed: u64) -> (Vector2<f64>, f64, f64, f64, usize) {
    let mut g = GaussMarkovCurrent::new(mean, t, speed_sigma, direction_sigma, RandomStream::new(seed, 0)).unwrap();
    let (mut sum, mut min_speed, mut against) = (Vector2::zeros(), f64::INFINITY, 0);
    let (mut speeds, mut directions) = (Vec::with_capacity(steps), Vec::with_capacity(steps));
    let theta = mean.y.atan2(mean.x);
    for _ in 0..steps {
        g.advance(dt_s);
        let v = g.velocity_m_s();
        sum += v;
        min_speed = min_speed.min(v.norm());
        against += usize::from(v.dot(&mean) < 0.0);
        speeds.push(v.norm());
        // Wrapped about the mean's direction.
        let d = v.y.atan2(v.x) - theta;
        directions.push(d.sin().atan2(d.cos()));
    }
    let (_, speed_std) = mean_and_std(&speeds);
    let (_, direction_std) = mean_and_std(&directions);
    (sum / steps as f64, min_speed, speed_std, direction_std, against)
}

/// The standard error of the sample mean of a stationary first-order Gauss-Markov process of
/// standard deviation `sigma`, sampled `n` times every `h` (correlation `phi = e^(-h/T)` per
/// step): `Var(mean) = sigma^2 / n * (1 + phi) / (1 - phi)` to leading order in 1/n, i.e.
/// `sigma^2 2T / duration` for `h << T`. (Started at 0 instead of stationary, the variance is
/// smaller, so the bound is conservative.)
fn gm_standard_error(sigma: f64, t: f64, h: f64, n: usize) -> f64 {
    let phi = (-h / t).exp();
    (sigma * sigma / n as f64 * (1.0 + phi) / (1.0 - phi)).sqrt()
}

#[test]
fn a_drifting_current_averages_to_its_configured_mean_and_its_speed_is_never_negative() {
    // 100,000 correlation times of 20 s at 1 s steps; the bound is 5 standard errors of each
    // component of the sample mean (computed in the mean's frame, where the two are
    // independent). A direction sigma of 45 deg: the former speed-and-direction model averaged
    // e^(-sigma^2/2) = 0.735 of the mean, 0.044 m/s short here, 15 times this bound.
    let (t, h, n) = (20.0, 1.0, 2_000_000);
    for (mean, speed_sigma, direction_sigma_deg, seed) in [
        (GM_MEAN, 0.03, 45.0, 3),
        // A speed sigma larger than the mean speed: the current often turns against its mean.
        (Vector2::new(0.2, 0.0), 0.3, 20.0, 4),
        (Vector2::new(-0.1, -0.1), 0.0, 90.0, 5),
    ] {
        let sigma_theta = f64::to_radians(direction_sigma_deg);
        let (avg, min_speed, _, _, against) = long_run(mean, t, speed_sigma, sigma_theta, h, n, seed);
        let e = mean / mean.norm();
        let err = avg - mean;
        let (err_along, err_across) = (err.dot(&e), err.x * -e.y + err.y * e.x);
        let se_along = gm_standard_error(speed_sigma, t, h, n);
        let se_across = gm_standard_error(mean.norm() * sigma_theta, t, h, n);
        assert!(err_along.abs() <= 5.0 * se_along + 1e-15, "{mean:?}: mean along off by {err_along} (se {se_along})");
        assert!(err_across.abs() <= 5.0 * se_across + 1e-15, "{mean:?}: mean across off by {err_across} (se {se_across})");
        assert!(min_speed >= 0.0, "{mean:?}: speed {min_speed}");
        if speed_sigma > mean.norm() {
            // The reversal is a current against the mean, not a negative speed.
            assert!(against > n / 20, "{mean:?}: {against} samples against the mean");
        }
    }
}

#[test]
fn small_sigmas_are_the_speeds_and_the_directions_standard_deviations() {
    // To first order in sigma_a / |m| and sigma_theta (the doc comment's expansion): with
    // 0.01 m/s on 0.5 m/s and 2 deg, the second-order terms are below 1 %; the sampling error
    // of a standard deviation over n / (2T/h) independent samples is about 1/sqrt(2 n_eff).
    let (mean, t, h, n) = (Vector2::new(0.3, 0.4), 20.0, 1.0, 1_000_000);
    let (_, _, speed_std, direction_std, _) = long_run(mean, t, 0.01, 2f64.to_radians(), h, n, 9);
    let rel = 5.0 / (2.0 * n as f64 * h / (2.0 * t)).sqrt() + 0.01;
    assert!((speed_std / 0.01 - 1.0).abs() < rel, "speed std {speed_std}");
    assert!((direction_std / 2f64.to_radians() - 1.0).abs() < rel, "direction std {direction_std}");
}

#[test]
fn navigation_noise_has_the_given_spread_per_component() {
    let truth = VesselState { position_m: Vector2::new(10.0, -5.0), heading_rad: 0.3, velocity: Vector3::new(1.0, 0.01, 0.02) };
    let sigmas = [0.5, 0.5, 0.01, 0.02, 0.02, 0.003];
    let mut noise = NavigationNoise::new(0.5, 0.01, 0.02, 0.003, RandomStream::new(3, 1)).unwrap();
    let n = 50_000;
    let mut columns = vec![Vec::with_capacity(n); 6];
    for _ in 0..n {
        let d = noise.measure(&truth).to_vector() - truth.to_vector();
        for (c, v) in columns.iter_mut().zip(d.iter()) {
            c.push(*v);
        }
    }
    for (i, (c, sigma)) in columns.iter().zip(sigmas).enumerate() {
        let (m, s) = mean_and_std(c);
        assert!(m.abs() < 5.0 * sigma / (n as f64).sqrt(), "component {i}: mean {m}");
        assert!((s / sigma - 1.0).abs() < 0.02, "component {i}: std {s} vs {sigma}");
    }
    let mut exact = NavigationNoise::new(0.0, 0.0, 0.0, 0.0, RandomStream::new(3, 1)).unwrap();
    assert_eq!(exact.measure(&truth), truth);
    assert!(NavigationNoise::<f64>::new(-1.0, 0.0, 0.0, 0.0, RandomStream::new(0, 0)).is_err());
}

#[test]
fn limits_clamp_and_say_which_side_held() {
    let limits = ActuatorLimits::new([0.0, 10.0], [-0.4363, 0.4363]).unwrap();
    let (f, s) = limits.apply(&Vector2::new(-134.0, 7.7));
    assert_eq!(f, Vector2::new(0.0, 0.4363));
    assert_eq!((s.thrust, s.rudder), (Side::Lower, Side::Upper));
    let (f, s) = limits.apply(&Vector2::new(2.5, -0.1));
    assert_eq!(f, Vector2::new(2.5, -0.1));
    assert_eq!(s, Saturation::NONE);
    assert!(ActuatorLimits::new([10.0, 0.0], [-0.4, 0.4]).is_err());
    assert!(ActuatorLimits::new([0.0, f64::NAN], [-0.4, 0.4]).is_err());
}

/// The LAUV about its centre, as published (data/vessels/lauv.toml).
fn lauv_centre() -> (Matrix3<f64>, Matrix3<f64>) {
    (Matrix3::new(19.0, 0.0, 0.0, 0.0, 34.0, 0.0, 0.0, 0.0, 2.1), Matrix3::new(2.4, 0.0, 0.0, 0.0, 23.0, -11.5, 0.0, 3.1, 9.7))
}

#[test]
fn quadratic_damping_at_the_pivot_equals_the_centre_frame_force_moved_there() {
    // Derived again: M_P = T' M_C T, so M_P^-1 T' tau = T^-1 M_C^-1 tau, with tau the drag at
    // the centre from the centre's velocities nu_C = T nu_P.
    let vessel = Vessel::<f64>::lauv().unwrap();
    let q = QuadraticDamping { x_uu: -2.4, y_vv: -80.0, n_rr: -9.1 };
    let plant = Plant::new(vessel.clone(), Some(q), RudderLift::Constant).unwrap();
    let linear = Plant::linear(vessel.clone());
    let x_p = vessel.pivot_offset_m();
    let t = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, -x_p, 0.0, 0.0, 1.0);
    let (m_c, _) = lauv_centre();
    for (u, v, r) in [(1.2, -0.3, 0.2), (-0.5, 0.4, -0.7), (0.0, 0.0, 0.0), (2.0, 0.05, -0.01)] {
        let y = Vector6::new(3.0, -4.0, 0.7, u, v, r);
        let (f, current) = (Vector2::new(4.0, 0.1), Vector2::new(-0.05, 0.16));
        let extra = plant.derivative(&y, &f, &current) - linear.derivative(&y, &f, &current);
        let nu_c = t * Vector3::new(u, v, r);
        let tau_c = Vector3::new(q.x_uu * nu_c.x.abs() * nu_c.x, q.y_vv * nu_c.y.abs() * nu_c.y, q.n_rr * nu_c.z.abs() * nu_c.z);
        let expected = t.try_inverse().unwrap() * m_c.try_inverse().unwrap() * tau_c;
        assert!(extra.fixed_rows::<3>(0).norm() == 0.0);
        assert!((extra.fixed_rows::<3>(3) - expected).norm() < 1e-12, "({u}, {v}, {r}): {extra:?} vs {expected:?}");
    }
    assert!(Plant::new(vessel, Some(QuadraticDamping { x_uu: 2.4, y_vv: -80.0, n_rr: -9.1 }), RudderLift::Constant).is_err());
}

#[test]
fn fin_lift_grows_with_the_square_of_the_speed_and_equals_the_model_at_1_m_s() {
    let vessel = Vessel::<f64>::lauv().unwrap();
    let lift = Plant::new(vessel.clone(), None, RudderLift::SpeedSquared).unwrap();
    let model = Plant::linear(vessel);
    let rudder_effect = |p: &Plant<f64>, u: f64| {
        let y = Vector6::new(0.0, 0.0, 0.3, u, 0.02, 0.01);
        let with = p.derivative(&y, &Vector2::new(3.0, 0.2), &Vector2::zeros());
        let without = p.derivative(&y, &Vector2::new(3.0, 0.0), &Vector2::zeros());
        with - without
    };
    assert!((rudder_effect(&lift, 1.0) - rudder_effect(&model, 1.0)).norm() < 1e-15);
    assert!((rudder_effect(&lift, 2.0) - rudder_effect(&model, 2.0) * 4.0).norm() < 1e-12);
    assert!((rudder_effect(&lift, -0.5) + rudder_effect(&model, -0.5) * 0.25).norm() < 1e-12, "reversed astern");
    assert_eq!(rudder_effect(&lift, 0.0).norm(), 0.0);
}

#[test]
fn anti_windup_drops_only_the_increments_that_push_a_saturated_input_further() {
    // A state whose errors make both integral states grow: the vessel behind and to port of the
    // reference (error < 0 along, < 0 across), heading 30 deg off the line.
    let vessel = Vessel::<f64>::lauv().unwrap();
    let ctrl = Controller::new(&vessel, Line::along_x(1.0).unwrap(), 1.0, Gains::uniform(0.5, 10.0, 0.007), Mode::Tracking).unwrap();
    let state = VesselState { position_m: Vector2::new(-20.0, -8.0), heading_rad: 0.5, velocity: Vector3::new(0.8, 0.05, 0.02) };
    // The effect of each integral state on the inputs, by finite differences of the law.
    let eps = 1e-3;
    let base = ctrl.evaluate(1.0, &state, &Vector2::zeros()).f;
    let effect = |i: usize| {
        let mut s = Vector2::zeros();
        s[i] = eps;
        (ctrl.evaluate(1.0, &state, &s).f - base) / eps
    };
    let (ex, ey) = (effect(0), effect(1));
    let run_with = |saturation: Saturation| {
        let mut c = ctrl.clone();
        c.update(0.99, &state).unwrap();
        c.set_saturation(saturation);
        c.update(1.0, &state).unwrap().integral_m_s
    };
    let free = run_with(Saturation::NONE);
    let (mut frozen, mut kept) = (0, 0);
    assert!(free.x < 0.0 && free.y < 0.0, "both states grow (negatively): {free:?}");
    for side in [Side::Upper, Side::Lower] {
        for (is_thrust, name) in [(true, "thrust"), (false, "rudder")] {
            let saturation = if is_thrust {
                Saturation { thrust: side, ..Saturation::NONE }
            } else {
                Saturation { rudder: side, ..Saturation::NONE }
            };
            let got = run_with(saturation);
            let pick = |e: Vector2<f64>| if is_thrust { e.x } else { e.y };
            for (i, e) in [(0, ex), (1, ey)] {
                // The increment free[i] changes this input by pick(e) * free[i]; it winds up if
                // that moves the input further beyond the side it is held at.
                let change = pick(e) * free[i];
                let winds = match side {
                    Side::Upper => change > 0.0,
                    _ => change < 0.0,
                };
                let expected = if winds { 0.0 } else { free[i] };
                if winds { frozen += 1 } else { kept += 1 }
                assert!((got[i] - expected).abs() < 1e-15, "{name} {side:?}, state {i}: {} vs {expected}", got[i]);
            }
        }
    }
    // Each side of each input freezes the states that push it on and keeps the others.
    assert_eq!((frozen, kept), (4, 4));
}
