//! numpy <-> Rust conversion: all layout knowledge in one place.
//!
//! Inputs are taken as array-likes (`PyArrayLike`, so lists and other dtypes are converted
//! to float64) and checked for shape and finiteness; the error names the argument. Outputs
//! are fresh numpy arrays that own their data.

#![allow(dead_code)] // converters are shared by all binding files; not each is used yet

use commaware_core::geometry::Point;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;

use crate::error::invalid;

/// Extracts a `(k, 2)` array of positions [m]; rejects other shapes and non-finite values.
pub fn points(name: &str, a: &PyArrayLike2<'_, f64, AllowTypeChange>) -> PyResult<Vec<Point>> {
    let v = a.as_array();
    if v.ncols() != 2 {
        return Err(invalid(name, format!("must have shape (k, 2), got {:?}", v.shape())));
    }
    let out: Vec<Point> = v.rows().into_iter().map(|r| [r[0], r[1]]).collect();
    if let Some(i) = out.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(invalid(name, format!("must be finite, row {i} is {:?}", out[i])));
    }
    Ok(out)
}

/// Extracts a 1-D array of length `len` (any length if `None`); rejects non-finite values.
pub fn vector(name: &str, a: &PyArrayLike1<'_, f64, AllowTypeChange>, len: Option<usize>) -> PyResult<Vec<f64>> {
    let v = a.as_array();
    if let Some(n) = len
        && v.len() != n
    {
        return Err(invalid(name, format!("must have shape ({n},), got ({},)", v.len())));
    }
    let out = v.to_vec();
    if let Some(i) = out.iter().position(|x| !x.is_finite()) {
        return Err(invalid(name, format!("must be finite, entry {i} is {}", out[i])));
    }
    Ok(out)
}

/// Extracts a finite `(rows, cols)` matrix as row-major data.
pub fn matrix(name: &str, a: &PyArrayLike2<'_, f64, AllowTypeChange>, rows: usize, cols: usize) -> PyResult<Vec<f64>> {
    let v = a.as_array();
    if v.shape() != [rows, cols] {
        return Err(invalid(name, format!("must have shape ({rows}, {cols}), got {:?}", v.shape())));
    }
    let out: Vec<f64> = v.iter().copied().collect();
    if let Some(i) = out.iter().position(|x| !x.is_finite()) {
        return Err(invalid(name, format!("must be finite, entry {i} is {}", out[i])));
    }
    Ok(out)
}

/// A finite 2-vector, e.g. a position `(x, y)` [m].
pub fn point(name: &str, p: (f64, f64)) -> PyResult<Point> {
    if p.0.is_finite() && p.1.is_finite() {
        Ok([p.0, p.1])
    } else {
        Err(invalid(name, format!("must be finite, got {p:?}")))
    }
}

/// Moves a vector into a new 1-D numpy array.
pub fn to_py1(py: Python<'_>, v: Vec<f64>) -> Bound<'_, PyArray1<f64>> {
    Array1::from_vec(v).into_pyarray(py)
}

/// Moves row-major data into a new `(rows, cols)` numpy array.
pub fn to_py2(py: Python<'_>, v: Vec<f64>, rows: usize, cols: usize) -> Bound<'_, PyArray2<f64>> {
    Array2::from_shape_vec((rows, cols), v).expect("to_py2: data length must equal rows * cols").into_pyarray(py)
}

/// Points as a new `(k, 2)` numpy array.
pub fn points_to_py<'py>(py: Python<'py>, pts: &[Point]) -> Bound<'py, PyArray2<f64>> {
    to_py2(py, pts.iter().flat_map(|p| [p[0], p[1]]).collect(), pts.len(), 2)
}

/// Equal-length point sequences as a new `(n, k, 2)` numpy array (every robot's trajectory).
pub fn paths_to_py<'py>(py: Python<'py>, paths: &[&[Point]]) -> Bound<'py, PyArray3<f64>> {
    let k = paths.first().map_or(0, |p| p.len());
    let flat = paths.iter().flat_map(|p| p.iter().flat_map(|q| [q[0], q[1]])).collect();
    Array3::from_shape_vec((paths.len(), k, 2), flat).expect("paths_to_py: paths of equal length").into_pyarray(py)
}

/// A `seed` argument: a Python int in [0, 2^64) (numpy integers too). Anything else raises
/// InvalidParameterError naming `seed` (a ValueError, not PyO3's TypeError/OverflowError).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Seed(pub u64);

impl<'a, 'py> FromPyObject<'a, 'py> for Seed {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> PyResult<Self> {
        obj.extract::<u64>().map(Seed).map_err(|_| {
            let shown = obj.repr().map_or_else(|_| "?".to_owned(), |r| r.to_string());
            invalid("seed", format!("must be an integer in [0, 2**64), got {shown}"))
        })
    }
}
