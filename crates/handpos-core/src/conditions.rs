//! The conditions of Theorem 1 (tracking) and Corollary 1 (path following), checked from their
//! definitions, the steady state the theorem predicts, and (for a controller run at a fixed
//! rate with its output held over the step) the stability of the sampled outer loop.
//!
//! A violated condition is a report, not an error: the theorem's conditions are sufficient,
//! not necessary (the paper's own case study violates (13) with the public LAUV numbers and
//! still converges; see `docs/ERRATA.md`).

use nalgebra::{Matrix3, Vector2};

use crate::controller::{Controller, Mode};
use crate::vessel::Coefficients;
use crate::error::{finite, positive, Error};
use crate::real::{c, to_f64, Real};

/// How `value` must compare with `bound` for a condition to hold.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// `value > bound`.
    Greater,
    /// `0 < value < bound`.
    PositiveAndLess,
    /// `value < bound`.
    Less,
}

impl Relation {
    /// `">"` or `"<"`, for tables.
    pub fn symbol(self) -> &'static str {
        match self {
            Relation::Greater => ">",
            Relation::PositiveAndLess | Relation::Less => "<",
        }
    }
}

/// One condition with its value and verdict.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition<T: Real> {
    /// A short stable name (`"eq13_speed"`, ...).
    pub name: &'static str,
    /// Where it comes from in the paper.
    pub equation: &'static str,
    /// What it says, in words.
    pub description: &'static str,
    /// The quantity checked.
    pub value: T,
    /// What it is compared with.
    pub bound: T,
    /// How.
    pub relation: Relation,
    /// Whether it holds.
    pub holds: bool,
}

impl<T: Real> Condition<T> {
    pub(crate) fn new(
        name: &'static str,
        equation: &'static str,
        description: &'static str,
        value: T,
        relation: Relation,
        bound: T,
    ) -> Self {
        // Written so that NaN never holds.
        let holds = match relation {
            Relation::Greater => value > bound,
            Relation::PositiveAndLess => value > T::zero() && value < bound,
            Relation::Less => value < bound,
        };
        Self { name, equation, description, value, bound, relation, holds }
    }

    /// The same with `holds` decided by a test more exact than `value < bound` (the sampled
    /// radii, which round to 1 for tiny steps).
    pub(crate) fn decided(self, holds: bool) -> Self {
        Self { holds, ..self }
    }
}

/// The equilibrium Theorem 1 / Corollary 1 predict: psi at the crab angle, `r = v_r = 0`,
/// `u_r` at the desired relative speed.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyState<T: Real> {
    /// Crab angle phi relative to the line (rad): `atan2(-V_y, u_d - V_x)` (tracking) or
    /// `atan2(-V_y, u_d)` (path following), current in the line frame.
    pub crab_angle_rad: T,
    /// Heading at steady state, NED (rad): line course plus crab angle.
    pub heading_rad: T,
    /// `U_d = sqrt((u_d - V_x)^2 + V_y^2)` (Theorem 1) or `sqrt(u_d^2 + V_y^2)` (Corollary 1),
    /// the steady relative surge speed (m/s).
    pub relative_speed_m_s: T,
    /// `tau_u = d11 U_d / m11` (eq. 3d with `r = v_r = 0`, `u_r' = 0`).
    pub tau_u: T,
    /// `tau_r = 0` (eq. 3f with `r = v_r = 0`, `r' = 0`).
    pub tau_r: T,
    /// Thrust at steady state (N).
    pub thrust_n: T,
    /// Rudder at steady state (rad).
    pub rudder_rad: T,
}

impl<T: Real> SteadyState<T> {
    /// The equilibrium on a line of course `course_rad` at the crab angle `crab_angle_rad` and
    /// relative surge `relative_speed_m_s`, with `r = v_r = 0`: `tau_u = d11 U / m11` (eq. 3d
    /// with `u_r' = 0`), `tau_r = 0` (eq. 3f with `r' = 0`), and the inputs that make them.
    fn on_line(k: &Coefficients<T>, course_rad: T, crab_angle_rad: T, relative_speed_m_s: T) -> Self {
        let tau_u = k.d11 * relative_speed_m_s / k.m11;
        Self {
            crab_angle_rad,
            heading_rad: course_rad + crab_angle_rad,
            relative_speed_m_s,
            tau_u,
            tau_r: T::zero(),
            thrust_n: tau_u / k.tau_u_per_thrust,
            rudder_rad: T::zero(),
        }
    }
}

/// The conditions that hold in a report (12 of the continuous-time theorem, 2 sampled ones),
/// in a fixed order, and the predicted steady state.
///
/// The conditions are stored inline, [`ConditionReport::CAPACITY`] at most, without
/// allocation; [`ConditionReport::conditions`] gives the ones this report has.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConditionReport<T: Real> {
    storage: [Condition<T>; CAPACITY],
    len: usize,
    /// The predicted steady state.
    pub steady_state: SteadyState<T>,
    /// The supremum of the line speeds `u_d` (m/s) for which (13) / (35) holds in this
    /// current: `(13)` holds for every `u_d` in `(u_lo, eq13_max_speed_m_s)` and fails above
    /// it. `None` when no positive `u_d` makes it hold: when `|V_y| >= Y2/Y1` (the current
    /// across the line alone is too strong, see
    /// [`ConditionReport::eq13_max_cross_current_m_s`]), when `Y2/Y1` is not positive and
    /// finite (Assumption 6 broken), or in tracking when `V_x + sqrt((Y2/Y1)^2 - V_y^2) <= 0`
    /// (a current against the line so strong that even `u_d -> 0` is too fast relative to
    /// the water).
    pub eq13_max_speed_m_s: Option<T>,
    /// In a report of [`check_conditions_sampled`]: [`largest_stable_dt_s`] for the
    /// controller, so that a message can say which step would do. `None` in a report of
    /// [`check_conditions`], or when no step makes the sampled loop stable.
    pub largest_stable_dt_s: Option<T>,
    eq13_bound_m_s: T,
}

/// See [`ConditionReport::CAPACITY`].
const CAPACITY: usize = 24;

impl<T: Real> ConditionReport<T> {
    /// The most conditions a report holds: room for the 12 of [`check_conditions`], the
    /// sampled ones of [`check_conditions_sampled`] and [`crate::sampled::check_sampled`], the
    /// pre-flight ones ([`crate::sampled::add_preflight`]) and more to come.
    pub const CAPACITY: usize = CAPACITY;

    /// The conditions of this report, in a fixed order.
    pub fn conditions(&self) -> &[Condition<T>] {
        self.storage.get(..self.len).unwrap_or(&self.storage)
    }

    /// The condition named `name`, if the report has it.
    pub fn get(&self, name: &str) -> Option<&Condition<T>> {
        self.conditions().iter().find(|c| c.name == name)
    }

    /// Whether every condition holds.
    pub fn ok(&self) -> bool {
        self.conditions().iter().all(|c| c.holds)
    }

    /// The conditions that fail.
    pub fn failures(&self) -> impl Iterator<Item = &Condition<T>> {
        self.conditions().iter().filter(|c| !c.holds)
    }

    /// The largest current across the line `|V_y|` (m/s) for which (13) / (35) can hold at
    /// some line speed: `Y2/Y1`, since `U_d >= |V_y|` whatever `u_d` is. `None` when `Y2/Y1`
    /// is not positive and finite (Assumption 6 broken: no current will do).
    pub fn eq13_max_cross_current_m_s(&self) -> Option<T> {
        positive_finite(self.eq13_bound_m_s)
    }

    /// A report of `conditions` (at most [`CAPACITY`]), with no sampled conditions yet.
    fn of(conditions: &[Condition<T>], steady_state: SteadyState<T>, eq13_max_speed_m_s: Option<T>, eq13_bound_m_s: T) -> Self {
        let mut report = Self {
            storage: [conditions[0]; CAPACITY],
            len: 0,
            steady_state,
            eq13_max_speed_m_s,
            largest_stable_dt_s: None,
            eq13_bound_m_s,
        };
        for condition in conditions {
            report.push(*condition);
        }
        report
    }

    /// Appends `condition` (dropped if the report were full, which the fixed lists of this
    /// module never make it).
    pub(crate) fn push(&mut self, condition: Condition<T>) {
        if let Some(slot) = self.storage.get_mut(self.len) {
            *slot = condition;
            self.len += 1;
        }
    }
}

fn positive_finite<T: Real>(x: T) -> Option<T> {
    (x.is_finite() && x > T::zero()).then_some(x)
}

/// Checks Theorem 1 (tracking) or Corollary 1 (path following) for `controller` in the
/// constant current `current_m_s` (NED), from the definitions of `a, b, c, d` in the proof
/// (the printed (16) is wrong; docs/ERRATA.md item 4). Continuous time: the sampled loop is
/// [`check_conditions_sampled`].
///
/// The forward-motion condition (Assumption 7) differs per mode, as the two outer loops
/// regulate different velocities of the hand position `h` (line frame, current `V`):
/// - tracking (eq. 12): `h` follows `p_d`, moving at `u_d` over ground, so at steady state its
///   velocity relative to the water is `(u_d - V_x, -V_y)` and the vessel heads at the crab
///   angle `atan2(-V_y, u_d - V_x)`; it points forward along the line (`|phi| < 90 deg`) only
///   if `u_d > V_x` (`"assumption7_tracking"`). With `u_d < V_x` the current carries `h` faster
///   than the reference and the vessel must head backwards to hold it back.
/// - path following (eq. 34a): the outer loop regulates the *water-relative* along-line
///   velocity `xi_3` of `h` to `u_d`, so its ground velocity along the line is `u_d + V_x`;
///   the vessel makes progress along the path only if `u_d + V_x > 0`
///   (`"assumption7_path_following"`). The crab angle `atan2(-V_y, u_d)` always points forward,
///   so the printed `u_d > V_x` is neither needed nor sufficient here.
///
/// Fails only for a non-finite current; `l > 0` and positive gains hold by construction of the
/// controller (they are still reported, as (14) asks).
pub fn check_conditions<T: Real>(
    controller: &Controller<T>,
    current_m_s: Vector2<T>,
) -> Result<ConditionReport<T>, Error> {
    finite("current x (m/s)", current_m_s.x)?;
    finite("current y (m/s)", current_m_s.y)?;
    use Relation::{Greater, PositiveAndLess};
    let k = controller.coefficients();
    let g = controller.gains();
    let l = controller.hand_distance_m();
    let line = controller.line();
    let u_d = line.speed_m_s();
    let v = line.vector_to_line(&current_m_s);
    let zero = T::zero();
    let one = T::one();
    let eq13_bound = k.y2 / k.y1;

    // Water-relative along-line velocity of h at steady state, and the forward condition.
    let (along, forward) = match controller.mode() {
        Mode::Tracking => (
            u_d - v.x,
            Condition::new(
                "assumption7_tracking",
                "Assumption 7 (Theorem 1)",
                "u_d > V_x (line frame): h moves at u_d over ground, so the vessel moves at u_d - V_x through the water; the crab angle atan2(-V_y, u_d - V_x) points forward only then",
                u_d,
                Greater,
                v.x,
            ),
        ),
        Mode::PathFollowing => (
            u_d,
            Condition::new(
                "assumption7_path_following",
                "Assumption 7 (Corollary 1, eq. 34a)",
                "u_d + V_x > 0 (line frame): h moves at u_d through the water, so at u_d + V_x over ground; it progresses along the path only then",
                u_d + v.x,
                Greater,
                zero,
            ),
        ),
    };
    let (speed_name, speed_eq, speed_desc) = match controller.mode() {
        Mode::Tracking => ("eq13_speed", "(13)", "0 < U_d < Y2/Y1, U_d = |(u_d - V_x, V_y)| (equivalently d > c)"),
        Mode::PathFollowing => ("eq35_speed", "(35)", "0 < U_d < Y2/Y1, U_d = |(u_d, V_y)| (equivalently d > c)"),
    };
    let u_rel = (along * along + v.y * v.y).sqrt();
    let crab = (-v.y).atan2(along);

    // The proof's constants (after (18)), for the speed u_rel.
    let a = (k.y1 - (k.x1 - one) / l) * u_rel;
    let b = k.y2 + k.x2 / l;
    let cc = k.y1 * u_rel * u_rel / l;
    let d = k.y2 * u_rel / l;

    let conditions = [
        Condition::new("assumption6_y1", "Assumption 6", "Y1 > 0 (stable sway: Y(u_r) < 0)", k.y1, Greater, zero),
        Condition::new("assumption6_y2", "Assumption 6", "Y2 > 0 (stable sway: Y(u_r) < 0)", k.y2, Greater, zero),
        forward,
        Condition::new(speed_name, speed_eq, speed_desc, u_rel, PositiveAndLess, eq13_bound),
        Condition::new("a_positive", "(16), corrected", "a = (Y1 - (X1 - 1)/l) U_d > 0", a, Greater, zero),
        Condition::new("b_positive", "(16), corrected", "b = Y2 + X2/l > 0, i.e. l > -X2/Y2", b, Greater, zero),
        Condition::new("c_positive", "proof of Thm 1", "c = Y1 U_d^2 / l > 0", cc, Greater, zero),
        // d > c, which makes psi = phi + pi a saddle, is (13) again (d/c = Y2 / (Y1 U_d)); it
        // is not listed twice.
        Condition::new("d_positive", "proof of Thm 1", "d = Y2 U_d / l > 0", d, Greater, zero),
        Condition::new("gains_positive_x", "(14)", "min(k_vx, k_px, k_Ix) > 0", g.kv.x.min(g.kp.x).min(g.ki.x), Greater, zero),
        Condition::new("gains_positive_y", "(14)", "min(k_vy, k_py, k_Iy) > 0", g.kv.y.min(g.kp.y).min(g.ki.y), Greater, zero),
        Condition::new("hurwitz_x", "(15)", "k_vx k_px > k_Ix (s^3 + k_v s^2 + k_p s + k_I Hurwitz)", g.kv.x * g.kp.x, Greater, g.ki.x),
        Condition::new("hurwitz_y", "(15)", "k_vy k_py > k_Iy (s^3 + k_v s^2 + k_p s + k_I Hurwitz)", g.kv.y * g.kp.y, Greater, g.ki.y),
    ];

    let steady_state = SteadyState::on_line(k, line.course_rad(), crab, u_rel);
    let mut report = ConditionReport::of(&conditions, steady_state, eq13_max_speed(controller.mode(), eq13_bound, v), eq13_bound);
    if let Some(approach) = controller.approach() {
        for condition in approach_conditions(approach, controller.mode(), v, u_rel) {
            report.push(condition);
        }
    }
    Ok(report)
}

/// The shaping for getting under way ([`crate::approach`]) is inactive at the steady state,
/// so that the closed loop there is the paper's: at the steady state `mu = 0`, so the demanded
/// velocity of `h` through the water is its velocity, `w = [u_d, 0] - V` in tracking and
/// `[u_d, -V_y]` in path following (line frame), and the correction `c = [u_d, 0] - w` is the
/// current `V` (its cross part `[0, V_y]` in path following); the vessel moves along its
/// heading (`v_r = 0`), so `w`'s part along the heading is all of it, `U_d`.
fn approach_conditions<T: Real>(approach: &crate::approach::Approach<T>, mode: Mode, v: Vector2<T>, u_rel: T) -> [Condition<T>; 2] {
    let correction = match mode {
        Mode::Tracking => v.norm(),
        Mode::PathFollowing => v.y.abs(),
    };
    [
        Condition::new(
            "approach_speed_above_current",
            "crate::approach, steady state",
            "approach speed > |c| at the steady state, c = V (tracking) or V_y (path following): the bound on the outer loop's correction is not reached there",
            approach.approach_speed_m_s(),
            Relation::Greater,
            correction,
        ),
        Condition::new(
            "steerage_below_steady_speed",
            "crate::approach, steady state",
            "steerage speed < U_d, the demanded speed of h along the heading at the steady state: the steerage shaping is inactive there",
            approach.steerage_speed_m_s(),
            Relation::Less,
            u_rel,
        ),
    ]
}

/// The conditions of the ILOS stability theorem (Borhaug, Pavlov, Pettersen, CDC 2008,
/// Theorem 1; Caharija et al., IEEE TCST 2016, Theorem 1, 2D case) for `controller` on its
/// line in the constant current `current_m_s` (NED, m/s), and the steady state it predicts.
///
/// With `V_max = |V|` (the papers bound the current's magnitude) and the sway model
/// `v_r' = X(u_r) r + Y(u_r) v_r` of eq. (3) (`X(u) = -X1 u + X2`, `Y(u) = -Y1 u - Y2`):
/// - `Y(u_d) < 0`: sway damped at the desired speed;
/// - `u_d > V_max`: the vessel is faster through the water than the current;
/// - `0 < sigma < u_d - V_max`;
/// - `Delta > |X(u_d)| / |Y(u_d)| * 5/4 * (u_d + 2 V_max + sigma) / (u_d - V_max - sigma)`.
///
/// They give uniform global asymptotic (and local exponential) stability of `y_e = 0`; like
/// Theorem 1's they are sufficient, not necessary. The bound on `Delta` is the papers' as
/// recalled here: the constants (`5/4`, `2 V_max`) could not be checked against the printed
/// theorem in this project (docs/ERRATA.md says so), and a violated one is reported, never
/// enforced. The steady state: `psi = chi - asin(V_perp / u_d)`, `u_r = u_d`,
/// `v_r = r = 0`, `tau_u = d11 u_d / m11`, `tau_r = 0`.
pub fn check_ilos_conditions<T: Real>(
    controller: &crate::ilos::IlosController<T>,
    current_m_s: Vector2<T>,
) -> Result<ConditionReport<T>, Error> {
    use Relation::{Greater, Less, PositiveAndLess};
    finite("current x (m/s)", current_m_s.x)?;
    finite("current y (m/s)", current_m_s.y)?;
    let k = controller.coefficients();
    let g = controller.gains();
    let line = controller.line();
    let u_d = line.speed_m_s();
    let zero = T::zero();
    let v_max = current_m_s.norm();
    let cross = line.vector_to_line(&current_m_s).y;
    let y = k.y_of(u_d);
    let x = k.x_of(u_d);
    let room = u_d - v_max - g.sigma_m_s;
    let lookahead_bound = x.abs() / y.abs() * c(1.25) * (u_d + c::<T>(2.0) * v_max + g.sigma_m_s) / room;
    let lookahead_bound = if room > zero { lookahead_bound } else { T::max_value().unwrap_or(lookahead_bound) };
    let conditions = [
        Condition::new("ilos_sway_damped", "ILOS Thm 1", "Y(u_d) = -Y1 u_d - Y2 < 0 (sway damped at u_d)", y, Less, zero),
        Condition::new("ilos_speed", "ILOS Thm 1", "u_d > V_max = |V| (faster through the water than the current)", u_d, Greater, v_max),
        Condition::new("ilos_sigma", "ILOS Thm 1", "0 < sigma < u_d - V_max", g.sigma_m_s, PositiveAndLess, u_d - v_max),
        Condition::new(
            "ilos_lookahead",
            "ILOS Thm 1",
            "Delta > |X(u_d)|/|Y(u_d)| * 5/4 * (u_d + 2 V_max + sigma)/(u_d - V_max - sigma)",
            g.lookahead_m,
            Greater,
            lookahead_bound,
        ),
        Condition::new(
            "ilos_gains_positive",
            "yaw and surge loops",
            "min(k_u, k_psi, k_r) > 0",
            g.surge_gain_1_s.min(g.heading_gain_1_s2).min(g.yaw_rate_gain_1_s),
            Greater,
            zero,
        ),
    ];
    let ratio = cross / u_d;
    // |V_perp| >= u_d has no steady state (and fails `ilos_speed`); the crab angle is then
    // clamped to +-90 deg rather than made NaN.
    let crab = -ratio.max(-T::one()).min(T::one()).asin();
    let steady_state = SteadyState::on_line(k, line.course_rad(), crab, u_d);
    Ok(ConditionReport::of(&conditions, steady_state, None, k.y2 / k.y1))
}

/// The supremum of the `u_d > 0` with `U_d(u_d) < B = Y2/Y1`, from (13) / (35) solved for
/// `u_d` (line-frame current `v`):
/// - tracking: `(u_d - V_x)^2 + V_y^2 < B^2` is the interval `|u_d - V_x| < sqrt(B^2 - V_y^2)`,
///   whose upper end is `V_x + sqrt(B^2 - V_y^2)`;
/// - path following: `u_d^2 + V_y^2 < B^2`, upper end `sqrt(B^2 - V_y^2)`.
///
/// Empty (None) when `B^2 <= V_y^2` or the upper end is not positive.
fn eq13_max_speed<T: Real>(mode: Mode, bound: T, v: Vector2<T>) -> Option<T> {
    let bound = positive_finite(bound)?;
    let room = bound * bound - v.y * v.y;
    if !(room > T::zero()) {
        return None;
    }
    let half_width = room.sqrt();
    let top = match mode {
        Mode::Tracking => v.x + half_width,
        Mode::PathFollowing => half_width,
    };
    positive_finite(top)
}

/// The safety factor on the step of the sampled conditions: the sampled outer loop must be
/// stable at the step `(1 + SAMPLED_STEP_MARGIN) dt`, i.e. `dt` must stay this fraction below
/// the step at which the linear sampled loop loses stability.
///
/// Why a margin on the step and not on the radius (`rho < 1 - m`): the slow poles of the PID
/// loop (near `-0.025 +- 0.009j` rad/s with the paper's gains) map to `z = exp(s dt)`, with
/// `|z| = 0.9996` at `dt = 0.015 s`, so every radius margin would refuse small steps, which are
/// the safest. The loss of stability at large steps comes from the fast pole near `-k_v`,
/// whose `z` approaches `-1`; a margin on the step measures the distance to that.
///
/// The value, measured with the paper's gains (kp 0.5, kv 10, kI 0.007, l = 1 m), LAUV and
/// current (-0.05, 0.16) m/s, hold sampling: the linear sampled loop loses stability at
/// `dt* = 0.2000 s` in both modes (the fast eigenvalue, near `1 - dt k_v`, reaches -1; the
/// radius is 0.9962 at 0.15 s, 0.9950 at 0.1995 s, 1.0000 at 0.2 s, 1.1005 at 0.21 s). The
/// nonlinear loop diverges earlier, by how hard the start turns it: bisecting the step at which
/// 200 s runs stop diverging, for u_d = 0.5 and 1 m/s, both modes and initial headings 45 (the
/// paper's), 0, 90, 180 and -90 deg, gave boundaries from 0.1768 s (tracking, u_d = 1,
/// psi0 = 45 deg: `0.884 dt*`) to 0.1990 s (`0.995 dt*`); no step below a boundary failed. The
/// condition must refuse every step at or above `0.884 dt*`, so the margin must exceed
/// `1/0.884 - 1 = 0.13`; with 0.25 it accepts `dt < 0.8 dt* = 0.16 s`, 10 % below the worst
/// boundary measured, and still accepts the step 0.15 s that converges in every case.
pub const SAMPLED_STEP_MARGIN: f64 = 0.25;

/// The per-step transition matrix of one axis of the sampled outer loop, written
/// `A = I + h B(h)`; this returns `B(h)`. State `(w, e, s)` = (water-relative velocity error of
/// `h`, position error, integral state), `mu = -kv w - kp e - kI s` held over the step `h`:
/// `w+ = w + h mu`, `e+ = e + h w + h^2/2 mu` (`+ h V`, a constant input that does not affect
/// stability), `s+ = s + h/2 (e + e+) = s + h e + h^2/2 w + h^3/4 mu` (the trapezoid rule of
/// [`Controller::update`]).
///
/// Why `B` and not `A`: the eigenvalues of `A` are `z = 1 + h lambda(B)`, and for small steps
/// they crowd around 1 (a triple root at `h = 0`), where the roots of a cubic are known to
/// `eps^(1/3)` only; those of `B` are near the continuous poles (roots of
/// `s^3 + kv s^2 + kp s + kI`, well apart), and `|z| < 1` is decided without cancellation as
/// `2 Re lambda + h |lambda|^2 < 0`.
fn sampled_axis_generator<T: Real>(kv: T, kp: T, ki: T, h: T) -> Matrix3<T> {
    let half: T = c(0.5);
    let h2 = h * half;
    let h3 = h * h * c(0.25);
    let one = T::one();
    // Rows: w+, e+, s+; columns: w, e, s; (A - I) / h.
    Matrix3::new(
        -kv, -kp, -ki,
        one - h2 * kv, -h2 * kp, -h2 * ki,
        h2 - h3 * kv, one - h3 * kp, -h3 * ki,
    )
}

/// The eigenvalues `(re, im)` of a real 3x3 matrix, from its characteristic polynomial
/// `z^3 - tr z^2 + (sum of principal 2x2 minors) z - det` solved in closed form (no iteration
/// to converge, no allocation, no_std).
fn eigenvalues3<T: Real>(m: &Matrix3<T>) -> [(T, T); 3] {
    let tr = m[(0, 0)] + m[(1, 1)] + m[(2, 2)];
    let minors = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)] + m[(0, 0)] * m[(2, 2)] - m[(0, 2)] * m[(2, 0)]
        + m[(1, 1)] * m[(2, 2)]
        - m[(1, 2)] * m[(2, 1)];
    cubic_roots(-tr, minors, -m.determinant())
}

/// The roots `(re, im)` of `z^3 + a z^2 + b z + c0` (Cardano, or the trigonometric form for
/// three real roots), the real root polished by Newton's method before deflating by it.
fn cubic_roots<T: Real>(a: T, b: T, c0: T) -> [(T, T); 3] {
    let zero = T::zero();
    let three: T = c(3.0);
    let third = T::one() / three;
    let p = b - a * a * third;
    let q: T = c::<T>(2.0 / 27.0) * a * a * a - a * b * third + c0;
    let disc: T = q * q * c(0.25) + p * p * p * c(1.0 / 27.0);
    let shift = a * third;
    if disc > zero {
        // One real root, then the other two from the quadratic. The larger cube root first,
        // the other from u v = -p/3, avoiding cancellation.
        let s = disc.sqrt();
        let w = if q > zero { -q * c(0.5) - s } else { -q * c(0.5) + s };
        let u = w.cbrt();
        let t = if u == zero { u } else { u - p / (three * u) };
        let mut r = t - shift;
        for _ in 0..3 {
            let f = ((r + a) * r + b) * r + c0;
            let d = (three * r + c::<T>(2.0) * a) * r + b;
            let next = r - f / d;
            if next.is_finite() {
                r = next;
            }
        }
        // z^3 + a z^2 + b z + c0 = (z - r)(z^2 + bb z + cc).
        let bb = a + r;
        let cc = b + r * bb;
        let qd = bb * bb - c::<T>(4.0) * cc;
        let half: T = c(0.5);
        if qd < zero {
            let im = (-qd).sqrt() * half;
            [(r, zero), (-bb * half, im), (-bb * half, -im)]
        } else {
            // Real pair: the larger-magnitude root first, the other from their product cc.
            let big = -(bb + bb.signum() * qd.sqrt()) * half;
            let small = if big == zero { zero } else { cc / big };
            [(r, zero), (big, zero), (small, zero)]
        }
    } else if p == zero {
        [(-shift, zero); 3]
    } else {
        // Three real roots: t_k = 2 sqrt(-p/3) cos(theta/3 - 2 pi k / 3).
        let m = c::<T>(2.0) * (-p * third).sqrt();
        let arg = (three * q / (p * m)).max(-T::one()).min(T::one());
        let theta = arg.acos() * third;
        let step = T::two_pi() * third;
        let root = |k: f64| (m * (theta - step * c::<T>(k)).cos() - shift, zero);
        [root(0.0), root(1.0), root(2.0)]
    }
}

/// For one axis at step `h`: the spectral radius of `A = I + h B` and whether it is `< 1`
/// (decided as `max (2 Re lambda + h |lambda|^2) < 0` over the eigenvalues of `B`, exact where
/// `|1 + h lambda|` rounds to 1).
fn axis_radius<T: Real>(kv: T, kp: T, ki: T, h: T) -> (T, bool) {
    let one = T::one();
    let mut radius = T::zero();
    let mut stable = true;
    for (re, im) in eigenvalues3(&sampled_axis_generator(kv, kp, ki, h)) {
        let (zr, zi) = (one + h * re, h * im);
        radius = radius.max((zr * zr + zi * zi).sqrt());
        stable &= c::<T>(2.0) * re + h * (re * re + im * im) < T::zero();
    }
    (radius, stable && radius.is_finite())
}

/// The spectral radius of the per-step transition matrix of the sampled outer loop, per axis
/// of the line frame `[along, across]`, at the step `dt_s`, without margin (see
/// [`check_conditions_sampled`] for the model). In path following the along axis is the
/// `1 x 1` loop `w+ = (1 - h k_vx) w` of eq. (34a), whose radius is `|1 - h k_vx|`.
///
/// Fails unless `dt_s` is positive and finite.
pub fn sampled_spectral_radii<T: Real>(controller: &Controller<T>, dt_s: T) -> Result<Vector2<T>, Error> {
    positive("dt (s)", dt_s)?;
    let (r, _) = radii_at(controller, dt_s);
    Ok(r)
}

/// Radii per axis at step `h` and whether each is inside the unit circle.
fn radii_at<T: Real>(controller: &Controller<T>, h: T) -> (Vector2<T>, [bool; 2]) {
    let g = controller.gains();
    let along = match controller.mode() {
        Mode::Tracking => axis_radius(g.kv.x, g.kp.x, g.ki.x, h),
        Mode::PathFollowing => {
            let r = (T::one() - h * g.kv.x).abs();
            (r, r < T::one())
        }
    };
    let across = axis_radius(g.kv.y, g.kp.y, g.ki.y, h);
    (Vector2::new(along.0, across.0), [along.1, across.1])
}

/// Whether both axes of the linear sampled loop are stable with the margin at step `h`.
fn sampled_holds<T: Real>(controller: &Controller<T>, h: T) -> bool {
    let (_, [x, y]) = radii_at(controller, h * c(1.0 + SAMPLED_STEP_MARGIN));
    x && y
}

/// [`check_conditions`] plus the conditions of the outer loop sampled at the fixed step
/// `dt_s` with its output held over the step ([`crate::Sampling::Hold`], an autopilot's
/// zero-order hold): `"sampled_x"` (along the line) and `"sampled_y"` (across it).
///
/// Model, per axis of the line frame, with `w` the water-relative velocity error of `h`, `e`
/// its position error and `s` the integral state, as [`Controller::update`] computes them
/// (trapezoid rule for `s`, then the law), and `mu` held over the step `h`:
/// `mu_k = -k_v w_k - k_p e_k - k_I s_k`, `w_{k+1} = w_k + h mu_k`,
/// `e_{k+1} = e_k + h w_k + h^2/2 mu_k` (`+ h V`, no effect on stability),
/// `s_{k+1} = s_k + h/2 (e_k + e_{k+1})`. In path following the along axis has
/// `mu = -k_vx w` only (eq. 34a: `e` drifts freely), so it is the `1 x 1` loop in `w`.
/// Each condition's value is the spectral radius of its transition matrix at the step
/// `(1 + SAMPLED_STEP_MARGIN) dt_s` (see [`SAMPLED_STEP_MARGIN`] for why the margin is on the
/// step), and it holds if that radius is `< 1`.
///
/// Necessary, not sufficient: the feedback linearization (eq. 9) makes `h` a double integrator
/// only at the sampling instants, since `f` (not `mu`) is held and the vessel's nonlinear
/// terms change within the step. This is the stability of the linearized sampled loop, not a
/// proof that the nonlinear one converges.
///
/// Also sets [`ConditionReport::largest_stable_dt_s`]. Fails for a non-finite current or
/// unless `dt_s` is positive and finite.
pub fn check_conditions_sampled<T: Real>(
    controller: &Controller<T>,
    current_m_s: Vector2<T>,
    dt_s: T,
) -> Result<ConditionReport<T>, Error> {
    positive("dt (s)", dt_s)?;
    let mut report = check_conditions(controller, current_m_s)?;
    let (r, [x_holds, y_holds]) = radii_at(controller, dt_s * c(1.0 + SAMPLED_STEP_MARGIN));
    let along_desc = match controller.mode() {
        Mode::Tracking => "spectral radius of the sampled along-line PID loop (w, e, s), mu held over (1 + margin) dt, < 1",
        Mode::PathFollowing => "|1 - (1 + margin) dt k_vx| < 1: the sampled along-line velocity loop of eq. (34a), mu held over the step",
    };
    report.push(Condition::new(
        "sampled_x",
        "sampled (12a) / (34a), hold",
        along_desc,
        r.x,
        Relation::Less,
        T::one(),
    )
    .decided(x_holds));
    report.push(Condition::new(
        "sampled_y",
        "sampled (12b) / (34b), hold",
        "spectral radius of the sampled cross-line PID loop (w, e, s), mu held over (1 + margin) dt, < 1",
        r.y,
        Relation::Less,
        T::one(),
    )
    .decided(y_holds));
    report.largest_stable_dt_s = largest_stable_dt_s(controller);
    Ok(report)
}

/// The largest step `dt` (s) for which the sampled conditions of [`check_conditions_sampled`]
/// hold (margin included), by bisection; `None` if they hold for no step (the continuous loop
/// is not Hurwitz, so small steps fail too) or for every step tried (up to `2^60` times the
/// smallest).
///
/// Method: from `h0 = 1e-6 / max(k_v, sqrt(k_p), cbrt(k_I))` (the loop's fastest rate), the
/// step is doubled until the conditions fail, then the last interval bisected to a relative
/// width of `1e-6`. This assumes the steps that hold form one interval `(0, dt_max)`, as
/// they do for a Hurwitz PID loop (eigenvalues `~ 1 + h s` for small `h`, leaving the unit
/// circle once through `-1` as `h k_v` grows); the tests scan the paper's gains to confirm it.
pub fn largest_stable_dt_s<T: Real>(controller: &Controller<T>) -> Option<T> {
    let g = controller.gains();
    let rate = g.kv.x.max(g.kv.y).max(g.kp.x.max(g.kp.y).sqrt()).max(g.ki.x.max(g.ki.y).cbrt());
    let mut lo = positive_finite(c::<T>(1e-6) / rate)?;
    if !sampled_holds(controller, lo) {
        return None;
    }
    let two: T = c(2.0);
    let mut hi = lo * two;
    let mut found = false;
    for _ in 0..60 {
        if !sampled_holds(controller, hi) {
            found = true;
            break;
        }
        lo = hi;
        hi *= two;
    }
    if !found {
        return None;
    }
    let tolerance: T = c(1e-6);
    for _ in 0..200 {
        if hi - lo <= tolerance * hi {
            break;
        }
        let mid = (lo + hi) * c(0.5);
        if sampled_holds(controller, mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(lo)
}

/// The steady inputs against the actuator limits: `"steady_thrust_within_limits"` and
/// `"steady_rudder_within_limits"`, each holding when the input the steady state `steady`
/// needs is strictly inside its `[min, max]` (an input held at a limit has no authority left
/// to correct with, and one beyond it cannot be made: the equilibrium is not reachable).
///
/// Each condition's `value` is the steady input and its `bound` the limit on the side the
/// input is on (`value < max` when it is at or above the middle of the range, `value > min`
/// below it), so a failure names the limit crossed.
///
/// The steady thrust is the one that holds `u_r = U_d` with `r = v_r = 0`:
/// - without `plant`, the controller's linear model's, `steady.thrust_n = d11 U_d / b11`;
/// - with `plant`, the plant's surge equation (eq. 1 plus its quadratic damping, which at
///   `v = r = 0` acts on surge only): `b11 f_u = d11 U_d - X_uu U_d |U_d|`, from the plant's
///   own `d11`, `b11` (scaled as the plant is) and `X_uu`.
///
/// The steady rudder is `steady.rudder_rad` (0: `r = v_r = 0` needs `tau_r = 0`); a plant's
/// quadratic damping (`|v| v`, `|r| r`) and fin-lift law change nothing at `v = r = 0` and a
/// zero rudder, so it is the same for every plant. Which model the thrust came from is in the
/// condition's description.
pub fn steady_input_conditions<T: Real>(
    steady: &SteadyState<T>,
    limits: &crate::actuators::ActuatorLimits<T>,
    plant: Option<&crate::plant::Plant<T>>,
) -> [Condition<T>; 2] {
    let speed = steady.relative_speed_m_s;
    let (thrust, thrust_desc) = match plant {
        None => (
            steady.thrust_n,
            "min < steady thrust < max ([actuators] thrust, N): the thrust d11 U_d / b11 of the controller's linear model at U_d (the plant was not given)",
        ),
        Some(p) => {
            let k = p.vessel().coefficients();
            let b11 = k.tau_u_per_thrust * k.m11;
            match p.quadratic_damping() {
                Some(q) => (
                    (k.d11 * speed - q.x_uu * speed * speed.abs()) / b11,
                    "min < steady thrust < max ([actuators] thrust, N): the plant's (d11 U_d - X_uu U_d |U_d|) / b11 at U_d, its linear and quadratic drag",
                ),
                None => (
                    k.d11 * speed / b11,
                    "min < steady thrust < max ([actuators] thrust, N): the plant's d11 U_d / b11 at U_d (a linear plant)",
                ),
            }
        }
    };
    let within = |name, description, value: T, [lo, hi]: [T; 2]| {
        let middle = (lo + hi) * c::<T>(0.5);
        if value >= middle {
            Condition::new(name, "steady state vs [actuators]", description, value, Relation::Less, hi)
        } else {
            Condition::new(name, "steady state vs [actuators]", description, value, Relation::Greater, lo)
        }
    };
    [
        within("steady_thrust_within_limits", thrust_desc, thrust, limits.thrust_n()),
        within(
            "steady_rudder_within_limits",
            "min < steady rudder < max ([actuators] rudder, rad): 0 at the steady state (r = v_r = 0 needs tau_r = 0), in the model and in any plant",
            steady.rudder_rad,
            limits.rudder_rad(),
        ),
    ]
}

// ---------------------------------------------------------------------------------------------
// Turns: the conditions of flying a curved path (issue 20)

/// The share of the rudder's range (on the side a turn needs) held back from a steady turn:
/// [`check_turns`]' `"turn_yaw_rate"` holds when the turn needs at most `1 - 0.2 = 80 %` of it
/// (and `"turn_thrust"` holds back the same share of the thrust's range: measured there).
///
/// Why a margin: the steady turn uses the rudder to hold the yaw rate alone, and the outer
/// loop needs authority left to correct with. A constant current `V` is the one disturbance
/// this can be sized by: on a path of curvature `kappa` flown at `u_d` over ground, the hand
/// position's velocity through the water is `w = u_d t - V`, and its course through the water
/// turns at `|w x w'| / |w|^2 = u_d^2 kappa (u_d - V.t) / |w|^2`, which over the directions
/// of `t` is largest with the current following (`V.t = |V|`), at `u_d^2 kappa / (u_d - |V|)`
/// (its derivative in `cos(angle(V, t))` is `|V| (u_d^2 - |V|^2) > 0`). Holding back `0.2` of
/// the rudder covers a following current up to `0.2 u_d`: the paper's 0.167 m/s at 1 m/s. The
/// rest of what the loop needs (the transient where the curvature jumps, a model error) is
/// not sized by this, and a turn near the bound is marginal.
pub const TURN_RUDDER_MARGIN: f64 = 0.2;

/// A steady turn of the model at the pivot point ([`steady_turn`]).
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyTurn<T: Real> {
    /// The surge `u_r` it was computed at (m/s).
    pub surge_m_s: T,
    /// The rudder held (rad).
    pub rudder_rad: T,
    /// The yaw rate `r` (rad/s, > 0 to starboard).
    pub yaw_rate_rad_s: T,
    /// The sway at the pivot point `v_r = -X(u) r / Y(u)` (m/s).
    pub sway_m_s: T,
    /// Where along the centre line (m ahead of the pivot point) the body does not sway, the
    /// turn's centre being abeam of it: `x_c = -v_r / r = X(u) / Y(u)`.
    pub centre_abeam_m: T,
    /// The radius of the pivot point's circle, `sqrt(u^2 + v^2) / |r|` (m).
    pub pivot_radius_m: T,
}

/// The steady turn of the model at surge `surge_m_s` (held, by the thrust) with the rudder
/// held at `rudder_rad`: the steady state of the sway and yaw rows of eq. (3),
/// `v' = X(u) r + Y(u) v = 0` and `r' = F_r(u, v, r) + tau_r = 0` with
/// `tau_r = (tau_r/rudder) rudder`. At a fixed `u` both are linear in `(v, r)` (eq. 43:
/// `F_r` is linear in `v` and `r`), so the 2x2 solve is exact, not a linearisation:
/// `v = -X r / Y`, then `F_r(u, -X/Y, 1) r = -tau_r`, so
/// `r = -(tau_r/rudder) rudder / F_r(u, -X/Y, 1)`.
///
/// Every point of the body at `x` ahead of the pivot then moves at `(u, v + x r)`: the turn's
/// centre is abeam of `x_c = X/Y`, at `u / r` to the side. The equilibrium exists wherever the
/// denominator is not zero; it is a stable one of the open loop only where the sway-yaw
/// dynamics are (the LAUV's linear model loses that near 1.2 m/s), and the controller holds it
/// by feedback either way. NaN where no steady turn exists (`Y(u) = 0`, or a zero
/// denominator), which a condition reports as not holding.
pub fn steady_turn<T: Real>(k: &Coefficients<T>, surge_m_s: T, rudder_rad: T) -> SteadyTurn<T> {
    let x = k.x_of(surge_m_s);
    let y = k.y_of(surge_m_s);
    let centre_abeam_m = x / y;
    // F_r per unit yaw rate on the steady sway line v = -X r / Y.
    let f_r_per_r = k.f_r(surge_m_s, -centre_abeam_m, T::one());
    let yaw_rate_rad_s = -k.tau_r_per_rudder * rudder_rad / f_r_per_r;
    let sway_m_s = -centre_abeam_m * yaw_rate_rad_s;
    SteadyTurn {
        surge_m_s,
        rudder_rad,
        yaw_rate_rad_s,
        sway_m_s,
        centre_abeam_m,
        pivot_radius_m: (surge_m_s * surge_m_s + sway_m_s * sway_m_s).sqrt() / yaw_rate_rad_s.abs(),
    }
}

/// The smallest radius (m) of a turn that [`check_turns`]' `"turn_yaw_rate"` passes at speed
/// `speed_m_s` with the rudder limited to `rudder_limit_rad` (the magnitude on the side the
/// turn needs): `u_d / ((1 - TURN_RUDDER_MARGIN) |r_max|)`, `r_max` the yaw rate of the steady
/// turn at `u_r = u_d` with the rudder at its limit ([`steady_turn`]). A rounded corner's
/// `turn_radius` below it asks for more than the rudder gives. It takes the pivot's surge as
/// `u_d`, which holds for a hand distance small against the radius (the check computes the
/// surge on the turn exactly, [`check_turns`]). Fails unless both are positive and finite.
pub fn min_turn_radius_m<T: Real>(k: &Coefficients<T>, speed_m_s: T, rudder_limit_rad: T) -> Result<T, Error> {
    let speed_m_s = positive("turn speed (m/s)", speed_m_s)?;
    let limit = positive("rudder limit (rad)", rudder_limit_rad)?;
    let r_max = steady_turn(k, speed_m_s, limit).yaw_rate_rad_s.abs();
    Ok(speed_m_s / ((T::one() - c(TURN_RUDDER_MARGIN)) * r_max))
}

/// The surge at the pivot point and the centre-abeam point `x_c` of the steady turn in which
/// the hand position, `l` ahead of the pivot, runs at `u_d` on a circle of curvature `kappa`
/// (still water): the yaw rate is `r = u_d kappa` and the hand is at
/// `R = sqrt((l - x_c)^2 + (u/r)^2)` from the centre, so `u = u_d sqrt(1 - ((l - x_c) kappa)^2)`
/// with `x_c = X(u)/Y(u)` ([`steady_turn`]), found by fixed-point iteration from `u = u_d`
/// (`x_c` changes slowly with `u`). `None` when no forward turn exists
/// (`|l - x_c| kappa >= 1`).
fn turn_surge<T: Real>(k: &Coefficients<T>, speed_m_s: T, curvature_1_m: T, hand_distance_m: T) -> (T, T, Option<T>) {
    let mut u = speed_m_s;
    let mut x_c = k.x_of(u) / k.y_of(u);
    if curvature_1_m == T::zero() {
        return (u, x_c, Some(u));
    }
    for _ in 0..32 {
        x_c = k.x_of(u) / k.y_of(u);
        let q = (hand_distance_m - x_c) * curvature_1_m;
        let room = T::one() - q * q;
        if !(room > T::zero()) {
            return (speed_m_s, x_c, None);
        }
        u = speed_m_s * room.sqrt();
    }
    (u, x_c, Some(u))
}

/// What [`check_turns`] checks a path against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnCheck<T: Real> {
    /// The speed along the path `u_d` (m/s, > 0): of the reference over ground (tracking), of
    /// the hand position through the water (path following).
    pub speed_m_s: T,
    /// The hand distance `l` (m, > 0).
    pub hand_distance_m: T,
    /// The rudder's `[min, max]` (rad), or `None` for ideal actuators (no limit).
    pub rudder_rad: Option<[T; 2]>,
    /// The thrust's `[min, max]` (N), or `None` for no limit.
    pub thrust_n: Option<[T; 2]>,
    /// Tracking or path following (the tube of the projection, `"curvature_tube"`, is path
    /// following's; ILOS projects as path following does).
    pub mode: Mode,
    /// Where the hand position starts (NED, m), for `"curvature_tube"` (path following only).
    pub start_m: Option<Vector2<T>>,
}

/// One condition of [`check_turns`], with the piece of the path it is about.
#[non_exhaustive]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnCondition<T: Real> {
    /// The piece's index ([`crate::path::Path::piece`]).
    pub piece_index: usize,
    /// The piece.
    pub piece: crate::path::Piece<T>,
    /// The condition.
    pub condition: Condition<T>,
}

/// A placeholder to fill the caller's slice with before [`check_turns`] writes it: piece 0,
/// a straight of zero length, a condition named `""` that does not hold.
impl<T: Real> Default for TurnCondition<T> {
    fn default() -> Self {
        let nan = T::zero() / T::zero();
        let piece = crate::path::Piece { kind: crate::path::PieceKind::Straight, s_start_m: T::zero(), length_m: T::zero(), max_curvature_1_m: T::zero() };
        Self { piece_index: 0, piece, condition: Condition::new("", "", "", nan, Relation::Less, nan) }
    }
}

/// How many conditions [`check_turns`] writes for `path` with `check`: four per piece
/// (`"turn_yaw_rate"`, `"turn_thrust"`, `"turn_hand_distance"`, `"turn_zero_dynamics"`), and
/// `"curvature_tube"` in path following with a start.
pub fn turn_condition_count<T: Real, P: crate::path::Path<T> + ?Sized>(path: &P, check: &TurnCheck<T>) -> usize {
    4 * path.piece_count() + usize::from(check.mode == Mode::PathFollowing && check.start_m.is_some())
}

/// The conditions of flying `path` with the model `k` (the controller's [`Coefficients`]),
/// per piece ([`crate::path::Path::piece`], each with its largest `|kappa|`), written into
/// `out` in order (per piece `"turn_yaw_rate"`, `"turn_thrust"`, `"turn_hand_distance"`,
/// `"turn_zero_dynamics"`, then `"curvature_tube"`); returns how many ([`turn_condition_count`]). In still water, with the
/// turn held steady over the piece (a short piece needs less: the check is for its smallest
/// radius held):
///
/// - `"turn_yaw_rate"`: `u_d |kappa| < (1 - TURN_RUDDER_MARGIN) |r_max(u)|`. A vehicle on a
///   curve of curvature `kappa` at `u_d` turns at `r = u_d kappa`
///   ([`crate::path::yaw_rate_for_curvature_rad_s`]); `r_max(u)` is the steady turn of the
///   model with the rudder at its limit on the side the turn needs ([`steady_turn`]), at the
///   pivot's surge `u` on the turn (as `"turn_hand_distance"` derives it). The side: the sign
///   of the turn times that of `r` per unit rudder; for a spline piece, whose curvature may
///   change sign, the smaller side. Without rudder limits (ideal actuators) the model holds
///   any steady turn, and the condition holds (its bound is infinite).
/// - `"turn_thrust"`: the thrust that holds the surge on the turn,
///   `T = -F_ur(u, v, r) / (tau_u/thrust) = (d11 u - (m22 v + m23 r) r) / b11` (eq. 39 with
///   `u' = 0`, `v = -x_c r`), below `max - TURN_RUDDER_MARGIN (max - min)` (above `min` if it
///   is below the middle of the range). The turn's sway and yaw load the surge row through
///   `C(nu)`: with the LAUV (`m23 < 0` at the pivot, `v r < 0`) the thrust grows as `r^2`, and
///   it is this, not the rudder, that limits its tight turns at 1 m/s (a circle of 1.2 m
///   needs 12.8 N of its 10 N. Measured, the paper's controller on circles at 1 m/s flown from
///   the exact steady turn with the inputs clamped to the LAUV's limits: in still water it
///   leaves the circle at radii 1.0, 1.2 and 1.4 m (17.3, 12.8, 10.1 N by this formula) and
///   stays at 1.5 m (9.1 N), and with neither input clamped it stays at all of them (the
///   zero dynamics are stable there); in the paper's current it leaves at 1.5 m and stays at 2 m
///   (6.2 N): the margin, 8 N here, separates both). Without thrust limits it holds.
/// - `"turn_hand_distance"`: `R = 1/|kappa| > |l - x_c|`. In the steady turn every point `x`
///   ahead of the pivot moves at `(u, v + x r)` through the water, so the turn's centre is
///   abeam of `x_c = X(u)/Y(u)` (where `v = -X r/Y` vanishes), at `u/r` to the side. The hand
///   position `h`, `l` ahead of the pivot, is on the circle `R = sqrt((l - x_c)^2 + (u/r)^2)`,
///   and the pivot on `sqrt(x_c^2 + (u/r)^2) = sqrt(R^2 - (l - x_c)^2 + x_c^2)` (inside `h`'s
///   circle unless `x_c > l/2`). With `r = u_d/R` the surge is
///   `u = u_d sqrt(1 - ((l - x_c)/R)^2)`: a steady turn going forward exists only for
///   `R > |l - x_c|`; at `R = |l - x_c|` the vessel spins in place about `h`'s centre.
/// - `"turn_zero_dynamics"`: the heading left free when `h` is held on the turn is stable
///   there. With `h` exactly on the reference (eq. 9 makes the error dynamics exact), its
///   velocity in the body is `u_d (cos beta, sin beta)`, `beta = chi - psi`, so
///   `u = u_d cos beta`, `v + l r = u_d sin beta` and `r = u_d kappa - beta'`; the sway row
///   `v' = X(u) r + Y(u) v` of eq. (3) becomes
///   `l beta'' = A beta' + g(beta)`, `A = l Y(u) - X(u) - u`,
///   `g = u_d (X(u) kappa + Y(u) (sin beta - l kappa))`, whose equilibrium is the steady turn
///   (`sin beta* = kappa (l - x_c)`). Linearised there, with `X' = -X1`, `Y' = -Y1`:
///   `g'(beta*) = u_d (u_d kappa^2 (l - x_c) (X1 - Y1 x_c) + Y(u) cos beta*)`, and the
///   eigenvalues are `(A +- sqrt(A^2 + 4 l g')) / (2 l)`. The value is their largest real part
///   (1/s), which must be `< 0`. On a straight it is the line's in still water
///   (`A = -l (a + b)` with Theorem 1's `a`, `b` at `U_d = u_d`, `g' = u_d Y(u_d)`); a current,
///   which Theorem 1's conditions (13)-(16) handle on a line, is not in it.
/// - `"curvature_tube"` (path following, with a start): `|e_0| < 1/|kappa|` on the piece the
///   start projects on, `e_0` its cross-track distance. The projection that defines the path
///   variable is unique only in the tube `|e| < 1/|kappa|` (`crate::path`, `Path::nearest`):
///   beyond the centre of a turn the nearest point can jump. (Found by sampling each piece at
///   17 points and refining with `Path::nearest`.)
///
/// Fails for a speed or hand distance not positive and finite, rudder limits not finite or
/// with `min > max`, a start not finite, or `out` shorter than [`turn_condition_count`].
pub fn check_turns<T: Real, P: crate::path::Path<T> + ?Sized>(
    k: &Coefficients<T>,
    path: &P,
    check: &TurnCheck<T>,
    out: &mut [TurnCondition<T>],
) -> Result<usize, Error> {
    positive("turn speed (m/s)", check.speed_m_s)?;
    positive("hand distance l (m)", check.hand_distance_m)?;
    if let Some([lo, hi]) = check.rudder_rad {
        finite("rudder limit min (rad)", lo)?;
        finite("rudder limit max (rad)", hi)?;
        if lo > hi {
            return Err(Error::InvalidParameter {
                name: "rudder limits (rad)",
                value: to_f64(lo),
                expected: "min <= max",
            });
        }
    }
    if let Some([lo, hi]) = check.thrust_n {
        finite("thrust limit min (N)", lo)?;
        finite("thrust limit max (N)", hi)?;
        if lo > hi {
            return Err(Error::InvalidParameter { name: "thrust limits (N)", value: to_f64(lo), expected: "min <= max" });
        }
    }
    if let Some(start) = check.start_m {
        finite("start position x (m)", start.x)?;
        finite("start position y (m)", start.y)?;
    }
    let needed = turn_condition_count(path, check);
    if out.len() < needed {
        return Err(Error::InvalidParameter {
            name: "turn conditions output length",
            value: out.len() as f64,
            expected: ">= turn_condition_count(path, check)",
        });
    }
    let zero = T::zero();
    let mut n = 0;
    for index in 0..path.piece_count() {
        let Some(piece) = path.piece(index) else { break };
        // A corner of zero length (collinear legs) does not turn.
        let kappa = if piece.length_m > zero { piece.max_curvature_1_m } else { zero };
        // Which way it turns; a spline piece may turn both ways.
        let starboard = match piece.kind {
            crate::path::PieceKind::Spline { .. } => None,
            _ => Some(path.point_at(piece.s_start_m + piece.length_m * c(0.5)).curvature_1_m >= zero),
        };
        for (slot, condition) in out[n..n + 4].iter_mut().zip(piece_conditions(k, check, kappa, starboard)) {
            *slot = TurnCondition { piece_index: index, piece, condition };
        }
        n += 4;
    }
    if let (Mode::PathFollowing, Some(start)) = (check.mode, check.start_m)
        && let Some((index, piece, e0)) = start_projection(path, &start)
    {
        let kappa = if piece.length_m > zero { piece.max_curvature_1_m } else { zero };
        out[n] = TurnCondition {
            piece_index: index,
            piece,
            condition: Condition::new(
                "curvature_tube",
                "path following, projection (path.rs)",
                "|e_0| < 1/|kappa|: the start's cross-track distance against the smallest radius of the piece it projects on; the projection is unique only inside that tube",
                e0.abs(),
                Relation::Less,
                T::one() / kappa,
            ),
        };
        n += 1;
    }
    Ok(n)
}

/// The four per-piece conditions of [`check_turns`] for a piece of largest curvature `kappa`
/// (>= 0) turning to starboard (`Some(true)`), to port, or either way (`None`: the smaller
/// side of the rudder). `check`'s speed and hand distance are taken as checked.
fn piece_conditions<T: Real>(k: &Coefficients<T>, check: &TurnCheck<T>, kappa: T, starboard: Option<bool>) -> [Condition<T>; 4] {
    let zero = T::zero();
    let (u_d, l) = (check.speed_m_s, check.hand_distance_m);
    let keep = T::one() - c::<T>(TURN_RUDDER_MARGIN);
    // (Where no forward steady turn exists, turn_hand_distance fails, and the yaw rate is
    // judged at u = u_d: the pivot's own turning circle.)
    let (u, x_c, turning) = turn_surge(k, u_d, kappa, l);
    let needs = crate::path::yaw_rate_for_curvature_rad_s(u_d, kappa);
    let (bound, description) = match check.rudder_rad {
        None => (
            T::one() / zero,
            "u_d |kappa| < (1 - 0.2) r_max(u): ideal actuators (no rudder limit), so the model holds any steady turn and this holds",
        ),
        Some([lo, hi]) => {
            let per_rudder = steady_turn(k, u, T::one()).yaw_rate_rad_s;
            // The rudder's sign that turns the way the piece does.
            let limit = match starboard {
                None => hi.min(-lo),
                Some(starboard) if starboard == (per_rudder >= zero) => hi,
                Some(_) => -lo,
            };
            (
                keep * (per_rudder * limit.max(zero)).abs(),
                "u_d |kappa| < (1 - 0.2) r_max(u): the yaw rate the piece needs at its smallest radius against the steady turn of the model with the rudder at its limit (on the side the turn needs), at the pivot's surge u on the turn, with 20 % of the rudder held back for the loop",
            )
        }
    };
    let yaw = Condition::new("turn_yaw_rate", "eq. (3), steady turn", description, needs, Relation::Less, bound)
        .decided(kappa == zero || needs <= bound);
    // The surge row at the steady turn (its sway v = -x_c r); its sign does not matter.
    let r = needs;
    let thrust = -k.f_ur(u, -x_c * r, r) / k.tau_u_per_thrust;
    let thrust_condition = match check.thrust_n {
        None => Condition::new(
            "turn_thrust",
            "eq. (39), steady turn",
            "thrust on the turn (d11 u - (m22 v + m23 r) r) / b11 < max - 0.2 (max - min): no thrust limit, so this holds",
            thrust,
            Relation::Less,
            T::one() / zero,
        ),
        Some([lo, hi]) if thrust >= (lo + hi) * c::<T>(0.5) => Condition::new(
            "turn_thrust",
            "eq. (39), steady turn",
            "thrust on the turn (d11 u - (m22 v + m23 r) r) / b11 < max - 0.2 (max - min): the turn's sway and yaw load the surge row through C(nu), and the loop needs thrust left to correct with",
            thrust,
            Relation::Less,
            hi - c::<T>(TURN_RUDDER_MARGIN) * (hi - lo),
        ),
        Some([lo, _]) => Condition::new(
            "turn_thrust",
            "eq. (39), steady turn",
            "thrust on the turn (d11 u - (m22 v + m23 r) r) / b11 > min: the turn's sway and yaw load the surge row through C(nu)",
            thrust,
            Relation::Greater,
            lo,
        ),
    };
    let hand = Condition::new(
        "turn_hand_distance",
        "eq. (3), steady turn",
        "R = 1/|kappa| > |l - x_c|, x_c = X(u)/Y(u) the point abeam of the turn's centre: h, l ahead of the pivot, runs on R = sqrt((l - x_c)^2 + (u/r)^2), so a forward steady turn exists only then",
        T::one() / kappa,
        Relation::Greater,
        (l - x_c).abs(),
    );
    [yaw, thrust_condition, hand, zero_dynamics_condition(k, u_d, kappa, l, turning.map(|u| (u, x_c)))]
}

/// The smallest radius (m) of a turn, either way, for which every per-piece condition of
/// [`check_turns`] holds with `check` (`"turn_yaw_rate"`, `"turn_thrust"`,
/// `"turn_hand_distance"`, `"turn_zero_dynamics"`; the start is not used): what a rounded
/// corner's `turn_radius` or a circle's radius must exceed. Unlike [`min_turn_radius_m`] it
/// takes the hand distance, the thrust and the surge on the turn into account (for the LAUV
/// at 1 m/s with l = 1 m and its limits: 1.64 m, the thrust binding, against 0.48 m from the
/// rudder alone). Found by halving from `1000 max(l, 1 m)` until a condition fails, then
/// bisecting to `1e-9` relative: it assumes the radii that pass are those above one bound,
/// as they are when each condition's demand grows with the curvature. `None` if even the
/// first radius fails. Fails as [`check_turns`] does for bad `check` values.
pub fn smallest_turn_radius_m<T: Real>(k: &Coefficients<T>, check: &TurnCheck<T>) -> Result<Option<T>, Error> {
    let path = crate::path::Circle::new(Vector2::zeros(), T::one(), T::zero(), true)?;
    let mut scratch = [TurnCondition::default(); 5];
    // Validates check as check_turns does.
    check_turns(k, &path, &TurnCheck { mode: Mode::Tracking, start_m: None, ..*check }, &mut scratch)?;
    let passes = |radius: T| {
        let kappa = T::one() / radius;
        piece_conditions(k, check, kappa, None).iter().all(|c| c.holds)
    };
    let mut pass = check.hand_distance_m.max(T::one()) * c(1000.0);
    if !passes(pass) {
        return Ok(None);
    }
    let mut fail = pass;
    let mut found = false;
    for _ in 0..200 {
        fail *= c(0.5);
        if !passes(fail) {
            found = true;
            break;
        }
        pass = fail;
    }
    if !found {
        return Ok(Some(fail));
    }
    for _ in 0..200 {
        if pass - fail <= c::<T>(1e-9) * pass {
            break;
        }
        let mid = (pass + fail) * c(0.5);
        if passes(mid) {
            pass = mid;
        } else {
            fail = mid;
        }
    }
    Ok(Some(pass))
}

/// `"turn_zero_dynamics"` ([`check_turns`]) at the steady turn of surge `u` and `x_c`.
/// NaN (not holding) where there is no forward steady turn (`turn: None`).
fn zero_dynamics_condition<T: Real>(k: &Coefficients<T>, u_d: T, kappa: T, l: T, turn: Option<(T, T)>) -> Condition<T> {
    let nan = T::zero() / T::zero();
    let (u, x_c) = turn.unwrap_or((nan, nan));
    let cos_beta = u / u_d;
    let a = l * k.y_of(u) - k.x_of(u) - u;
    let g = u_d * (u_d * kappa * kappa * (l - x_c) * (k.x1 - k.y1 * x_c) + k.y_of(u) * cos_beta);
    let disc = a * a + c::<T>(4.0) * l * g;
    let two_l = c::<T>(2.0) * l;
    let largest = if disc >= T::zero() { (a + disc.sqrt()) / two_l } else if disc < T::zero() { a / two_l } else { nan };
    Condition::new(
        "turn_zero_dynamics",
        "eq. (3), h held on the turn",
        "largest real part of the eigenvalues of l beta'' = A beta' + g'(beta*) beta (the heading left free with h on the turn, beta = course - heading), A = l Y - X - u, g' = u_d (u_d kappa^2 (l - x_c)(X1 - Y1 x_c) + Y cos beta*), < 0",
        largest,
        Relation::Less,
        T::zero(),
    )
}

/// The piece the start projects on, and its cross-track distance: the nearest of 17 samples
/// per piece (one lap of a closed path), refined by `Path::nearest` within one sample spacing.
fn start_projection<T: Real, P: crate::path::Path<T> + ?Sized>(
    path: &P,
    start: &Vector2<T>,
) -> Option<(usize, crate::path::Piece<T>, T)> {
    const SAMPLES: usize = 16;
    let mut best: Option<(T, T, T)> = None; // (distance^2, s, spacing)
    for index in 0..path.piece_count() {
        let piece = path.piece(index)?;
        let spacing = piece.length_m / c(SAMPLES as f64);
        for j in 0..=SAMPLES {
            let s = piece.s_start_m + spacing * c(j as f64);
            let d2 = (path.point_at(s).position_m - start).norm_squared();
            if best.is_none_or(|(b, _, _)| d2 < b) {
                best = Some((d2, s, spacing));
            }
        }
    }
    let (_, s, spacing) = best?;
    let projection = path.nearest(start, s, spacing.max(T::default_epsilon()));
    let s = projection.point.s_m;
    let e0 = projection.cross_track_m;
    // The piece holding s (before the start: the first; beyond the end: the last).
    let mut found = path.piece(0).map(|p| (0, p))?;
    for index in 0..path.piece_count() {
        let piece = path.piece(index)?;
        if s >= piece.s_start_m {
            found = (index, piece);
        }
    }
    Some((found.0, found.1, e0))
}
