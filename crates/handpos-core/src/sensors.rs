//! What the controller sees of the vessel: the true state, or the state with navigation noise.

use nalgebra::{Vector2, Vector3};

use crate::error::{finite, Error};
use crate::random::RandomStream;
use crate::vessel::VesselState;
use crate::real::{c, to_f64, Real};

/// Zero-mean white Gaussian noise added to each measured component, independent between
/// components and samples, with these standard deviations (each >= 0; 0 leaves that component
/// exact).
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub struct NavigationNoise<T: Real> {
    position_m: T,
    heading_rad: T,
    speed_m_s: T,
    yaw_rate_rad_s: T,
    rng: RandomStream,
}

impl<T: Real> NavigationNoise<T> {
    /// Standard deviations of the pivot point's x and y (m), of psi (rad), of u_r and v_r
    /// (m/s) and of r (rad/s); drawing from `rng`.
    pub fn new(position_m: T, heading_rad: T, speed_m_s: T, yaw_rate_rad_s: T, rng: RandomStream) -> Result<Self, Error> {
        for (name, sigma) in [
            ("position noise sigma (m)", position_m),
            ("heading noise sigma (rad)", heading_rad),
            ("speed noise sigma (m/s)", speed_m_s),
            ("yaw rate noise sigma (rad/s)", yaw_rate_rad_s),
        ] {
            finite(name, sigma)?;
            if sigma < T::zero() {
                return Err(Error::InvalidParameter { name, value: to_f64(sigma), expected: ">= 0" });
            }
        }
        Ok(Self { position_m, heading_rad, speed_m_s, yaw_rate_rad_s, rng })
    }

    /// The true state with one draw of the noise added. Six deviates are drawn whatever the
    /// standard deviations, so that changing one does not shift the others' sequences. Out of
    /// line, as [`crate::GaussMarkovCurrent::advance`].
    #[inline(never)]
    pub fn measure(&mut self, truth: &VesselState<T>) -> VesselState<T> {
        let mut n = || -> T { c(self.rng.standard_normal()) };
        let (nx, ny, npsi, nu, nv, nr) = (n(), n(), n(), n(), n(), n());
        VesselState {
            position_m: truth.position_m + Vector2::new(nx, ny) * self.position_m,
            heading_rad: truth.heading_rad + npsi * self.heading_rad,
            velocity: truth.velocity
                + Vector3::new(nu * self.speed_m_s, nv * self.speed_m_s, nr * self.yaw_rate_rad_s),
        }
    }
}

/// What the controller is given each sample.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub enum Sensors<T: Real> {
    /// The true state.
    Exact,
    /// The true state plus noise.
    Noisy(NavigationNoise<T>),
}

impl<T: Real> Sensors<T> {
    /// Checks restored (deserialised) sensors as [`NavigationNoise::new`] checks new ones.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        match self {
            Sensors::Exact => Ok(()),
            Sensors::Noisy(n) => {
                NavigationNoise::new(n.position_m, n.heading_rad, n.speed_m_s, n.yaw_rate_rad_s, n.rng.clone()).map(|_| ())
            }
        }
    }

    /// The state the controller sees.
    #[inline(always)]
    pub fn measure(&mut self, truth: &VesselState<T>) -> VesselState<T> {
        match self {
            Sensors::Exact => *truth,
            Sensors::Noisy(noise) => noise.measure(truth),
        }
    }
}
