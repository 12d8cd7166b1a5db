//! Curved reference paths parametrised by arc length: straight segments, circular arcs and
//! circles, waypoint polylines with rounded corners, and Catmull-Rom splines; and a time
//! reference moving along any of them at constant speed.
//!
//! The paper treats a straight line (Section IV) but its feedback linearisation, eq. (9), takes
//! any twice-differentiable reference `p_d(t)`: its outer loop needs `p_d`, `p_d'` and `p_d''`.
//! A path here is a curve `p(s)` in NED (x north, y east, m) parametrised by its arc length `s`
//! (m from the path's start), so that `|dp/ds| = 1` (Fossen, *Handbook of Marine Craft
//! Hydrodynamics and Motion Control*, 2nd ed., 2021, ch. 12, path parametrisation). At each `s`
//! a [`PathPoint`] gives:
//! - the position `p(s)`;
//! - the unit tangent `t = dp/ds = (cos chi, sin chi)`, `chi` the course (rad, NED: clockwise
//!   from north). The course is *unwrapped*: continuous in `s`, so that a circle's course gains
//!   `2 pi` per lap and `dchi/ds` never sees a jump of `2 pi`;
//! - the signed curvature `kappa = dchi/ds` (1/m), `> 0` turning to starboard (course
//!   increasing, clockwise seen from above with north up), and for a curve given by a parameter
//!   `u`, `kappa = (x' y'' - y' x'') / (x'^2 + y'^2)^(3/2)` (Fossen 2021, ch. 12);
//! - with the normal `n = (-sin chi, cos chi)`, the tangent rotated +90 deg (to starboard of
//!   the direction of travel), the Frenet relation `dt/ds = kappa n`.
//!
//! **Time reference** ([`PathReference`]): a point moving along the path at constant speed
//! `u_d` from `s0_m` at `t0_s` has `s(t) = s0 + u_d (t - t0)` and
//! `p_d = p(s)`, `p_d' = u_d t`, `p_d'' = u_d^2 kappa n`: what eq. (9)'s feed-forward needs.
//! Where the curvature jumps (a straight joining an arc, the joints of a spline) `p_d''` jumps
//! with it: the reference is then twice differentiable piecewise, with bounded `p_d''`.
//!
//! **Projection** ([`Path::nearest`], for path following): the point of the path nearest a
//! position `h` solves `f(s) = (p(s) - h) . t(s) = 0`, with
//! `f'(s) = 1 + kappa (p - h) . n = 1 - kappa e`, `e = (h - p) . n` the signed cross-track
//! distance (> 0 to starboard). Newton's method on `s` from a hint (the previous `s`), bounded
//! to a window around it, is local and takes a few iterations per step. The root is unique in
//! the window when the position lies in the *tube* `|e| < 1 / |kappa|` over the whole window,
//! where `f' > 0` and `f` is strictly increasing (the radius of curvature bounds the tube in
//! which the path-following parametrisation is valid; Maghenem et al., arXiv 1704.00573). Out
//! of the tube (beyond the centre of a turn) the nearest point can jump, and Newton is not
//! guaranteed: the result then says it did not converge.
//!
//! **Ends**: an open path goes on beyond both ends along its end tangents (straight, zero
//! curvature), as [`crate::Waypoints`] goes on along its last leg: a reference that must keep
//! moving (Assumption 7) then stays defined, and so does the projection near the ends.
//!
//! Kinds:
//! - [`Segment`]: a straight segment, `p(s) = a + s t`;
//! - [`Arc`]: a circular arc of radius `R` about a centre `c`, the point at *position angle*
//!   `theta` (from north, clockwise) being `c + R (cos theta, sin theta)`; clockwise (seen from
//!   above) `theta(s) = theta0 + s/R`, `chi = theta + pi/2`, `kappa = +1/R`; counter-clockwise
//!   `theta(s) = theta0 - s/R`, `chi = theta - pi/2`, `kappa = -1/R`. [`Circle`] is a full
//!   closed lap that wraps (any `s`, laps counted by the course);
//! - [`RoundedWaypoints`]: the polyline of waypoints with each inner corner, of turn
//!   `a = chi_out - chi_in` (wrapped to `(-pi, pi)`), replaced by an arc of radius `R` tangent to
//!   both legs. The arc starts and ends at the tangent length `R tan(|a|/2)` from the waypoint
//!   along each leg, and its length is `R |a|`, so the path is shorter than the polyline by
//!   `sum(2 R tan(|a|/2) - R |a|)`; the arc passes the waypoint at `R (1/cos(a/2) - 1)`. A radius
//!   whose tangent length exceeds half of either adjacent leg is refused (the arcs of two
//!   corners would overlap). Position and tangent are continuous, the curvature jumps between
//!   0 and `+-1/R`;
//! - [`Spline`]: a Catmull-Rom spline through points (Catmull, Rom 1974), uniform, centripetal
//!   (Yuksel, Schaefer, Keyser 2011: no cusps or self-intersections within a piece) or chordal,
//!   as cubic Hermite pieces. With knot intervals `d_i = |P_(i+1) - P_i|^alpha` (`alpha` = 0,
//!   1/2, 1) the tangent at `P_i` is the derivative of the quadratic through `P_(i-1), P_i,
//!   P_(i+1)` (Barry, Goldman 1988):
//!   `m_i = (d_i (P_i - P_(i-1))/d_(i-1) + d_(i-1) (P_(i+1) - P_i)/d_i) / (d_(i-1) + d_i)`,
//!   with the end points reflected (`P_(-1) = 2 P_0 - P_1`, so `m_0 = (P_1 - P_0)/d_0`). Piece `i`
//!   is `p(u) = h00 P_i + h10 d_i m_i + h01 P_(i+1) + h11 d_i m_(i+1)`, `u in [0, 1]`, the Hermite
//!   basis `h00 = 2u^3 - 3u^2 + 1`, `h10 = u^3 - 2u^2 + u`, `h01 = -2u^3 + 3u^2`,
//!   `h11 = u^3 - u^2`. It passes through every point with a continuous tangent (C1; the
//!   curvature jumps at the points). Its arc length `S(u) = int_0^u |p'(v)| dv` is tabulated
//!   per piece at `u_j = j / SPLINE_INTERVALS` by 5-point Gauss-Legendre quadrature on each
//!   interval (Abramowitz, Stegun 25.4.30), and `u(s)` is found by Newton's method on
//!   `S(u) - s` (derivative `|p'(u)|`) within the interval, the same quadrature giving `S`
//!   between `u_j` and `u`, from the cubic Hermite interpolant of the inverse `u(S)` (slopes
//!   `1/|p'(u_j)|`): the path then moves at `|dp/ds| = 1` to the quadrature's accuracy.
//!
//! **Conditions**: a vehicle at speed `U` on a piece of curvature `kappa` must turn at
//! `r = U kappa` ([`yaw_rate_for_curvature_rad_s`]); [`Path::piece`] gives each straight, arc
//! or spline piece with its largest `|kappa|` (smallest radius), so that a check can report
//! per piece what the fins must give.
//!
//! No allocation: the paths borrow their points, and the rounded corners and the spline keep
//! their per-piece tables in slices the caller provides ([`RoundedLeg`], [`SplinePiece`]).
//! [`OwnedPath`] holds any of them with its points and tables in fixed-capacity arrays (at most
//! [`MAX_PATH_POINTS`]), with no lifetime, for a simulator or a binding (and with the `serde`
//! feature it is saved as what it was built from, a [`PathSpec`], and rebuilt and checked
//! from it).
//! The paper's straight line is [`crate::Line`]; the simulator flies a path with either
//! controller through [`crate::curve`] ([`crate::Simulator::on_path`]), and
//! [`crate::curve_tracking`] is the tracking law written in NED for a caller with its own loop.
//!
//! **For the controller that flies it** ([`crate::curve_tracking`]): with
//! eq. (9), `xi_34' = mu` for the hand position's velocity relative to the water, and the
//! error `e = h - p_d` moves with the ground velocity, `e' = xi_34 + V - p_d'`. The outer loop
//! `mu = p_d'' - k_v (xi_34 - p_d') - k_p e - k_I int e`, written in a fixed frame (NED) with
//! the same gains on both axes, gives `e'' = mu - p_d'' + V' = -k_v (e' - V) - k_p e -
//! k_I int e + V'`: the line's error equation of eq. (12), whatever the curve. So for a
//! constant current the integral states still converge to `k_v V / k_I`, the current
//! estimate of eq. (23), and the closed loop has the polynomial of condition (15). In the
//! path's rotating frame instead, a constant current turns with the course, and the integral
//! states would have to follow a sinusoid on a circle (a steady error): per-axis gains along
//! and across a curve need that frame, and with it lose the exact current estimate.

use nalgebra::Vector2;

use crate::error::{finite, finite_time, positive, Error};
use crate::real::{c, to_f64, wrap_pi, Real};

/// A point of a path at arc length `s_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPoint<T: Real> {
    /// `p(s)`, NED (m).
    pub position_m: Vector2<T>,
    /// The unit tangent `dp/ds = (cos chi, sin chi)`.
    pub tangent: Vector2<T>,
    /// The course `chi` (rad, NED, clockwise from north), unwrapped: continuous along the path.
    pub course_rad: T,
    /// The signed curvature `dchi/ds` (1/m): `> 0` turning to starboard (course increasing).
    pub curvature_1_m: T,
    /// The arc length from the path's start (m), as asked.
    pub s_m: T,
}

impl<T: Real> PathPoint<T> {
    /// The normal `n = (-sin chi, cos chi)`: the tangent rotated +90 deg, to starboard of the
    /// direction of travel (`dt/ds = kappa n`).
    #[inline]
    pub fn normal(&self) -> Vector2<T> {
        Vector2::new(-self.tangent.y, self.tangent.x)
    }

    /// The signed cross-track distance of `position_m` from this point, `(h - p) . n` (m, > 0
    /// to starboard of the path).
    #[inline]
    pub fn cross_track_m(&self, position_m: &Vector2<T>) -> T {
        (position_m - self.position_m).dot(&self.normal())
    }

    /// The along-track offset of `position_m` from this point, `(h - p) . t` (m); 0 at the
    /// projection.
    #[inline]
    pub fn along_track_m(&self, position_m: &Vector2<T>) -> T {
        (position_m - self.position_m).dot(&self.tangent)
    }
}

/// The projection of a position on a path ([`Path::nearest`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection<T: Real> {
    /// The path's point nearest the position (locally, within the window).
    pub point: PathPoint<T>,
    /// The signed cross-track distance `(h - p) . n` (m, > 0 to starboard).
    pub cross_track_m: T,
    /// Whether Newton's method converged inside the window (false when the position is out of
    /// the tube, or its projection beyond the window: `point` is then the last iterate).
    pub converged: bool,
}

/// What a piece of a path is ([`Piece`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PieceKind {
    /// A straight segment (zero curvature).
    Straight,
    /// A circular arc of constant curvature.
    Arc,
    /// The arc that rounds the corner at waypoint `waypoint` of a [`RoundedWaypoints`] (of zero
    /// length where the legs are collinear).
    Corner {
        /// The corner's waypoint index (0-based; inner waypoints only).
        waypoint: usize,
    },
    /// A cubic piece of a [`Spline`], from point `index` to point `index + 1`.
    Spline {
        /// The index of the piece's first point.
        index: usize,
    },
}

/// One piece of a path, for the conditions: where it lies along the path and how sharply it
/// turns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Piece<T: Real> {
    /// What it is.
    pub kind: PieceKind,
    /// The arc length at its start (m).
    pub s_start_m: T,
    /// Its length (m).
    pub length_m: T,
    /// Its largest `|kappa|` (1/m): `1/R` on an arc, 0 on a straight, the maximum over the piece
    /// on a spline (sampled and refined, see [`SplinePiece`]).
    pub max_curvature_1_m: T,
}

impl<T: Real> Piece<T> {
    /// Its smallest radius of curvature, `1 / max |kappa|` (m; infinite for a straight).
    pub fn min_radius_m(&self) -> T {
        T::one() / self.max_curvature_1_m
    }

    /// The largest yaw rate the piece needs at speed `speed_m_s` along it,
    /// `U max |kappa|` ([`yaw_rate_for_curvature_rad_s`]; rad/s).
    pub fn yaw_rate_rad_s(&self, speed_m_s: T) -> T {
        yaw_rate_for_curvature_rad_s(speed_m_s, self.max_curvature_1_m)
    }
}

/// The yaw rate a point moving at `speed_m_s` along a path of curvature `curvature_1_m` turns
/// at: `r = dchi/dt = U dchi/ds = U kappa` (rad/s, > 0 to starboard). At steady state on a
/// curve the vessel's heading follows the course up to the crab angle, and its yaw rate is near
/// this; the rudder must be able to hold it at that speed.
#[inline]
pub fn yaw_rate_for_curvature_rad_s<T: Real>(speed_m_s: T, curvature_1_m: T) -> T {
    speed_m_s * curvature_1_m
}

/// A path parametrised by arc length (module documentation).
pub trait Path<T: Real> {
    /// Its length (m): of one lap for a closed path.
    fn length_m(&self) -> T;

    /// Whether it is closed (a [`Circle`]): `s` then runs on over further laps, and the course
    /// gains one turn per lap.
    fn is_closed(&self) -> bool {
        false
    }

    /// The point at arc length `s_m` (m from the start). Beyond the ends of an open path, on the
    /// straight extensions along its end tangents; any `s` on a closed one. A NaN `s` gives a
    /// NaN point.
    fn point_at(&self, s_m: T) -> PathPoint<T>;

    /// The number of pieces ([`Path::piece`]).
    fn piece_count(&self) -> usize;

    /// Piece `index` (in order along the path); `None` past the last.
    fn piece(&self, index: usize) -> Option<Piece<T>>;

    /// The leg of the path at arc length `s_m`, for a record of a run leg by leg: on
    /// [`RoundedWaypoints`] the leg of the polyline, the arc that turns onto it counted with it
    /// (as a sharp corner's overshoot falls on the leg after the corner); on a [`Spline`] the
    /// piece from point `i` to point `i + 1`; 0 on the other kinds. Before the start the first,
    /// beyond the end the last.
    fn leg_at(&self, s_m: T) -> usize {
        let _ = s_m;
        0
    }

    /// The smallest radius of curvature over all pieces (m; infinite for a straight path).
    fn min_radius_m(&self) -> T {
        let mut kappa = T::zero();
        for i in 0..self.piece_count() {
            if let Some(p) = self.piece(i) {
                kappa = kappa.max(p.max_curvature_1_m);
            }
        }
        T::one() / kappa
    }

    /// The point nearest `position_m`, searched within `[hint_s_m - window_m, hint_s_m +
    /// window_m]` (m) from the hint (the previous projection): Newton's method on
    /// `f(s) = (p(s) - h) . t(s)`, `f'(s) = 1 - kappa e` (module documentation), each step kept
    /// in the window (of `|window_m|`). Unique in the window when `h` is in the tube
    /// `|e| < 1/|kappa|` over it. A NaN input gives a NaN point, not converged; nothing panics.
    fn nearest(&self, position_m: &Vector2<T>, hint_s_m: T, window_m: T) -> Projection<T> {
        newton_projection(self, position_m, hint_s_m, window_m)
    }
}

/// A path borrowed: what it borrows is the path (`PathReference::new(&spline, ..)`).
impl<T: Real, P: Path<T> + ?Sized> Path<T> for &P {
    fn length_m(&self) -> T {
        (**self).length_m()
    }
    fn is_closed(&self) -> bool {
        (**self).is_closed()
    }
    #[inline]
    fn point_at(&self, s_m: T) -> PathPoint<T> {
        (**self).point_at(s_m)
    }
    fn piece_count(&self) -> usize {
        (**self).piece_count()
    }
    fn piece(&self, index: usize) -> Option<Piece<T>> {
        (**self).piece(index)
    }
    fn min_radius_m(&self) -> T {
        (**self).min_radius_m()
    }
    fn leg_at(&self, s_m: T) -> usize {
        (**self).leg_at(s_m)
    }
    fn nearest(&self, position_m: &Vector2<T>, hint_s_m: T, window_m: T) -> Projection<T> {
        (**self).nearest(position_m, hint_s_m, window_m)
    }
}

/// Newton's method for [`Path::nearest`] on any path.
fn newton_projection<T: Real, P: Path<T> + ?Sized>(path: &P, h: &Vector2<T>, hint_s_m: T, window_m: T) -> Projection<T> {
    let window_m = window_m.abs();
    let lo = hint_s_m - window_m;
    let hi = hint_s_m + window_m;
    let mut s = hint_s_m;
    let mut point = path.point_at(s);
    // A step below a few ulps of s (or of the path's length, for s near 0) is convergence.
    let tolerance = T::default_epsilon() * c(16.0) * (s.abs() + path.length_m() + window_m);
    let mut converged = false;
    for _ in 0..MAX_PROJECTION_ITERATIONS {
        let offset = point.position_m - h;
        let f = offset.dot(&point.tangent);
        let slope = T::one() + point.curvature_1_m * offset.dot(&point.normal());
        // Out of the tube (slope <= 0) Newton would step the wrong way: take a gradient step
        // of the squared distance instead (f' = 1, exact on a straight).
        let slope = if slope > c(0.1) { slope } else { T::one() };
        let next = (s - f / slope).clamp(lo, hi);
        let step = (next - s).abs();
        s = next;
        point = path.point_at(s);
        if step <= tolerance {
            converged = true;
            break;
        }
    }
    // Clamped at the window's edge with the projection beyond it: not the local minimum.
    if converged && (s == lo || s == hi) && window_m > T::zero() {
        let f = (point.position_m - h).dot(&point.tangent);
        converged = f.abs() <= tolerance * c(1e3);
    }
    Projection { point, cross_track_m: point.cross_track_m(h), converged }
}

/// The most Newton iterations of a projection: from a hint a step's travel away, 3 or 4 reach
/// the rounding of `s` inside the tube.
const MAX_PROJECTION_ITERATIONS: usize = 32;

/// The point at distance `s_m` along the straight line from `start_m` with unit tangent
/// `tangent` and course `course_rad`.
#[inline]
fn straight_point<T: Real>(start_m: Vector2<T>, tangent: Vector2<T>, course_rad: T, along_m: T, s_m: T) -> PathPoint<T> {
    PathPoint { position_m: start_m + tangent * along_m, tangent, course_rad, curvature_1_m: T::zero(), s_m }
}

/// Fails with [`Error::InvalidWaypoint`] unless every point is finite and differs from the
/// previous one, and there are at least 2.
fn check_points<T: Real>(points_m: &[Vector2<T>]) -> Result<(), Error> {
    if points_m.len() < 2 {
        return Err(Error::InvalidParameter { name: "number of path points", value: points_m.len() as f64, expected: ">= 2" });
    }
    for (index, p) in points_m.iter().enumerate() {
        for (name, x) in [("path point north x (m)", p.x), ("path point east y (m)", p.y)] {
            if !x.is_finite() {
                return Err(Error::InvalidWaypoint { index, name, value: to_f64(x), expected: "finite" });
            }
        }
        if index > 0 {
            let d = (p - points_m[index - 1]).norm();
            if !(d > T::zero() && d.is_finite()) {
                return Err(Error::InvalidWaypoint {
                    index,
                    name: "distance from the previous path point (m)",
                    value: to_f64(d),
                    expected: "> 0 and finite (consecutive points distinct)",
                });
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Straight segment

/// A straight segment from `start_m` to `end_m`: `p(s) = start + s t` (extended beyond both
/// ends).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment<T: Real> {
    start_m: Vector2<T>,
    tangent: Vector2<T>,
    course_rad: T,
    length_m: T,
}

impl<T: Real> Segment<T> {
    /// From `start_m` to `end_m` (NED, m; finite and distinct).
    pub fn new(start_m: Vector2<T>, end_m: Vector2<T>) -> Result<Self, Error> {
        check_points(&[start_m, end_m])?;
        let d = end_m - start_m;
        let length_m = d.norm();
        Ok(Self { start_m, tangent: d / length_m, course_rad: d.y.atan2(d.x), length_m })
    }

    /// From `start_m` along `course_rad` (rad, NED) for `length_m` (m, > 0).
    pub fn along(start_m: Vector2<T>, course_rad: T, length_m: T) -> Result<Self, Error> {
        finite("segment start x (m)", start_m.x)?;
        finite("segment start y (m)", start_m.y)?;
        finite("segment course (rad)", course_rad)?;
        positive("segment length (m)", length_m)?;
        let (s, co) = course_rad.sin_cos();
        Ok(Self { start_m, tangent: Vector2::new(co, s), course_rad, length_m })
    }

    /// Its start (NED, m).
    pub fn start_m(&self) -> Vector2<T> {
        self.start_m
    }

    /// Its course (rad).
    pub fn course_rad(&self) -> T {
        self.course_rad
    }
}

impl<T: Real> Path<T> for Segment<T> {
    fn length_m(&self) -> T {
        self.length_m
    }

    #[inline]
    fn point_at(&self, s_m: T) -> PathPoint<T> {
        straight_point(self.start_m, self.tangent, self.course_rad, s_m, s_m)
    }

    fn piece_count(&self) -> usize {
        1
    }

    fn piece(&self, index: usize) -> Option<Piece<T>> {
        (index == 0).then(|| Piece {
            kind: PieceKind::Straight,
            s_start_m: T::zero(),
            length_m: self.length_m,
            max_curvature_1_m: T::zero(),
        })
    }

    /// Closed form: `s = (h - start) . t`, clamped to the window.
    fn nearest(&self, position_m: &Vector2<T>, hint_s_m: T, window_m: T) -> Projection<T> {
        let s = (position_m - self.start_m).dot(&self.tangent);
        let window_m = window_m.abs();
        let lo = hint_s_m - window_m;
        let hi = hint_s_m + window_m;
        let converged = s >= lo && s <= hi;
        let point = self.point_at(s.clamp(lo, hi));
        Projection { point, cross_track_m: point.cross_track_m(position_m), converged }
    }
}

// ---------------------------------------------------------------------------------------------
// Arcs and circles

/// The geometry shared by [`Arc`] and [`Circle`].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Round<T: Real> {
    centre_m: Vector2<T>,
    radius_m: T,
    start_angle_rad: T,
    /// +1 clockwise (starboard turn), -1 counter-clockwise.
    sign: T,
}

impl<T: Real> Round<T> {
    fn new(centre_m: Vector2<T>, radius_m: T, start_angle_rad: T, clockwise: bool) -> Result<Self, Error> {
        finite("arc centre x (m)", centre_m.x)?;
        finite("arc centre y (m)", centre_m.y)?;
        positive("arc radius (m)", radius_m)?;
        finite("arc start angle (rad)", start_angle_rad)?;
        Ok(Self { centre_m, radius_m, start_angle_rad, sign: if clockwise { T::one() } else { -T::one() } })
    }

    /// `theta = theta0 + sign s/R`; `p = c + R (cos, sin)(theta)`, `t = sign (-sin, cos)(theta)`,
    /// `chi = theta + sign pi/2`, `kappa = sign/R`.
    #[inline]
    fn point(&self, s_m: T) -> PathPoint<T> {
        let theta = self.start_angle_rad + self.sign * s_m / self.radius_m;
        let (sin, cos) = theta.sin_cos();
        PathPoint {
            position_m: self.centre_m + Vector2::new(cos, sin) * self.radius_m,
            tangent: Vector2::new(-sin, cos) * self.sign,
            course_rad: theta + self.sign * T::frac_pi_2(),
            curvature_1_m: self.sign / self.radius_m,
            s_m,
        }
    }

    fn piece(&self, length_m: T) -> Piece<T> {
        Piece { kind: PieceKind::Arc, s_start_m: T::zero(), length_m, max_curvature_1_m: T::one() / self.radius_m }
    }
}

/// A circular arc about `centre_m` of radius `radius_m`, starting at the position angle
/// `start_angle_rad` (from north, clockwise: the start is `centre + R (cos, sin)(angle)`) and
/// sweeping `sweep_rad` clockwise (a starboard turn) or counter-clockwise; extended beyond its
/// ends along its end tangents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc<T: Real> {
    round: Round<T>,
    length_m: T,
}

impl<T: Real> Arc<T> {
    /// An arc (see [`Arc`]); `radius_m > 0`, `0 < sweep_rad <= 2 pi`.
    pub fn new(centre_m: Vector2<T>, radius_m: T, start_angle_rad: T, sweep_rad: T, clockwise: bool) -> Result<Self, Error> {
        let round = Round::new(centre_m, radius_m, start_angle_rad, clockwise)?;
        let sweep_rad = positive("arc sweep (rad)", sweep_rad)?;
        if !(sweep_rad <= T::two_pi()) {
            return Err(Error::InvalidParameter {
                name: "arc sweep (rad)",
                value: to_f64(sweep_rad),
                expected: "<= 2 pi (a longer path is a Circle)",
            });
        }
        Ok(Self { round, length_m: radius_m * sweep_rad })
    }

    /// Its centre (NED, m).
    pub fn centre_m(&self) -> Vector2<T> {
        self.round.centre_m
    }

    /// Its radius (m).
    pub fn radius_m(&self) -> T {
        self.round.radius_m
    }
}

impl<T: Real> Path<T> for Arc<T> {
    fn length_m(&self) -> T {
        self.length_m
    }

    fn point_at(&self, s_m: T) -> PathPoint<T> {
        if s_m < T::zero() {
            let start = self.round.point(T::zero());
            straight_point(start.position_m, start.tangent, start.course_rad, s_m, s_m)
        } else if s_m > self.length_m {
            let end = self.round.point(self.length_m);
            straight_point(end.position_m, end.tangent, end.course_rad, s_m - self.length_m, s_m)
        } else {
            self.round.point(s_m)
        }
    }

    fn piece_count(&self) -> usize {
        1
    }

    fn piece(&self, index: usize) -> Option<Piece<T>> {
        (index == 0).then(|| self.round.piece(self.length_m))
    }
}

/// A full circle about `centre_m` of radius `radius_m`, starting at the position angle
/// `start_angle_rad` (from north, clockwise) and flown clockwise (starboard) or
/// counter-clockwise, lap after lap: closed, any `s`, the course turning `+-2 pi` per lap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle<T: Real> {
    round: Round<T>,
}

impl<T: Real> Circle<T> {
    /// A circle (see [`Circle`]); `radius_m > 0`.
    pub fn new(centre_m: Vector2<T>, radius_m: T, start_angle_rad: T, clockwise: bool) -> Result<Self, Error> {
        Ok(Self { round: Round::new(centre_m, radius_m, start_angle_rad, clockwise)? })
    }

    /// Its centre (NED, m).
    pub fn centre_m(&self) -> Vector2<T> {
        self.round.centre_m
    }

    /// Its radius (m).
    pub fn radius_m(&self) -> T {
        self.round.radius_m
    }
}

impl<T: Real> Path<T> for Circle<T> {
    fn length_m(&self) -> T {
        T::two_pi() * self.round.radius_m
    }

    fn is_closed(&self) -> bool {
        true
    }

    /// (The angle `s/R` is used as is, not reduced by laps: `sin`, `cos` reduce it, and the
    /// course stays unwrapped.)
    #[inline]
    fn point_at(&self, s_m: T) -> PathPoint<T> {
        self.round.point(s_m)
    }

    fn piece_count(&self) -> usize {
        1
    }

    fn piece(&self, index: usize) -> Option<Piece<T>> {
        (index == 0).then(|| self.round.piece(self.length_m()))
    }

    /// Closed form: the position angle of `h` about the centre gives `s` up to whole laps; the
    /// lap nearest the hint is taken (the window is not needed: every lap is the same circle).
    /// At the centre every point is nearest; the one at the angle 0 is given.
    fn nearest(&self, position_m: &Vector2<T>, hint_s_m: T, _window_m: T) -> Projection<T> {
        let r = &self.round;
        let d = position_m - r.centre_m;
        let theta = d.y.atan2(d.x);
        let length = self.length_m();
        let s0 = r.sign * (theta - r.start_angle_rad) * r.radius_m;
        let s = s0 + ((hint_s_m - s0) / length).round() * length;
        let point = r.point(s);
        Projection { point, cross_track_m: point.cross_track_m(position_m), converged: s.is_finite() }
    }
}

// ---------------------------------------------------------------------------------------------
// Waypoints with rounded corners

/// The table entry of one leg of a [`RoundedWaypoints`]: its straight part, from the end of
/// the previous corner's arc, then the arc that rounds the corner at its end waypoint. The
/// caller provides the storage (one per leg, `Default` to fill an array); the constructor
/// fills it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundedLeg<T: Real> {
    /// Arc length at the start of the straight part (m).
    s_start_m: T,
    /// Start of the straight part (NED, m).
    start_m: Vector2<T>,
    tangent: Vector2<T>,
    /// The leg's course, unwrapped (the first leg's atan2 plus the turns before).
    course_rad: T,
    /// Length of the straight part (m).
    straight_m: T,
    /// Length of the corner's arc at the leg's end (m; 0 on the last leg and where the next leg
    /// is collinear).
    arc_m: T,
    /// Curvature of that arc (1/m, signed).
    curvature_1_m: T,
    /// Its centre (NED, m).
    centre_m: Vector2<T>,
}

impl<T: Real> Default for RoundedLeg<T> {
    fn default() -> Self {
        Self {
            s_start_m: T::zero(),
            start_m: Vector2::zeros(),
            tangent: Vector2::zeros(),
            course_rad: T::zero(),
            straight_m: T::zero(),
            arc_m: T::zero(),
            curvature_1_m: T::zero(),
            centre_m: Vector2::zeros(),
        }
    }
}

/// A waypoint polyline with each inner corner rounded by an arc of radius `turn_radius_m`
/// tangent to both legs (module documentation), over the caller's waypoints and table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoundedWaypoints<'a, T: Real> {
    points_m: &'a [Vector2<T>],
    legs: &'a [RoundedLeg<T>],
    turn_radius_m: T,
    length_m: T,
}

impl<'a, T: Real> RoundedWaypoints<'a, T> {
    /// Rounds the corners of `points_m` (NED, m; at least 2, finite, consecutive distinct) with
    /// arcs of `turn_radius_m` (m, > 0), filling `table` (at least one entry per leg, i.e.
    /// `points_m.len() - 1`; the first that many are used).
    ///
    /// Fails with [`Error::InvalidParameter`] for a radius that is not positive or a table too
    /// short, and with [`Error::InvalidWaypoint`] naming the corner's waypoint index, with the
    /// radius as the value, where the radius does not fit: its tangent length
    /// `R tan(|turn|/2)` exceeds half of either adjacent leg (a reversal, `|turn| = pi`, never
    /// fits).
    pub fn new(points_m: &'a [Vector2<T>], turn_radius_m: T, table: &'a mut [RoundedLeg<T>]) -> Result<Self, Error> {
        let radius = positive("corner turn radius (m)", turn_radius_m)?;
        check_points(points_m)?;
        let n_legs = points_m.len() - 1;
        if table.len() < n_legs {
            return Err(Error::InvalidParameter {
                name: "rounded waypoints table length",
                value: table.len() as f64,
                expected: ">= the number of legs (waypoints - 1)",
            });
        }
        let legs = &mut table[..n_legs];
        let leg_vector = |i: usize| points_m[i + 1] - points_m[i];
        let half = c::<T>(0.5);
        let mut course = {
            let d = leg_vector(0);
            d.y.atan2(d.x)
        };
        // Tangent length at the leg's start corner (0 at the first waypoint).
        let mut entry_tangent_m = T::zero();
        let mut s_m = T::zero();
        for i in 0..n_legs {
            let d = leg_vector(i);
            let leg_m = d.norm();
            let tangent = d / leg_m;
            // The corner at waypoint i + 1 (none after the last leg).
            let (turn, exit_tangent_m) = if i + 1 < n_legs {
                let next = leg_vector(i + 1);
                let turn = wrap_pi(next.y.atan2(next.x) - d.y.atan2(d.x));
                // Collinear legs within the rounding of atan2: no corner (not an arc of 1e-16 rad
                // that would report a curvature 1/R to the conditions).
                let turn = if turn.abs() <= T::default_epsilon() * c(8.0) { T::zero() } else { turn };
                let tangent_m = radius * (turn.abs() * half).tan();
                let next_m = next.norm();
                if !(tangent_m <= leg_m * half && tangent_m <= next_m * half) {
                    return Err(Error::InvalidWaypoint {
                        index: i + 1,
                        name: "corner turn radius (m), whose tangent length R tan(turn/2) exceeds half an adjacent leg",
                        value: to_f64(radius),
                        expected: "small enough that R tan(|turn|/2) <= half of each leg at the corner",
                    });
                }
                (turn, tangent_m)
            } else {
                (T::zero(), T::zero())
            };
            let start_m = points_m[i] + tangent * entry_tangent_m;
            // (>= 0 even in floats: both tangent lengths are <= half the leg, and rounded
            // subtraction is monotone, so leg - t1 >= leg/2 >= t2.)
            let straight_m = leg_m - entry_tangent_m - exit_tangent_m;
            let (arc_m, curvature_1_m, centre_m) = if turn == T::zero() {
                (T::zero(), T::zero(), start_m)
            } else {
                let sign = turn.signum();
                let normal = Vector2::new(-tangent.y, tangent.x);
                (radius * turn.abs(), sign / radius, start_m + tangent * straight_m + normal * (sign * radius))
            };
            legs[i] = RoundedLeg { s_start_m: s_m, start_m, tangent, course_rad: course, straight_m, arc_m, curvature_1_m, centre_m };
            s_m += straight_m + arc_m;
            course += turn;
            entry_tangent_m = exit_tangent_m;
        }
        let legs: &'a [RoundedLeg<T>] = legs;
        Ok(Self { points_m, legs, turn_radius_m: radius, length_m: s_m })
    }

    /// The waypoints (NED, m).
    pub fn points_m(&self) -> &'a [Vector2<T>] {
        self.points_m
    }

    /// The corner radius (m).
    pub fn turn_radius_m(&self) -> T {
        self.turn_radius_m
    }

    /// The leg whose straight-and-arc interval contains `s_m` (the first before the start, the
    /// last after the end).
    #[inline]
    fn leg(&self, s_m: T) -> &RoundedLeg<T> {
        let after = self.legs.partition_point(|l| l.s_start_m <= s_m);
        &self.legs[after.max(1).min(self.legs.len()) - 1]
    }
}

impl<T: Real> Path<T> for RoundedWaypoints<'_, T> {
    fn length_m(&self) -> T {
        self.length_m
    }

    fn point_at(&self, s_m: T) -> PathPoint<T> {
        let leg = self.leg(s_m);
        let along = s_m - leg.s_start_m;
        if along <= leg.straight_m || leg.arc_m == T::zero() {
            // (Also before the first waypoint and beyond the last, on the extensions.)
            return straight_point(leg.start_m, leg.tangent, leg.course_rad, along, s_m);
        }
        // On the arc: chi = chi_leg + kappa sigma, p = centre - n(chi) / kappa.
        let sigma = along - leg.straight_m;
        let course_rad = leg.course_rad + leg.curvature_1_m * sigma;
        let (sin, cos) = course_rad.sin_cos();
        let normal = Vector2::new(-sin, cos);
        PathPoint {
            position_m: leg.centre_m - normal / leg.curvature_1_m,
            tangent: Vector2::new(cos, sin),
            course_rad,
            curvature_1_m: leg.curvature_1_m,
            s_m,
        }
    }

    /// Straight 0, the corner at waypoint 1, straight 1, ..., the last straight: `2 legs - 1`.
    fn piece_count(&self) -> usize {
        2 * self.legs.len() - 1
    }

    /// Leg `i` from the start of the arc onto it (the end of straight `i - 1`).
    fn leg_at(&self, s_m: T) -> usize {
        let inner = &self.legs[..self.legs.len() - 1];
        inner.partition_point(|l| l.s_start_m + l.straight_m <= s_m)
    }

    fn piece(&self, index: usize) -> Option<Piece<T>> {
        let leg = self.legs.get(index / 2)?;
        if index.is_multiple_of(2) {
            Some(Piece { kind: PieceKind::Straight, s_start_m: leg.s_start_m, length_m: leg.straight_m, max_curvature_1_m: T::zero() })
        } else if index / 2 + 1 < self.legs.len() {
            Some(Piece {
                kind: PieceKind::Corner { waypoint: index / 2 + 1 },
                s_start_m: leg.s_start_m + leg.straight_m,
                length_m: leg.arc_m,
                max_curvature_1_m: leg.curvature_1_m.abs(),
            })
        } else {
            None
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Catmull-Rom spline

/// The intervals per spline piece of the arc-length table ([`SplinePiece`]).
pub const SPLINE_INTERVALS: usize = 16;

/// 5-point Gauss-Legendre nodes on [-1, 1] and their weights (Abramowitz, Stegun, Table 25.4).
const GAUSS_NODES: [f64; 5] = [-0.906_179_845_938_664, -0.538_469_310_105_683_1, 0.0, 0.538_469_310_105_683_1, 0.906_179_845_938_664];
const GAUSS_WEIGHTS: [f64; 5] =
    [0.236_926_885_056_189_1, 0.478_628_670_499_366_5, 0.568_888_888_888_888_9, 0.478_628_670_499_366_5, 0.236_926_885_056_189_1];

/// Which Catmull-Rom: the knot intervals `d_i = |P_(i+1) - P_i|^alpha`.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CatmullRom {
    /// `alpha = 0`: equal knot intervals, `m_i = (P_(i+1) - P_(i-1)) / 2`.
    Uniform,
    /// `alpha = 1/2`: no cusp or self-intersection within a piece (Yuksel et al. 2011).
    Centripetal,
    /// `alpha = 1`: knot intervals the chord lengths.
    Chordal,
}

impl CatmullRom {
    fn knot_interval<T: Real>(self, chord_m: T) -> T {
        match self {
            CatmullRom::Uniform => T::one(),
            CatmullRom::Centripetal => chord_m.sqrt(),
            CatmullRom::Chordal => chord_m,
        }
    }
}

/// The table entry of one piece of a [`Spline`]: the cubic `p(u) = a + b u + c u^2 + d u^3`
/// (the Hermite form of the module documentation, expanded), its arc length `S(u_j)` at
/// `u_j = j / SPLINE_INTERVALS`, `|p'(u_j)|` and the unwrapped course there, and its largest `|kappa|` (the
/// largest over the quadrature nodes and interval ends, 97 samples, refined by golden section
/// around the largest). The caller provides the storage (one per piece, `Default` to fill an
/// array); [`Spline::new`] fills it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplinePiece<T: Real> {
    coefficients: [Vector2<T>; 4],
    s_start_m: T,
    length_m: T,
    arc_m: [T; SPLINE_INTERVALS + 1],
    /// `|p'(u_j)|` (m), the slope `dS/du` at the table's nodes.
    speed_m: [T; SPLINE_INTERVALS + 1],
    course_rad: [T; SPLINE_INTERVALS + 1],
    max_curvature_1_m: T,
}

impl<T: Real> Default for SplinePiece<T> {
    fn default() -> Self {
        Self {
            coefficients: [Vector2::zeros(); 4],
            s_start_m: T::zero(),
            length_m: T::zero(),
            arc_m: [T::zero(); SPLINE_INTERVALS + 1],
            speed_m: [T::zero(); SPLINE_INTERVALS + 1],
            course_rad: [T::zero(); SPLINE_INTERVALS + 1],
            max_curvature_1_m: T::zero(),
        }
    }
}

impl<T: Real> SplinePiece<T> {
    #[inline]
    fn position(&self, u: T) -> Vector2<T> {
        let [a, b, c2, d] = &self.coefficients;
        a + (b + (c2 + d * u) * u) * u
    }

    /// `dp/du`.
    #[inline]
    fn velocity(&self, u: T) -> Vector2<T> {
        let [_, b, c2, d] = &self.coefficients;
        b + (c2 * c::<T>(2.0) + d * (c::<T>(3.0) * u)) * u
    }

    /// `d2p/du2`.
    #[inline]
    fn acceleration(&self, u: T) -> Vector2<T> {
        let [_, _, c2, d] = &self.coefficients;
        c2 * c::<T>(2.0) + d * (c::<T>(6.0) * u)
    }

    /// `kappa = (x' y'' - y' x'') / |p'|^3`.
    #[inline]
    fn curvature(&self, u: T) -> T {
        let v = self.velocity(u);
        let a = self.acceleration(u);
        let speed = v.norm();
        (v.x * a.y - v.y * a.x) / (speed * speed * speed)
    }

    /// `int_u0^u1 |p'(u)| du` by 5-point Gauss-Legendre.
    #[inline]
    fn arc_between(&self, u0: T, u1: T) -> T {
        let half = (u1 - u0) * c::<T>(0.5);
        let mid = (u1 + u0) * c::<T>(0.5);
        let mut sum = T::zero();
        for (x, w) in GAUSS_NODES.iter().zip(GAUSS_WEIGHTS.iter()) {
            sum += c::<T>(*w) * self.velocity(mid + half * c::<T>(*x)).norm();
        }
        sum * half
    }

    /// The parameter `u` at arc length `sigma_m` from the piece's start (`0 <= sigma <= length`)
    /// and its table interval: Newton on `S(u_j) + int_(u_j)^u |p'| - sigma` in the interval.
    #[inline]
    fn parameter(&self, sigma_m: T) -> (T, usize) {
        let inner = &self.arc_m[1..SPLINE_INTERVALS];
        let j = inner.partition_point(|s| *s <= sigma_m);
        let du = T::one() / c::<T>(SPLINE_INTERVALS as f64);
        let u0 = c::<T>(j as f64) * du;
        let u1 = u0 + du;
        let (s0, s1) = (self.arc_m[j], self.arc_m[j + 1]);
        // First guess: the cubic Hermite interpolant of the inverse u(S) on the interval, from
        // its values u_j, u_(j+1) and slopes du/dS = 1/|p'| at both ends (error O(dS^4), ~1e-8).
        let span = s1 - s0;
        let x = ((sigma_m - s0) / span).clamp(T::zero(), T::one());
        let (x2, x3) = (x * x, x * x * x);
        let (two, three) = (c::<T>(2.0), c::<T>(3.0));
        let h10 = x3 - two * x2 + x;
        let h01 = three * x2 - two * x3;
        let h11 = x3 - x2;
        let mut u = (u0 + du * h01 + span * (h10 / self.speed_m[j] + h11 / self.speed_m[j + 1])).clamp(u0, u1);
        // Newton converges quadratically: a step below eps^(3/4) leaves an error of the order
        // of its square, far below the rounding of u. (Waiting for a step of a few ulps
        // instead spends every iteration where the rounding of g keeps the steps above that.)
        let root = T::default_epsilon().sqrt();
        let tolerance = root * root.sqrt();
        for _ in 0..MAX_PARAMETER_ITERATIONS {
            let g = s0 + self.arc_between(u0, u) - sigma_m;
            let next = (u - g / self.velocity(u).norm()).clamp(u0, u1);
            let step = (next - u).abs();
            u = next;
            if step <= tolerance {
                break;
            }
        }
        (u, j)
    }

    /// The point at parameter `u` in table interval `j`, at arc length `s_m`.
    #[inline]
    fn point(&self, u: T, j: usize, s_m: T) -> PathPoint<T> {
        let v = self.velocity(u);
        let tangent = v / v.norm();
        // Unwrapped from the course tabulated at the interval's start, from which it turns by
        // far less than pi within the interval (checked when the table was built).
        let at_j = self.course_rad[j];
        let course_rad = at_j + wrap_pi(tangent.y.atan2(tangent.x) - at_j);
        PathPoint { position_m: self.position(u), tangent, course_rad, curvature_1_m: self.curvature(u), s_m }
    }
}

/// Newton iterations for `u(s)` on a spline piece at most: from the Hermite interpolation of the
/// table, 2 reach the rounding of `u`.
const MAX_PARAMETER_ITERATIONS: usize = 12;

/// A Catmull-Rom spline through points (module documentation), parametrised by arc length,
/// over the caller's table; extended beyond its end points along its end tangents.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spline<'a, T: Real> {
    pieces: &'a [SplinePiece<T>],
    kind: CatmullRom,
    length_m: T,
}

impl<'a, T: Real> Spline<'a, T> {
    /// The spline of kind `kind` through `points_m` (NED, m; at least 2, finite, consecutive
    /// distinct), filling `table` (at least one entry per piece, `points_m.len() - 1`).
    ///
    /// Fails with [`Error::InvalidParameter`] for a table too short, with
    /// [`Error::InvalidWaypoint`] for a bad point, and, naming the piece's first point, for a
    /// piece with a cusp (`|dp/du|` vanishing, or the course turning by more than `pi/2`
    /// between two of its 97 samples: a uniform spline through very unevenly spaced points).
    pub fn new(points_m: &[Vector2<T>], kind: CatmullRom, table: &'a mut [SplinePiece<T>]) -> Result<Self, Error> {
        check_points(points_m)?;
        let n = points_m.len();
        if table.len() < n - 1 {
            return Err(Error::InvalidParameter {
                name: "spline table length",
                value: table.len() as f64,
                expected: ">= the number of pieces (points - 1)",
            });
        }
        let d = |i: usize| kind.knot_interval((points_m[i + 1] - points_m[i]).norm());
        // The tangent at point i (per unit knot parameter), end points reflected.
        let m = |i: usize| -> Vector2<T> {
            if i == 0 {
                (points_m[1] - points_m[0]) / d(0)
            } else if i == n - 1 {
                (points_m[n - 1] - points_m[n - 2]) / d(n - 2)
            } else {
                let (d0, d1) = (d(i - 1), d(i));
                ((points_m[i] - points_m[i - 1]) * (d1 / d0) + (points_m[i + 1] - points_m[i]) * (d0 / d1)) / (d0 + d1)
            }
        };
        let (two, three) = (c::<T>(2.0), c::<T>(3.0));
        let mut s_m = T::zero();
        let mut course = {
            let b = m(0);
            b.y.atan2(b.x)
        };
        let du = T::one() / c::<T>(SPLINE_INTERVALS as f64);
        for i in 0..n - 1 {
            let (p0, p1) = (points_m[i], points_m[i + 1]);
            let (m0, m1) = (m(i) * d(i), m(i + 1) * d(i));
            let mut piece = SplinePiece {
                coefficients: [p0, m0, (p1 - p0) * three - m0 * two - m1, (p0 - p1) * two + m0 + m1],
                s_start_m: s_m,
                ..SplinePiece::default()
            };
            let cusp = |value: f64| Error::InvalidWaypoint {
                index: i,
                name: "spline piece from this point: a cusp (|dp/du| (m) vanishing or the course reversing)",
                value,
                expected: "a smooth piece (use the centripetal Catmull-Rom, or space the points more evenly)",
            };
            let chord = (p1 - p0).norm();
            let mut best = (T::zero(), T::zero());
            let mut sample = |u: T, course: &mut T| -> Result<(), Error> {
                let v = piece.velocity(u);
                let speed = v.norm();
                if !(speed > chord * c(1e-9)) {
                    return Err(cusp(to_f64(speed)));
                }
                let turn = wrap_pi(v.y.atan2(v.x) - *course);
                if !(turn.abs() < T::frac_pi_2()) {
                    return Err(cusp(to_f64(turn)));
                }
                *course += turn;
                let kappa = piece.curvature(u).abs();
                if kappa > best.0 {
                    best = (kappa, u);
                }
                Ok(())
            };
            // The course at the piece's start, from the previous piece's end (equal tangent
            // directions, C1).
            sample(T::zero(), &mut course)?;
            let mut courses = [T::zero(); SPLINE_INTERVALS + 1];
            let mut arcs = [T::zero(); SPLINE_INTERVALS + 1];
            let mut speeds = [T::zero(); SPLINE_INTERVALS + 1];
            courses[0] = course;
            speeds[0] = piece.velocity(T::zero()).norm();
            for j in 0..SPLINE_INTERVALS {
                let u0 = c::<T>(j as f64) * du;
                let (half, mid) = (du * c::<T>(0.5), u0 + du * c::<T>(0.5));
                for x in GAUSS_NODES {
                    sample(mid + half * c::<T>(x), &mut course)?;
                }
                sample(u0 + du, &mut course)?;
                courses[j + 1] = course;
                arcs[j + 1] = arcs[j] + piece.arc_between(u0, u0 + du);
                speeds[j + 1] = piece.velocity(u0 + du).norm();
            }
            piece.course_rad = courses;
            piece.arc_m = arcs;
            piece.speed_m = speeds;
            piece.length_m = arcs[SPLINE_INTERVALS];
            piece.max_curvature_1_m = refine_max_curvature(&piece, best.1, du * c(0.5));
            table[i] = piece;
            s_m += piece.length_m;
        }
        let pieces: &'a [SplinePiece<T>] = &table[..n - 1];
        Ok(Self { pieces, kind, length_m: s_m })
    }

    /// The kind of Catmull-Rom.
    pub fn kind(&self) -> CatmullRom {
        self.kind
    }

    fn end_point(&self, piece: &SplinePiece<T>, at_end: bool) -> PathPoint<T> {
        let (u, j, s) = if at_end { (T::one(), SPLINE_INTERVALS - 1, piece.s_start_m + piece.length_m) } else { (T::zero(), 0, piece.s_start_m) };
        piece.point(u, j, s)
    }
}

/// The largest `|kappa|` of `piece` near `u_best` (its largest sample), by golden-section search
/// on `[u_best - half_width, u_best + half_width]` within `[0, 1]`.
fn refine_max_curvature<T: Real>(piece: &SplinePiece<T>, u_best: T, half_width: T) -> T {
    let kappa = |u: T| piece.curvature(u).abs();
    let (mut lo, mut hi) = ((u_best - half_width).max(T::zero()), (u_best + half_width).min(T::one()));
    let ratio = c::<T>(0.618_033_988_749_894_8);
    let (mut a, mut b) = (hi - (hi - lo) * ratio, lo + (hi - lo) * ratio);
    let (mut ka, mut kb) = (kappa(a), kappa(b));
    for _ in 0..60 {
        if ka > kb {
            hi = b;
            (b, kb) = (a, ka);
            a = hi - (hi - lo) * ratio;
            ka = kappa(a);
        } else {
            lo = a;
            (a, ka) = (b, kb);
            b = lo + (hi - lo) * ratio;
            kb = kappa(b);
        }
    }
    kappa(u_best).max(ka).max(kb)
}

impl<T: Real> Path<T> for Spline<'_, T> {
    fn length_m(&self) -> T {
        self.length_m
    }

    fn point_at(&self, s_m: T) -> PathPoint<T> {
        let last = self.pieces.len() - 1;
        if s_m < T::zero() {
            let start = self.end_point(&self.pieces[0], false);
            return straight_point(start.position_m, start.tangent, start.course_rad, s_m, s_m);
        }
        if s_m > self.length_m {
            let end = self.end_point(&self.pieces[last], true);
            return straight_point(end.position_m, end.tangent, end.course_rad, s_m - self.length_m, s_m);
        }
        let after = self.pieces.partition_point(|p| p.s_start_m <= s_m);
        let piece = &self.pieces[after.max(1).min(last + 1) - 1];
        let sigma = (s_m - piece.s_start_m).clamp(T::zero(), piece.length_m);
        let (u, j) = piece.parameter(sigma);
        piece.point(u, j, s_m)
    }

    fn piece_count(&self) -> usize {
        self.pieces.len()
    }

    fn leg_at(&self, s_m: T) -> usize {
        self.pieces.partition_point(|p| p.s_start_m <= s_m).clamp(1, self.pieces.len()) - 1
    }

    fn piece(&self, index: usize) -> Option<Piece<T>> {
        self.pieces.get(index).map(|p| Piece {
            kind: PieceKind::Spline { index },
            s_start_m: p.s_start_m,
            length_m: p.length_m,
            max_curvature_1_m: p.max_curvature_1_m,
        })
    }
}

// ---------------------------------------------------------------------------------------------
// Any path, and the time reference

/// Any of the paths, for a caller that picks the kind at run time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AnyPath<'a, T: Real> {
    /// A straight segment.
    Segment(Segment<T>),
    /// A circular arc.
    Arc(Arc<T>),
    /// A full circle, flown lap after lap.
    Circle(Circle<T>),
    /// Waypoints with rounded corners.
    Rounded(RoundedWaypoints<'a, T>),
    /// A Catmull-Rom spline.
    Spline(Spline<'a, T>),
}

macro_rules! dispatch {
    ($self:ident, $p:ident => $e:expr) => {
        match $self {
            AnyPath::Segment($p) => $e,
            AnyPath::Arc($p) => $e,
            AnyPath::Circle($p) => $e,
            AnyPath::Rounded($p) => $e,
            AnyPath::Spline($p) => $e,
        }
    };
}

impl<T: Real> Path<T> for AnyPath<'_, T> {
    fn length_m(&self) -> T {
        dispatch!(self, p => p.length_m())
    }
    fn is_closed(&self) -> bool {
        dispatch!(self, p => p.is_closed())
    }
    #[inline]
    fn point_at(&self, s_m: T) -> PathPoint<T> {
        dispatch!(self, p => p.point_at(s_m))
    }
    fn piece_count(&self) -> usize {
        dispatch!(self, p => p.piece_count())
    }
    fn piece(&self, index: usize) -> Option<Piece<T>> {
        dispatch!(self, p => p.piece(index))
    }
    fn nearest(&self, position_m: &Vector2<T>, hint_s_m: T, window_m: T) -> Projection<T> {
        dispatch!(self, p => p.nearest(position_m, hint_s_m, window_m))
    }
    fn leg_at(&self, s_m: T) -> usize {
        dispatch!(self, p => p.leg_at(s_m))
    }
}

/// The reference at one time ([`PathReference::reference_at`]): `p_d`, `p_d'`, `p_d''` for
/// eq. (9), and the path's point there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceState<T: Real> {
    /// The path's point at `s(t)` (its position is `p_d`).
    pub point: PathPoint<T>,
    /// `p_d' = u_d t` (NED, m/s).
    pub velocity_m_s: Vector2<T>,
    /// `p_d'' = u_d^2 kappa n` (NED, m/s^2).
    pub acceleration_m_s2: Vector2<T>,
}

/// A point moving along `path` at constant speed `speed_m_s`, at arc length `s0_m` at time
/// `t0_s` (s, the controller's clock, `f64` whatever `T` as for [`crate::Line`]):
/// `s(t) = s0 + u_d (t - t0)`, summed in f64 and then rounded to `T` (in f32 its resolution
/// is then `|s| 6e-8`: 6 mm at 100 km along).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathReference<T: Real, P: Path<T>> {
    path: P,
    speed_m_s: T,
    s0_m: f64,
    t0_s: f64,
}

impl<T: Real, P: Path<T>> PathReference<T, P> {
    /// The reference on `path` at `speed_m_s` (m/s, > 0), at `s0_m` (m) at `t0_s` (s).
    pub fn new(path: P, speed_m_s: T, s0_m: T, t0_s: f64) -> Result<Self, Error> {
        let speed_m_s = positive("path reference speed (m/s)", speed_m_s)?;
        let s0_m = to_f64(finite("path reference start s0 (m)", s0_m)?);
        let t0_s = finite_time("path reference time origin t0 (s)", t0_s)?;
        Ok(Self { path, speed_m_s, s0_m, t0_s })
    }

    /// The path.
    pub fn path(&self) -> &P {
        &self.path
    }

    /// The speed `u_d` (m/s).
    pub fn speed_m_s(&self) -> T {
        self.speed_m_s
    }

    /// The arc length at time `t_s` (m): `s0 + u_d (t - t0)`.
    #[inline]
    pub fn s_at(&self, t_s: f64) -> T {
        c(self.s0_m + to_f64(self.speed_m_s) * (t_s - self.t0_s))
    }

    /// The reference at time `t_s` (s): `p_d = p(s(t))`, `p_d' = u_d t`, `p_d'' = u_d^2 kappa n`.
    #[inline]
    pub fn reference_at(&self, t_s: f64) -> ReferenceState<T> {
        let point = self.path.point_at(self.s_at(t_s));
        let u = self.speed_m_s;
        ReferenceState {
            point,
            velocity_m_s: point.tangent * u,
            acceleration_m_s2: point.normal() * (u * u * point.curvature_1_m),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// A path that owns its points and tables

/// The most points an [`OwnedPath`] holds (as [`crate::Waypoints`]' owned form holds).
pub const MAX_PATH_POINTS: usize = 64;

/// What a path is built from: the arguments of its constructor. [`OwnedPath::new`] builds it.
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PathSpec<'a, T: Real> {
    /// [`Segment::new`].
    Segment {
        /// Start (NED, m).
        start_m: Vector2<T>,
        /// End (NED, m).
        end_m: Vector2<T>,
    },
    /// [`Arc::new`].
    Arc {
        /// Centre (NED, m).
        centre_m: Vector2<T>,
        /// Radius (m).
        radius_m: T,
        /// Position angle of the start about the centre, from north (rad).
        start_angle_rad: T,
        /// Sweep (rad).
        sweep_rad: T,
        /// Clockwise (a starboard turn) or not.
        clockwise: bool,
    },
    /// [`Circle::new`].
    Circle {
        /// Centre (NED, m).
        centre_m: Vector2<T>,
        /// Radius (m).
        radius_m: T,
        /// Position angle of the start about the centre, from north (rad).
        start_angle_rad: T,
        /// Clockwise (a starboard turn) or not.
        clockwise: bool,
    },
    /// [`RoundedWaypoints::new`].
    Rounded {
        /// The waypoints (NED, m).
        points_m: &'a [Vector2<T>],
        /// The corner radius (m).
        turn_radius_m: T,
    },
    /// [`Spline::new`].
    Spline {
        /// The points (NED, m).
        points_m: &'a [Vector2<T>],
        /// Which Catmull-Rom.
        kind: CatmullRom,
    },
}

/// The scalars of a [`PathSpec`], the points being kept apart.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Params<T: Real> {
    Segment { start_m: Vector2<T>, end_m: Vector2<T> },
    Arc { centre_m: Vector2<T>, radius_m: T, start_angle_rad: T, sweep_rad: T, clockwise: bool },
    Circle { centre_m: Vector2<T>, radius_m: T, start_angle_rad: T, clockwise: bool },
    Rounded { turn_radius_m: T },
    Spline { kind: CatmullRom },
}

/// The built path of an [`OwnedPath`], its tables in place.
// (The spline's table is large, 23 kB in f64; there is no heap to box it on.)
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
enum Built<T: Real> {
    Segment(Segment<T>),
    Arc(Arc<T>),
    Circle(Circle<T>),
    Rounded { legs: [RoundedLeg<T>; MAX_PATH_POINTS], turn_radius_m: T, length_m: T },
    Spline { pieces: [SplinePiece<T>; MAX_PATH_POINTS], kind: CatmullRom, length_m: T },
}

/// Any path with its own copy of its points and tables (at most [`MAX_PATH_POINTS`] points, no
/// allocation), with no lifetime: [`OwnedPath::path`] is the borrowed path over them, and it is
/// a [`Path`] itself, exactly as that one.
#[cfg_attr(feature = "serde", derive(serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "SavedSpec<T>", bound(deserialize = "T: serde::Deserialize<'de>")))]
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedPath<T: Real> {
    params: Params<T>,
    points_m: [Vector2<T>; MAX_PATH_POINTS],
    len: usize,
    built: Built<T>,
}

impl<T: Real> OwnedPath<T> {
    /// Builds `spec` as its constructor does, copying the points (at most
    /// [`MAX_PATH_POINTS`]); fails as that constructor fails, or with
    /// [`Error::InvalidParameter`] for too many points.
    pub fn new(spec: PathSpec<'_, T>) -> Result<Self, Error> {
        let mut points = [Vector2::zeros(); MAX_PATH_POINTS];
        let copy = |points_m: &[Vector2<T>], points: &mut [Vector2<T>; MAX_PATH_POINTS]| {
            if points_m.len() > MAX_PATH_POINTS {
                return Err(Error::InvalidParameter {
                    name: "number of path points",
                    value: points_m.len() as f64,
                    expected: "at most MAX_PATH_POINTS (64)",
                });
            }
            points[..points_m.len()].copy_from_slice(points_m);
            Ok(points_m.len())
        };
        let (params, len, built) = match spec {
            PathSpec::Segment { start_m, end_m } => (Params::Segment { start_m, end_m }, 0, Built::Segment(Segment::new(start_m, end_m)?)),
            PathSpec::Arc { centre_m, radius_m, start_angle_rad, sweep_rad, clockwise } => (
                Params::Arc { centre_m, radius_m, start_angle_rad, sweep_rad, clockwise },
                0,
                Built::Arc(Arc::new(centre_m, radius_m, start_angle_rad, sweep_rad, clockwise)?),
            ),
            PathSpec::Circle { centre_m, radius_m, start_angle_rad, clockwise } => (
                Params::Circle { centre_m, radius_m, start_angle_rad, clockwise },
                0,
                Built::Circle(Circle::new(centre_m, radius_m, start_angle_rad, clockwise)?),
            ),
            PathSpec::Rounded { points_m, turn_radius_m } => {
                let len = copy(points_m, &mut points)?;
                let mut legs = [RoundedLeg::default(); MAX_PATH_POINTS];
                let length_m = RoundedWaypoints::new(&points[..len], turn_radius_m, &mut legs)?.length_m();
                (Params::Rounded { turn_radius_m }, len, Built::Rounded { legs, turn_radius_m, length_m })
            }
            PathSpec::Spline { points_m, kind } => {
                let len = copy(points_m, &mut points)?;
                let mut pieces = [SplinePiece::default(); MAX_PATH_POINTS];
                let length_m = Spline::new(&points[..len], kind, &mut pieces)?.length_m();
                (Params::Spline { kind }, len, Built::Spline { pieces, kind, length_m })
            }
        };
        Ok(Self { params, points_m: points, len, built })
    }

    /// What it was built from.
    pub fn spec(&self) -> PathSpec<'_, T> {
        let points_m = &self.points_m[..self.len];
        match self.params {
            Params::Segment { start_m, end_m } => PathSpec::Segment { start_m, end_m },
            Params::Arc { centre_m, radius_m, start_angle_rad, sweep_rad, clockwise } => {
                PathSpec::Arc { centre_m, radius_m, start_angle_rad, sweep_rad, clockwise }
            }
            Params::Circle { centre_m, radius_m, start_angle_rad, clockwise } => {
                PathSpec::Circle { centre_m, radius_m, start_angle_rad, clockwise }
            }
            Params::Rounded { turn_radius_m } => PathSpec::Rounded { points_m, turn_radius_m },
            Params::Spline { kind } => PathSpec::Spline { points_m, kind },
        }
    }

    /// The path, borrowed from this one's arrays.
    #[inline]
    pub fn path(&self) -> AnyPath<'_, T> {
        let pieces = self.len.saturating_sub(1);
        match &self.built {
            Built::Segment(p) => AnyPath::Segment(*p),
            Built::Arc(p) => AnyPath::Arc(*p),
            Built::Circle(p) => AnyPath::Circle(*p),
            Built::Rounded { legs, turn_radius_m, length_m } => AnyPath::Rounded(RoundedWaypoints {
                points_m: &self.points_m[..self.len],
                legs: &legs[..pieces],
                turn_radius_m: *turn_radius_m,
                length_m: *length_m,
            }),
            Built::Spline { pieces: table, kind, length_m } => {
                AnyPath::Spline(Spline { pieces: &table[..pieces], kind: *kind, length_m: *length_m })
            }
        }
    }
}

impl<T: Real> Path<T> for OwnedPath<T> {
    fn length_m(&self) -> T {
        self.path().length_m()
    }
    fn is_closed(&self) -> bool {
        self.path().is_closed()
    }
    #[inline]
    fn point_at(&self, s_m: T) -> PathPoint<T> {
        self.path().point_at(s_m)
    }
    fn piece_count(&self) -> usize {
        self.path().piece_count()
    }
    fn piece(&self, index: usize) -> Option<Piece<T>> {
        self.path().piece(index)
    }
    fn nearest(&self, position_m: &Vector2<T>, hint_s_m: T, window_m: T) -> Projection<T> {
        self.path().nearest(position_m, hint_s_m, window_m)
    }
    fn leg_at(&self, s_m: T) -> usize {
        self.path().leg_at(s_m)
    }
}

#[cfg(feature = "serde")]
impl<T: Real + serde::Serialize> serde::Serialize for OwnedPath<T> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.spec().serialize(serializer)
    }
}

/// A [`PathSpec`] as saved, before [`OwnedPath::new`] builds and checks it.
#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
#[serde(bound(deserialize = "T: serde::Deserialize<'de>"))]
enum SavedSpec<T: Real> {
    Segment { start_m: Vector2<T>, end_m: Vector2<T> },
    Arc { centre_m: Vector2<T>, radius_m: T, start_angle_rad: T, sweep_rad: T, clockwise: bool },
    Circle { centre_m: Vector2<T>, radius_m: T, start_angle_rad: T, clockwise: bool },
    Rounded { points_m: UpTo<Vector2<T>>, turn_radius_m: T },
    Spline { points_m: UpTo<Vector2<T>>, kind: CatmullRom },
}

#[cfg(feature = "serde")]
impl<T: Real> TryFrom<SavedSpec<T>> for OwnedPath<T> {
    type Error = Error;
    fn try_from(saved: SavedSpec<T>) -> Result<Self, Error> {
        match saved {
            SavedSpec::Segment { start_m, end_m } => Self::new(PathSpec::Segment { start_m, end_m }),
            SavedSpec::Arc { centre_m, radius_m, start_angle_rad, sweep_rad, clockwise } => {
                Self::new(PathSpec::Arc { centre_m, radius_m, start_angle_rad, sweep_rad, clockwise })
            }
            SavedSpec::Circle { centre_m, radius_m, start_angle_rad, clockwise } => {
                Self::new(PathSpec::Circle { centre_m, radius_m, start_angle_rad, clockwise })
            }
            SavedSpec::Rounded { points_m, turn_radius_m } => Self::new(PathSpec::Rounded { points_m: points_m.points(), turn_radius_m }),
            SavedSpec::Spline { points_m, kind } => Self::new(PathSpec::Spline { points_m: points_m.points(), kind }),
        }
    }
}

/// At most [`MAX_PATH_POINTS`] points, read without allocating (as `reference.rs` reads a
/// waypoint path's; that module is a layer above this one).
#[cfg(feature = "serde")]
struct UpTo<X>([X; MAX_PATH_POINTS], usize);

#[cfg(feature = "serde")]
impl<T: Real> UpTo<Vector2<T>> {
    fn points(&self) -> &[Vector2<T>] {
        &self.0[..self.1]
    }
}

#[cfg(feature = "serde")]
impl<'de, T: Real + serde::Deserialize<'de>> serde::Deserialize<'de> for UpTo<Vector2<T>> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Elements<T>(core::marker::PhantomData<T>);
        impl<'de, T: Real + serde::Deserialize<'de>> serde::de::Visitor<'de> for Elements<T> {
            type Value = UpTo<Vector2<T>>;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "a sequence of at most {MAX_PATH_POINTS} points")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut out = UpTo([Vector2::zeros(); MAX_PATH_POINTS], 0);
                while let Some(x) = seq.next_element()? {
                    if out.1 == MAX_PATH_POINTS {
                        return Err(serde::de::Error::invalid_length(out.1 + 1, &self));
                    }
                    out.0[out.1] = x;
                    out.1 += 1;
                }
                Ok(out)
            }
        }
        deserializer.deserialize_seq(Elements(core::marker::PhantomData))
    }
}
