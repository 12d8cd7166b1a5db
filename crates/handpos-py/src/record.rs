//! Column-wise recording of a run, handed to Python as numpy arrays without a copy.

use handpos_core::Sample;
use numpy::{IntoPyArray, PyArrayMethods};
use pyo3::exceptions::PyMemoryError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PySlice};

/// The columns of `Simulator.run` (trajectory.csv writes every one a Result has). `x` to `r`,
/// `hx`, `hy` and the two errors are the true vehicle's; the last four, `*_meas`, are the same
/// computed from the measured state the controller was given (the filter's estimate when the
/// world has a navigation filter), and are returned only by a simulator with navigation noise
/// (without it they are the true ones). `thrust` and `rudder`
/// are the inputs applied (clamped by the actuators), `thrust_cmd` and `rudder_cmd` the
/// controller's commands; `current_x`/`current_y` the true current, `leg` the active leg of a
/// waypoint path, `thrust_sat`/`rudder_sat` +1 at the upper limit, -1 at the lower, 0 free
/// (a magnitude limit, or a rate limit holding the input short of its command that way),
/// `schedule_delay` how long a waiting reference has waited so far (s; 0 unless the
/// controller's `wait_distance_m` is set).
pub const RUN_KEYS: [&str; 36] = [
    "t",
    "x",
    "y",
    "psi",
    "u_r",
    "v_r",
    "r",
    "hx",
    "hy",
    "ref_x",
    "ref_y",
    "tau_u",
    "tau_r",
    "thrust",
    "rudder",
    "current_x_est",
    "current_y_est",
    "cross_track_error",
    "along_track_error",
    "thrust_cmd",
    "rudder_cmd",
    "integral_along",
    "integral_cross",
    "mu_along",
    "mu_cross",
    "current_cross_est",
    "current_x",
    "current_y",
    "leg",
    "thrust_sat",
    "rudder_sat",
    "schedule_delay",
    "hx_meas",
    "hy_meas",
    "cross_track_error_meas",
    "along_track_error_meas",
];

/// How many of [`RUN_KEYS`] a simulator with exact navigation returns (all but the `*_meas`).
pub const EXACT_KEYS: usize = RUN_KEYS.len() - 4;

/// Bytes one recorded sample takes (one f64 per column).
pub const BYTES_PER_ROW: u64 = (RUN_KEYS.len() * 8) as u64;

/// The memory budget of one `run` where the machine's cannot be read (not Linux): 4 GiB.
const FALLBACK_BUDGET_BYTES: u64 = 4 << 30;

/// The most bytes of arrays one `run` may ask for: half of what the machine can still give,
/// the smaller of `MemAvailable` (`/proc/meminfo`) and, when an address-space limit
/// (`RLIMIT_AS`, `/proc/self/limits`) is set, that limit less the address space in use
/// (`VmSize`, `/proc/self/status`). The other half is left to Python, numpy and what the
/// caller does with the arrays. 4 GiB where none of these can be read.
pub fn memory_budget() -> (u64, String) {
    let available = read_kib("/proc/meminfo", "MemAvailable:").map(|kib| kib.saturating_mul(1024));
    let limit = address_space_limit();
    let in_use = read_kib("/proc/self/status", "VmSize:").map(|kib| kib.saturating_mul(1024));
    let headroom = limit.map(|l| l.saturating_sub(in_use.unwrap_or(0)));
    match (available, headroom) {
        (Some(a), Some(h)) if h < a => {
            (h / 2, format!("half of the {} left under the address-space limit (RLIMIT_AS)", gib(h)))
        }
        (Some(a), _) => (a / 2, format!("half of the {} of memory available (MemAvailable)", gib(a))),
        (None, Some(h)) => {
            (h / 2, format!("half of the {} left under the address-space limit (RLIMIT_AS)", gib(h)))
        }
        (None, None) => (FALLBACK_BUDGET_BYTES, "the default of 4 GiB".to_owned()),
    }
}

/// The most samples one `run` may record, and where that cap comes from (see `memory_budget`).
pub fn max_rows() -> (u64, String) {
    let (bytes, why) = memory_budget();
    (bytes / BYTES_PER_ROW, why)
}

/// `bytes` as "1.5 GiB" (or MiB below 1 GiB).
pub fn gib(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", b / (1u64 << 30) as f64)
    } else {
        format!("{:.1} MiB", b / (1u64 << 20) as f64)
    }
}

/// The value in kB of the line `key` of a `/proc` file such as `/proc/meminfo`.
fn read_kib(path: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse().ok()
}

/// The soft `RLIMIT_AS` in bytes, `None` when unlimited or unreadable.
fn address_space_limit() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/limits").ok()?;
    let line = text.lines().find(|l| l.starts_with("Max address space"))?;
    // "Max address space   <soft>   <hard>   bytes"
    line["Max address space".len()..].split_whitespace().next()?.parse().ok()
}

/// A recording is one row-major table, a row of 36 floats a sample: recording a sample is one
/// store, where pushing to 31 vectors checked 31 capacities per sample (recording cost more
/// than the step itself: 290 against 130 ns a step). Python gets the table as one
/// `(samples, 36)` numpy array that owns this buffer, and each key a column view of it
/// (strided, no copy).
pub struct Recorder {
    rows: Vec<[f64; RUN_KEYS.len()]>,
    last_step: Option<u64>,
    /// How many of RUN_KEYS `into_dict` returns.
    keys: usize,
}

impl Recorder {
    /// An empty recording for up to `rows` samples (more grow the table as needed).
    pub fn with_capacity(rows: u64) -> Self {
        let rows = usize::try_from(rows).unwrap_or(usize::MAX).min(1 << 22);
        Self { rows: Vec::with_capacity(rows), last_step: None, keys: RUN_KEYS.len() }
    }

    /// An empty recording with room for exactly `rows` samples, reserved up front with a
    /// fallible allocation: a `MemoryError` naming the rows and bytes when the memory is not
    /// there (instead of the abort of an infallible allocation).
    pub fn try_with_capacity(rows: u64) -> PyResult<Self> {
        let fail = || {
            PyMemoryError::new_err(format!(
                "cannot reserve memory to record {rows} samples ({} bytes, {}): raise record_every \
                 or run in shorter pieces",
                rows.saturating_mul(BYTES_PER_ROW),
                gib(rows.saturating_mul(BYTES_PER_ROW))
            ))
        };
        let n = usize::try_from(rows).map_err(|_| fail())?;
        let mut table = Vec::new();
        table.try_reserve_exact(n).map_err(|_| fail())?;
        Ok(Self { rows: table, last_step: None, keys: RUN_KEYS.len() })
    }

    /// This recording for a simulator with `sensors`: without noise the `*_meas` columns
    /// are left out of `into_dict` (they are the true ones).
    pub fn for_sensors(mut self, sensors: &handpos_core::Sensors<f64>) -> Self {
        self.keys = if matches!(sensors, handpos_core::Sensors::Exact) { EXACT_KEYS } else { RUN_KEYS.len() };
        self
    }

    /// Marks `step` as recorded without recording it: a later `finish` will not add it.
    pub fn skip(&mut self, step: u64) {
        self.last_step = Some(step);
    }

    pub fn last_step(&self) -> Option<u64> {
        self.last_step
    }

    pub fn push(&mut self, s: &Sample<f64>) {
        let o = &s.output;
        let (est_x, est_y) = o.current_estimate_m_s.map_or((f64::NAN, f64::NAN), |v| (v.x, v.y));
        let row = [
            s.t_s,
            s.state.position_m.x,
            s.state.position_m.y,
            s.state.heading_rad,
            s.state.velocity.x,
            s.state.velocity.y,
            s.state.velocity.z,
            s.hand_position_m.x,
            s.hand_position_m.y,
            o.reference_m.x,
            o.reference_m.y,
            o.tau.x,
            o.tau.y,
            s.applied_f.x,
            s.applied_f.y,
            est_x,
            est_y,
            s.error_m.y,
            s.error_m.x,
            o.f.x,
            o.f.y,
            o.integral_m_s.x,
            o.integral_m_s.y,
            o.mu.x,
            o.mu.y,
            o.cross_current_estimate_m_s,
            s.current_m_s.x,
            s.current_m_s.y,
            s.leg as f64,
            f64::from(s.saturation.thrust.sign()),
            f64::from(s.saturation.rudder.sign()),
            o.schedule_delay_s,
            o.hand_position_m.x,
            o.hand_position_m.y,
            o.error_m.y,
            o.error_m.x,
        ];
        self.rows.push(row);
        self.last_step = Some(s.step);
    }

    /// The recording as a dict of column views of one `(samples, 36)` array: every key of
    /// [`RUN_KEYS`], or the first [`EXACT_KEYS`] after [`Recorder::for_sensors`] with exact
    /// navigation (whose measured columns would repeat the true ones).
    pub fn into_dict(mut self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        // A run stopped early gives back the memory reserved for the rest.
        if self.rows.len() < self.rows.capacity() / 2 {
            self.rows.shrink_to_fit();
        }
        let samples = self.rows.len();
        let table = self.rows.into_flattened().into_pyarray(py).reshape([samples, RUN_KEYS.len()])?;
        let every = PySlice::full(py);
        let d = PyDict::new(py);
        for (c, key) in RUN_KEYS.iter().enumerate().take(self.keys) {
            d.set_item(*key, table.as_any().get_item((&every, c))?)?;
        }
        Ok(d)
    }
}
