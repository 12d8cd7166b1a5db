//! The straight reference line of Sections IV-V.

use nalgebra::{Matrix2, Vector2};

use crate::error::{finite, finite_time, positive, Error};
use crate::real::{c, Real};

/// A straight line traversed at constant speed:
/// `p_d(t) = start_m + speed_m_s (t - t0_s) (cos chi, sin chi)`.
///
/// The paper works with the line along the NED x-axis from the origin, reached at t = 0
/// (Section IV, "without loss of generality"); the controller works in this line's frame
/// (x along the line, y across it to starboard), where the paper's equations hold as printed.
///
/// Times are `f64` whatever the working precision `T`: the controller is given the clock of
/// the vehicle, and f32 cannot resolve a 20 ms step at t = 1e5 s (its spacing there is 7.8 ms).
/// Only the time since the line's origin, `t - t0_s`, is turned into `T`.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line<T: Real> {
    start_m: Vector2<T>,
    course_rad: T,
    speed_m_s: T,
    /// The time at which the reference point is at `start_m` (s, the controller's clock).
    t0_s: f64,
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
        Ok(Self { start_m, course_rad, speed_m_s, t0_s: 0.0, rotation: Matrix2::new(c, -s, s, c) })
    }

    /// The same line with its reference point at `start_m` at time `t0_s` (s) of the clock the
    /// controller is updated with: an autopilot whose clock reads 3600 s at the start of the
    /// leg gives `t0_s = 3600`, and the along-track error starts at 0, not at -3600 u_d.
    pub fn with_time_origin(mut self, t0_s: f64) -> Result<Self, Error> {
        self.t0_s = finite_time("line time origin t0 (s)", t0_s)?;
        Ok(self)
    }

    /// Checks a restored (deserialised) line as [`Line::new`] and [`Line::with_time_origin`]
    /// check a new one, its rotation exactly theirs.
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        let rebuilt = Self::new(self.start_m, self.course_rad, self.speed_m_s)?.with_time_origin(self.t0_s)?;
        if rebuilt != *self {
            return Err(Error::InvalidParameter {
                name: "line rotation",
                value: crate::real::to_f64(self.course_rad),
                expected: "R(course) of the line's course (the saved line was altered)",
            });
        }
        Ok(())
    }

    /// The time at which the reference point is at the start (s).
    pub fn t0_s(&self) -> f64 {
        self.t0_s
    }

    /// Time since the line's origin, `t_s - t0_s`, in the working precision (s).
    #[inline(always)]
    pub fn elapsed(&self, t_s: f64) -> T {
        c(t_s - self.t0_s)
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
    pub fn point(&self, t_s: f64) -> Vector2<T> {
        self.point_after(self.elapsed(t_s))
    }

    /// The reference point `elapsed_s` after the line's origin (NED, m).
    #[inline(always)]
    pub(crate) fn point_after(&self, elapsed_s: T) -> Vector2<T> {
        self.start_m + self.rotation.column(0) * (self.speed_m_s * elapsed_s)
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
