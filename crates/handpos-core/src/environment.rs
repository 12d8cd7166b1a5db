//! The environment a plant moves in: the ocean current, constant (the paper's Assumption 4) or
//! slowly varying, as a real current is.

use nalgebra::Vector2;

use crate::error::{finite, positive, Error};
use crate::random::RandomStream;
use crate::real::{c, to_f64, Real};

/// A current drifting about its mean `m` (NED): its two components in the mean's frame wander
/// by independent first-order Gauss-Markov processes, `x' = -x / T + w`, each a stationary
/// random process with correlation time `T`, the usual model of slowly varying currents
/// (Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2011, Sec. 8.3):
///
/// `V = m + a e + c n`, with `e` the unit vector of the mean's direction (north when `m = 0`),
/// `n` the unit vector 90 deg clockwise of it (the direction's increase, seen from above),
/// `a` the deviation along the mean (standard deviation `sigma_a` = the speed's sigma) and `c`
/// the deviation across it (`sigma_c = |m| sigma_theta`, the direction's sigma in rad).
///
/// **The mean is the configured one, exactly.** Each deviation starts at 0 and obeys the
/// linear recursion below, so `E[a_k] = e^(-k h/T) E[a_0] = 0` and `E[c_k] = 0` at every step,
/// not only once stationary, whatever the sigmas: `E[V_k] = m`. The earlier model put the
/// processes on the speed `s` and the direction `d` instead; with `d ~ N(0, sigma^2)`
/// independent of `s`, `E[cos d] = e^(-sigma^2/2)` and `E[sin d] = 0`, so its mean was
/// `e^(-sigma^2/2) m` (27 % short at sigma = 45 deg), and `s` could go negative. Scaling the
/// speed's mean by `e^(+sigma^2/2)` would repair the mean only once `d` is stationary (a
/// process started at `d = 0` has `Var d_k = sigma^2 (1 - e^(-2 k h/T))`), and keeping the
/// speed >= 0 would need a reflection or a clamp whose shift of the mean has to be solved for
/// numerically; the component model needs neither.
///
/// **The speed is physical**: it is `|V|`, never negative. A deviation `a < -|m|` turns the
/// current against its mean direction (as a tidal current turns), it does not make a negative
/// speed.
///
/// **The sigmas mean what they say to first order**: `|V| = sqrt((|m| + a)^2 + c^2) ~ |m| + a`
/// and the direction `theta + atan2(c, |m| + a) ~ theta + c / |m|`, so for `sigma_a << |m|`
/// and `sigma_theta << 1` the speed's standard deviation is `sigma_a` and the direction's
/// `sigma_theta`; for large ones the components, not the polar parts, have these spreads.
/// With `m = 0` the direction is undefined and the across deviation is 0: the current wanders
/// along north only, by `sigma_a`.
///
/// It is discretised exactly: over a step `h`,
/// `x+ = e^(-h/T) x + sigma sqrt(1 - e^(-2h/T)) n` with `n ~ N(0, 1)`, so the statistics do not
/// depend on the step. The current is held through the stages of a step and advanced after it
/// ([`GaussMarkovCurrent::advance`]). It starts at its mean (both deviations 0).
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub struct GaussMarkovCurrent<T: Real> {
    mean_m_s: Vector2<T>,
    /// `e`: the unit vector along the mean (north for a zero mean).
    along: Vector2<T>,
    time_constant_s: T,
    along_sigma_m_s: T,
    across_sigma_m_s: T,
    along_deviation_m_s: T,
    across_deviation_m_s: T,
    velocity_m_s: Vector2<T>,
    rng: RandomStream,
}

impl<T: Real> GaussMarkovCurrent<T> {
    /// About the mean `mean_m_s` (NED), with correlation time `time_constant_s` (> 0) and the
    /// standard deviations of the speed (m/s) and of the direction (rad), each >= 0 (to first
    /// order; exactly, those of the components along and across the mean, the latter
    /// `|mean| direction_sigma_rad`), drawing from `rng`.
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
        let speed = mean_m_s.norm();
        let along = if speed > T::zero() { mean_m_s / speed } else { Vector2::new(T::one(), T::zero()) };
        Ok(Self {
            mean_m_s,
            along,
            time_constant_s,
            along_sigma_m_s: speed_sigma_m_s,
            across_sigma_m_s: speed * direction_sigma_rad,
            along_deviation_m_s: T::zero(),
            across_deviation_m_s: T::zero(),
            velocity_m_s: mean_m_s,
            rng,
        })
    }

    /// Checks a restored (deserialised) process as [`GaussMarkovCurrent::new`] checks a new
    /// one (its mean finite, time constant > 0, sigmas >= 0), its state finite and its
    /// direction `along` the unit vector of the mean that `new` computes.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        let fresh = Self::new(self.mean_m_s, self.time_constant_s, self.along_sigma_m_s, T::zero(), self.rng.clone())?;
        if fresh.along != self.along {
            return Err(Error::InvalidParameter {
                name: "current direction (along the mean)",
                value: to_f64(self.along.x),
                expected: "the unit vector of the mean (the saved current was altered)",
            });
        }
        for (name, x) in [
            ("current across sigma (m/s)", self.across_sigma_m_s),
            ("current along deviation (m/s)", self.along_deviation_m_s),
            ("current across deviation (m/s)", self.across_deviation_m_s),
            ("current x (m/s)", self.velocity_m_s.x),
            ("current y (m/s)", self.velocity_m_s.y),
        ] {
            finite(name, x)?;
        }
        if self.across_sigma_m_s < T::zero() {
            return Err(Error::InvalidParameter {
                name: "current across sigma (m/s)",
                value: to_f64(self.across_sigma_m_s),
                expected: ">= 0",
            });
        }
        Ok(())
    }

    /// The current now (NED, m/s): the mean plus the deviations along and across it.
    #[inline]
    pub fn velocity_m_s(&self) -> Vector2<T> {
        self.velocity_m_s
    }

    /// The mean (NED, m/s): the process's expectation at every step.
    pub fn mean_m_s(&self) -> Vector2<T> {
        self.mean_m_s
    }

    /// The deviations (m/s) from the mean along it and across it (90 deg clockwise).
    pub fn deviations_m_s(&self) -> (T, T) {
        (self.along_deviation_m_s, self.across_deviation_m_s)
    }

    /// The stationary standard deviations (m/s) of the deviations along and across the mean.
    pub fn sigmas_m_s(&self) -> (T, T) {
        (self.along_sigma_m_s, self.across_sigma_m_s)
    }

    /// Advances both processes by `dt_s` (> 0; the exact discretisation above). Out of line:
    /// a simulator step with a constant current should not carry its code.
    #[inline(never)]
    pub fn advance(&mut self, dt_s: T) {
        let decay = (-dt_s / self.time_constant_s).exp();
        let spread = (T::one() - decay * decay).sqrt();
        let n_along: T = c(self.rng.standard_normal());
        let n_across: T = c(self.rng.standard_normal());
        self.along_deviation_m_s = decay * self.along_deviation_m_s + self.along_sigma_m_s * spread * n_along;
        self.across_deviation_m_s = decay * self.across_deviation_m_s + self.across_sigma_m_s * spread * n_across;
        let (e, a, x) = (self.along, self.along_deviation_m_s, self.across_deviation_m_s);
        // n = (-e_y, e_x): e turned 90 deg towards east from north.
        self.velocity_m_s = Vector2::new(self.mean_m_s.x + a * e.x - x * e.y, self.mean_m_s.y + a * e.y + x * e.x);
    }
}

/// The ocean current of a run.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub enum Current<T: Real> {
    /// Constant (NED, m/s), as Theorem 1 assumes (Assumption 4).
    Constant(Vector2<T>),
    /// Drifting about a mean.
    GaussMarkov(GaussMarkovCurrent<T>),
}

impl<T: Real> Current<T> {
    /// Checks a restored (deserialised) current as its constructors check a new one.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        match self {
            Current::Constant(v) => Current::constant(*v).map(|_| ()),
            Current::GaussMarkov(g) => g.check_restored(),
        }
    }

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
            Current::GaussMarkov(g) => g.mean_m_s(),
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
