//! The conditions of Theorem 1 (tracking) and Corollary 1 (path following), checked from their
//! definitions, and the steady state the theorem predicts.
//!
//! A violated condition is a report, not an error: the theorem's conditions are sufficient,
//! not necessary (the paper's own case study violates (13) with the public LAUV numbers and
//! still converges; see `ERRATA.md`).

use nalgebra::Vector2;

use crate::controller::{Controller, Mode};
use crate::error::{finite, Error};
use crate::Real;

/// How `value` must compare with `bound` for a condition to hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Relation {
    /// `value > bound`.
    Greater,
    /// `0 < value < bound`.
    PositiveAndLess,
}

impl Relation {
    /// `">"` or `"<"`, for tables.
    pub fn symbol(self) -> &'static str {
        match self {
            Relation::Greater => ">",
            Relation::PositiveAndLess => "<",
        }
    }
}

/// One condition with its value and verdict.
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
    fn new(
        name: &'static str,
        equation: &'static str,
        description: &'static str,
        value: T,
        relation: Relation,
        bound: T,
    ) -> Self {
        let holds = match relation {
            Relation::Greater => value > bound,
            Relation::PositiveAndLess => value > T::zero() && value < bound,
        };
        Self { name, equation, description, value, bound, relation, holds }
    }
}

/// The equilibrium Theorem 1 / Corollary 1 predict: psi at the crab angle, `r = v_r = 0`,
/// `u_r` at the desired relative speed.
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

/// Number of conditions in a report.
pub const CONDITION_COUNT: usize = 12;

/// All conditions, in a fixed order, and the predicted steady state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConditionReport<T: Real> {
    /// The conditions.
    pub conditions: [Condition<T>; CONDITION_COUNT],
    /// The predicted steady state.
    pub steady_state: SteadyState<T>,
}

impl<T: Real> ConditionReport<T> {
    /// Whether every condition holds.
    pub fn ok(&self) -> bool {
        self.conditions.iter().all(|c| c.holds)
    }

    /// The conditions that fail.
    pub fn failures(&self) -> impl Iterator<Item = &Condition<T>> {
        self.conditions.iter().filter(|c| !c.holds)
    }
}

/// Checks Theorem 1 (tracking) or Corollary 1 (path following) for `controller` in the
/// constant current `current_m_s` (NED), from the definitions of `a, b, c, d` in the proof
/// (the printed (16) is wrong; ERRATA item 4).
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

    let (speed_name, speed_eq, speed_desc, along) = match controller.mode() {
        Mode::Tracking => ("eq13_speed", "(13)", "0 < U_d < Y2/Y1, U_d = |(u_d - V_x, V_y)| (equivalently d > c)", u_d - v.x),
        Mode::PathFollowing => ("eq35_speed", "(35)", "0 < U_d < Y2/Y1, U_d = |(u_d, V_y)| (equivalently d > c)", u_d),
    };
    let u_rel = (along * along + v.y * v.y).sqrt();
    let crab = (-v.y).atan2(along);

    // The proof's constants (after (18)), for the speed u_rel.
    let a = (k.y1 - (k.x1 - one) / l) * u_rel;
    let b = k.y2 + k.x2 / l;
    let c = k.y1 * u_rel * u_rel / l;
    let d = k.y2 * u_rel / l;

    let conditions = [
        Condition::new("assumption6_y1", "Assumption 6", "Y1 > 0 (stable sway: Y(u_r) < 0)", k.y1, Greater, zero),
        Condition::new("assumption6_y2", "Assumption 6", "Y2 > 0 (stable sway: Y(u_r) < 0)", k.y2, Greater, zero),
        Condition::new("assumption7", "Assumption 7", "u_d > V_x (forward motion, line frame)", u_d, Greater, v.x),
        Condition::new(speed_name, speed_eq, speed_desc, u_rel, PositiveAndLess, k.y2 / k.y1),
        Condition::new("a_positive", "(16), corrected", "a = (Y1 - (X1 - 1)/l) U_d > 0", a, Greater, zero),
        Condition::new("b_positive", "(16), corrected", "b = Y2 + X2/l > 0, i.e. l > -X2/Y2", b, Greater, zero),
        Condition::new("c_positive", "proof of Thm 1", "c = Y1 U_d^2 / l > 0", c, Greater, zero),
        // d > c, which makes psi = phi + pi a saddle, is (13) again (d/c = Y2 / (Y1 U_d)); it
        // is not listed twice.
        Condition::new("d_positive", "proof of Thm 1", "d = Y2 U_d / l > 0", d, Greater, zero),
        Condition::new("gains_positive_x", "(14)", "min(k_vx, k_px, k_Ix) > 0", g.kv.x.min(g.kp.x).min(g.ki.x), Greater, zero),
        Condition::new("gains_positive_y", "(14)", "min(k_vy, k_py, k_Iy) > 0", g.kv.y.min(g.kp.y).min(g.ki.y), Greater, zero),
        Condition::new("hurwitz_x", "(15)", "k_vx k_px > k_Ix (s^3 + k_v s^2 + k_p s + k_I Hurwitz)", g.kv.x * g.kp.x, Greater, g.ki.x),
        Condition::new("hurwitz_y", "(15)", "k_vy k_py > k_Iy (s^3 + k_v s^2 + k_p s + k_I Hurwitz)", g.kv.y * g.kp.y, Greater, g.ki.y),
    ];

    let tau_u = k.d11 * u_rel / k.m11;
    let steady_state = SteadyState {
        crab_angle_rad: crab,
        heading_rad: line.course_rad() + crab,
        relative_speed_m_s: u_rel,
        tau_u,
        tau_r: zero,
        thrust_n: tau_u / k.tau_u_per_thrust,
        rudder_rad: zero,
    };
    Ok(ConditionReport { conditions, steady_state })
}
