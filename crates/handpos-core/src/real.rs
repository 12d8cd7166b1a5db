//! The float types the crate works with, the two conversions every module uses, and the
//! wrapping of angles: the bottom layer of the crate, which uses none of its modules.

/// The float types the crate works with (`f32`, `f64`).
pub trait Real: nalgebra::RealField + Copy {}
impl<T: nalgebra::RealField + Copy> Real for T {}

/// A constant in the working precision (`na::convert`, exact for f64, rounded for f32).
#[inline(always)]
pub(crate) fn c<T: Real>(x: f64) -> T {
    nalgebra::convert(x)
}

/// A value as f64, for error messages and reports (NaN if it cannot be represented).
#[inline]
pub(crate) fn to_f64<T: Real>(x: T) -> f64 {
    x.to_subset().unwrap_or(f64::NAN)
}

/// `x` wrapped to `[-pi, pi]` (by whole turns; exact for the headings of a run, which are far
/// below `2 pi / epsilon`).
pub fn wrap_pi<T: Real>(x: T) -> T {
    let turn = T::two_pi();
    x - (x / turn).round() * turn
}

/// `None`, the serde default of a field added after a format was saved (an older save has
/// not got it): `#[serde(default)]` would ask `T: Default` of the float type.
#[cfg(feature = "serde")]
pub(crate) fn none<X>() -> Option<X> {
    None
}

/// Zero, the serde default of a number added after a format was saved.
#[cfg(feature = "serde")]
pub(crate) fn zero<T: Real>() -> T {
    T::zero()
}
