//! The environment a plant moves in: the ocean current, constant (the paper's Assumption 4) or
//! slowly varying, as a real current is.

use nalgebra::Vector2;

use crate::error::{finite, positive, Error};
use crate::random::RandomStream;
use crate::{c, to_f64, Real};

/// A current drifting about its mean by first-order Gauss-Markov processes on its speed and
/// its direction, `x' = -x / T + w`: each deviation is a stationary random process with
/// standard deviation `sigma` and correlation time `T`, the usual model of slowly varying
/// currents (Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2011,
/// Sec. 8.3).
///
/// It is discretised exactly: over a step `h`,
/// `x+ = e^(-h/T) x + sigma sqrt(1 - e^(-2h/T)) n` with `n ~ N(0, 1)`, so the statistics do not
/// depend on the step. The current is held through the stages of a step and advanced after it
/// ([`GaussMarkovCurrent::advance`]). It starts at its mean (both deviations 0).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussMarkovCurrent<T: Real> {
    mean_speed_m_s: T,
    mean_direction_rad: T,
    time_constant_s: T,
    speed_sigma_m_s: T,
    direction_sigma_rad: T,
    speed_deviation_m_s: T,
    direction_deviation_rad: T,
    velocity_m_s: Vector2<T>,
    rng: RandomStream,
}

impl<T: Real> GaussMarkovCurrent<T> {
    /// About the mean `mean_m_s` (NED), with correlation time `time_constant_s` (> 0) and the
    /// stationary standard deviations of the speed (m/s) and of the direction (rad), each
    /// >= 0, drawing from `rng`.
    pub fn new(
        mean_m_s: Vector2<T>,
        time_constant_s: T,
        speed_sigma_m_s: T,
        direction_sigma_rad: T,
        rng: RandomStream,
    ) -> Result<Self, Error> {
        finite("mean current x (m/s)", mean_m_s.x)?;
        finite("mean current y (m/s)", mean_m_s.y)?;
        positive("current time constant (s)", time_constant_s)?;
        for (name, sigma) in [
            ("current speed sigma (m/s)", speed_sigma_m_s),
            ("current direction sigma (rad)", direction_sigma_rad),
        ] {
            finite(name, sigma)?;
            if sigma < T::zero() {
                return Err(Error::InvalidParameter { name, value: to_f64(sigma), expected: ">= 0" });
            }
        }
        Ok(Self {
            mean_speed_m_s: mean_m_s.norm(),
            mean_direction_rad: mean_m_s.y.atan2(mean_m_s.x),
            time_constant_s,
            speed_sigma_m_s,
            direction_sigma_rad,
            speed_deviation_m_s: T::zero(),
            direction_deviation_rad: T::zero(),
            velocity_m_s: mean_m_s,
            rng,
        })
    }

    /// The current now (NED, m/s): speed `mean + deviation` towards `mean direction +
    /// deviation`.
    #[inline]
    pub fn velocity_m_s(&self) -> Vector2<T> {
        self.velocity_m_s
    }

    /// The deviations of the speed (m/s) and of the direction (rad) from the mean.
    pub fn deviations(&self) -> (T, T) {
        (self.speed_deviation_m_s, self.direction_deviation_rad)
    }

    /// Advances both processes by `dt_s` (> 0; the exact discretisation above). Out of line:
    /// a simulator step with a constant current should not carry its code.
    #[inline(never)]
    pub fn advance(&mut self, dt_s: T) {
        let decay = (-dt_s / self.time_constant_s).exp();
        let spread = (T::one() - decay * decay).sqrt();
        let n_speed: T = c(self.rng.standard_normal());
        let n_direction: T = c(self.rng.standard_normal());
        self.speed_deviation_m_s = decay * self.speed_deviation_m_s + self.speed_sigma_m_s * spread * n_speed;
        self.direction_deviation_rad =
            decay * self.direction_deviation_rad + self.direction_sigma_rad * spread * n_direction;
        let speed = self.mean_speed_m_s + self.speed_deviation_m_s;
        let (s, co) = (self.mean_direction_rad + self.direction_deviation_rad).sin_cos();
        self.velocity_m_s = Vector2::new(speed * co, speed * s);
    }
}

/// The ocean current of a run.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub enum Current<T: Real> {
    /// Constant (NED, m/s), as Theorem 1 assumes (Assumption 4).
    Constant(Vector2<T>),
    /// Drifting about a mean.
    GaussMarkov(GaussMarkovCurrent<T>),
}

impl<T: Real> Current<T> {
    /// A constant current (NED, m/s), checked finite.
    pub fn constant(velocity_m_s: Vector2<T>) -> Result<Self, Error> {
        finite("current x (m/s)", velocity_m_s.x)?;
        finite("current y (m/s)", velocity_m_s.y)?;
        Ok(Current::Constant(velocity_m_s))
    }

    /// The current now (NED, m/s).
    #[inline(always)]
    pub fn velocity_m_s(&self) -> Vector2<T> {
        match self {
            Current::Constant(v) => *v,
            Current::GaussMarkov(g) => g.velocity_m_s(),
        }
    }

    /// The mean current (NED, m/s): what the integral states should estimate.
    pub fn mean_m_s(&self) -> Vector2<T> {
        match self {
            Current::Constant(v) => *v,
            Current::GaussMarkov(g) => {
                let (s, co) = g.mean_direction_rad.sin_cos();
                Vector2::new(g.mean_speed_m_s * co, g.mean_speed_m_s * s)
            }
        }
    }

    /// Advances a drifting current by `dt_s`; a constant one stays.
    #[inline(always)]
    pub fn advance(&mut self, dt_s: T) {
        if let Current::GaussMarkov(g) = self {
            g.advance(dt_s);
        }
    }
}
