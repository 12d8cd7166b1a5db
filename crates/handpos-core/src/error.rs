//! The one error type of the crate.

use core::fmt;

use crate::real::{to_f64, Real};

/// Every way a handpos-core call can fail. Values are carried as `f64` whatever the working
/// precision, so that messages can name them.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// An input that must be finite is NaN or infinite (bad input: the caller's value).
    NonFinite {
        /// What the number is (`"mass[1][2]"`, `"initial state"`, ...).
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A computed value is NaN or infinite although every input was finite: the control law
    /// overflowed (for example a state so far from the line that `kp e` exceeds the float
    /// range, or a vessel whose actuation is tiny next to the force asked of it).
    Overflow {
        /// What overflowed (`"controller output thrust"`, ...).
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A diagonal entry of the damping matrix is negative. handpos takes `D` as in
    /// `M nu' + C(nu) nu + D nu = B f`, where damping opposes motion and the diagonal is
    /// positive; SNAME/Fossen hydrodynamic derivatives (`X_u`, `Y_v`, `N_r` < 0) enter as
    /// `D = -[[X_u, 0, 0], [0, Y_v, Y_r], [0, N_v, N_r]]`.
    NegativeDamping {
        /// Row and column of the diagonal entry (0-based).
        index: usize,
        /// The entry.
        value: f64,
    },
    /// An entry of a vessel matrix is NaN or infinite.
    NonFiniteEntry {
        /// `"mass"`, `"damping"` or `"actuation"`.
        matrix: &'static str,
        /// Row (0-based).
        row: usize,
        /// Column (0-based).
        col: usize,
        /// The entry.
        value: f64,
    },
    /// A parameter is outside its domain (`dt_s <= 0`, a gain that is not positive, ...).
    InvalidParameter {
        /// The parameter's name, with its unit.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// An entry of a waypoint list ([`crate::Waypoints`]) or of its legs is outside its domain.
    /// A variant of its own because [`Error::InvalidParameter`] has room for a value but not
    /// for the index that says which of the waypoints or legs it is.
    InvalidWaypoint {
        /// The waypoint's index for a point, the leg's for a leg (leg `i` runs from waypoint `i`
        /// to waypoint `i + 1`); 0-based.
        index: usize,
        /// What is wrong with it, with its unit (`"leg speed (m/s)"`, ...).
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// The mass matrix is not symmetric.
    MassNotSymmetric {
        /// Row of the offending entry (0-based).
        row: usize,
        /// Column of the offending entry (0-based).
        col: usize,
        /// `M[row][col]`.
        value: f64,
        /// `M[col][row]`.
        transposed: f64,
    },
    /// The mass matrix is not positive definite (a leading minor is not positive).
    MassNotPositiveDefinite {
        /// Which minor: `"m11"`, `"m22"` or `"m22*m33 - m23^2"`.
        minor: &'static str,
        /// Its value.
        value: f64,
    },
    /// An entry that port-starboard symmetry (Assumption 2, eq. 2) makes zero is not zero.
    NotPortStarboardSymmetric {
        /// `"mass"`, `"damping"` or `"actuation"`.
        matrix: &'static str,
        /// Row (0-based).
        row: usize,
        /// Column (0-based).
        col: usize,
        /// The entry.
        value: f64,
    },
    /// The thrust column of B makes no surge force (`b11 = 0`).
    NoThrust {
        /// `b11`.
        b11: f64,
    },
    /// The rudder makes no yaw acceleration, so no pivot point exists (Assumption 5).
    NoPivotPoint {
        /// `(M^-1 B)[yaw][rudder]`.
        yaw_per_rudder: f64,
    },
    /// The pivot point lies so far from the vessel (beyond [`crate::vessel::MAX_PIVOT_RADII`]
    /// yaw radii of gyration) that the rudder makes almost no yaw moment for its sway force,
    /// and the model moved there would be numerically meaningless.
    PivotTooFar {
        /// Where the pivot point is, ahead of the given origin (m).
        pivot_offset_m: f64,
        /// The largest offset accepted (m).
        limit_m: f64,
    },
    /// A vessel said to be given at its pivot point is not: the rudder still makes sway there.
    NotAtPivot {
        /// Where the pivot point is, ahead of the given origin (m).
        pivot_offset_m: f64,
    },
    /// The controller was updated with a time earlier than the previous one.
    TimeWentBackwards {
        /// The time given (s).
        t_s: f64,
        /// The previous time (s).
        last_t_s: f64,
    },
    /// A run became non-finite or left the [`crate::Envelope`].
    Diverged {
        /// The step that failed (1-based: the first step is 1).
        step: u64,
        /// The time the failed step would have reached (s).
        t_s: f64,
        /// Which quantity left the envelope.
        what: &'static str,
        /// Its value.
        value: f64,
    },
}

/// Numbers are written with `{:?}`: the shortest form that reads back to the same f64, with an
/// exponent for very large or small values (`1e300`, not the 301 digits `{}` writes).
impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::NonFinite { what, value } => write!(f, "{what} must be finite, got {value:?}"),
            Error::Overflow { what, value } => {
                write!(f, "{what} is {value:?} for finite inputs: the control law overflowed")
            }
            Error::NegativeDamping { index, value } => write!(
                f,
                "damping matrix entry [{index}][{index}] = {value:?} is negative: D is the damping of \
                 M nu' + C nu + D nu = B f and opposes motion, so its diagonal is positive; SNAME \
                 coefficients (X_u, Y_v, N_r < 0) enter with their signs flipped, \
                 D = -[[X_u, 0, 0], [0, Y_v, Y_r], [0, N_v, N_r]]"
            ),
            Error::NonFiniteEntry { matrix, row, col, value } => {
                write!(f, "{matrix} matrix entry [{row}][{col}] must be finite, got {value:?}")
            }
            Error::InvalidParameter { name, value, expected } => {
                write!(f, "{name} must be {expected}, got {value:?}")
            }
            Error::InvalidWaypoint { index, name, value, expected } => {
                write!(f, "{name} at index {index} must be {expected}, got {value:?}")
            }
            Error::MassNotSymmetric { row, col, value, transposed } => write!(
                f,
                "mass matrix must be symmetric: M[{row}][{col}] = {value:?} but M[{col}][{row}] = {transposed:?}"
            ),
            Error::MassNotPositiveDefinite { minor, value } => write!(
                f,
                "mass matrix must be positive definite: {minor} = {value:?} is not positive"
            ),
            Error::NotPortStarboardSymmetric { matrix, row, col, value } => write!(
                f,
                "{matrix} matrix must have the port-starboard symmetric structure of eq. (2): \
                 entry [{row}][{col}] = {value:?} must be 0"
            ),
            Error::NoThrust { b11 } => {
                write!(f, "actuation[0][0] (surge force per unit thrust) must be non-zero, got {b11:?}")
            }
            Error::NoPivotPoint { yaw_per_rudder } => write!(
                f,
                "the rudder makes no yaw acceleration ((M^-1 B)[2][1] = {yaw_per_rudder:?}): \
                 no pivot point exists (Assumption 5)"
            ),
            Error::PivotTooFar { pivot_offset_m, limit_m } => write!(
                f,
                "the pivot point lies {pivot_offset_m:?} m ahead of the origin, beyond {limit_m:?} m \
                 (100 yaw radii of gyration sqrt(m33/m22)): the rudder makes almost no yaw moment \
                 for its sway force (Assumption 5)"
            ),
            Error::NotAtPivot { pivot_offset_m } => write!(
                f,
                "vessel given with frame = pivot, but the rudder still makes sway there: the pivot \
                 point is {pivot_offset_m:?} m ahead of the given origin (use frame = centre)"
            ),
            Error::TimeWentBackwards { t_s, last_t_s } => write!(
                f,
                "controller updated at t = {t_s:?} s, earlier than the previous update at {last_t_s:?} s"
            ),
            Error::Diverged { step, t_s, what, value } => write!(
                f,
                "run diverged at step {step} (t = {t_s:?} s): {what} = {value:?} left the envelope"
            ),
        }
    }
}

impl core::error::Error for Error {}

/// Fails with [`Error::NonFinite`] unless `x` is finite.
pub(crate) fn finite<T: Real>(what: &'static str, x: T) -> Result<T, Error> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::NonFinite { what, value: to_f64(x) })
    }
}

/// Fails with [`Error::Overflow`] unless `x`, computed from finite inputs, is finite.
pub(crate) fn no_overflow<T: Real>(what: &'static str, x: T) -> Result<T, Error> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(Error::Overflow { what, value: to_f64(x) })
    }
}

/// Fails with [`Error::NonFinite`] unless the time `t_s` (f64 whatever the working precision)
/// is finite.
pub(crate) fn finite_time(what: &'static str, t_s: f64) -> Result<f64, Error> {
    if t_s.is_finite() {
        Ok(t_s)
    } else {
        Err(Error::NonFinite { what, value: t_s })
    }
}

/// Fails with [`Error::InvalidParameter`] unless `x` is finite and strictly positive.
pub(crate) fn positive<T: Real>(name: &'static str, x: T) -> Result<T, Error> {
    let x = finite(name, x)?;
    if x > T::zero() {
        Ok(x)
    } else {
        Err(Error::InvalidParameter { name, value: to_f64(x), expected: "> 0" })
    }
}
