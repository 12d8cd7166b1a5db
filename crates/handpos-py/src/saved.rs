//! A Simulator saved as bytes, for pickling and `copy.deepcopy` (any world: limits, plant
//! terms, a drifting current, noise, waypoints; either controller): the core's serde form of
//! the whole simulator, random streams included, in CBOR (RFC 8949, `ciborium`), behind a
//! format number.
//!
//! Why CBOR: binary and exact (an f64 is written in the shortest of half, single or double
//! precision that gives back the same bits, so every value round-trips bit for bit, infinities
//! too), self-describing (a field is found by its name, so a corrupted or foreign payload
//! fails with the field it could not read), and its decoder keeps the message of the core's
//! checks (postcard, for one, drops it), so that a saved simulator with an altered value is
//! refused with the name of that value. It was already in the lock file (criterion uses it).

use handpos_core::Simulator;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};

use crate::errors::HandposError;

/// The format of the bytes `to_bytes` writes; `from_bytes` refuses any other. Raise it when
/// the saved state changes shape (a new part of the world, a field renamed).
pub const FORMAT: u32 = 1;

#[derive(Serialize)]
struct Saving<'a> {
    format: u32,
    simulator: &'a Simulator<f64>,
}

/// The format number alone (the other fields are skipped unread).
#[derive(Deserialize)]
struct Header {
    format: u32,
}

#[derive(Deserialize)]
struct Saved {
    simulator: Simulator<f64>,
}

fn message<E: std::fmt::Debug>(e: ciborium::de::Error<E>) -> String {
    match e {
        ciborium::de::Error::Semantic(_, msg) => msg,
        ciborium::de::Error::Syntax(at) => format!("not CBOR at byte {at}"),
        other => format!("{other:?}"),
    }
}

/// The simulator's whole state as bytes.
pub fn to_bytes(sim: &Simulator<f64>) -> PyResult<Vec<u8>> {
    let mut out = Vec::new();
    ciborium::into_writer(&Saving { format: FORMAT, simulator: sim }, &mut out)
        .map_err(|e| HandposError::new_err(format!("cannot save the Simulator: {e:?}")))?;
    Ok(out)
}

/// The simulator `to_bytes` saved, checked as a constructed one (HandposError naming the
/// value otherwise).
pub fn from_bytes(data: &[u8]) -> PyResult<Simulator<f64>> {
    let header: Header = ciborium::from_reader(data)
        .map_err(|e| HandposError::new_err(format!("not a saved Simulator: {}", message(e))))?;
    if header.format != FORMAT {
        return Err(HandposError::new_err(format!(
            "a Simulator saved in pickle format {}; this handpos reads format {FORMAT} only (pickle it again with the \
             handpos that saved it, or build a new one from the same arguments)",
            header.format
        )));
    }
    let saved: Saved = ciborium::from_reader(data)
        .map_err(|e| HandposError::new_err(format!("cannot restore the saved Simulator: {}", message(e))))?;
    Ok(saved.simulator)
}
