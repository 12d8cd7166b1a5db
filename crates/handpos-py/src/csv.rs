//! The native CSV writer of `trajectory.csv`: every float as Python's `repr` writes it (the
//! shortest decimal that reads back to the same bits, `nan`, `inf`, `-inf`), streamed to a
//! Python binary file object in blocks, so that the file written is the file object's (an
//! atomic temporary file, for `Result.write_csv`) and Ctrl-C stops it between two blocks.

use numpy::PyReadonlyArray1;
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::convert::describe;
use crate::errors::config_error;

/// Bytes gathered before they are handed to the file object's `write` (and signals looked at).
const BLOCK_BYTES: usize = 1 << 20;

/// Appends Python's `repr(v)` for a float: the shortest digits that read back to the same
/// bits, ties to even (`ryu`, as CPython's dtoa), in fixed notation when the decimal point
/// falls within -4 < decpt <= 16 of them, else as `d.ddde+XX` with at least two exponent
/// digits, exactly as CPython's `float_repr_style = 'short'`; `nan`, `inf`, `-inf`.
pub fn push_repr(out: &mut Vec<u8>, v: f64, ryu_buf: &mut ryu::Buffer) {
    if v.is_nan() {
        out.extend_from_slice(b"nan");
        return;
    }
    if v.is_infinite() {
        out.extend_from_slice(if v > 0.0 { b"inf" } else { b"-inf" });
        return;
    }
    if v.is_sign_negative() {
        out.push(b'-');
    }
    // ryu writes "123.45", "0.0001", "1e16", "1.2345e-7": read back its digits and the place
    // of the decimal point, whatever the form.
    let text = ryu_buf.format_finite(v.abs()).as_bytes();
    let e_at = text.iter().position(|&b| b == b'e').unwrap_or(text.len());
    let (mantissa, exponent) = text.split_at(e_at);
    let exponent: i32 = std::str::from_utf8(exponent.get(1..).unwrap_or(b"0"))
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let mut digits = [0u8; 40];
    let mut n = 0usize;
    let mut point: i32 = 0; // digits of the mantissa before its '.', leading zeros excluded
    let mut seen_point = false;
    for &b in mantissa {
        if b == b'.' {
            seen_point = true;
        } else if n == 0 && b == b'0' {
            if seen_point {
                point -= 1;
            }
        } else if n < digits.len() {
            digits[n] = b;
            n += 1;
            if !seen_point {
                point += 1;
            }
        }
    }
    while n > 0 && digits[n - 1] == b'0' {
        n -= 1;
    }
    if n == 0 {
        out.extend_from_slice(b"0.0");
        return;
    }
    let digits = &digits[..n];
    let decpt = point + exponent; // value = 0.DIGITS x 10^decpt
    if -4 < decpt && decpt <= 16 {
        if decpt <= 0 {
            out.extend_from_slice(b"0.");
            out.extend(std::iter::repeat_n(b'0', decpt.unsigned_abs() as usize));
            out.extend_from_slice(digits);
        } else {
            let (int_part, frac_part) = digits.split_at((decpt as usize).min(n));
            out.extend_from_slice(int_part);
            out.extend(std::iter::repeat_n(b'0', (decpt as usize).saturating_sub(n)));
            out.push(b'.');
            out.extend_from_slice(if frac_part.is_empty() { b"0" } else { frac_part });
        }
    } else {
        let (first, rest) = digits.split_at(1);
        out.extend_from_slice(first);
        if !rest.is_empty() {
            out.push(b'.');
            out.extend_from_slice(rest);
        }
        let exp10 = decpt - 1;
        out.push(b'e');
        out.push(if exp10 < 0 { b'-' } else { b'+' });
        // |exp10| <= 324: two or three digits.
        let magnitude = exp10.unsigned_abs();
        if magnitude >= 100 {
            out.push(b'0' + (magnitude / 100) as u8);
        }
        out.push(b'0' + (magnitude / 10 % 10) as u8);
        out.push(b'0' + (magnitude % 10) as u8);
    }
}

/// Hands `data` to `file.write`, again with the rest while it writes only part.
fn write_all(file: &Bound<'_, PyAny>, mut data: &[u8]) -> PyResult<()> {
    while !data.is_empty() {
        let written = file.call_method1("write", (PyBytes::new(file.py(), data),))?;
        if written.is_none() {
            return Ok(()); // a writer that returns None takes everything
        }
        let n: usize = written.extract()?;
        if n == 0 || n > data.len() {
            return Err(PyOSError::new_err(format!(
                "the file's write() returned {n} for {} bytes",
                data.len()
            )));
        }
        data = &data[n..];
    }
    Ok(())
}

/// Writes a CSV table to `file` (a binary file object: anything with `write(bytes)`): the
/// line `header` joined by commas, then one line per row of `columns` (1-D float64 arrays
/// of one length), each float as `repr` writes it. Returns the bytes written. The file is
/// neither flushed nor closed. Ctrl-C (looked for after every MiB) stops the write with
/// KeyboardInterrupt, the file then holding a prefix of the table.
#[pyfunction]
#[pyo3(signature = (file, columns, header))]
pub fn write_csv(
    py: Python<'_>,
    file: &Bound<'_, PyAny>,
    columns: Vec<Bound<'_, PyAny>>,
    header: Vec<String>,
) -> PyResult<u64> {
    if header.len() != columns.len() {
        return Err(config_error(format!(
            "write_csv: {} header names for {} columns",
            header.len(),
            columns.len()
        )));
    }
    for name in &header {
        if name.is_empty() || name.contains([',', '\n', '\r', '"']) {
            return Err(config_error(format!(
                "write_csv: column name {name:?} must be non-empty, without commas, quotes or line breaks"
            )));
        }
    }
    let mut arrays: Vec<PyReadonlyArray1<'_, f64>> = Vec::with_capacity(columns.len());
    for (name, column) in header.iter().zip(&columns) {
        let array = column.extract::<PyReadonlyArray1<'_, f64>>().map_err(|_| {
            config_error(format!(
                "write_csv: column {name:?} must be a 1-D float64 numpy array, got {}",
                describe(column)
            ))
        })?;
        arrays.push(array);
    }
    let views: Vec<_> = arrays.iter().map(|a| a.as_array()).collect();
    let rows = views.first().map_or(0, |v| v.len());
    for (name, view) in header.iter().zip(&views) {
        if view.len() != rows {
            return Err(config_error(format!(
                "write_csv: column {name:?} has {} values, the first column {rows}",
                view.len()
            )));
        }
    }
    let mut total: u64 = 0;
    let mut buf: Vec<u8> = Vec::with_capacity(BLOCK_BYTES + 1024);
    buf.extend_from_slice(header.join(",").as_bytes());
    buf.push(b'\n');
    let mut ryu_buf = ryu::Buffer::new();
    for row in 0..rows {
        for (i, view) in views.iter().enumerate() {
            if i > 0 {
                buf.push(b',');
            }
            push_repr(&mut buf, view[row], &mut ryu_buf);
        }
        buf.push(b'\n');
        if buf.len() >= BLOCK_BYTES {
            write_all(file, &buf)?;
            total += buf.len() as u64;
            buf.clear();
            py.check_signals()?;
        }
    }
    write_all(file, &buf)?;
    total += buf.len() as u64;
    Ok(total)
}
