//! Actuator limits: the thrust and rudder a vehicle can make, applied to the commanded inputs,
//! and which input is held at which limit, for the controller's anti-windup
//! ([`crate::Controller::set_saturation`]); and the actuators' dynamics
//! ([`ActuatorDynamics`]): rate limits and first-order lags of the fin servo and the thruster.

use nalgebra::Vector2;

use crate::error::{finite, positive, Error};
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

/// The dynamics of the two actuators (issue 18): a rate limit (thrust N/s, rudder rad/s) and a
/// first-order lag (time constant, s) for each of the thruster and the fin servo, each
/// optional. With the magnitude limits ([`Actuators`]) they make the actuator; the simulator
/// carries its state, the output `a` (`[thrust N, rudder rad]`), from one step to the next.
///
/// # The discrete actuator
///
/// Per input, over a step `dt` with the command `u_k` held (zero-order hold) from the output
/// `a_k`, in this order:
/// 1. the magnitude limit on the command: `c_k = clamp(u_k, min, max)` (a servo is asked for
///    no more than its travel; the lag then never pulls the output past a stop);
/// 2. the lag, integrated exactly over the step for the held `c_k`
///    (`T a' = c - a`): `e_k = a_k + (1 - exp(-dt/T)) (c_k - a_k)`; without a lag `e_k = c_k`;
/// 3. the rate limit: `a_{k+1} = a_k + clamp(e_k - a_k, -R dt, R dt)`, so that
///    `|a_{k+1} - a_k| <= R dt`; without one `a_{k+1} = e_k`;
/// 4. the magnitude limit on the output (a no-op but for rounding: `a_{k+1}` lies between two
///    values inside the range).
///
/// The plant sees `a_{k+1}`, the output at the step's end, held over the step: the inputs it
/// is given (and `Sample::applied_f`, trajectory.csv's `thrust`, `rudder`) are the actuator's
/// output at the sampling instants, which never differ by more than `R dt` from one to the
/// next, and the lag's samples are exact (a step command gives `a_k = u (1 - exp(-k dt/T))`).
/// Without lag and rate limit this is the ideal (clamped) actuator held as today. What it
/// approximates: over the step the true output follows `u + (a_k - u) exp(-s/T)`, whose mean is
/// `u + (a_k - u) (T/dt) (1 - exp(-dt/T))`; the held end value exceeds it (towards `u`) by
/// `(u - a_k) (h/2 - h^2/3 + O(h^3))`, `h = dt/T`: to first order the plant sees the lag's curve
/// half a step early, the same half step by which the zero-order hold of the ideal actuator's
/// command leads a continuous one's. (At 10 Hz with `T = 0.5 s`, `h = 0.2`: the impulse of a
/// step is that of the curve half a step later within 0.1 % of the gap `u - a_k`.)
///
/// # Saturation, for the anti-windup
///
/// An input is `Upper` (`Lower`) when its command is above (below) its magnitude range, as
/// without dynamics, or else when the rate limit held its output short of the command in that
/// direction (`e_k - a_k` beyond `R dt`): the integral states then cannot move the input for a
/// while and would wind up. A pure lag does not count: it is linear and stable, so every change
/// of the command moves the output by `1 - exp(-dt/T)` of it within the step and all of it in
/// time; the loop through it stays closed (its phase lag is the linear loop's business, not
/// windup), and marking every step whose output differs from its command would stop the
/// integral states in every transient and delay the current estimate in a drifting current.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ActuatorDynamics<T: Real> {
    thrust_rate_n_s: Option<T>,
    rudder_rate_rad_s: Option<T>,
    thrust_time_constant_s: Option<T>,
    rudder_time_constant_s: Option<T>,
    initial_f: Option<Vector2<T>>,
}

impl<T: Real> ActuatorDynamics<T> {
    /// Rate limits (thrust N/s, rudder rad/s) and lag time constants (s), each `None` or
    /// finite and `> 0`. The output starts at the first command, clamped (as if the actuator
    /// had been holding it); [`ActuatorDynamics::starting_at`] gives another start.
    pub fn new(
        thrust_rate_n_s: Option<T>,
        rudder_rate_rad_s: Option<T>,
        thrust_time_constant_s: Option<T>,
        rudder_time_constant_s: Option<T>,
    ) -> Result<Self, Error> {
        let check = |name, x: Option<T>| x.map(|x| positive(name, x)).transpose();
        Ok(Self {
            thrust_rate_n_s: check("thrust rate limit (N/s)", thrust_rate_n_s)?,
            rudder_rate_rad_s: check("rudder rate limit (rad/s)", rudder_rate_rad_s)?,
            thrust_time_constant_s: check("thrust time constant (s)", thrust_time_constant_s)?,
            rudder_time_constant_s: check("rudder time constant (s)", rudder_time_constant_s)?,
            initial_f: None,
        })
    }

    /// These dynamics with the output starting at `initial_f` = `[thrust N, rudder rad]`
    /// (finite; inside the magnitude limits, which the simulator checks): `[0, 0]` for a
    /// vehicle at rest with its thruster off and its fin centred.
    pub fn starting_at(mut self, initial_f: Vector2<T>) -> Result<Self, Error> {
        finite("initial thrust (N)", initial_f.x)?;
        finite("initial rudder (rad)", initial_f.y)?;
        self.initial_f = Some(initial_f);
        Ok(self)
    }

    /// Checks restored (deserialised) dynamics as [`ActuatorDynamics::new`] and
    /// [`ActuatorDynamics::starting_at`] check new ones.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        let d = Self::new(self.thrust_rate_n_s, self.rudder_rate_rad_s, self.thrust_time_constant_s, self.rudder_time_constant_s)?;
        if let Some(f) = self.initial_f {
            d.starting_at(f)?;
        }
        Ok(())
    }

    /// The thrust rate limit (N/s), if any.
    pub fn thrust_rate_n_s(&self) -> Option<T> {
        self.thrust_rate_n_s
    }

    /// The rudder rate limit (rad/s), if any.
    pub fn rudder_rate_rad_s(&self) -> Option<T> {
        self.rudder_rate_rad_s
    }

    /// The thruster's lag time constant (s), if any.
    pub fn thrust_time_constant_s(&self) -> Option<T> {
        self.thrust_time_constant_s
    }

    /// The fin servo's lag time constant (s), if any.
    pub fn rudder_time_constant_s(&self) -> Option<T> {
        self.rudder_time_constant_s
    }

    /// The output at the start, if given (else the first command, clamped).
    pub fn initial_f(&self) -> Option<Vector2<T>> {
        self.initial_f
    }

    /// The per-step constants for the step `dt_s` (> 0): `1 - exp(-dt/T)` and `R dt`.
    pub fn discretized(&self, dt_s: T) -> Result<ActuatorStep<T>, Error> {
        positive("dt (s)", dt_s)?;
        // -expm1(-dt/T) is 1 - exp(-dt/T) without the cancellation of a short step.
        let lag = |t: Option<T>| t.map(|t| -((-dt_s / t).exp_m1()));
        let rate = |r: Option<T>| r.map(|r| r * dt_s);
        Ok(ActuatorStep {
            lag_fraction: [lag(self.thrust_time_constant_s), lag(self.rudder_time_constant_s)],
            max_change: [rate(self.thrust_rate_n_s), rate(self.rudder_rate_rad_s)],
        })
    }
}

/// [`ActuatorDynamics`] for one step `dt`: per input (thrust, rudder) the lag's fraction
/// `1 - exp(-dt/T)` and the rate limit's largest change `R dt`, `None` where absent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorStep<T: Real> {
    lag_fraction: [Option<T>; 2],
    max_change: [Option<T>; 2],
}

impl<T: Real> ActuatorStep<T> {
    /// The output at the end of a step from the output `a` with the command `commanded` held
    /// (`[thrust N, rudder rad]` each), through `actuators`' magnitude limits, and the
    /// saturation for the anti-windup (see [`ActuatorDynamics`]).
    #[inline]
    pub fn apply(&self, actuators: &Actuators<T>, a: &Vector2<T>, commanded: &Vector2<T>) -> (Vector2<T>, Saturation) {
        let (target, magnitude) = actuators.apply(commanded);
        let mut out = target;
        let mut sides = [magnitude.thrust, magnitude.rudder];
        for i in 0..2 {
            let mut next = match self.lag_fraction[i] {
                Some(fraction) => a[i] + fraction * (target[i] - a[i]),
                None => target[i],
            };
            if let Some(max) = self.max_change[i] {
                let change = next - a[i];
                if change > max {
                    next = a[i] + max;
                    if sides[i] == Side::Free {
                        sides[i] = Side::Upper;
                    }
                } else if change < -max {
                    next = a[i] - max;
                    if sides[i] == Side::Free {
                        sides[i] = Side::Lower;
                    }
                }
            }
            out[i] = next;
        }
        // Inside the range already but for rounding (between two values inside it).
        let (out, _) = actuators.apply(&out);
        (out, Saturation { thrust: sides[0], rudder: sides[1] })
    }
}
