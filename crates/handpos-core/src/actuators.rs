//! Actuator limits: the thrust and rudder a vehicle can make, applied to the commanded inputs,
//! and which input is held at which limit, for the controller's anti-windup
//! ([`crate::Controller::set_saturation`]).

use nalgebra::Vector2;

use crate::error::{finite, Error};
use crate::real::{to_f64, Real};

/// Where an input is with respect to its limits.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Side {
    /// Inside its range: the command was applied as given.
    #[default]
    Free,
    /// Held at its upper limit (the command was above it).
    Upper,
    /// Held at its lower limit (the command was below it).
    Lower,
}

impl Side {
    /// `+1` at the upper limit, `-1` at the lower, `0` when free.
    pub fn sign(self) -> i8 {
        match self {
            Side::Free => 0,
            Side::Upper => 1,
            Side::Lower => -1,
        }
    }
}

/// Which physical input is held at a limit, and at which. (Not `non_exhaustive`: an
/// under-actuated vehicle of the paper has exactly these two inputs, and an autopilot builds
/// this from its own actuator feedback.)
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Saturation {
    /// The thrust.
    pub thrust: Side,
    /// The rudder.
    pub rudder: Side,
}

impl Saturation {
    /// No input at a limit.
    pub const NONE: Self = Self { thrust: Side::Free, rudder: Side::Free };

    /// Whether some input is at a limit.
    pub fn any(&self) -> bool {
        self.thrust != Side::Free || self.rudder != Side::Free
    }
}

/// The range of each physical input: thrust (N) and rudder (rad), each `[min, max]`.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorLimits<T: Real> {
    thrust_n: [T; 2],
    rudder_rad: [T; 2],
}

impl<T: Real> ActuatorLimits<T> {
    /// Limits `[min, max]` on thrust (N) and rudder (rad); each finite with `min < max`.
    pub fn new(thrust_n: [T; 2], rudder_rad: [T; 2]) -> Result<Self, Error> {
        for (name, [lo, hi]) in [("thrust limits (N)", thrust_n), ("rudder limits (rad)", rudder_rad)] {
            finite(name, lo)?;
            finite(name, hi)?;
            if !(lo < hi) {
                return Err(Error::InvalidParameter { name, value: to_f64(lo), expected: "[min, max] with min < max" });
            }
        }
        Ok(Self { thrust_n, rudder_rad })
    }

    /// `[min, max]` thrust (N).
    pub fn thrust_n(&self) -> [T; 2] {
        self.thrust_n
    }

    /// `[min, max]` rudder (rad).
    pub fn rudder_rad(&self) -> [T; 2] {
        self.rudder_rad
    }

    /// The inputs applied for the commanded `f = [thrust (N), rudder (rad)]`: each clamped to
    /// its range, and which limits held.
    #[inline]
    pub fn apply(&self, commanded: &Vector2<T>) -> (Vector2<T>, Saturation) {
        let clamp = |x: T, [lo, hi]: [T; 2]| {
            if x > hi {
                (hi, Side::Upper)
            } else if x < lo {
                (lo, Side::Lower)
            } else {
                (x, Side::Free)
            }
        };
        let (thrust, thrust_side) = clamp(commanded.x, self.thrust_n);
        let (rudder, rudder_side) = clamp(commanded.y, self.rudder_rad);
        (Vector2::new(thrust, rudder), Saturation { thrust: thrust_side, rudder: rudder_side })
    }
}

/// The actuators of a run: ideal (the paper's assumption: any input is made) or limited.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuators<T: Real> {
    /// Every command is applied as given.
    Ideal,
    /// Commands are clamped to limits.
    Limited(ActuatorLimits<T>),
}

impl<T: Real> Actuators<T> {
    /// Checks restored (deserialised) actuators as [`ActuatorLimits::new`] checks new ones.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        match self {
            Actuators::Ideal => Ok(()),
            Actuators::Limited(l) => ActuatorLimits::new(l.thrust_n, l.rudder_rad).map(|_| ()),
        }
    }

    /// The applied inputs and the saturation for the commanded ones.
    #[inline(always)]
    pub fn apply(&self, commanded: &Vector2<T>) -> (Vector2<T>, Saturation) {
        match self {
            Actuators::Ideal => (*commanded, Saturation::NONE),
            Actuators::Limited(limits) => limits.apply(commanded),
        }
    }
}
