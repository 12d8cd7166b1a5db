//! Piecewise-linear references through waypoints, and a controller that flies them leg by leg.
//!
//! The paper treats one straight line at constant speed (Section IV) and notes in its
//! introduction that this is no real restriction, "since it is common for marine operations to
//! define a desired trajectory as a piecewise linear trajectory, i.e., desired trajectories are
//! generally defined by several waypoints and straight lines connecting these". [`Waypoints`]
//! is such a trajectory, and [`Mission`] flies it with the paper's controller unchanged: each
//! leg is a [`Line`] in whose frame the controller works (eq. 12 or 34), and at a leg change
//! [`Controller::set_line`] moves the integral states into the new leg's frame, so that the
//! current estimate of eq. (23) (corrected, `docs/ERRATA.md` item 5) carries over.
//!
//! Which leg is active:
//! - **tracking** (eq. 12, Theorem 1): by time. The reference point moves along the legs at
//!   their speeds from the time origin `t0_s`; the active leg is the one whose time interval
//!   contains `t - t0_s` ([`Waypoints::leg_at_time`]).
//! - **path following** (eq. 34, Corollary 1): by position, there being no clock along the
//!   path. Leg `i` ends when the hand position `h` reaches its *finish line*: the line across the
//!   leg at `switch_distance_m` before its end waypoint, i.e. when `h`'s along-track coordinate
//!   in the leg's frame reaches `L_i - switch_distance_m` ([`Waypoints::along_track_m`]).
//!
//! After the last waypoint the reference goes on along the last leg at its speed, in both
//! modes: a mission that ended in station keeping would break Assumption 7 (`u_d > V_x`), which
//! needs the reference to move.
//!
//! Times are `f64` seconds on the controller's clock, whatever `T` (see [`Line`]).

use nalgebra::Vector2;

use crate::actuators::Saturation;
use crate::conditions::check_conditions;
use crate::approach::Approach;
use crate::controller::{ControlOutput, Controller, Gains, Mode};
use crate::error::{finite, finite_time, Error};
use crate::line::Line;
use crate::vessel::{Vessel, VesselState};
use crate::real::{to_f64, wrap_pi, Real};
use crate::telemetry::Telemetry;

/// The speeds of the legs of a [`Waypoints`] path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LegSpeeds<'a, T: Real> {
    /// The same speed `u_d` on every leg (m/s, > 0).
    Uniform(T),
    /// One speed per leg (m/s, each > 0): `speeds[i]` on leg `i`, from waypoint `i` to `i + 1`.
    PerLeg(&'a [T]),
}

/// A piecewise-linear path through waypoints (NED, m), each leg traversed at its own speed,
/// over borrowed slices (no allocation).
///
/// Leg `i` runs from `points_m[i]` to `points_m[i + 1]`; the reference point is at
/// `points_m[0]` at `t0_s`, and passes `points_m[i]` at [`Waypoints::leg_start_s`]`(i)`. Before
/// `t0_s` the reference is on the first leg's extension behind the first waypoint, after the
/// last waypoint on the last leg's extension beyond it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoints<'a, T: Real> {
    points_m: &'a [Vector2<T>],
    speeds: LegSpeeds<'a, T>,
    t0_s: f64,
}

impl<'a, T: Real> Waypoints<'a, T> {
    /// A path through `points_m` (NED, m; at least 2, all finite, consecutive points distinct)
    /// with the leg speeds `speeds`, whose reference point is at `points_m[0]` at time `t0_s`
    /// (s, the controller's clock).
    ///
    /// Fails with [`Error::InvalidParameter`] for fewer than 2 points, a speed slice whose
    /// length is not the number of legs or a non-finite `t0_s`, and with
    /// [`Error::InvalidWaypoint`], naming the index, for a non-finite point, a point equal to
    /// the previous one, a speed that is not positive and finite, or a leg whose duration
    /// (length / speed) is not finite.
    pub fn new(points_m: &'a [Vector2<T>], speeds: LegSpeeds<'a, T>, t0_s: f64) -> Result<Self, Error> {
        let t0_s = finite_time("waypoints time origin t0 (s)", t0_s)?;
        if points_m.len() < 2 {
            return Err(Error::InvalidParameter {
                name: "number of waypoints",
                value: points_m.len() as f64,
                expected: ">= 2",
            });
        }
        for (index, p) in points_m.iter().enumerate() {
            for (name, x) in [("waypoint north x (m)", p.x), ("waypoint east y (m)", p.y)] {
                if !x.is_finite() {
                    return Err(Error::InvalidWaypoint { index, name, value: to_f64(x), expected: "finite" });
                }
            }
        }
        let legs = points_m.len() - 1;
        match speeds {
            LegSpeeds::Uniform(speed) => check_speed(0, speed)?,
            LegSpeeds::PerLeg(s) if s.len() != legs => {
                return Err(Error::InvalidParameter {
                    name: "number of leg speeds",
                    value: s.len() as f64,
                    expected: "one per leg: the number of waypoints minus 1",
                });
            }
            LegSpeeds::PerLeg(s) => {
                for (index, speed) in s.iter().enumerate() {
                    check_speed(index, *speed)?;
                }
            }
        }
        let path = Self { points_m, speeds, t0_s };
        let mut t_s = t0_s;
        for index in 0..legs {
            let length = path.length(index);
            if !(length > T::zero()) {
                return Err(Error::InvalidWaypoint {
                    index: index + 1,
                    name: "distance from the previous waypoint (m)",
                    value: to_f64(length),
                    expected: "> 0 (consecutive waypoints distinct)",
                });
            }
            if !length.is_finite() {
                return Err(Error::InvalidWaypoint {
                    index: index + 1,
                    name: "distance from the previous waypoint (m)",
                    value: to_f64(length),
                    expected: "finite",
                });
            }
            // The leg start times are sums of these in f64; all of them must be finite.
            t_s += path.duration(index);
            if !t_s.is_finite() {
                return Err(Error::InvalidWaypoint {
                    index,
                    name: "time at the end of the leg (s)",
                    value: t_s,
                    expected: "finite (a leg too long for its speed)",
                });
            }
        }
        Ok(path)
    }

    /// [`Waypoints::new`] with one speed for all legs.
    pub fn with_speed(points_m: &'a [Vector2<T>], speed_m_s: T, t0_s: f64) -> Result<Self, Error> {
        Self::new(points_m, LegSpeeds::Uniform(speed_m_s), t0_s)
    }

    /// The waypoints (NED, m).
    pub fn points_m(&self) -> &'a [Vector2<T>] {
        self.points_m
    }

    /// The leg speeds.
    pub fn speeds(&self) -> LegSpeeds<'a, T> {
        self.speeds
    }

    /// The time at which the reference point is at the first waypoint (s).
    pub fn t0_s(&self) -> f64 {
        self.t0_s
    }

    /// Number of legs, one less than the number of waypoints (at least 1).
    pub fn leg_count(&self) -> usize {
        self.points_m.len() - 1
    }

    /// Index of the last leg.
    pub fn last_leg(&self) -> usize {
        self.points_m.len() - 2
    }

    /// Speed `u_d` of leg `leg` (m/s); `None` past the last leg.
    pub fn leg_speed_m_s(&self, leg: usize) -> Option<T> {
        (leg < self.leg_count()).then(|| self.speed(leg))
    }

    /// Length of leg `leg` (m); `None` past the last leg.
    pub fn leg_length_m(&self, leg: usize) -> Option<T> {
        (leg < self.leg_count()).then(|| self.length(leg))
    }

    /// Course `chi` of leg `leg` (rad, NED, clockwise from north), in `[-pi, pi]` (atan2 of the
    /// leg's direction, so that a reverse leg is at `+-pi`, not at `chi + pi` of the previous
    /// one); `None` past the last leg.
    pub fn leg_course_rad(&self, leg: usize) -> Option<T> {
        (leg < self.leg_count()).then(|| self.course(leg))
    }

    /// Time the reference point takes over leg `leg`, its length over its speed (s); `None`
    /// past the last leg (which goes on for ever).
    pub fn leg_duration_s(&self, leg: usize) -> Option<f64> {
        (leg < self.leg_count()).then(|| self.duration(leg))
    }

    /// The time at which the reference point passes waypoint `leg`, the start of leg `leg` (s):
    /// `t0_s` plus the durations of the legs before it, summed in that order in f64; `None`
    /// past the last leg.
    pub fn leg_start_s(&self, leg: usize) -> Option<f64> {
        (leg < self.leg_count()).then(|| (0..leg).fold(self.t0_s, |t, i| t + self.duration(i)))
    }

    /// Leg `leg` as a [`Line`]: from waypoint `leg` along the leg's course at its speed, with
    /// its time origin at [`Waypoints::leg_start_s`]`(leg)`, the time the reference passes that
    /// waypoint. Fails with [`Error::InvalidParameter`] past the last leg.
    pub fn leg_line(&self, leg: usize) -> Result<Line<T>, Error> {
        match self.leg_start_s(leg) {
            Some(start_s) => self.line(leg, start_s),
            None => Err(Error::InvalidParameter {
                name: "leg index",
                value: leg as f64,
                expected: "less than the number of legs",
            }),
        }
    }

    /// The active leg at time `t_s` (s) and its [`Line`] ([`Waypoints::leg_line`]): the leg whose
    /// interval `[leg_start_s(i), leg_start_s(i + 1))` contains `t_s`; leg 0 before `t0_s`, the
    /// last leg after the last waypoint. The line's reference point at `t_s` is the reference
    /// of the whole path. Fails only for a non-finite `t_s`.
    pub fn leg_at_time(&self, t_s: f64) -> Result<(usize, Line<T>), Error> {
        let t_s = finite_time("waypoints time t (s)", t_s)?;
        let (leg, start_s) = self.leg_after(0, self.t0_s, t_s);
        Ok((leg, self.line(leg, start_s)?))
    }

    /// The reference point at time `t_s` (NED, m): [`Waypoints::leg_at_time`]'s line there.
    pub fn reference_m(&self, t_s: f64) -> Result<Vector2<T>, Error> {
        let (_, line) = self.leg_at_time(t_s)?;
        Ok(line.point(t_s))
    }

    /// Along-track coordinate of `point_m` (NED, m) in the frame of leg `leg`: its distance
    /// from waypoint `leg` along the leg (m; negative behind it, the leg's length at its end
    /// waypoint); `None` past the last leg. [`Mission`] ends leg `leg` in path following when
    /// the hand position reaches `L - switch_distance_m`.
    pub fn along_track_m(&self, leg: usize, point_m: &Vector2<T>) -> Option<T> {
        (leg < self.leg_count()).then(|| self.along(leg, point_m))
    }

    // Private accessors for `leg < leg_count()` (checked by callers); slices index out of
    // bounds nowhere else.

    fn vector(&self, leg: usize) -> Vector2<T> {
        self.points_m[leg + 1] - self.points_m[leg]
    }

    fn length(&self, leg: usize) -> T {
        self.vector(leg).norm()
    }

    fn course(&self, leg: usize) -> T {
        let d = self.vector(leg);
        d.y.atan2(d.x)
    }

    fn speed(&self, leg: usize) -> T {
        match self.speeds {
            LegSpeeds::Uniform(speed) => speed,
            LegSpeeds::PerLeg(s) => s[leg],
        }
    }

    fn duration(&self, leg: usize) -> f64 {
        to_f64(self.length(leg)) / to_f64(self.speed(leg))
    }

    fn along(&self, leg: usize, point_m: &Vector2<T>) -> T {
        let d = self.vector(leg);
        (point_m - self.points_m[leg]).dot(&d) / d.norm()
    }

    /// The line of leg `leg` whose reference passes its first waypoint at `start_s`.
    pub(crate) fn line(&self, leg: usize, start_s: f64) -> Result<Line<T>, Error> {
        Line::new(self.points_m[leg], self.course(leg), self.speed(leg))?.with_time_origin(start_s)
    }

    /// The leg active now and its start time, from leg `leg` (started at `start_s`): by time
    /// in tracking, by the hand position's finish lines in path following (see
    /// [`Mission::update`]); forward only.
    pub(crate) fn next_leg(
        &self,
        mode: Mode,
        (leg, start_s): (usize, f64),
        t_s: f64,
        state: &VesselState<T>,
        hand_distance_m: T,
        switch_distance_m: T,
    ) -> (usize, f64) {
        match mode {
            Mode::PathFollowing => {
                let h = hand_position_m(state, hand_distance_m);
                let (mut leg, mut start_s) = (leg, start_s);
                while leg < self.last_leg() && self.along(leg, &h) >= self.length(leg) - switch_distance_m {
                    start_s += self.duration(leg);
                    leg += 1;
                }
                (leg, start_s)
            }
            _ => self.leg_after(leg, start_s, t_s),
        }
    }

    /// Checks `switch_distance_m` (>= 0 and shorter than every leg).
    pub(crate) fn check_switch_distance(&self, switch_distance_m: T) -> Result<T, Error> {
        let switch_distance_m = finite("switch distance (m)", switch_distance_m)?;
        if !(switch_distance_m >= T::zero()) {
            return Err(Error::InvalidParameter {
                name: "switch distance (m)",
                value: to_f64(switch_distance_m),
                expected: ">= 0",
            });
        }
        for index in 0..self.leg_count() {
            // A leg no longer than the distance would end where it starts, and be skipped.
            if !(switch_distance_m < self.length(index)) {
                return Err(Error::InvalidWaypoint {
                    index,
                    name: "leg length (m), not longer than the switch distance",
                    value: to_f64(self.length(index)),
                    expected: "> switch distance",
                });
            }
        }
        Ok(switch_distance_m)
    }

    /// From leg `leg`, which starts at `start_s`, the leg active at `t_s` and its start time
    /// (forward only: `leg` itself if `t_s` is before its end, whatever its start).
    fn leg_after(&self, mut leg: usize, mut start_s: f64, t_s: f64) -> (usize, f64) {
        while leg < self.last_leg() {
            let end_s = start_s + self.duration(leg);
            if t_s < end_s {
                break;
            }
            leg += 1;
            start_s = end_s;
        }
        (leg, start_s)
    }

    /// Whether the last leg, active from `start_s`, is complete at `t_s` for `state`: by
    /// time in tracking (the reference has reached the last waypoint, `t_s >= start_s +
    /// L_last / u_last`), by the hand position in path following (it has reached the last
    /// leg's finish line, `along_last(h) >= L_last - switch_distance_m`, the rule that ends
    /// every other leg). See [`Mission::is_complete`].
    pub(crate) fn last_leg_done(
        &self,
        mode: Mode,
        start_s: f64,
        t_s: f64,
        state: &VesselState<T>,
        hand_distance_m: T,
        switch_distance_m: T,
    ) -> bool {
        let last = self.last_leg();
        match mode {
            Mode::PathFollowing => {
                self.along(last, &hand_position_m(state, hand_distance_m)) >= self.length(last) - switch_distance_m
            }
            _ => t_s >= start_s + self.duration(last),
        }
    }
}

/// The hand position `h = p + l (cos psi, sin psi)` (eq. 6c-d, NED, m) that the legs' finish
/// lines are crossed by.
fn hand_position_m<T: Real>(state: &VesselState<T>, hand_distance_m: T) -> Vector2<T> {
    let (sin, cos) = state.heading_rad.sin_cos();
    state.position_m + Vector2::new(cos, sin) * hand_distance_m
}

fn check_speed<T: Real>(index: usize, speed: T) -> Result<(), Error> {
    if speed.is_finite() && speed > T::zero() {
        Ok(())
    } else {
        Err(Error::InvalidWaypoint { index, name: "leg speed (m/s)", value: to_f64(speed), expected: "finite and > 0" })
    }
}

/// Where a mission is on its path: the active leg, when the reference passed its first
/// waypoint, and whether the path is complete (shared by [`Mission`] and [`OwnedMission`]).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Progress {
    leg: usize,
    /// When the reference passes the active leg's first waypoint (s).
    leg_start_s: f64,
    /// Latched by [`Progress::update`]: see [`Mission::is_complete`].
    complete: bool,
}

impl Progress {
    fn start(t0_s: f64) -> Self {
        Self { leg: 0, leg_start_s: t0_s, complete: false }
    }

    /// [`Mission::update`] for `controller` flying `waypoints` from this progress.
    fn update<T: Real>(
        &mut self,
        waypoints: &Waypoints<'_, T>,
        controller: &mut Controller<T>,
        switch_distance_m: T,
        t_s: f64,
        state: &VesselState<T>,
    ) -> Result<(ControlOutput<T>, usize), Error> {
        let t_s = finite_time("mission time t (s)", t_s)?;
        state.check_finite("mission state")?;
        // Checked here, before the leg or the completion can change, so that a time going
        // backwards leaves the mission unchanged (the controller would refuse it only after).
        if let Some((last_t_s, _)) = controller.last_update()
            && t_s < last_t_s
        {
            return Err(Error::TimeWentBackwards { t_s, last_t_s });
        }
        let (mode, l) = (controller.mode(), controller.hand_distance_m());
        // A reference that waits (crate::approach) is that much behind the path's schedule:
        // its legs change, and the path completes, by the schedule's time.
        let schedule_s = t_s - controller.schedule_delay_s();
        let (leg, start_s) = waypoints.next_leg(mode, (self.leg, self.leg_start_s), schedule_s, state, l, switch_distance_m);
        if leg != self.leg {
            // set_line checks the time and fails without changing the controller.
            controller.set_line(waypoints.line(leg, start_s)?, t_s)?;
            self.leg = leg;
            self.leg_start_s = start_s;
        }
        if leg == waypoints.last_leg() && !self.complete {
            self.complete = waypoints.last_leg_done(mode, start_s, schedule_s, state, l, switch_distance_m);
        }
        let out = controller.update(t_s, state)?;
        Ok((out, self.leg))
    }
}

/// The paper's controller flying a [`Waypoints`] path leg by leg: owns a [`Controller`] whose
/// line is the active leg, and changes it with [`Controller::set_line`] (which keeps the NED
/// current estimate) when the leg changes. No allocation. ([`OwnedMission`] is the same over
/// its own copy of the path.)
///
/// The leg changes by time in [`Mode::Tracking`] ([`Waypoints::leg_at_time`]) and by the hand
/// position's finish lines in [`Mode::PathFollowing`] (see the module documentation and
/// [`Mission::update`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Mission<'a, T: Real> {
    controller: Controller<T>,
    waypoints: Waypoints<'a, T>,
    switch_distance_m: T,
    progress: Progress,
}

impl<'a, T: Real> Mission<'a, T> {
    /// The controller of [`Controller::new`] for `vessel`, hand distance `hand_distance_m`,
    /// `gains` and `mode`, on leg 0 of `waypoints`.
    ///
    /// `switch_distance_m` (m, >= 0, shorter than every leg; used in path following only) is
    /// how far before a leg's end waypoint its finish line lies: 0 is ArduPilot's finish line
    /// through the waypoint, a positive one starts the turn early (MSS's along-track distance
    /// to the waypoint below R), so that `h`, which lags a corner, overshoots it less.
    pub fn new(
        vessel: &Vessel<T>,
        waypoints: Waypoints<'a, T>,
        hand_distance_m: T,
        gains: Gains<T>,
        mode: Mode,
        switch_distance_m: T,
    ) -> Result<Self, Error> {
        let switch_distance_m = waypoints.check_switch_distance(switch_distance_m)?;
        let controller = Controller::new(vessel, waypoints.line(0, waypoints.t0_s)?, hand_distance_m, gains, mode)?;
        Ok(Self { controller, waypoints, switch_distance_m, progress: Progress::start(waypoints.t0_s) })
    }

    /// One sample of the autopilot at time `t_s` (s): moves to the leg that is active now, then
    /// [`Controller::update`]. Returns the control output and the index of the active leg.
    ///
    /// The active leg:
    /// - tracking: the one whose time interval contains `t_s` ([`Waypoints::leg_at_time`]);
    /// - path following: from the active leg on, the first whose finish line the hand position
    ///   `h = p + l (cos psi, sin psi)` (eq. 6c-d) has not reached, i.e. the first `i` with
    ///   `along_i(h) < L_i - switch_distance_m` ([`Waypoints::along_track_m`]), or the last
    ///   leg. `h` and not the pivot point `p`, because `h` is the output the controller puts on
    ///   the line (eq. 9 makes it a double integrator; `p` trails it by `l` and swings out at a
    ///   turn). A line across the leg, unlike a circle of acceptance round the waypoint, is
    ///   crossed by a vessel that is still far from the path when it gets there (the LSTS DUNE
    ///   issue 93 case), so the mission never stalls on a leg. Legs are only ever advanced: a
    ///   vessel pushed back behind a finish line stays on the next leg.
    ///
    /// At a change of leg, [`Controller::set_line`] moves the integral states into the new
    /// leg's frame, keeping the NED current estimate (tracking) or the part of the cross-track
    /// current the new leg can see (path following). The saturation given with
    /// [`Mission::set_saturation`] is kept across it.
    ///
    /// Fails, with the mission unchanged, for a non-finite `t_s` or state or a time earlier
    /// than the previous update; fails after the leg change and the completion (which then
    /// stand, being functions of the time or position alone) if the law overflows.
    pub fn update(&mut self, t_s: f64, state: &VesselState<T>) -> Result<(ControlOutput<T>, usize), Error> {
        self.progress.update(&self.waypoints, &mut self.controller, self.switch_distance_m, t_s, state)
    }

    /// Whether the path has been flown to its end, by the rule that ends every leg applied to
    /// the last one ([`Mission::update`]):
    /// - tracking: the reference has reached the last waypoint, i.e. an update came at
    ///   `t_s >= leg_start_s(last) + L_last / u_last` (the sum of the leg durations after
    ///   `t0_s`);
    /// - path following: on the last leg, the hand position has reached its finish line,
    ///   `along_last(h) >= L_last - switch_distance_m` (past the perpendicular through the
    ///   last waypoint, or within the switch distance of it).
    ///
    /// Latched: once complete a mission stays complete (legs only advance too). The controller
    /// goes on along the last leg's extension after it (module documentation); what to do at
    /// the end (a new mission, loiter, surface) is the autopilot's.
    pub fn is_complete(&self) -> bool {
        self.progress.complete
    }

    /// Anti-windup for a waypoint flight: [`Controller::set_saturation`] on the mission's
    /// controller (which input was held at which limit since the last update, from the
    /// actuators' feedback or [`crate::ActuatorLimits::apply`]); kept across leg changes,
    /// until set again.
    pub fn set_saturation(&mut self, saturation: Saturation) {
        self.controller.set_saturation(saturation);
    }

    /// The saturation last given with [`Mission::set_saturation`].
    pub fn saturation(&self) -> Saturation {
        self.controller.saturation()
    }

    /// The shaping of the controller's outer loop for getting under way
    /// ([`Controller::set_approach`]); with a wait distance, in tracking, the legs change and
    /// the path completes by the schedule of the reference that waited.
    pub fn set_approach(&mut self, approach: Option<Approach<T>>) {
        self.controller.set_approach(approach);
    }

    /// The index of the active leg.
    pub fn leg(&self) -> usize {
        self.progress.leg
    }

    /// The log record of the update `out` at `t_s` (s), whose command was applied as
    /// `applied_f`: [`Telemetry::new`] with this mission's mode, active leg and
    /// [`Mission::saturation`] (call it after [`Mission::set_saturation`] for this command's
    /// saturation, before it for the one this update integrated with).
    pub fn telemetry(&self, t_s: f64, out: &ControlOutput<T>, applied_f: Vector2<T>) -> Telemetry<T> {
        Telemetry::new(t_s, self.controller.mode(), self.progress.leg, out, applied_f, self.saturation())
    }

    /// The controller, whose line is the active leg.
    pub fn controller(&self) -> &Controller<T> {
        &self.controller
    }

    /// The path.
    pub fn waypoints(&self) -> &Waypoints<'a, T> {
        &self.waypoints
    }

    /// The switch distance before each leg's end waypoint (m; path following).
    pub fn switch_distance_m(&self) -> T {
        self.switch_distance_m
    }

    /// The current estimate (NED, m/s; `None` in path following): [`Controller::current_estimate_m_s`].
    pub fn current_estimate_m_s(&self) -> Option<Vector2<T>> {
        self.controller.current_estimate_m_s()
    }

    /// A bumpless start from a known current: [`Controller::set_current_estimate_m_s`].
    pub fn set_current_estimate_m_s(&mut self, current_m_s: Vector2<T>) -> Result<(), Error> {
        self.controller.set_current_estimate_m_s(current_m_s)
    }

    /// [`Controller::set_max_gap_s`].
    pub fn set_max_gap_s(&mut self, max_gap_s: f64) -> Result<(), Error> {
        self.controller.set_max_gap_s(max_gap_s)
    }

    /// The heading relative to the active leg's course, `psi - chi` wrapped to `[-pi, pi]`
    /// (rad): at steady state it is the crab angle. (The control law itself needs no wrapping:
    /// it uses only `sin`, `cos` of `psi - chi`.) The vessel's `psi` is not wrapped and may
    /// have wound up by whole turns; this is the same for any of them.
    pub fn heading_error_rad(&self, heading_rad: T) -> T {
        wrap_pi(heading_rad - self.controller.line().course_rad())
    }

    /// The heading the vessel settles to on the active leg in the current `current_m_s` (NED,
    /// m/s): the leg's course plus the crab angle of the steady state of Theorem 1 /
    /// Corollary 1 ([`check_conditions`]), wrapped to `[-pi, pi]` (rad). On a leg at course
    /// `pi` (a reverse leg) the sum would otherwise exceed `pi`, and compared with a heading
    /// near `-pi` would look like a whole turn off. Fails only for a non-finite current.
    pub fn predicted_steady_heading_rad(&self, current_m_s: Vector2<T>) -> Result<T, Error> {
        let steady = check_conditions(&self.controller, current_m_s)?.steady_state;
        Ok(wrap_pi(self.controller.line().course_rad() + steady.crab_angle_rad))
    }
}

/// A [`Mission`] over its own copy of the path (a [`WaypointPath`], at most [`MAX_WAYPOINTS`]
/// points, no allocation), with no lifetime: for an autopilot that cannot keep the slices of
/// a [`Waypoints`] alive beside it (a binding, a task holding its mission in a static). It
/// flies exactly as the [`Mission`] over the same points does.
#[derive(Debug, Clone, PartialEq)]
pub struct OwnedMission<T: Real> {
    controller: Controller<T>,
    path: WaypointPath<T>,
    progress: Progress,
}

impl<T: Real> OwnedMission<T> {
    /// [`Mission::new`] over `path`, whose switch distance it uses.
    pub fn new(vessel: &Vessel<T>, path: WaypointPath<T>, hand_distance_m: T, gains: Gains<T>, mode: Mode) -> Result<Self, Error> {
        let waypoints = path.waypoints();
        let controller = Controller::new(vessel, waypoints.line(0, waypoints.t0_s)?, hand_distance_m, gains, mode)?;
        let progress = Progress::start(waypoints.t0_s);
        Ok(Self { controller, path, progress })
    }

    /// [`Mission::update`].
    pub fn update(&mut self, t_s: f64, state: &VesselState<T>) -> Result<(ControlOutput<T>, usize), Error> {
        let waypoints = self.path.waypoints();
        self.progress.update(&waypoints, &mut self.controller, self.path.switch_distance_m(), t_s, state)
    }

    /// [`Mission::is_complete`].
    pub fn is_complete(&self) -> bool {
        self.progress.complete
    }

    /// [`Mission::set_saturation`].
    pub fn set_saturation(&mut self, saturation: Saturation) {
        self.controller.set_saturation(saturation);
    }

    /// The saturation last given with [`OwnedMission::set_saturation`].
    pub fn saturation(&self) -> Saturation {
        self.controller.saturation()
    }

    /// [`Mission::set_approach`].
    pub fn set_approach(&mut self, approach: Option<Approach<T>>) {
        self.controller.set_approach(approach);
    }

    /// The index of the active leg.
    pub fn leg(&self) -> usize {
        self.progress.leg
    }

    /// [`Mission::telemetry`].
    pub fn telemetry(&self, t_s: f64, out: &ControlOutput<T>, applied_f: Vector2<T>) -> Telemetry<T> {
        Telemetry::new(t_s, self.controller.mode(), self.progress.leg, out, applied_f, self.saturation())
    }

    /// The controller, whose line is the active leg.
    pub fn controller(&self) -> &Controller<T> {
        &self.controller
    }

    /// The path.
    pub fn path(&self) -> &WaypointPath<T> {
        &self.path
    }

    /// The current estimate (NED, m/s; `None` in path following): [`Controller::current_estimate_m_s`].
    pub fn current_estimate_m_s(&self) -> Option<Vector2<T>> {
        self.controller.current_estimate_m_s()
    }

    /// A bumpless start from a known current: [`Controller::set_current_estimate_m_s`].
    pub fn set_current_estimate_m_s(&mut self, current_m_s: Vector2<T>) -> Result<(), Error> {
        self.controller.set_current_estimate_m_s(current_m_s)
    }

    /// [`Controller::set_max_gap_s`].
    pub fn set_max_gap_s(&mut self, max_gap_s: f64) -> Result<(), Error> {
        self.controller.set_max_gap_s(max_gap_s)
    }
}

/// The most waypoints a [`WaypointPath`] holds (a simulator owns its path; an autopilot that
/// needs more flies a [`Mission`] over its own slices).
pub const MAX_WAYPOINTS: usize = 64;

/// A [`Waypoints`] path that owns its points and speeds, in fixed-capacity arrays (no
/// allocation), with the switch distance of path following: what a [`crate::Simulator`] flies.
///
/// With the `serde` feature it is saved as its points, its speeds (one for a uniform speed, one
/// per leg otherwise), `t0_s` and the switch distance, and restored through
/// [`WaypointPath::new`], so that a restored path is validated as a new one.
#[cfg_attr(feature = "serde", derive(serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "SavedPath<T>", bound(deserialize = "T: serde::Deserialize<'de>")))]
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointPath<T: Real> {
    points_m: [Vector2<T>; MAX_WAYPOINTS],
    speeds_m_s: [T; MAX_WAYPOINTS],
    len: usize,
    uniform: bool,
    t0_s: f64,
    switch_distance_m: T,
}

impl<T: Real> WaypointPath<T> {
    /// A copy of `points_m` (at most [`MAX_WAYPOINTS`]) and `speeds`, validated as
    /// [`Waypoints::new`] and [`Mission::new`] validate them.
    pub fn new(points_m: &[Vector2<T>], speeds: LegSpeeds<'_, T>, t0_s: f64, switch_distance_m: T) -> Result<Self, Error> {
        if points_m.len() > MAX_WAYPOINTS {
            return Err(Error::InvalidParameter {
                name: "number of waypoints",
                value: points_m.len() as f64,
                expected: "at most MAX_WAYPOINTS (64)",
            });
        }
        let waypoints = Waypoints::new(points_m, speeds, t0_s)?;
        let switch_distance_m = waypoints.check_switch_distance(switch_distance_m)?;
        let mut path = Self {
            points_m: [Vector2::zeros(); MAX_WAYPOINTS],
            speeds_m_s: [T::zero(); MAX_WAYPOINTS],
            len: points_m.len(),
            uniform: matches!(speeds, LegSpeeds::Uniform(_)),
            t0_s,
            switch_distance_m,
        };
        path.points_m[..points_m.len()].copy_from_slice(points_m);
        match speeds {
            LegSpeeds::Uniform(speed) => path.speeds_m_s[0] = speed,
            LegSpeeds::PerLeg(s) => path.speeds_m_s[..s.len()].copy_from_slice(s),
        }
        Ok(path)
    }

    /// The path as a [`Waypoints`] over this path's arrays.
    pub fn waypoints(&self) -> Waypoints<'_, T> {
        let speeds = if self.uniform {
            LegSpeeds::Uniform(self.speeds_m_s[0])
        } else {
            LegSpeeds::PerLeg(&self.speeds_m_s[..self.len - 1])
        };
        Waypoints { points_m: &self.points_m[..self.len], speeds, t0_s: self.t0_s }
    }

    /// The switch distance of path following (m).
    pub fn switch_distance_m(&self) -> T {
        self.switch_distance_m
    }
}

#[cfg(feature = "serde")]
impl<T: Real + serde::Serialize> serde::Serialize for WaypointPath<T> {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let speeds = if self.uniform { 1 } else { self.len - 1 };
        let mut out = serializer.serialize_struct("WaypointPath", 5)?;
        out.serialize_field("points_m", &self.points_m[..self.len])?;
        out.serialize_field("speeds_m_s", &self.speeds_m_s[..speeds])?;
        out.serialize_field("uniform", &self.uniform)?;
        out.serialize_field("t0_s", &self.t0_s)?;
        out.serialize_field("switch_distance_m", &self.switch_distance_m)?;
        out.end()
    }
}

/// A [`WaypointPath`] as saved (see its `Serialize`), before [`WaypointPath::new`] checks it.
#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
#[serde(bound(deserialize = "T: serde::Deserialize<'de>"))]
struct SavedPath<T: Real> {
    points_m: UpTo<Vector2<T>>,
    speeds_m_s: UpTo<T>,
    uniform: bool,
    t0_s: f64,
    switch_distance_m: T,
}

/// A sequence of at most [`MAX_WAYPOINTS`] elements, read without allocating.
#[cfg(feature = "serde")]
struct UpTo<X>([Option<X>; MAX_WAYPOINTS], usize);

#[cfg(feature = "serde")]
impl<X: Copy> UpTo<X> {
    /// The elements read, into `out` (of which the first `len` are overwritten); their number.
    fn copy_into(&self, out: &mut [X; MAX_WAYPOINTS]) -> usize {
        for (dst, src) in out.iter_mut().zip(self.0.iter().flatten()) {
            *dst = *src;
        }
        self.1
    }
}

#[cfg(feature = "serde")]
impl<'de, X: Copy + serde::Deserialize<'de>> serde::Deserialize<'de> for UpTo<X> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Elements<X>(core::marker::PhantomData<X>);
        impl<'de, X: Copy + serde::Deserialize<'de>> serde::de::Visitor<'de> for Elements<X> {
            type Value = UpTo<X>;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "a sequence of at most {MAX_WAYPOINTS} elements")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<UpTo<X>, A::Error> {
                let mut out = UpTo([None; MAX_WAYPOINTS], 0);
                while let Some(x) = seq.next_element()? {
                    if out.1 == MAX_WAYPOINTS {
                        return Err(serde::de::Error::invalid_length(out.1 + 1, &self));
                    }
                    out.0[out.1] = Some(x);
                    out.1 += 1;
                }
                Ok(out)
            }
        }
        deserializer.deserialize_seq(Elements(core::marker::PhantomData))
    }
}

#[cfg(feature = "serde")]
impl<T: Real> TryFrom<SavedPath<T>> for WaypointPath<T> {
    type Error = Error;
    fn try_from(saved: SavedPath<T>) -> Result<Self, Error> {
        let mut points = [Vector2::zeros(); MAX_WAYPOINTS];
        let mut speeds = [T::zero(); MAX_WAYPOINTS];
        let n_points = saved.points_m.copy_into(&mut points);
        let n_speeds = saved.speeds_m_s.copy_into(&mut speeds);
        let speeds = if saved.uniform {
            if n_speeds != 1 {
                return Err(Error::InvalidParameter {
                    name: "number of saved waypoint speeds",
                    value: n_speeds as f64,
                    expected: "1 for a uniform speed",
                });
            }
            LegSpeeds::Uniform(speeds[0])
        } else {
            LegSpeeds::PerLeg(&speeds[..n_speeds])
        };
        Self::new(&points[..n_points], speeds, saved.t0_s, saved.switch_distance_m)
    }
}
