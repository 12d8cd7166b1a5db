//! `sin`, `cos` of a heading a small step away from one whose `sin`, `cos` are known.
//!
//! Within one RK4 step the stage headings differ from the step's first heading `psi0` by
//! `delta = dt/2 r` or `dt r`, a few milliradians for a marine vehicle. The angle-addition
//! formulas with short Taylor series for `sin delta`, `cos delta` then give the stage's
//! `sin`, `cos` from those of `psi0` (computed once per step by the math library) for a
//! fraction of the cost of a library `sin_cos`, and as accurately (see the tests).

use crate::real::{c, Real};

/// Largest `|delta|` (rad) the series below are used for: 2^-4, a yaw rate of 6.25 rad/s over
/// a step of 0.01 s, 0.625 rad/s over 0.1 s. There the first omitted terms, `delta^11 / 11!`
/// and `delta^10 / 10!`, are under 3e-19 of the result, far below its rounding; beyond it the
/// caller uses the library.
pub(crate) const MAX_DELTA_RAD: f64 = 1.0 / 16.0;

/// `(sin delta, cos delta)` for `|delta| <= MAX_DELTA_RAD`, by their Taylor series to
/// `delta^9` and `delta^8`, in Horner's form in `z = delta^2`. (Not Estrin's, although its
/// chain of dependent operations is shorter: its `z^4 = delta^8` underflows into subnormal
/// numbers for the tiny turns of a steady state, `delta` below 2e-5 in f32, and subnormal
/// arithmetic made the f32 step 2.5 times slower. Horner's multiplies `z` only by numbers near
/// 1, so its products stay normal down to `delta` of 1e-19.)
#[inline(always)]
pub(crate) fn small_sin_cos<T: Real>(delta: T) -> (T, T) {
    let z = delta * delta;
    // sin d = d (1 - z/3! (1 - z/(4 5) (1 - z/(6 7) (1 - z/(8 9)))))
    let sin_poly = T::one()
        - z * c::<T>(1.0 / 6.0)
            * (T::one() - z * c::<T>(1.0 / 20.0) * (T::one() - z * c::<T>(1.0 / 42.0) * (T::one() - z * c::<T>(1.0 / 72.0))));
    // cos d = 1 - z/2! (1 - z/(3 4) (1 - z/(5 6) (1 - z/(7 8))))
    let cos_poly = T::one()
        - z * c::<T>(0.5)
            * (T::one() - z * c::<T>(1.0 / 12.0) * (T::one() - z * c::<T>(1.0 / 30.0) * (T::one() - z * c::<T>(1.0 / 56.0))));
    (delta * sin_poly, cos_poly)
}

/// `(sin psi, cos psi)` from `(sin psi0, cos psi0)` by angle addition, where
/// `delta = psi - psi0` (exact in floats when `psi` is `psi0` plus a small step, by Sterbenz's
/// lemma, unless both are within a step of 0; then within half an ulp of `delta`, under 2e-18
/// rad), and whether `|delta| <= MAX_DELTA_RAD` (false for NaN): when it is not, the result is
/// meaningless and the caller must use the library instead. No library call here, on purpose: a call in the
/// middle of an RK4 step makes the compiler spill its registers around it.
#[inline(always)]
pub(crate) fn sin_cos_near<T: Real>(psi: T, psi0: T, (sin0, cos0): (T, T)) -> ((T, T), bool) {
    let delta = psi - psi0;
    let (sd, cd) = small_sin_cos(delta);
    // sin(a + d) = sin a cos d + cos a sin d; cos(a + d) = cos a cos d - sin a sin d.
    ((sin0 * cd + cos0 * sd, cos0 * cd - sin0 * sd), delta.abs() <= c(MAX_DELTA_RAD))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units of `eps |b|` (at least eps 1e-300): one ulp of `b`, or two just below
    /// a power of two.
    fn ulps(a: f64, b: f64) -> f64 {
        let unit = f64::EPSILON * b.abs().max(1e-300);
        (a - b).abs() / unit
    }

    #[test]
    fn series_match_the_library_over_the_whole_range() {
        let n = 20_000;
        let mut worst = (0.0f64, 0.0f64);
        for i in 0..=n {
            let d = MAX_DELTA_RAD * (2.0 * i as f64 / n as f64 - 1.0);
            let (s, co) = small_sin_cos(d);
            let (s_ref, c_ref) = d.sin_cos();
            worst.0 = worst.0.max(ulps(s, s_ref));
            worst.1 = worst.1.max(ulps(co, c_ref));
        }
        // The series round a few times; the library is within an ulp of exact. (Measured
        // worst: 1.00 for sin, 0.50 for cos, in these units.)
        assert!(worst.0 <= 1.5 && worst.1 <= 1.5, "worst sin, cos error in ulps: {worst:?}");
    }

    #[test]
    fn angle_addition_matches_the_library_for_stage_sized_steps() {
        let mut worst = 0.0f64;
        // Headings over several turns, and wound up to the envelope's 1e6 rad (the heading is
        // not wrapped); steps of both signs.
        let wound = [1e3 + 0.25, -4.5e4, 1e6 - 0.5, -1e6 + 0.125];
        for psi0 in (0..2_000).map(|i| -20.0 + 40.0 * (i as f64 / 2_000.0)).chain(wound) {
            // (The largest just inside the range: psi0 + d rounds, and psi - psi0 with it.)
            for &d in &[1e-9, -3e-5, 5e-3, -0.062] {
                let psi = psi0 + d;
                let ((s, co), ok) = sin_cos_near(psi, psi0, psi0.sin_cos());
                assert!(ok, "psi0 = {psi0}, delta = {d}");
                let (s_ref, c_ref) = psi.sin_cos();
                // Against the size of the vector (1), not of each component near its zero.
                worst = worst.max((s - s_ref).abs().max((co - c_ref).abs()) / f64::EPSILON);
            }
        }
        // (Measured worst: 1.0.)
        assert!(worst <= 2.0, "worst error {worst} eps");
    }

    #[test]
    fn steps_beyond_the_series_range_or_nan_are_flagged() {
        let psi0 = 0.3f64;
        for psi in [psi0 + MAX_DELTA_RAD * 1.001, psi0 - MAX_DELTA_RAD * 1.001, psi0 - 7.0, f64::NAN] {
            assert!(!sin_cos_near(psi, psi0, psi0.sin_cos()).1, "psi = {psi}");
        }
        assert!(sin_cos_near(psi0 + MAX_DELTA_RAD, psi0, psi0.sin_cos()).1);
    }

    #[test]
    fn single_precision_is_within_its_rounding() {
        let mut worst = 0.0f32;
        for i in 0..2_000 {
            let psi0 = -20.0f32 + 40.0 * (i as f32 / 2_000.0);
            for &d in &[1e-6f32, -3e-3, 0.062] {
                let psi = psi0 + d;
                let ((s, co), ok) = sin_cos_near(psi, psi0, psi0.sin_cos());
                assert!(ok);
                let (s_ref, c_ref) = (psi as f64).sin_cos();
                worst = worst.max(((s as f64 - s_ref).abs().max((co as f64 - c_ref).abs()) / f32::EPSILON as f64) as f32);
            }
        }
        // (Measured worst: 0.91.)
        assert!(worst <= 2.0, "worst error {worst} eps (f32)");
    }
}
