//! Getting under way from any start: the outer loop's demand shaped for a vehicle whose thrust
//! is forward only and whose fins need speed, and a tracking reference that waits for it.
//!
//! # Why the paper's law stalls
//! The outer loop of eq. (12) asks for an acceleration `mu` of the hand position in any
//! direction, and eq. (9) turns it into `tau_u = c mu_x + s mu_y - a_1`: when the reference lies
//! behind the vehicle (`c = cos(psi - chi)` of the wrong sign for the demand) the law asks for
//! thrust astern. A propeller that does not reverse gives 0 N, the drag brings the vehicle to
//! rest, and fins whose lift grows with `u_r |u_r|` have no authority at rest: the vehicle stops
//! and drifts with the current. Far from the line the demand is also out of all proportion
//! (`k_p |e|` = 50 m/s^2 at 100 m with the paper's gains), and the integral states wind up.
//!
//! # The shaped outer loop
//! Eq. (12) is a velocity loop in disguise: with `xi_34` the velocity of `h` through the water
//! (eq. 6),
//!
//! `mu = -k_v (xi_34 - [u_d, 0]) - k_p e - k_I int e = -k_v (xi_34 - w)`, with
//! `w = [u_d, 0] - c`, `c = (k_p e + k_I int e) / k_v` (per axis),
//!
//! so `w` is the velocity through the water the loop wants `h` to have (for eq. 34, the
//! along-line part of `c` is 0). [`Approach`] bounds and turns that demand before the same
//! velocity loop acts on it:
//! 1. **approach speed**: `c` is scaled down to at most `approach_speed_m_s` in magnitude
//!    (direction kept), so `h` closes on its reference at a bounded speed instead of a demand
//!    that grows with the distance;
//! 2. **steerage**: with `n = (cos, sin)(psi - chi)` the heading and `n_perp` its normal (line
//!    frame), `a = w . n` and `b = w . n_perp`: if `a < steerage_speed_m_s` the demand becomes
//!    `w' = u_min n + b' n_perp`, with `b' = b` for `a >= 0` and `b' = sgn(b) |w|` for `a < 0`
//!    (`sgn(0) = +1`): a demand pointing astern becomes a demand of the same size to the side it
//!    leans to, with the vehicle kept moving ahead at `u_min`. The sideways demand is what makes
//!    eq. (9) turn the vehicle (the lateral velocity of `h` is `v_r + l r`), and the forward
//!    part keeps the fins working while it turns. `w'` is continuous in `w` except across
//!    `b = 0` with `a < 0` (dead astern), where the side is chosen once: the turn moves `w` away
//!    from dead astern, so the choice is not revisited.
//! 3. **a reference that waits** (tracking): with `d` the distance of `h` behind its reference
//!    (`|(min(e_x, 0), e_y)|`) and `D = wait_distance_m`, the reference moves at
//!    `g u_d`, `g = clamp(2 - d / D, 0, 1)`: at full speed within `D`, stopped beyond `2 D`.
//!    The time it has waited, `delta = int (1 - g) dt`, is the run's delay behind schedule: the
//!    reference is the line's, `delta` later (the line's time origin moved by `delta`), and
//!    the velocity the loop wants is `[g u_d, 0] - c`. `delta` is integrated with the `g` of the
//!    previous sample (forward Euler, exact while `g` is 0 or 1); the reference's acceleration
//!    while `g` changes is not fed forward (a bounded term of the approach, zero once `g = 1`).
//!
//! While shaping is active the integral states are held (conditional integration, as for a
//! saturated actuator): what they integrate then is the approach, not the current.
//!
//! # Where the paper's result is kept
//! Near the paper's steady state `c` is the current estimate `k_I int e / k_v = V` (eq. 23
//! corrected), `|V|` = 0.17 m/s in the case study, and `w = [u_d, 0] - V` has `a = |w| cos(..)
//! ~ 1.06 m/s` along a heading at the crab angle; `d = 0`. So with
//! `approach_speed_m_s > |V|`, `steerage_speed_m_s < |[u_d, 0] - V|` (with a margin for the
//! crab angle) and any `wait_distance_m`, none of the three is active in a neighbourhood of the
//! steady state, `w' = w`, `g = 1`, and the closed loop there is the paper's: Theorem 1's
//! equilibrium and its local exponential stability (and the sampled-data condition of
//! `check`) hold unchanged, with the reference delayed by a constant `delta` (a line with
//! another time origin, which the paper's result covers: Section IV takes it at `t = 0`
//! "without loss of generality"). What shaping changes is the approach from far away, which the
//! paper's theorem does not cover once the inputs are limited; that is measured by sweeps of
//! starts (`sweeps/lauv-starts*.toml`, `sweeps/usv-starts*.toml`: before and after, both modes).

use nalgebra::Vector2;

use crate::error::{positive, Error};
use crate::real::Real;

/// The shaping of the outer loop's demand for getting under way (see the [module](self)
/// documentation for the derivation). Off by default: a [`crate::Controller`] without it is the
/// paper's law, bit for bit.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Approach<T: Real> {
    steerage_speed_m_s: T,
    approach_speed_m_s: T,
    wait_distance_m: Option<T>,
}

/// What the shaping did at one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Shaped<T: Real> {
    /// The velocity `h` should have through the water, line frame (m/s).
    pub velocity_m_s: Vector2<T>,
    /// Whether the approach speed or the steerage changed the demand (the integral states are
    /// then held).
    pub active: bool,
}

impl<T: Real> Approach<T> {
    /// Shaping with a least speed along the heading `steerage_speed_m_s` (> 0: the speed at
    /// which the fins steer; a third to a half of the line's speed is typical), a largest
    /// closing speed `approach_speed_m_s` (> 0; it must exceed the current's speed, as the
    /// integral term's share of the demand is the current estimate), and, for tracking, the
    /// distance behind its reference beyond which the reference slows (`wait_distance_m`, > 0;
    /// it stops at twice that distance; `None`: it never waits).
    pub fn new(steerage_speed_m_s: T, approach_speed_m_s: T, wait_distance_m: Option<T>) -> Result<Self, Error> {
        positive("steerage speed (m/s)", steerage_speed_m_s)?;
        positive("approach speed (m/s)", approach_speed_m_s)?;
        if let Some(d) = wait_distance_m {
            positive("wait distance (m)", d)?;
        }
        Ok(Self { steerage_speed_m_s, approach_speed_m_s, wait_distance_m })
    }

    /// Checks a restored (deserialised) shaping as [`Approach::new`] checks a new one.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        Self::new(self.steerage_speed_m_s, self.approach_speed_m_s, self.wait_distance_m).map(|_| ())
    }

    /// The least speed along the heading of the demanded velocity of `h` (m/s).
    pub fn steerage_speed_m_s(&self) -> T {
        self.steerage_speed_m_s
    }

    /// The largest magnitude of the outer loop's velocity correction (m/s).
    pub fn approach_speed_m_s(&self) -> T {
        self.approach_speed_m_s
    }

    /// The distance behind the reference beyond which a tracking reference slows (m).
    pub fn wait_distance_m(&self) -> Option<T> {
        self.wait_distance_m
    }

    /// The factor `g` in `[0, 1]` of the reference's speed for the position error `error_m`
    /// (line frame, `[along, cross]`, m): `clamp(2 - d / D, 0, 1)` with `d` the distance of `h`
    /// behind its reference; 1 without a wait distance.
    #[inline]
    pub fn reference_speed_scale(&self, error_m: &Vector2<T>) -> T {
        let Some(d_wait) = self.wait_distance_m else {
            return T::one();
        };
        let behind = Vector2::new(error_m.x.min(T::zero()), error_m.y).norm();
        let two = T::one() + T::one();
        (two - behind / d_wait).max(T::zero()).min(T::one())
    }

    /// The demanded velocity of `h` through the water for the reference velocity
    /// `reference_m_s` (line frame) and the correction `correction_m_s` (`(k_p e + k_I int e) /
    /// k_v` per axis, line frame), with `(sin, cos)` of the heading relative to the line: steps
    /// 1 and 2 of the [module](self) documentation.
    #[inline]
    pub(crate) fn shape(&self, reference_m_s: Vector2<T>, correction_m_s: Vector2<T>, sin: T, cos: T) -> Shaped<T> {
        let size = correction_m_s.norm();
        let bounded = size > self.approach_speed_m_s;
        let correction = if bounded { correction_m_s * (self.approach_speed_m_s / size) } else { correction_m_s };
        let w = reference_m_s - correction;
        let (along, side) = (w.x * cos + w.y * sin, -w.x * sin + w.y * cos);
        if along >= self.steerage_speed_m_s {
            return Shaped { velocity_m_s: w, active: bounded };
        }
        let side = if along >= T::zero() {
            side
        } else if side >= T::zero() {
            w.norm()
        } else {
            -w.norm()
        };
        let u = self.steerage_speed_m_s;
        Shaped { velocity_m_s: Vector2::new(u * cos - side * sin, u * sin + side * cos), active: true }
    }
}
