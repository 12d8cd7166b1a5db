//! Flying a curved path ([`crate::path`]) with either controller: the local frame of the path
//! that the controller works in at each sample, the feed-forward the curve adds, and the
//! steady state a run on a curve is judged against.
//!
//! # The local frame
//!
//! Both controllers are written in the frame of a straight line (x along it, y across it to
//! starboard). On a curve each sample gives them the line tangent to the path at the point
//! they are measured against, with its origin there ([`crate::Line`]); the reference's
//! acceleration, which a line does not have, is added as feed-forward:
//!
//! - **Tracking** (eq. 12). The point is the reference `p_d = p(s(t))`, `s(t) = s0 + u_d (t -
//!   t0)`, and the frame's x-axis the tangent `t` there: the error is `[along, cross]` of `h -
//!   p_d`, the velocity error `xi_34 - u_d t`, and `p_d'' = u_d^2 kappa n` is `[0, u_d^2 kappa]`
//!   in the frame. With the same gains on both axes the law is then the NED law of
//!   [`crate::curve_tracking`], `mu = p_d'' - k_v (xi_34 - p_d') - k_p e - k_I int e`, whose
//!   error obeys the line's equation on any curve: the integral states, kept as one vector in
//!   NED and rotated into each new frame ([`crate::Controller`]'s `set_frame`), still converge
//!   to `k_v V / k_I` (eq. 23), and the closed loop has the polynomial of (15). Different gains
//!   along and across would turn with the frame, and a constant current with them: refused.
//! - **Path following** (eq. 34). The point is the projection of `h` on the path,
//!   `s* = argmin |h - p(s)|` ([`crate::path::Path::nearest`], from the previous `s*`), so that
//!   the error is `[0, e]`, `e = (h - p(s*)) . n`. Differentiating `h = p(s*) + e n(s*)` with
//!   `dt/ds = kappa n`, `dn/ds = -kappa t`: `h' . t = s*' (1 - kappa e)` and `e' = h' . n`,
//!   hence `e'' = n . mu - kappa (t . h')^2 / (1 - kappa e)` and
//!   `(t . xi_34)' = t . mu + kappa s*' (n . xi_34)`. eq. (34) with the feed-forward
//!   `[-kappa s*' (n . xi_34), kappa (t . h')^2 / (1 - kappa e)]` makes both the line's
//!   equations again. `h'` is the ground velocity, `xi_34 + V`; the controller uses its current
//!   estimate for `V`: the integral of the cross-track error along the normal of the moment,
//!   kept as a vector in NED, converges to `k_vy V / k_Iy` wherever the path turns through
//!   enough directions (on a circle; on a straight line only its part across the line is
//!   observable, eq. 34b's state, and the feed-forward is zero there). `1 - kappa e` is held
//!   at 0.1 or more: `|e| < 1/|kappa|` is the tube where the projection is unique.
//! - **ILOS** (Caharija et al., IEEE TCST 24(5), 2016, Sec. V; Fossen's MSS does the same). The
//!   point is the projection of the pivot, the frame's course `chi_p(s*)`, and `chi_p' = kappa
//!   s*'` is added to `r_d` (`s*' = (t . p') / (1 - kappa e)` with the pivot's water-relative
//!   velocity `p'`). `y_int` integrates the cross-track error to the path as on a line.
//!
//! On a segment, the local frame is the segment's line at every sample and the feed-forward
//! is zero: the controllers are the line's, to rounding (the frame's origin moves with the
//! point, so positions are differences of other numbers).
//!
//! # The steady state on a curve
//!
//! On a line the steady state has `r = 0` and the heading at the crab angle
//! ([`crate::SteadyState`]). On a curve the heading turns with the path and there is no one
//! heading; [`steady_on_path`] gives, at a point of the path, the *quasi-steady* state: the
//! hand position (pivot, for ILOS) on the path at its speed, the yaw rate the path's course
//! turns at, `r = kappa (t . h')`, and the sway of a steady turn at that rate,
//! `v_r = -X(u_r) r / Y(u_r)` (eq. 3e with `v_r' = 0`). The heading is then the direction of
//! the water-relative velocity of `h` less the angle of `[u_r, v_r + l r]` in the body frame
//! (`xi_34 = R(psi) [u_r, v_r + l r]`, eq. 6), `u_r` found so that the two have the same length.
//! In a current the crab angle turns as the tangent turns against the current, and the yaw rate
//! is the course rate times `1 + d delta / d chi` (`delta` the direction of `xi_34` from the
//! tangent; derived at [`steady_on_path`]).
//! On a line it is the crab angle of Theorem 1 / Corollary 1 exactly; on a circle in still
//! water it is the exact steady turn; in a current on a curve it neglects the accelerations of
//! the turning crab angle (of order `kappa u_d |V|`), and a run is judged against it with the
//! verdict's tolerances ([`crate::verdict`]).

use nalgebra::Vector2;

use crate::controller::Mode;
use crate::error::{finite, finite_time, positive, Error};
use crate::line::Line;
use crate::path::{OwnedPath, Path, PathPoint, Projection};
use crate::real::{c, to_f64, Real};
use crate::vessel::{Coefficients, VesselState};

/// The path's storage: on the heap where there is one (a spline's tables are some 30 kB in
/// f64, and a sweep holds thousands of simulators), inline without `std`.
#[cfg(feature = "std")]
type Stored<X> = std::boxed::Box<X>;
#[cfg(not(feature = "std"))]
type Stored<X> = X;

#[cfg(feature = "std")]
fn store<X>(x: X) -> Stored<X> {
    std::boxed::Box::new(x)
}
#[cfg(not(feature = "std"))]
fn store<X>(x: X) -> Stored<X> {
    x
}

/// The smallest `1 - kappa e` the path-following feed-forward divides by (see the module doc):
/// out of the tube the projection is not unique, and the division would blow up at its edge.
const MIN_TUBE_FACTOR: f64 = 0.1;

/// The fixed-point steps of [`steady_on_path`] (computed at every step of a curved run, for
/// its verdict).
const STEADY_ITERATIONS: usize = 4;

/// A curved path to fly and the reference's schedule on it: at speed `speed_m_s` from arc
/// length `s0_m` at time `t0_s`. In tracking the reference is at `s0 + u_d (t - t0)`; in path
/// following and ILOS `u_d` is the speed along the path through the water (eq. 34a) and the
/// vessel is measured against its projection.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, PartialEq)]
pub struct CurvePath<T: Real> {
    path: Stored<OwnedPath<T>>,
    speed_m_s: T,
    s0_m: T,
    t0_s: f64,
}

/// Where the controller is measured on the path at one sample, and the line it is given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame<T: Real> {
    /// The path's point the controller is measured against (the reference, or the
    /// projection).
    pub point: PathPoint<T>,
    /// The tangent line there, its reference point at `point` now.
    pub line: Line<T>,
    /// The feed-forward of the outer loop, line frame (m/s^2; zero for ILOS).
    pub acceleration_m_s2: Vector2<T>,
    /// The course rate of the path at the point (rad/s): `kappa s'`.
    pub course_rate_rad_s: T,
    /// Whether the projection converged (always true in tracking).
    pub converged: bool,
}

/// The quasi-steady state on a path at one point (module documentation): the heading, and the
/// yaw rate at which it turns there (the course rate `kappa s'` of the path's point, plus the
/// turning of the crab angle as the current's angle to the tangent changes).
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyOnPath<T: Real> {
    /// The heading (rad, NED, on the path's unwrapped course).
    pub heading_rad: T,
    /// The yaw rate (rad/s).
    pub yaw_rate_rad_s: T,
}

/// The point a controller steers: the hand position at `hand_distance_m` ahead of the pivot
/// (hand-position control) or the pivot (ILOS, `hand_distance_m = 0`), in the steady state of
/// [`steady_on_path`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Steering<T: Real> {
    /// The hand-position controller in `mode`, with hand distance `l` (m).
    HandPosition {
        /// Tracking or path following.
        mode: Mode,
        /// `l` (m).
        hand_distance_m: T,
    },
    /// ILOS: the pivot, at the relative surge `u_d`.
    Ilos,
}

impl<T: Real> CurvePath<T> {
    /// `path` flown at `speed_m_s` (m/s, > 0), the reference at arc length `s0_m` (m, finite)
    /// at `t0_s` (s, finite).
    pub fn new(path: OwnedPath<T>, speed_m_s: T, s0_m: T, t0_s: f64) -> Result<Self, Error> {
        positive("path speed (m/s)", speed_m_s)?;
        finite("path start s0 (m)", s0_m)?;
        finite_time("path time origin t0 (s)", t0_s)?;
        Ok(Self { path: store(path), speed_m_s, s0_m, t0_s })
    }

    /// The path.
    pub fn path(&self) -> &OwnedPath<T> {
        &self.path
    }

    /// The speed `u_d` (m/s).
    pub fn speed_m_s(&self) -> T {
        self.speed_m_s
    }

    /// The arc length of the reference at `t0_s` (m).
    pub fn s0_m(&self) -> T {
        self.s0_m
    }

    /// The time the reference is at `s0_m` (s).
    pub fn t0_s(&self) -> f64 {
        self.t0_s
    }

    /// Checks a restored (deserialised) path as [`CurvePath::new`] checks a new one (the path
    /// itself is rebuilt and checked as it is read).
    #[cfg(feature = "serde")]
    pub(crate) fn check_restored(&self) -> Result<(), Error> {
        positive("path speed (m/s)", self.speed_m_s)?;
        finite("path start s0 (m)", self.s0_m)?;
        finite_time("path time origin t0 (s)", self.t0_s)?;
        Ok(())
    }

    /// The tracking reference's arc length at `t_s` (s): `s0 + u_d (t - t0)`, in f64.
    #[inline]
    pub fn s_at(&self, t_s: f64) -> T {
        c(to_f64(self.s0_m) + to_f64(self.speed_m_s) * (t_s - self.t0_s))
    }

    /// The tracking frame at `t_s`: the reference's point, its tangent line and `p_d'' = [0,
    /// u_d^2 kappa]` (module documentation).
    #[inline]
    pub fn tracking_frame(&self, t_s: f64) -> Result<LocalFrame<T>, Error> {
        let point = self.path.point_at(self.s_at(t_s));
        let u = self.speed_m_s;
        let line = Line::new(point.position_m, point.course_rad, u)?.with_time_origin(t_s)?;
        Ok(LocalFrame {
            point,
            line,
            acceleration_m_s2: Vector2::new(T::zero(), u * u * point.curvature_1_m),
            course_rate_rad_s: u * point.curvature_1_m,
            converged: true,
        })
    }

    /// The projection of `position_m` on the path, from the previous arc length `hint_s_m`
    /// within `window_m` (m), or, when that does not converge (the first sample, a jump), from
    /// the nearest of points sampled along the whole path (for a closed path, its lap nearest
    /// the hint).
    pub fn project(&self, position_m: &Vector2<T>, hint_s_m: T, window_m: T) -> Projection<T> {
        let local = self.path.nearest(position_m, hint_s_m, window_m);
        if local.converged {
            return local;
        }
        self.project_globally(position_m, hint_s_m)
    }

    /// [`CurvePath::project`] without a hint: the nearest of points sampled along the path,
    /// refined by Newton's method.
    pub fn project_globally(&self, position_m: &Vector2<T>, hint_s_m: T) -> Projection<T> {
        let length = self.path.length_m();
        // Samples no further apart than a quarter of the smallest radius (so that one lies in
        // the tube of the true nearest point) and than 1/256 of the path, at most 4096.
        let radius = self.path.min_radius_m();
        let spacing = (radius * c(0.25)).min(length / c(256.0)).max(length / c(4096.0));
        let count = to_f64((length / spacing).ceil()) as usize;
        // A closed path: the lap the hint is on, so that the laps counted go on.
        let lap_start = if self.path.is_closed() { (hint_s_m / length).floor() * length } else { T::zero() };
        let mut best = (c::<T>(f64::INFINITY), lap_start);
        for i in 0..=count {
            let s = lap_start + spacing * c(i as f64);
            let d = (self.path.point_at(s).position_m - position_m).norm_squared();
            if d < best.0 {
                best = (d, s);
            }
        }
        self.path.nearest(position_m, best.1, spacing * c(2.0))
    }

    /// The path-following frame at `t_s` (s) for the hand position (or the pivot, ILOS)
    /// projected at `projection`, whose water-relative velocity is `velocity_m_s` (NED), with
    /// the current estimate `current_m_s` (NED) for the ground velocity (module documentation).
    pub fn following_frame(
        &self,
        t_s: f64,
        projection: &Projection<T>,
        velocity_m_s: &Vector2<T>,
        current_m_s: &Vector2<T>,
    ) -> Result<LocalFrame<T>, Error> {
        let point = projection.point;
        let kappa = point.curvature_1_m;
        let tube = (T::one() - kappa * projection.cross_track_m).max(c(MIN_TUBE_FACTOR));
        let t = point.tangent;
        let n = point.normal();
        let ground = velocity_m_s + current_m_s;
        let along_ground = ground.dot(&t);
        let s_rate = along_ground / tube;
        let acceleration = Vector2::new(-kappa * s_rate * velocity_m_s.dot(&n), kappa * along_ground * along_ground / tube);
        // The line's point at the projection now (path following has no clock along the path:
        // the along-track error is 0 by the projection, and the recorded reference is p(s*)).
        let line = Line::new(point.position_m, point.course_rad, self.speed_m_s)?.with_time_origin(t_s)?;
        Ok(LocalFrame { point, line, acceleration_m_s2: acceleration, course_rate_rad_s: kappa * s_rate, converged: projection.converged })
    }
}

/// The quasi-steady state at `point` of a path flown at `speed_m_s` in the constant current
/// `current_m_s` (NED), by the vessel of coefficients `k` steered as `steering` (module
/// documentation). `None` where it does not exist (the vessel would have to move backwards
/// through the water, or no surge speed gives the demanded velocity).
pub fn steady_on_path<T: Real>(
    k: &Coefficients<T>,
    steering: Steering<T>,
    point: &PathPoint<T>,
    speed_m_s: T,
    current_m_s: Vector2<T>,
) -> Option<SteadyOnPath<T>> {
    let t = point.tangent;
    let n = point.normal();
    let kappa = point.curvature_1_m;
    let (v_t, v_n) = (current_m_s.dot(&t), current_m_s.dot(&n));
    match steering {
        Steering::HandPosition { mode, hand_distance_m: l } => {
            // The water-relative velocity of h, xi_34, in the path frame [along, across].
            let xi = match mode {
                Mode::Tracking => Vector2::new(speed_m_s - v_t, -v_n),
                Mode::PathFollowing => Vector2::new(speed_m_s, -v_n),
            };
            let along_ground = xi.x + v_t;
            let speed = xi.norm();
            // The heading turns with the course chi_p (at kappa s' = kappa (t . h')) and with
            // delta, the direction of xi from the tangent, which a current turns as the tangent
            // does (dv_t/dchi = v_n, dv_n/dchi = -v_t): d delta/d chi = (u_d v_t - |V|^2) /
            // |xi|^2 in tracking, u_d v_t / |xi|^2 in path following. (The body angle of
            // [u_r, v_r + l r] changes at second order in the current, and is left out.)
            let turning = match mode {
                Mode::Tracking => (speed_m_s * v_t - current_m_s.norm_squared()) / (speed * speed),
                Mode::PathFollowing => speed_m_s * v_t / (speed * speed),
            };
            let r = kappa * along_ground * (T::one() + turning);
            // u_r with u_r^2 + (v_r + l r)^2 = |xi|^2 and v_r = -X(u_r) r / Y(u_r): fixed-point
            // steps from |xi|. Each step shrinks the error by about (side / |xi|)^2 (1e-3 on
            // the LAUV's 10 m turn at 1 m/s), so four reach the rounding of u_r.
            let mut u = speed;
            let mut side = T::zero();
            for _ in 0..STEADY_ITERATIONS {
                let v = -k.x_of(u) * r / k.y_of(u);
                side = v + l * r;
                let u2 = speed * speed - side * side;
                if !(u2 > T::zero()) {
                    return None;
                }
                u = u2.sqrt();
            }
            // psi = direction of xi (NED) - angle of [u_r, v_r + l r] in the body frame.
            let heading = point.course_rad + xi.y.atan2(xi.x) - side.atan2(u);
            heading.is_finite().then_some(SteadyOnPath { heading_rad: heading, yaw_rate_rad_s: r })
        }
        Steering::Ilos => {
            // The pivot at u_r = u_d, its ground velocity along the path:
            // |w| sin(psi + beta - chi) = -V_n, w = [u_d, v_r], beta = atan2(v_r, u_d).
            let u = speed_m_s;
            let mut r = kappa * (u + v_t);
            let mut relative = T::zero();
            let mut beta = T::zero();
            for _ in 0..STEADY_ITERATIONS {
                let v = -k.x_of(u) * r / k.y_of(u);
                let w = (u * u + v * v).sqrt();
                let sine = -v_n / w;
                if !(sine.abs() < T::one()) {
                    return None;
                }
                beta = v.atan2(u);
                relative = sine.asin();
                // The course rate times 1 + d relative/d chi: asin(-v_n/|w|) turns with the
                // tangent as -v_n does (d(-v_n)/d chi = v_t).
                r = kappa * (w * relative.cos() + v_t) * (T::one() + v_t / (w * relative.cos()));
            }
            let heading = point.course_rad + relative - beta;
            heading.is_finite().then_some(SteadyOnPath { heading_rad: heading, yaw_rate_rad_s: r })
        }
    }
}

/// The water-relative velocity (NED, m/s) of the point at `hand_distance_m` ahead of the pivot
/// of `state` (eq. 6: `R(psi) [u_r, v_r + l r]`; the pivot's own for `l = 0`).
#[inline]
pub(crate) fn water_velocity<T: Real>(state: &VesselState<T>, (sin_psi, cos_psi): (T, T), hand_distance_m: T) -> Vector2<T> {
    let (u, v, r) = (state.velocity.x, state.velocity.y, state.velocity.z);
    let side = v + hand_distance_m * r;
    Vector2::new(u * cos_psi - side * sin_psi, u * sin_psi + side * cos_psi)
}
