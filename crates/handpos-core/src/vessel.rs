//! The vessel model of the paper: eq. (1)-(3) and Appendix I, at the pivot point.

use nalgebra::{Matrix3, Matrix3x2, Vector2, Vector3, Vector6};

use crate::error::{finite, Error};
use crate::real::{c, to_f64, Real};

/// How far the pivot point may lie from the given origin, in yaw radii of gyration
/// `rho = sqrt(m33 / m22)` (added mass included): 100 rho is some 25 hull lengths. Moving the
/// model there makes the terms of `m22 m33 - m23^2` at most `1 + 2 100^2 + 4 100` (about 2e4)
/// times larger, so their cancellation costs at most some four of f64's sixteen digits.
pub const MAX_PIVOT_RADII: f64 = 100.0;

/// Where the origin of the given matrices lies.
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// Any point on the centre line (e.g. the centre of gravity): the pivot point is found and
    /// the model is moved there.
    Centre,
    /// Already the pivot point of Assumption 5 (checked: the rudder must make no sway there).
    Pivot,
}

/// Pose and relative velocities of the vessel (eq. 1): `position_m` is the pivot point in NED,
/// `heading_rad` is psi, `velocity` is `nu_r = [u_r (m/s), v_r (m/s), r (rad/s)]`, the body-frame
/// velocity relative to the water.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VesselState<T: Real> {
    /// Pivot point `[x, y]` in NED (m).
    pub position_m: Vector2<T>,
    /// Heading psi (rad), clockwise from north.
    pub heading_rad: T,
    /// `[u_r (m/s), v_r (m/s), r (rad/s)]`, relative to the water, body frame.
    pub velocity: Vector3<T>,
}

impl<T: Real> VesselState<T> {
    /// From `[x, y, psi, u_r, v_r, r]`.
    #[inline]
    pub fn from_vector(y: &Vector6<T>) -> Self {
        Self {
            position_m: Vector2::new(y[0], y[1]),
            heading_rad: y[2],
            velocity: Vector3::new(y[3], y[4], y[5]),
        }
    }

    /// As `[x, y, psi, u_r, v_r, r]`, the layout the integrator works on.
    #[inline]
    pub fn to_vector(&self) -> Vector6<T> {
        Vector6::new(
            self.position_m.x,
            self.position_m.y,
            self.heading_rad,
            self.velocity.x,
            self.velocity.y,
            self.velocity.z,
        )
    }

    /// Fails with [`Error::NonFinite`] unless every component is finite.
    pub fn check_finite(&self, what: &'static str) -> Result<(), Error> {
        for x in self.to_vector().iter() {
            finite(what, *x)?;
        }
        Ok(())
    }

    /// The state of the point `A` of the centre line `offset_m = x_A - x_P` ahead of the pivot
    /// point (m, negative behind it): where a navigation system that reports at its antenna,
    /// its IMU or the centre of gravity sees the vessel. Its inverse is
    /// [`VesselState::pivot_from_point`]; for a point given from the model's origin (the centre
    /// of gravity, say) take `offset_m` from [`Vessel::offset_from_pivot_m`].
    ///
    /// Rigid-body kinematics in the plane: the body rotates at `r` about the vertical, so a
    /// point at body position `(d, 0)` from the pivot, `d = x_A - x_P`, is at
    /// `p_A = p_P + d (cos psi, sin psi)` (NED) and moves at `nu_A = nu_P + (r e_z) x (d e_x) =
    /// [u, v + d r, r]` (body axes): the surge `u` and the yaw rate `r` are the same at every
    /// point, the sway grows by `d r`. The heading is the body's, the same everywhere. The
    /// water's velocity is the same at every point (a uniform current), so the same holds for
    /// the velocities relative to the water that [`VesselState::velocity`] holds, and for the
    /// velocities over the ground alike. Exact, with no small-angle step.
    pub fn at_point(&self, offset_m: T) -> Self {
        let (sin, cos) = self.heading_rad.sin_cos();
        let (u, v, r) = (self.velocity.x, self.velocity.y, self.velocity.z);
        Self {
            position_m: self.position_m + Vector2::new(cos, sin) * offset_m,
            heading_rad: self.heading_rad,
            velocity: Vector3::new(u, v + offset_m * r, r),
        }
    }

    /// The pivot-point state (what the controller and the plant work with) from the state
    /// `point` of the centre-line point `A` that lies `offset_m = x_A - x_P` ahead of the pivot
    /// (m): the inverse of [`VesselState::at_point`], by the same rigid-body kinematics,
    /// `p_P = p_A + (x_P - x_A) (cos psi, sin psi)`, `v_P = v_A + (x_P - x_A) r`, surge, yaw
    /// rate and heading unchanged.
    pub fn pivot_from_point(point: &Self, offset_m: T) -> Self {
        point.at_point(-offset_m)
    }
}

/// The scalar coefficients of eq. (3) and Appendix I, at the pivot point.
///
/// `det = m22 m33 - m23^2` in every denominator (the printed eq. 40-41 drop the square; see
/// `docs/ERRATA.md` item 1).
#[non_exhaustive]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(missing_docs)] // the fields are the paper's symbols
pub struct Coefficients<T: Real> {
    pub m11: T,
    pub m22: T,
    pub m23: T,
    pub m33: T,
    pub d11: T,
    pub d22: T,
    pub d23: T,
    pub d32: T,
    pub d33: T,
    pub b11: T,
    pub b22: T,
    pub b32: T,
    /// `m22 m33 - m23^2`.
    pub det: T,
    /// eq. (40): `(m11 m33 - m23^2) / det`.
    pub x1: T,
    /// eq. (40): `(d33 m23 - d23 m33) / det`.
    pub x2: T,
    /// eq. (41): `(m11 - m22) m23 / det`.
    pub y1: T,
    /// eq. (41): `(d22 m33 - d32 m23) / det`.
    pub y2: T,
    /// `tau_u / thrust = b11 / m11` (Assumption 5: `M^-1 B f = [tau_u, 0, tau_r]`).
    pub tau_u_per_thrust: T,
    /// `tau_r / rudder = (m22 b32 - m23 b22) / det`.
    pub tau_r_per_rudder: T,
}

impl<T: Real> Coefficients<T> {
    /// Fails on the first coefficient that is not finite (a saved model restored).
    #[cfg(feature = "serde")]
    pub(crate) fn check_finite(&self) -> Result<(), Error> {
        let k = self;
        for (name, x) in [
            ("coefficient m11", k.m11), ("coefficient m22", k.m22), ("coefficient m23", k.m23),
            ("coefficient m33", k.m33), ("coefficient d11", k.d11), ("coefficient d22", k.d22),
            ("coefficient d23", k.d23), ("coefficient d32", k.d32), ("coefficient d33", k.d33),
            ("coefficient b11", k.b11), ("coefficient b22", k.b22), ("coefficient b32", k.b32),
            ("coefficient det", k.det), ("coefficient X1", k.x1), ("coefficient X2", k.x2),
            ("coefficient Y1", k.y1), ("coefficient Y2", k.y2),
            ("coefficient tau_u per thrust", k.tau_u_per_thrust), ("coefficient tau_r per rudder", k.tau_r_per_rudder),
        ] {
            crate::error::finite(name, x)?;
        }
        Ok(())
    }

    /// eq. (39): `F_ur = ((m22 v_r + m23 r) r - d11 u_r) / m11`.
    #[inline]
    pub fn f_ur(&self, u_r: T, v_r: T, r: T) -> T {
        self.f_ur_times_m11(u_r, v_r, r) / self.m11
    }

    /// `m11 F_ur`, for a caller that multiplies by a stored `1 / m11` instead of dividing.
    #[inline(always)]
    pub(crate) fn f_ur_times_m11(&self, u_r: T, v_r: T, r: T) -> T {
        (self.m22 * v_r + self.m23 * r) * r - self.d11 * u_r
    }

    /// eq. (42): `X(u_r) = -X1 u_r + X2`.
    #[inline]
    pub fn x_of(&self, u_r: T) -> T {
        -self.x1 * u_r + self.x2
    }

    /// eq. (42): `Y(u_r) = -Y1 u_r - Y2`.
    #[inline]
    pub fn y_of(&self, u_r: T) -> T {
        -self.y1 * u_r - self.y2
    }

    /// eq. (43): `F_r(u_r, v_r, r)`.
    #[inline]
    pub fn f_r(&self, u_r: T, v_r: T, r: T) -> T {
        self.f_r_times_det(u_r, v_r, r) / self.det
    }

    /// `det F_r`, for a caller that multiplies by a stored `1 / det` instead of dividing.
    #[inline(always)]
    pub(crate) fn f_r_times_det(&self, u_r: T, v_r: T, r: T) -> T {
        let k = self;
        let v_coef = k.m23 * k.d22 - k.m22 * (k.d32 + (k.m22 - k.m11) * u_r);
        let r_coef = k.m23 * (k.d23 + k.m11 * u_r) - k.m22 * (k.d33 + k.m23 * u_r);
        v_coef * v_r + r_coef * r
    }
}

/// The entries of `M` and `D` that port-starboard symmetry (Assumption 2) makes zero: surge
/// decoupled from sway and yaw (eq. 2).
const STRUCTURAL_ZEROS: [(usize, usize); 4] = [(0, 1), (0, 2), (1, 0), (2, 0)];

/// A 3-DOF vessel (eq. 1-2), stored at its pivot point (Assumption 5), with the zeros of
/// eq. (2) exact in `M`, `D` and `B`.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub struct Vessel<T: Real> {
    mass: Matrix3<T>,
    damping: Matrix3<T>,
    actuation: Matrix3x2<T>,
    mass_inv: Matrix3<T>,
    pivot_offset_m: T,
    coefficients: Coefficients<T>,
}

/// `(M^-1 B)[sway][rudder]` and `[yaw][rudder]` for a block-structured M (eq. 2).
fn rudder_accelerations<T: Real>(mass: &Matrix3<T>, actuation: &Matrix3x2<T>) -> (T, T) {
    let (m22, m23, m33) = (mass[(1, 1)], mass[(1, 2)], mass[(2, 2)]);
    let det = m22 * m33 - m23 * m23;
    let (b22, b32) = (actuation[(1, 1)], actuation[(2, 1)]);
    ((m33 * b22 - m23 * b32) / det, (m22 * b32 - m23 * b22) / det)
}

impl<T: Real> Vessel<T> {
    /// Builds a vessel from `M` (added mass included), `D` and `B` (columns: thrust, rudder)
    /// about an origin on the centre line, validating them, and moves it to its pivot point.
    ///
    /// The pivot point lies at `x_P = -G[1][1] / G[2][1]`, `G = M^-1 B`; with
    /// `T = [[1,0,0],[0,1,-x_P],[0,0,1]]` (velocities at the origin = `T` velocities at the
    /// pivot point) the model there is `M_P = T' M T`, `D_P = T' D T`, `B_P = T' B`, and
    /// `M_P^-1 B_P` has a zero sway row.
    pub fn from_matrices(
        mass: Matrix3<T>,
        damping: Matrix3<T>,
        actuation: Matrix3x2<T>,
        frame: Frame,
    ) -> Result<Self, Error> {
        check_entries("mass", mass.as_slice(), 3)?;
        check_entries("damping", damping.as_slice(), 3)?;
        check_entries("actuation", actuation.as_slice(), 3)?;
        check_mass(&mass)?;
        // A negative diagonal is the usual slip of entering SNAME derivatives (Y_v < 0) as D.
        for index in 0..3 {
            let value = damping[(index, index)];
            if value < T::zero() {
                return Err(Error::NegativeDamping { index, value: to_f64(value) });
            }
        }
        // Assumption 2 (port-starboard symmetry) gives the zero pattern of eq. (2).
        for &(row, col) in &STRUCTURAL_ZEROS {
            check_zero("mass", row, col, mass[(row, col)], &mass)?;
            check_zero("damping", row, col, damping[(row, col)], &damping)?;
        }
        // Thrust acts in surge only, the rudder in sway and yaw only (each against the size of
        // its own column).
        let thrust_scale = actuation[(0, 0)].abs();
        let rudder_scale = actuation[(1, 1)].abs().max(actuation[(2, 1)].abs());
        for &(row, col, scale) in &[(0, 1, rudder_scale), (1, 0, thrust_scale), (2, 0, thrust_scale)] {
            let value = actuation[(row, col)];
            if value.abs() > c::<T>(1e-12) * scale {
                return Err(Error::NotPortStarboardSymmetric {
                    matrix: "actuation",
                    row,
                    col,
                    value: to_f64(value),
                });
            }
        }
        if actuation[(0, 0)] == T::zero() {
            return Err(Error::NoThrust { b11: 0.0 });
        }
        let (sway, yaw) = rudder_accelerations(&mass, &actuation);
        if !(yaw.abs() > T::zero()) || !(sway / yaw).is_finite() {
            return Err(Error::NoPivotPoint { yaw_per_rudder: to_f64(yaw) });
        }
        let x_p = -sway / yaw;
        // Moving the model to x_p mixes m22 x_p^2 into m33 (T' M T), so the sway-yaw determinant
        // at the pivot is a difference of terms (x_p / rho)^2 times larger than itself: far away,
        // it cancels to nothing and the model there is noise. Such a pivot point also means the
        // rudder makes almost no yaw moment for its sway force; refuse it.
        let limit = c::<T>(MAX_PIVOT_RADII) * (mass[(2, 2)] / mass[(1, 1)]).sqrt();
        if !(x_p.abs() <= limit) {
            return Err(Error::PivotTooFar { pivot_offset_m: to_f64(x_p), limit_m: to_f64(limit) });
        }
        let pivot_offset_m = match frame {
            Frame::Centre => x_p,
            // A pivot-frame model rounded by hand leaves a small residual offset: accept it up
            // to 1e-4 yaw radii of gyration (25 um for the LAUV) and move by it all the same,
            // so that the stored model has exactly no sway from the rudder.
            Frame::Pivot if x_p.abs() <= c::<T>(1e-4) * (mass[(2, 2)] / mass[(1, 1)]).sqrt() => x_p,
            Frame::Pivot => return Err(Error::NotAtPivot { pivot_offset_m: to_f64(x_p) }),
        };
        let mut t = Matrix3::identity();
        t[(1, 2)] = -pivot_offset_m;
        let tt = t.transpose();
        Self::assemble(tt * mass * t, tt * damping * t, tt * actuation, pivot_offset_m)
    }

    /// A vessel from the model at its pivot point exactly as [`Vessel::mass`],
    /// [`Vessel::damping`] and [`Vessel::actuation`] return it, with the
    /// [`Vessel::pivot_offset_m`] it was moved by: restores a saved vessel bit for bit (its
    /// matrices, inverse mass and coefficients are computed from the same numbers by the same
    /// code as when it was built). [`Vessel::from_matrices`] with [`Frame::Pivot`] would move
    /// the model again by the rounding residual of its pivot point, and forget the offset.
    ///
    /// The matrices are validated as by [`Vessel::from_matrices`] with [`Frame::Pivot`]; the
    /// zeros of eq. (2) are then made exact and `M` exactly symmetric, as there (a saved model
    /// has them so already). The sign of D's diagonal is not checked: moving D to the pivot point
    /// mixes d22, d23 and d32 into d33, which a valid vessel may have negative there. Fails if
    /// `pivot_offset_m` is not finite.
    pub fn from_pivot_model(
        mass: Matrix3<T>,
        damping: Matrix3<T>,
        actuation: Matrix3x2<T>,
        pivot_offset_m: T,
    ) -> Result<Self, Error> {
        finite("pivot offset (m)", pivot_offset_m)?;
        // Validated as by `from_matrices`, but for the sign of D's diagonal (see above).
        let mut unsigned = damping;
        for i in 0..3 {
            unsigned[(i, i)] = unsigned[(i, i)].abs();
        }
        Self::from_matrices(mass, unsigned, actuation, Frame::Pivot)?;
        Self::assemble(mass, damping, actuation, pivot_offset_m)
    }

    /// Checks a restored (deserialised) vessel: its pivot model is valid and its derived parts
    /// (inverse mass, coefficients) are exactly those [`Vessel::from_pivot_model`] computes.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        let rebuilt = Self::from_pivot_model(self.mass, self.damping, self.actuation, self.pivot_offset_m)?;
        if rebuilt != *self {
            return Err(Error::InvalidParameter {
                name: "vessel inverse mass or coefficients",
                value: to_f64(self.pivot_offset_m),
                expected: "those of its pivot model (the saved vessel was altered)",
            });
        }
        Ok(())
    }

    /// The same vessel with its mass matrix times `mass_scale` and its damping times
    /// `damping_scale` (each finite and > 0): a plant that differs from the model. Scaling M
    /// leaves `M^-1 B` scaled, so the pivot point does not move.
    pub fn scaled(&self, mass_scale: T, damping_scale: T) -> Result<Self, Error> {
        crate::error::positive("mass scale", mass_scale)?;
        crate::error::positive("damping scale", damping_scale)?;
        Self::from_pivot_model(self.mass * mass_scale, self.damping * damping_scale, self.actuation, self.pivot_offset_m)
    }

    /// The vessel of a model already at its pivot point, with exact zeros and symmetry: the
    /// inverse mass, the coefficients and their checks.
    fn assemble(
        mut mass_p: Matrix3<T>,
        mut damping_p: Matrix3<T>,
        mut actuation_p: Matrix3x2<T>,
        pivot_offset_m: T,
    ) -> Result<Self, Error> {
        // Exact symmetry (T' M T is symmetric in exact arithmetic; keep it so in floats).
        let m23 = (mass_p[(1, 2)] + mass_p[(2, 1)]) * c(0.5);
        mass_p[(1, 2)] = m23;
        mass_p[(2, 1)] = m23;
        // The zeros of eq. (2), exact: the checks let entries through up to 1e-12 of their
        // neighbours (a model rounded by hand), and the plant skips these entries.
        for &(row, col) in &STRUCTURAL_ZEROS {
            mass_p[(row, col)] = T::zero();
            damping_p[(row, col)] = T::zero();
        }
        for &(row, col) in &[(0, 1), (1, 0), (2, 0)] {
            actuation_p[(row, col)] = T::zero();
        }
        // (Its entries at the zeros of M are never read: the plant uses the blocks only.)
        let mass_inv = mass_p
            .try_inverse()
            .ok_or(Error::MassNotPositiveDefinite { minor: "det M", value: 0.0 })?;
        let coefficients = coefficients_of(&mass_p, &damping_p, &actuation_p);
        // Finite inputs can still overflow or underflow on the way (entries near 1e300 or
        // 1e-300); refuse a model whose derived numbers are not finite and non-zero where
        // they divide.
        let k = &coefficients;
        for (what, x) in [
            ("pivot offset (m)", pivot_offset_m),
            ("det = m22 m33 - m23^2 at the pivot", k.det),
            ("X1", k.x1),
            ("X2", k.x2),
            ("Y1", k.y1),
            ("Y2", k.y2),
            ("tau_u per unit thrust", k.tau_u_per_thrust),
            ("tau_r per unit rudder", k.tau_r_per_rudder),
        ] {
            finite(what, x)?;
        }
        check_entries("mass (at the pivot)", mass_p.as_slice(), 3)?;
        check_entries("damping (at the pivot)", damping_p.as_slice(), 3)?;
        check_entries("inverse mass", mass_inv.as_slice(), 3)?;
        if k.tau_u_per_thrust == T::zero() || k.tau_r_per_rudder == T::zero() {
            return Err(Error::InvalidParameter {
                name: "actuation (thrust or rudder effect at the pivot)",
                value: 0.0,
                expected: "non-zero (it underflowed)",
            });
        }
        Ok(Self { mass: mass_p, damping: damping_p, actuation: actuation_p, mass_inv, pivot_offset_m, coefficients })
    }

    /// The LAUV (OceanScan / LSTS) of the paper's case study, from `data/vessels/lauv.toml`
    /// (the one public coefficient set; sources listed there), given at its centre and moved to
    /// its pivot point, 0.154 m ahead.
    pub fn lauv() -> Result<Self, Error> {
        // M = M_RB + M_A: m = 18 kg, X_udot = -1, Y_vdot = -16, Iz - N_rdot = 2.1 kg m^2.
        let mass = Matrix3::new(c(19.0), c(0.0), c(0.0), c(0.0), c(34.0), c(0.0), c(0.0), c(0.0), c(2.1));
        // D = -[[X_u, 0, 0], [0, Y_v, Y_r], [0, N_v, N_r]].
        let damping =
            Matrix3::new(c(2.4), c(0.0), c(0.0), c(0.0), c(23.0), c(-11.5), c(0.0), c(3.1), c(9.7));
        // Thrust (N); fin force 19.2 N/rad at x = -0.4 m, evaluated at u = 1 m/s.
        let actuation = Matrix3x2::new(c(1.0), c(0.0), c(0.0), c(19.2), c(0.0), c(-7.68));
        Self::from_matrices(mass, damping, actuation, Frame::Centre)
    }

    /// `M^-1` at the pivot point, as the plant's right-hand side uses it (computed once when
    /// the vessel is built; a restatement of the step elsewhere, such as the batch engine's
    /// SIMD lanes, needs these exact numbers).
    #[inline(always)]
    pub fn mass_inv(&self) -> &Matrix3<T> {
        &self.mass_inv
    }

    /// Mass matrix at the pivot point (kg, kg m, kg m^2). The entries that eq. (2) makes zero
    /// are exactly zero, whatever tiny values (below 1e-12 of their neighbours) were given.
    pub fn mass(&self) -> &Matrix3<T> {
        &self.mass
    }

    /// Damping matrix at the pivot point, with the zeros of eq. (2) exact as in [`Vessel::mass`].
    pub fn damping(&self) -> &Matrix3<T> {
        &self.damping
    }

    /// Actuation matrix at the pivot point (columns: thrust, rudder); thrust acts in surge
    /// only and the rudder in sway and yaw only, exactly (entries below 1e-12 of their column
    /// are set to zero).
    pub fn actuation(&self) -> &Matrix3x2<T> {
        &self.actuation
    }

    /// How far the pivot point lies ahead of the origin the matrices were given about (m).
    pub fn pivot_offset_m(&self) -> T {
        self.pivot_offset_m
    }

    /// How far the point `x_m` ahead of the origin the matrices were given about (m; the centre
    /// of gravity for [`Vessel::lauv`], an antenna 0.3 m ahead of it at `x_m = 0.3`) lies ahead
    /// of the pivot point: `x_m - pivot_offset_m` (m), the offset of
    /// [`VesselState::at_point`] and [`VesselState::pivot_from_point`].
    pub fn offset_from_pivot_m(&self, x_m: T) -> T {
        x_m - self.pivot_offset_m
    }

    /// The vessel a controller believes in: the pivot-point model whose coefficients are `k`
    /// (the pivot offset, which the coefficients do not keep, is 0). A controller keeps only
    /// its [`Coefficients`]; this rebuilds the model they stand for, for a check that flies it
    /// ([`crate::sampled_loop`]) or for saving the controller.
    pub fn believed(k: &Coefficients<T>) -> Result<Self, Error> {
        let z = T::zero();
        let mass = Matrix3::new(k.m11, z, z, z, k.m22, k.m23, z, k.m23, k.m33);
        let damping = Matrix3::new(k.d11, z, z, z, k.d22, k.d23, z, k.d32, k.d33);
        let actuation = Matrix3x2::new(k.b11, z, z, k.b22, z, k.b32);
        Self::from_pivot_model(mass, damping, actuation, z)
    }

    /// The coefficients of eq. (3) and Appendix I.
    pub fn coefficients(&self) -> &Coefficients<T> {
        &self.coefficients
    }

    /// Model inputs `[tau_u, tau_r]` of eq. (3) from physical inputs `f = [thrust, rudder]`.
    pub fn tau_from_f(&self, f: &Vector2<T>) -> Vector2<T> {
        let k = &self.coefficients;
        Vector2::new(f.x * k.tau_u_per_thrust, f.y * k.tau_r_per_rudder)
    }

    /// Physical inputs `f = [thrust, rudder]` from model inputs `[tau_u, tau_r]`.
    pub fn f_from_tau(&self, tau: &Vector2<T>) -> Vector2<T> {
        let k = &self.coefficients;
        Vector2::new(tau.x / k.tau_u_per_thrust, tau.y / k.tau_r_per_rudder)
    }

    /// Right-hand side of eq. (1) for `y = [x, y, psi, u_r, v_r, r]`, physical inputs `f` and a
    /// constant current `current_m_s` (NED):
    /// `eta' = R(psi) nu_r + V`, `nu_r' = M^-1 (B f - C(nu_r) nu_r - D nu_r)`, with
    /// `C(nu) = [[0, 0, -(m22 v + m23 r)], [0, 0, m11 u], [m22 v + m23 r, -m11 u, 0]]`.
    ///
    /// This works from the matrices, not from the coefficients of eq. (3), so that the
    /// controller (which uses the coefficients) is tested against an independent form.
    #[inline]
    pub fn derivative(&self, y: &Vector6<T>, f: &Vector2<T>, current_m_s: &Vector2<T>) -> Vector6<T> {
        self.derivative_trig(y, y[2].sin_cos(), f, current_m_s)
    }

    /// [`Vessel::derivative`] with `(sin psi, cos psi)` already computed.
    ///
    /// Written out per component, in scalars: from nalgebra's 3-vectors and 3x3 products the
    /// compiler staged partial results through the stack in pairs that did not line up with
    /// the loads after them, and each such load waited for its stores (a failed store-to-load
    /// forwarding; six such loads had a quarter of the step's perf samples).
    #[inline(always)]
    pub(crate) fn derivative_trig(
        &self,
        y: &Vector6<T>,
        (s, co): (T, T),
        f: &Vector2<T>,
        current_m_s: &Vector2<T>,
    ) -> Vector6<T> {
        let (u, v, r) = (y[3], y[4], y[5]);
        let (m, d, b, mi) = (&self.mass, &self.damping, &self.actuation, &self.mass_inv);
        // C(nu) nu = [-a r, b r, a u - b v] with a = m22 v + m23 r, b = m11 u (eq. 2).
        let coriolis_a = m[(1, 1)] * v + m[(1, 2)] * r;
        let coriolis_b = m[(0, 0)] * u;
        // g = B f - C(nu) nu - D nu, then nu' = M^-1 g, without the products by the zeros
        // of eq. (2) (exact zeros, see `from_matrices`): surge apart from sway and yaw.
        let g0 = b[(0, 0)] * f.x + coriolis_a * r - d[(0, 0)] * u;
        let g1 = b[(1, 1)] * f.y - coriolis_b * r - (d[(1, 1)] * v + d[(1, 2)] * r);
        let g2 = b[(2, 1)] * f.y - (coriolis_a * u - coriolis_b * v) - (d[(2, 1)] * v + d[(2, 2)] * r);
        Vector6::new(
            u * co - v * s + current_m_s.x,
            u * s + v * co + current_m_s.y,
            r,
            mi[(0, 0)] * g0,
            mi[(1, 1)] * g1 + mi[(1, 2)] * g2,
            mi[(2, 1)] * g1 + mi[(2, 2)] * g2,
        )
    }
}

fn coefficients_of<T: Real>(m: &Matrix3<T>, d: &Matrix3<T>, b: &Matrix3x2<T>) -> Coefficients<T> {
    let (m11, m22, m23, m33) = (m[(0, 0)], m[(1, 1)], m[(1, 2)], m[(2, 2)]);
    let (d11, d22, d23, d32, d33) = (d[(0, 0)], d[(1, 1)], d[(1, 2)], d[(2, 1)], d[(2, 2)]);
    let (b11, b22, b32) = (b[(0, 0)], b[(1, 1)], b[(2, 1)]);
    let det = m22 * m33 - m23 * m23;
    Coefficients {
        m11,
        m22,
        m23,
        m33,
        d11,
        d22,
        d23,
        d32,
        d33,
        b11,
        b22,
        b32,
        det,
        x1: (m11 * m33 - m23 * m23) / det,
        x2: (d33 * m23 - d23 * m33) / det,
        y1: (m11 - m22) * m23 / det,
        y2: (d22 * m33 - d32 * m23) / det,
        tau_u_per_thrust: b11 / m11,
        tau_r_per_rudder: (m22 * b32 - m23 * b22) / det,
    }
}

/// `entries` in nalgebra's column-major order, `rows` rows.
fn check_entries<T: Real>(matrix: &'static str, entries: &[T], rows: usize) -> Result<(), Error> {
    for (i, x) in entries.iter().enumerate() {
        if !x.is_finite() {
            return Err(Error::NonFiniteEntry { matrix, row: i % rows, col: i / rows, value: to_f64(*x) });
        }
    }
    Ok(())
}

/// The scale an off-diagonal entry `[i][j]` is compared with: `sqrt(|a_ii a_jj|)`, which bounds
/// it for a positive definite matrix, so that a huge diagonal entry elsewhere cannot hide an
/// asymmetry or a coupling.
fn pair_scale<T: Real>(a: &Matrix3<T>, i: usize, j: usize) -> T {
    (a[(i, i)] * a[(j, j)]).abs().sqrt()
}

fn check_mass<T: Real>(m: &Matrix3<T>) -> Result<(), Error> {
    for &(row, col) in &[(0, 1), (0, 2), (1, 2)] {
        let (a, b) = (m[(row, col)], m[(col, row)]);
        let tol = c::<T>(1e-9) * a.abs().max(b.abs()).max(pair_scale(m, row, col));
        if (a - b).abs() > tol {
            return Err(Error::MassNotSymmetric { row, col, value: to_f64(a), transposed: to_f64(b) });
        }
    }
    // With the structure of eq. (2), M > 0 iff these leading minors are positive.
    let det = m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(2, 1)];
    for (minor, value) in [("m11", m[(0, 0)]), ("m22", m[(1, 1)]), ("m22*m33 - m23^2", det)] {
        if !(value > T::zero()) {
            return Err(Error::MassNotPositiveDefinite { minor, value: to_f64(value) });
        }
    }
    Ok(())
}

fn check_zero<T: Real>(
    matrix: &'static str,
    row: usize,
    col: usize,
    value: T,
    whole: &Matrix3<T>,
) -> Result<(), Error> {
    if value.abs() > c::<T>(1e-12) * pair_scale(whole, row, col) {
        Err(Error::NotPortStarboardSymmetric { matrix, row, col, value: to_f64(value) })
    } else {
        Ok(())
    }
}
