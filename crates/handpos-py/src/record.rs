//! Column-wise recording of a run, handed to Python as numpy arrays without a copy.

use handpos_core::Sample;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The columns of `Simulator.run`; the first 19 are trajectory.csv's.
pub const RUN_KEYS: [&str; 24] = [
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
    "integral_along",
    "integral_cross",
    "mu_along",
    "mu_cross",
    "current_cross_est",
];

/// Bytes one recorded sample takes (one f64 per column).
pub const BYTES_PER_ROW: f64 = (RUN_KEYS.len() * 8) as f64;

/// The most samples one `run` records: 4 GiB of arrays, a sixth of this kind of machine's memory.
pub const MAX_ROWS: u64 = (4u64 << 30) / (RUN_KEYS.len() as u64 * 8);

pub struct Recorder {
    columns: [Vec<f64>; RUN_KEYS.len()],
    last_step: Option<u64>,
}

impl Recorder {
    pub fn with_capacity(rows: u64) -> Self {
        let rows = usize::try_from(rows).unwrap_or(usize::MAX).min(1 << 26);
        Self { columns: core::array::from_fn(|_| Vec::with_capacity(rows)), last_step: None }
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
            o.hand_position_m.x,
            o.hand_position_m.y,
            o.reference_m.x,
            o.reference_m.y,
            o.tau.x,
            o.tau.y,
            o.f.x,
            o.f.y,
            est_x,
            est_y,
            o.error_m.y,
            o.error_m.x,
            o.integral_m_s.x,
            o.integral_m_s.y,
            o.mu.x,
            o.mu.y,
            o.cross_current_estimate_m_s,
        ];
        for (col, v) in self.columns.iter_mut().zip(row) {
            col.push(v);
        }
        self.last_step = Some(s.step);
    }

    pub fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let d = PyDict::new(py);
        for (key, col) in RUN_KEYS.iter().zip(self.columns) {
            d.set_item(*key, col.into_pyarray(py))?;
        }
        Ok(d)
    }
}
