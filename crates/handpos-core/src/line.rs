//! The straight reference line of Sections IV-V.

use nalgebra::{Matrix2, Vector2};

use crate::error::{finite, positive, Error};
use crate::Real;

/// A straight line traversed at constant speed: `p_d(t) = start_m + speed_m_s t (cos chi, sin chi)`.
///
/// The paper works with the line along the NED x-axis from the origin (Section IV, "without loss
/// of generality"); the controller works in this line's frame (x along the line, y across it to
/// starboard), where the paper's equations hold as printed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line<T: Real> {
    start_m: Vector2<T>,
    course_rad: T,
    speed_m_s: T,
    /// `R(chi)`: line frame to NED.
    rotation: Matrix2<T>,
}

impl<T: Real> Line<T> {
    /// A line from `start_m` (NED, reached at t = 0) along `course_rad` at `speed_m_s` (> 0).
    pub fn new(start_m: Vector2<T>, course_rad: T, speed_m_s: T) -> Result<Self, Error> {
        finite("line start x (m)", start_m.x)?;
        finite("line start y (m)", start_m.y)?;
        finite("line course (rad)", course_rad)?;
        positive("line speed (m/s)", speed_m_s)?;
        let (s, c) = course_rad.sin_cos();
        Ok(Self { start_m, course_rad, speed_m_s, rotation: Matrix2::new(c, -s, s, c) })
    }

    /// The paper's line: along NED x from the origin at `speed_m_s`.
    pub fn along_x(speed_m_s: T) -> Result<Self, Error> {
        Self::new(Vector2::zeros(), T::zero(), speed_m_s)
    }

    /// Start point (NED, m).
    pub fn start_m(&self) -> Vector2<T> {
        self.start_m
    }

    /// Course chi (rad, NED).
    pub fn course_rad(&self) -> T {
        self.course_rad
    }

    /// Speed along the line, `u_d` (m/s).
    #[inline]
    pub fn speed_m_s(&self) -> T {
        self.speed_m_s
    }

    /// `R(chi)`, from the line frame to NED.
    #[inline]
    pub fn rotation(&self) -> &Matrix2<T> {
        &self.rotation
    }

    /// The reference point at time `t_s` (NED, m).
    #[inline]
    pub fn point(&self, t_s: T) -> Vector2<T> {
        self.start_m + self.rotation.column(0) * (self.speed_m_s * t_s)
    }

    /// A NED point in the line frame (along, across).
    #[inline]
    pub fn to_line_frame(&self, p_ned: &Vector2<T>) -> Vector2<T> {
        self.rotation.tr_mul(&(p_ned - self.start_m))
    }

    /// A line-frame vector in NED.
    #[inline]
    pub fn vector_to_ned(&self, v_line: &Vector2<T>) -> Vector2<T> {
        self.rotation * v_line
    }

    /// A NED vector in the line frame.
    #[inline]
    pub fn vector_to_line(&self, v_ned: &Vector2<T>) -> Vector2<T> {
        self.rotation.tr_mul(v_ned)
    }
}
