//! The plant: the vessel a simulator integrates, which may differ from the model the
//! controller believes (the controller takes only a [`Vessel`]'s coefficients). Beyond the
//! paper's linear model, a plant may have quadratic damping and fins whose force grows with the
//! square of the speed, as real hulls and fins do.

use nalgebra::{Vector2, Vector6};

use crate::error::{finite, Error};
use crate::vessel::Vessel;
use crate::real::{to_f64, Real};

/// Quadratic damping `[X_uu |u| u, Y_vv |v| v, N_rr |r| r]` added to the forces of eq. (1),
/// with SNAME signs (each coefficient <= 0: a drag), about the origin of the matrices the
/// [`Vessel`] was given in (the centre for `Frame::Centre`). The force is computed there, from
/// the velocities of that origin, and moved to the pivot point with the vessel
/// (`tau_P = T' tau_O`, `nu_O = T nu_P`, `T = [[1,0,0],[0,1,-x_P],[0,0,1]]`).
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadraticDamping<T: Real> {
    /// `X_uu` (kg/m).
    pub x_uu: T,
    /// `Y_vv` (kg/m).
    pub y_vv: T,
    /// `N_rr` (kg m^2).
    pub n_rr: T,
}

impl<T: Real> QuadraticDamping<T> {
    /// Checks each coefficient: finite and `<= 0` (SNAME signs), as [`Plant::new`] does (so
    /// that a description of the world can refuse a bad one before there is a vessel).
    pub fn validate(&self) -> Result<(), Error> {
        for (name, x) in [("X_uu (kg/m)", self.x_uu), ("Y_vv (kg/m)", self.y_vv), ("N_rr (kg m^2)", self.n_rr)] {
            finite(name, x)?;
            if x > T::zero() {
                return Err(Error::InvalidParameter {
                    name,
                    value: to_f64(x),
                    expected: "<= 0 (SNAME signs: quadratic damping is a drag, as in data/vessels/lauv.toml)",
                });
            }
        }
        Ok(())
    }
}

/// How the rudder's force depends on the speed.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RudderLift {
    /// As in the model: the actuation matrix's rudder column at every speed (the paper's).
    #[default]
    Constant,
    /// Fin lift grows with the square of the speed through the water: the rudder column times
    /// `u_r |u_r|` (m^2/s^2), so equal to the model at `u_r` = 1 m/s, zero at rest, and
    /// reversed when going astern.
    SpeedSquared,
}

/// The vessel a simulator integrates.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub struct Plant<T: Real> {
    vessel: Vessel<T>,
    quadratic: Option<QuadraticDamping<T>>,
    rudder_lift: RudderLift,
}

impl<T: Real> Plant<T> {
    /// The paper's model: the vessel as it is.
    pub fn linear(vessel: Vessel<T>) -> Self {
        Self { vessel, quadratic: None, rudder_lift: RudderLift::Constant }
    }

    /// A vessel with quadratic damping (if given) and a rudder-lift law.
    pub fn new(vessel: Vessel<T>, quadratic: Option<QuadraticDamping<T>>, rudder_lift: RudderLift) -> Result<Self, Error> {
        if let Some(q) = &quadratic {
            q.validate()?;
        }
        Ok(Self { vessel, quadratic, rudder_lift })
    }

    /// The linear part: the vessel's matrices at the pivot point.
    pub fn vessel(&self) -> &Vessel<T> {
        &self.vessel
    }

    /// Checks a restored (deserialised) plant as [`Plant::new`] checks a new one.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        self.vessel.check_restored()?;
        if let Some(q) = &self.quadratic {
            q.validate()?;
        }
        Ok(())
    }

    /// The quadratic damping, if any.
    pub fn quadratic_damping(&self) -> Option<&QuadraticDamping<T>> {
        self.quadratic.as_ref()
    }

    /// The rudder-lift law.
    pub fn rudder_lift(&self) -> RudderLift {
        self.rudder_lift
    }

    /// Whether this is the paper's linear model exactly (the simulator's fast path).
    #[inline(always)]
    pub fn is_linear(&self) -> bool {
        self.quadratic.is_none() && self.rudder_lift == RudderLift::Constant
    }

    /// The right-hand side of eq. (1) for this plant: state `[x, y, psi, u_r, v_r, r]`,
    /// physical inputs `f`, current `current_m_s` (NED).
    #[inline]
    pub fn derivative(&self, y: &Vector6<T>, f: &Vector2<T>, current_m_s: &Vector2<T>) -> Vector6<T> {
        self.derivative_trig(y, y[2].sin_cos(), f, current_m_s)
    }

    /// [`Plant::derivative`] with `(sin psi, cos psi)` already computed. Inlined into the
    /// stages: the simulator integrates the vessel itself when the plant is linear, so this is
    /// only on the step of a plant with more terms.
    #[inline(always)]
    pub(crate) fn derivative_trig(&self, y: &Vector6<T>, trig: (T, T), f: &Vector2<T>, current_m_s: &Vector2<T>) -> Vector6<T> {
        if self.is_linear() {
            return self.vessel.derivative_trig(y, trig, f, current_m_s);
        }
        let (u, v, r) = (y[3], y[4], y[5]);
        let f = match self.rudder_lift {
            RudderLift::Constant => *f,
            RudderLift::SpeedSquared => Vector2::new(f.x, f.y * u * u.abs()),
        };
        let mut d = self.vessel.derivative_trig(y, trig, &f, current_m_s);
        if let Some(q) = &self.quadratic {
            // At the given origin, x_P behind the pivot point: v_O = v_P - x_P r.
            let x_p = self.vessel.pivot_offset_m();
            let v_o = v - x_p * r;
            let (x, y) = (q.x_uu * u.abs() * u, q.y_vv * v_o.abs() * v_o);
            // tau_P = T' tau_O: the sway force at the origin makes a moment -x_P Y about P.
            let n = q.n_rr * r.abs() * r - x_p * y;
            // M^-1 tau_P in scalars, without the products by the zeros of eq. (2) (as
            // `Vessel::derivative_trig`: a 3x3 product through nalgebra's vectors cost the
            // step its store-to-load forwarding).
            let mi = self.vessel.mass_inv();
            d[3] += mi[(0, 0)] * x;
            d[4] += mi[(1, 1)] * y + mi[(1, 2)] * n;
            d[5] += mi[(2, 1)] * y + mi[(2, 2)] * n;
        }
        d
    }
}
