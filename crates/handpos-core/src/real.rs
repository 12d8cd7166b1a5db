//! The float types the crate works with, and the two conversions every module uses.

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
