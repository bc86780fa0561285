//! `commaware._core`: the PyO3 extension module over commaware-core.
//!
//! Every binding is "extract, validate shapes, call one core function, convert": no
//! numerics, randomness or reward logic lives here. One file per core module.

// PyO3 extracts arguments by value and returns nested tuples for pickling.
#![allow(clippy::needless_pass_by_value, clippy::type_complexity)]

mod channel;
mod convert;
mod error;
mod estimation;
mod geometry;
mod planning;
mod prediction;
mod sim;
mod team;
mod tracking;

use pyo3::prelude::*;

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    error::register(m)?;
    geometry::register(m)?;
    channel::register(m)?;
    estimation::register(m)?;
    prediction::register(m)?;
    tracking::register(m)?;
    planning::register(m)?;
    sim::register(m)?;
    team::register(m)?;
    Ok(())
}
