//! The classic fourth-order Runge-Kutta method with a fixed step.

use nalgebra::SVector;

use crate::real::{c, Real};

/// One RK4 step of `y' = f(t, y)` from `(t_s, y)` over `dt_s`; any state dimension `N`.
///
/// `k1 = f(t, y)`, `k2 = f(t + dt/2, y + dt/2 k1)`, `k3 = f(t + dt/2, y + dt/2 k2)`,
/// `k4 = f(t + dt, y + dt k3)`, `y+ = y + dt/6 (k1 + 2 k2 + 2 k3 + k4)`. No allocation: the
/// state lives on the stack.
#[inline]
pub fn rk4_step<T: Real, const N: usize>(
    mut f: impl FnMut(T, &SVector<T, N>) -> SVector<T, N>,
    t_s: T,
    y: &SVector<T, N>,
    dt_s: T,
) -> SVector<T, N> {
    let k1 = f(t_s, y);
    rk4_step_from(f, t_s, y, &k1, dt_s)
}

/// [`rk4_step`] with `k1 = f(t_s, y)` already known (a caller that evaluated the right-hand
/// side at the start of the step for another purpose need not evaluate it twice).
#[inline]
pub fn rk4_step_from<T: Real, const N: usize>(
    f: impl FnMut(T, &SVector<T, N>) -> SVector<T, N>,
    t_s: T,
    y: &SVector<T, N>,
    k1: &SVector<T, N>,
    dt_s: T,
) -> SVector<T, N> {
    y + rk4_increment_from(f, t_s, y, k1, dt_s)
}

/// The increment `dt/6 (k1 + 2 k2 + 2 k3 + k4)` of [`rk4_step_from`], for a caller that adds
/// it to the state itself (with compensated summation, say).
#[inline]
pub fn rk4_increment_from<T: Real, const N: usize>(
    mut f: impl FnMut(T, &SVector<T, N>) -> SVector<T, N>,
    t_s: T,
    y: &SVector<T, N>,
    k1: &SVector<T, N>,
    dt_s: T,
) -> SVector<T, N> {
    let half = dt_s * c(0.5);
    let k2 = f(t_s + half, &(y + k1 * half));
    let k3 = f(t_s + half, &(y + k2 * half));
    let k4 = f(t_s + dt_s, &(y + k3 * dt_s));
    (k1 + (k2 + k3) * c::<T>(2.0) + k4) * (dt_s / c(6.0))
}
