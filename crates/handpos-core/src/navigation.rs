//! A navigation filter between the sensors and the controller: an extended Kalman filter on
//! the vessel's kinematics and dynamics, with the controller's model as the process, driven by
//! the applied inputs, and the ocean current and the model's acceleration errors as
//! random-walk states.
//!
//! # The filter
//! State (11): `x = [x, y, psi, u_r, v_r, r, V_x, V_y, b_u, b_v, b_r]`: the pivot point (NED,
//! m), the heading (rad), the velocities relative to the water (body, m/s, rad/s), the current
//! (NED, m/s) and the accelerations the model misses (m/s^2, m/s^2, rad/s^2).
//!
//! Process, continuous (eq. 1 of the paper with the current and the model's error as states):
//! `eta' = R(psi) nu_r + V`, `nu_r' = M^-1 (B f - C(nu_r) nu_r - D nu_r) + b + w_nu`,
//! `V' = w_V`, `b' = w_b`, with `M, D, B` the model the controller believes
//! ([`Vessel::believed`] of its coefficients; the plant may differ), `f` the input applied over
//! the step, and `w_nu`, `w_V`, `w_b` white noises of spectral densities `q_u^2` (surge and
//! sway), `q_r^2` (yaw), `q_V^2` (each current component), `q_a^2` (surge and sway bias) and
//! `q_ra^2` (yaw bias):
//! - `q_u` (m/s per sqrt s) says how fast the model's velocity prediction drifts from the truth
//!   by white forcing (waves, turbulence); the smaller, the smoother the estimate;
//! - `b` takes up what the model misses slowly (quadratic drag, a fin lift that grows with
//!   speed, wrong coefficients): without it, a constant acceleration error `a` would be
//!   followed with a lag of about `a dt / K` in speed (`K` the speed gain, ~0.06 at
//!   `q_u = 0.003`, `sigma_u = 0.005`, `dt = 0.01`: 2 cm/s for the 0.13 m/s^2 of the LAUV's
//!   quadratic drag at 1 m/s); `q_a` says how fast that error changes (m/s^2 per sqrt s);
//! - `q_V` how fast the current changes (a current that moves by `dV` over `T` seconds has
//!   `q_V ~ dV / sqrt T`).
//!
//! Prediction over `dt`: the estimate moves by one RK4 step of the noiseless process (the
//! current held), and the covariance by `P- = Phi P Phi' + Q_d` with
//! - `Phi = I + A dt + (A dt)^2/2`, `A = df/dx` at the estimate: `exp(A dt)` to second order
//!   (the terms left out are `(lambda dt)^3/6` of the fastest mode: 2e-5 for the LAUV's yaw,
//!   `lambda` = 4.6/s, at 0.01 s; 0.016 at 0.1 s); the third and fourth order terms, which
//!   would make it RK4's own transition matrix, cost two more 11 x 11 products a step (a third
//!   of the filter's time) for nothing a covariance needs;
//! - `Q_d = diag(0, 0, 0, q_u^2, q_u^2, q_r^2, q_V^2, q_V^2, q_a^2, q_a^2, q_ra^2) dt` (white
//!   noise integrated over the step, to first order in `dt`).
//!
//! The Jacobian `A` (`c = cos psi`, `s = sin psi`; zero where not listed):
//! - `d x'/d psi = -u s - v c`, `d x'/d u = c`, `d x'/d v = -s`, `d x'/d V_x = 1`;
//! - `d y'/d psi = u c - v s`, `d y'/d u = s`, `d y'/d v = c`, `d y'/d V_y = 1`;
//! - `d psi'/d r = 1`; `d nu'/d b = I`;
//! - `d nu'/d nu = M^-1 dg/dnu` with `g = B f - C(nu) nu - D nu`, i.e.
//!   `dg0 = [-d11, m22 r, m22 v + 2 m23 r]`,
//!   `dg1 = [-m11 r, -d22, -m11 u - d23]`,
//!   `dg2 = [(m11 - m22) v - m23 r, (m11 - m22) u - d32, -m23 u - d33]`.
//!
//! Measurement: what the sensors give, `z = [x, y, psi, u_r, v_r, r] + n`, `n` white with
//! standard deviations `sigma_p` (each position axis, m), `sigma_psi` (rad), `sigma_u` (surge
//! and sway, m/s), `sigma_r` (rad/s): `z = H x + n`, `H = [I_6 0]`. Independent components
//! are taken one at a time (sequential scalar updates, the same result as the batch update
//! for a diagonal `R`, without a matrix inverse): for component `i`,
//! `S = P_ii + sigma_i^2`, `K = P e_i / S`, `x += K (z_i - x_i)`, `P -= K K' S`; the heading's
//! innovation is wrapped to `[-pi, pi]`.
//!
//! Start: the first measurement is the estimate, with the measurement variances as its
//! covariance, the current starts at 0 with standard deviation `sigma_V0` per axis, and the
//! acceleration errors at 0 with standard deviation [`INITIAL_BIAS_SIGMA`].
//!
//! The current state is what keeps the position estimate unbiased: without it, the model
//! predicts the vessel's motion through the water, the current moves it over ground as well,
//! and the filter would lag behind the measured position by the current times its time
//! constant: a bias of `h` that the controller cannot see.

use nalgebra::{SMatrix, SVector, Vector2};

use crate::error::{finite, positive, Error};
use crate::real::{c, to_f64, wrap_pi, Real};
use crate::rk4::rk4_step;
use crate::vessel::{Coefficients, Vessel, VesselState};

/// The filter's state dimension: pose (3), velocities (3), current (2), acceleration errors (3).
pub const FILTER_STATES: usize = 11;

/// The standard deviation of the initial acceleration errors (m/s^2 for surge and sway, rad/s^2
/// for yaw): the size of what a linear model misses at cruise speed (the LAUV's quadratic drag
/// at 1 m/s is 0.13 m/s^2), so that the filter finds it in seconds, not minutes.
pub const INITIAL_BIAS_SIGMA: f64 = 0.1;

type State<T> = SVector<T, FILTER_STATES>;
type Covariance<T> = SMatrix<T, FILTER_STATES, FILTER_STATES>;

/// The settings of the Kalman filter (see the module documentation for what each means).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct KalmanSettings<T: Real> {
    /// `q_u`: process noise of u_r and v_r (m/s per sqrt s), >= 0.
    pub speed_walk_m_s_per_sqrt_s: T,
    /// `q_r`: process noise of r (rad/s per sqrt s), >= 0.
    pub yaw_rate_walk_rad_s_per_sqrt_s: T,
    /// `q_V`: process noise of each current component (m/s per sqrt s), >= 0.
    pub current_walk_m_s_per_sqrt_s: T,
    /// `q_a`: process noise of the surge and sway acceleration errors (m/s^2 per sqrt s), >= 0.
    pub acceleration_walk_m_s2_per_sqrt_s: T,
    /// `q_ra`: process noise of the yaw acceleration error (rad/s^2 per sqrt s), >= 0.
    pub yaw_acceleration_walk_rad_s2_per_sqrt_s: T,
    /// `sigma_p`: standard deviation of each measured position axis (m), > 0.
    pub position_sigma_m: T,
    /// `sigma_psi`: standard deviation of the measured heading (rad), > 0.
    pub heading_sigma_rad: T,
    /// `sigma_u`: standard deviation of the measured u_r and v_r (m/s), > 0.
    pub speed_sigma_m_s: T,
    /// `sigma_r`: standard deviation of the measured r (rad/s), > 0.
    pub yaw_rate_sigma_rad_s: T,
    /// `sigma_V0`: standard deviation of the initial current estimate (0) per axis (m/s), > 0.
    pub initial_current_sigma_m_s: T,
}

impl<T: Real> KalmanSettings<T> {
    /// Settings, checked: the process noises finite and >= 0, the standard deviations finite
    /// and > 0 (a zero measurement variance would make the update divide by a covariance that
    /// may be zero too).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        speed_walk_m_s_per_sqrt_s: T,
        yaw_rate_walk_rad_s_per_sqrt_s: T,
        current_walk_m_s_per_sqrt_s: T,
        acceleration_walk_m_s2_per_sqrt_s: T,
        yaw_acceleration_walk_rad_s2_per_sqrt_s: T,
        position_sigma_m: T,
        heading_sigma_rad: T,
        speed_sigma_m_s: T,
        yaw_rate_sigma_rad_s: T,
        initial_current_sigma_m_s: T,
    ) -> Result<Self, Error> {
        for (name, q) in [
            ("navigation speed walk (m/s per sqrt s)", speed_walk_m_s_per_sqrt_s),
            ("navigation yaw rate walk (rad/s per sqrt s)", yaw_rate_walk_rad_s_per_sqrt_s),
            ("navigation current walk (m/s per sqrt s)", current_walk_m_s_per_sqrt_s),
            ("navigation acceleration walk (m/s^2 per sqrt s)", acceleration_walk_m_s2_per_sqrt_s),
            ("navigation yaw acceleration walk (rad/s^2 per sqrt s)", yaw_acceleration_walk_rad_s2_per_sqrt_s),
        ] {
            finite(name, q)?;
            if q < T::zero() {
                return Err(Error::InvalidParameter { name, value: to_f64(q), expected: ">= 0" });
            }
        }
        positive("navigation position sigma (m)", position_sigma_m)?;
        positive("navigation heading sigma (rad)", heading_sigma_rad)?;
        positive("navigation speed sigma (m/s)", speed_sigma_m_s)?;
        positive("navigation yaw rate sigma (rad/s)", yaw_rate_sigma_rad_s)?;
        positive("navigation initial current sigma (m/s)", initial_current_sigma_m_s)?;
        Ok(Self {
            speed_walk_m_s_per_sqrt_s,
            yaw_rate_walk_rad_s_per_sqrt_s,
            current_walk_m_s_per_sqrt_s,
            acceleration_walk_m_s2_per_sqrt_s,
            yaw_acceleration_walk_rad_s2_per_sqrt_s,
            position_sigma_m,
            heading_sigma_rad,
            speed_sigma_m_s,
            yaw_rate_sigma_rad_s,
            initial_current_sigma_m_s,
        })
    }

    /// Checks restored (deserialised) settings as [`KalmanSettings::new`] checks new ones.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        Self::new(
            self.speed_walk_m_s_per_sqrt_s,
            self.yaw_rate_walk_rad_s_per_sqrt_s,
            self.current_walk_m_s_per_sqrt_s,
            self.acceleration_walk_m_s2_per_sqrt_s,
            self.yaw_acceleration_walk_rad_s2_per_sqrt_s,
            self.position_sigma_m,
            self.heading_sigma_rad,
            self.speed_sigma_m_s,
            self.yaw_rate_sigma_rad_s,
            self.initial_current_sigma_m_s,
        )
        .map(|_| ())
    }

    /// The measurement variances `[sigma_p^2, sigma_p^2, sigma_psi^2, sigma_u^2, sigma_u^2,
    /// sigma_r^2]`.
    fn measurement_variances(&self) -> [T; 6] {
        let (p, h, u, r) = (self.position_sigma_m, self.heading_sigma_rad, self.speed_sigma_m_s, self.yaw_rate_sigma_rad_s);
        [p * p, p * p, h * h, u * u, u * u, r * r]
    }
}

/// The extended Kalman filter of the module documentation: its settings, the model, and (once
/// started) the estimate and its covariance.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct KalmanFilter<T: Real> {
    settings: KalmanSettings<T>,
    model: Vessel<T>,
    estimate: State<T>,
    covariance: Covariance<T>,
}

impl<T: Real> KalmanFilter<T> {
    /// A filter of the vessel whose coefficients are `model` (what the controller believes),
    /// started from the first measurement `measured` (see the module documentation).
    pub fn new(settings: KalmanSettings<T>, model: &Coefficients<T>, measured: &VesselState<T>) -> Result<Self, Error> {
        measured.check_finite("navigation filter's first measurement")?;
        let model = Vessel::believed(model)?;
        let mut estimate = State::zeros();
        estimate.fixed_rows_mut::<6>(0).copy_from(&measured.to_vector());
        let mut covariance = Covariance::zeros();
        for (i, var) in settings.measurement_variances().into_iter().enumerate() {
            covariance[(i, i)] = var;
        }
        let v0 = settings.initial_current_sigma_m_s * settings.initial_current_sigma_m_s;
        covariance[(6, 6)] = v0;
        covariance[(7, 7)] = v0;
        let b0 = c::<T>(INITIAL_BIAS_SIGMA * INITIAL_BIAS_SIGMA);
        for i in 8..11 {
            covariance[(i, i)] = b0;
        }
        Ok(Self { settings, model, estimate, covariance })
    }

    /// Checks a restored (deserialised) filter: its settings and model as their constructors
    /// check them, its estimate and covariance finite.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        self.settings.check_restored()?;
        self.model.check_restored()?;
        self.clone().set_estimate(self.estimate, self.covariance)
    }

    /// The settings.
    pub fn settings(&self) -> &KalmanSettings<T> {
        &self.settings
    }

    /// The estimated vessel state (what the controller is given).
    pub fn state(&self) -> VesselState<T> {
        VesselState::from_vector(&self.estimate.fixed_rows::<6>(0).into_owned())
    }

    /// The estimated current (NED, m/s).
    pub fn current_m_s(&self) -> Vector2<T> {
        Vector2::new(self.estimate[6], self.estimate[7])
    }

    /// The estimated acceleration errors of the model `[b_u (m/s^2), b_v (m/s^2), b_r (rad/s^2)]`.
    pub fn acceleration_error(&self) -> nalgebra::Vector3<T> {
        nalgebra::Vector3::new(self.estimate[8], self.estimate[9], self.estimate[10])
    }

    /// The whole estimate `[x, y, psi, u_r, v_r, r, V_x, V_y, b_u, b_v, b_r]`.
    pub fn estimate(&self) -> &SVector<T, FILTER_STATES> {
        &self.estimate
    }

    /// The covariance of the estimate (same order as [`KalmanFilter::estimate`]).
    pub fn covariance(&self) -> &SMatrix<T, FILTER_STATES, FILTER_STATES> {
        &self.covariance
    }

    /// Replaces the estimate and its covariance (for restoring a saved filter); both must be
    /// finite.
    pub fn set_estimate(
        &mut self,
        estimate: SVector<T, FILTER_STATES>,
        covariance: SMatrix<T, FILTER_STATES, FILTER_STATES>,
    ) -> Result<(), Error> {
        for x in estimate.iter() {
            finite("navigation filter estimate", *x)?;
        }
        for x in covariance.iter() {
            finite("navigation filter covariance", *x)?;
        }
        self.estimate = estimate;
        self.covariance = covariance;
        Ok(())
    }

    /// The process's right-hand side at `x` with input `f`.
    #[inline(always)]
    fn derivative(&self, x: &State<T>, f: &Vector2<T>) -> State<T> {
        let y6 = x.fixed_rows::<6>(0).into_owned();
        let current = Vector2::new(x[6], x[7]);
        let d6 = self.model.derivative_trig(&y6, y6[2].sin_cos(), f, &current);
        let mut d = State::zeros();
        d.fixed_rows_mut::<6>(0).copy_from(&d6);
        for i in 0..3 {
            d[3 + i] += x[8 + i];
        }
        d
    }

    /// `A = df/dx` at `x` (see the module documentation).
    fn jacobian(&self, x: &State<T>) -> Covariance<T> {
        let (s, co) = x[2].sin_cos();
        let (u, v, r) = (x[3], x[4], x[5]);
        let (m, d, mi) = (self.model.mass(), self.model.damping(), self.model.mass_inv());
        let (m11, m22, m23) = (m[(0, 0)], m[(1, 1)], m[(1, 2)]);
        let mut a = Covariance::zeros();
        a[(0, 2)] = -u * s - v * co;
        a[(0, 3)] = co;
        a[(0, 4)] = -s;
        a[(0, 6)] = T::one();
        a[(1, 2)] = u * co - v * s;
        a[(1, 3)] = s;
        a[(1, 4)] = co;
        a[(1, 7)] = T::one();
        a[(2, 5)] = T::one();
        for i in 0..3 {
            a[(3 + i, 8 + i)] = T::one();
        }
        let two = c::<T>(2.0);
        let dg = nalgebra::Matrix3::new(
            -d[(0, 0)],
            m22 * r,
            m22 * v + two * m23 * r,
            -m11 * r,
            -d[(1, 1)],
            -m11 * u - d[(1, 2)],
            (m11 - m22) * v - m23 * r,
            (m11 - m22) * u - d[(2, 1)],
            -m23 * u - d[(2, 2)],
        );
        a.fixed_view_mut::<3, 3>(3, 3).copy_from(&(mi * dg));
        a
    }

    /// One step: predicts the estimate over `dt_s` with the input `applied_f` (`[thrust N,
    /// rudder rad]`, held over the step), then corrects it with `measured`; returns the new
    /// estimate of the vessel's state. Fails (leaving the filter as it was) if the measurement
    /// or the new estimate is not finite.
    pub fn step(&mut self, measured: &VesselState<T>, applied_f: &Vector2<T>, dt_s: T) -> Result<VesselState<T>, Error> {
        // Prediction: the estimate by RK4 of the process, the covariance by the linearised
        // process's transition matrix (at the step's start) to second order.
        let mut x = rk4_step(|_, y: &State<T>| self.derivative(y, applied_f), T::zero(), &self.estimate, dt_s);
        let adt = self.jacobian(&self.estimate) * dt_s;
        let id = Covariance::<T>::identity();
        let phi = id + adt * (id + adt * c::<T>(0.5));
        let mut p = phi * self.covariance * phi.transpose();
        let k = &self.settings;
        let (qu, qr, qv) = (k.speed_walk_m_s_per_sqrt_s, k.yaw_rate_walk_rad_s_per_sqrt_s, k.current_walk_m_s_per_sqrt_s);
        let (qa, qra) = (k.acceleration_walk_m_s2_per_sqrt_s, k.yaw_acceleration_walk_rad_s2_per_sqrt_s);
        for (i, q) in [(3, qu), (4, qu), (5, qr), (6, qv), (7, qv), (8, qa), (9, qa), (10, qra)] {
            p[(i, i)] += q * q * dt_s;
        }
        // Correction, one measured component at a time.
        let z = measured.to_vector();
        for (i, var) in k.measurement_variances().into_iter().enumerate() {
            let innovation = if i == 2 { wrap_pi(z[i] - x[i]) } else { z[i] - x[i] };
            let s = p[(i, i)] + var;
            let gain: State<T> = p.column(i) / s;
            x += gain * innovation;
            p -= gain * gain.transpose() * s;
        }
        // Keep P symmetric against rounding.
        p = (p + p.transpose()) * c::<T>(0.5);
        for value in x.iter() {
            if !value.is_finite() {
                return Err(Error::Overflow { what: "navigation filter estimate", value: to_f64(*value) });
            }
        }
        self.estimate = x;
        self.covariance = p;
        Ok(self.state())
    }
}

/// What stands between the sensors and the controller.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Navigation<T: Real> {
    /// Nothing: the controller is given the measurement itself (the paper's world).
    #[default]
    None,
    /// The Kalman filter of the module documentation with these settings, started by the
    /// simulator from its first measurement and the controller's model.
    Kalman(KalmanSettings<T>),
}
