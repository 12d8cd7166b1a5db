//! The plant's step with its inputs held (zero-order hold), with the sin/cos shortcut that makes
//! it cheap: RK4 over a [`Plant`], one library sin/cos per step.

use nalgebra::{Vector2, Vector6};

use crate::plant::Plant;
use crate::rk4::rk4_increment_from;
use crate::trig::sin_cos_near;
use crate::vessel::Vessel;
use crate::real::Real;

/// What the hold step integrates: the right-hand side of eq. (1), for the paper's linear model
/// ([`Vessel`]) or a [`Plant`] with more in it. The simulator calls the step with the vessel
/// itself when the plant is linear, so that the common step carries no branch for the terms it
/// does not have (a branch in every stage cost the step some 50 % in registers spilled).
pub(crate) trait Dynamics<T: Real> {
    /// `y'` for the state `y` whose heading has `(sin, cos)` = `trig`.
    fn derivative_trig(&self, y: &Vector6<T>, trig: (T, T), f: &Vector2<T>, current: &Vector2<T>) -> Vector6<T>;
}

impl<T: Real> Dynamics<T> for Vessel<T> {
    #[inline(always)]
    fn derivative_trig(&self, y: &Vector6<T>, trig: (T, T), f: &Vector2<T>, current: &Vector2<T>) -> Vector6<T> {
        Vessel::derivative_trig(self, y, trig, f, current)
    }
}

impl<T: Real> Dynamics<T> for Plant<T> {
    #[inline(always)]
    fn derivative_trig(&self, y: &Vector6<T>, trig: (T, T), f: &Vector2<T>, current: &Vector2<T>) -> Vector6<T> {
        Plant::derivative_trig(self, y, trig, f, current)
    }
}

/// One RK4 step of `plant` over `dt_s` from `y` with the inputs `f` and the current held;
/// returns the increment and `(sin, cos)` of the heading at the step's end.
///
/// One library sin/cos per step, of the first heading: the later headings of the step (stages
/// and end) are a small turn away and get theirs by angle addition from it
/// ([`sin_cos_near`]). Fresh every step, so the series' rounding never accumulates, and
/// nothing waits for the call, as the stages' velocities do not depend on the heading. A step
/// that turned too far for the series (1/16 rad: a yaw rate over 6 rad/s at dt = 0.01 s, over
/// 0.6 rad/s at dt = 0.1 s) is taken again with the library's throughout, which costs about
/// both steps' time. The end's sin/cos is returned because the controller needs it next, and
/// the library's would keep it waiting.
#[inline(always)]
pub(crate) fn hold_step<T: Real, P: Dynamics<T>>(
    plant: &P,
    f: &Vector2<T>,
    current: &Vector2<T>,
    y: &Vector6<T>,
    dt_s: T,
) -> (Vector6<T>, (T, T)) {
    let trig0 = y[2].sin_cos();
    let psi0 = y[2];
    let mut near = true;
    let k1 = plant.derivative_trig(y, trig0, f, current);
    let stage = |_, y: &Vector6<T>| {
        let (trig, ok) = sin_cos_near(y[2], psi0, trig0);
        near &= ok;
        plant.derivative_trig(y, trig, f, current)
    };
    let increment = rk4_increment_from(stage, T::zero(), y, &k1, dt_s);
    let (trig, ok) = sin_cos_near(y[2] + increment[2], psi0, trig0);
    if near && ok {
        (increment, trig)
    } else {
        let increment = hold_step_library_trig(plant, f, current, y, &k1, dt_s);
        (increment, (y[2] + increment[2]).sin_cos())
    }
}

/// A hold RK4 step (`k1` given) with every stage's sin/cos from the library: for the rare step
/// whose headings are too far apart for [`sin_cos_near`]; returns the increment. Out of line,
/// so that the common step has no call in its stages (around a call the compiler spills the
/// step's registers).
#[cold]
#[inline(never)]
fn hold_step_library_trig<T: Real, P: Dynamics<T>>(
    plant: &P,
    f: &Vector2<T>,
    current: &Vector2<T>,
    y: &Vector6<T>,
    k1: &Vector6<T>,
    dt_s: T,
) -> Vector6<T> {
    rk4_increment_from(|_, y: &Vector6<T>| plant.derivative_trig(y, y[2].sin_cos(), f, current), T::zero(), y, k1, dt_s)
}
