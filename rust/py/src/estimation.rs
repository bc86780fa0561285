//! Bindings of `commaware_core::estimation` (Eq. 3-6): path loss, alpha, beta, base station.
//!
//! Positions `X` are `(k, 2)` [m], `y` is `(k,)` [dB], 2-vectors (`base_station`, `theta`)
//! are any array-like of length 2.

#![allow(non_snake_case)] // `X` is the paper's and the API's name for the positions

use commaware_core::estimation;
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;

use crate::convert;
use crate::error::core;

type Arr2<'py> = PyArrayLike2<'py, f64, AllowTypeChange>;
type Arr1<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

fn pair(name: &str, a: &Arr1<'_>) -> PyResult<[f64; 2]> {
    let v = convert::vector(name, a, Some(2))?;
    Ok([v[0], v[1]])
}

/// `(theta (2,), alpha)`: Eq. 4 (GLS/ML) if `beta` [m] is given, Eq. 5 (OLS) if None;
/// `noise_var` [dB^2] is a known nugget (needs `beta`).
#[pyfunction]
#[pyo3(signature = (X, y, base_station, beta = None, noise_var = 0.0))]
fn estimate_path_loss<'py>(
    py: Python<'py>,
    X: Arr2<'py>,
    y: Arr1<'py>,
    base_station: Arr1<'py>,
    beta: Option<f64>,
    noise_var: f64,
) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
    let (pts, y, bs) =
        (convert::points("X", &X)?, convert::vector("y", &y, None)?, pair("base_station", &base_station)?);
    let fit = core(py.detach(|| estimation::estimate_path_loss(&pts, &y, bs, beta, noise_var)))?;
    Ok((PyArray1::from_slice(py, &fit.theta), fit.alpha_db2))
}

/// beta [m] from the empirical correlation of the residuals (Eq. 6), pair-count weighted
/// if `weighted`; `bin_width` [m] (default: d_max / 20).
#[pyfunction]
#[pyo3(signature = (X, y, base_station, alpha, theta, weighted = true, bin_width = None))]
fn estimate_beta(
    py: Python<'_>,
    X: Arr2<'_>,
    y: Arr1<'_>,
    base_station: Arr1<'_>,
    alpha: f64,
    theta: Arr1<'_>,
    weighted: bool,
    bin_width: Option<f64>,
) -> PyResult<f64> {
    let (pts, y, bs) =
        (convert::points("X", &X)?, convert::vector("y", &y, None)?, pair("base_station", &base_station)?);
    let theta = pair("theta", &theta)?;
    core(py.detach(|| estimation::estimate_beta_empirical(&pts, &y, bs, alpha, theta, weighted, bin_width)))
}

/// `(d (m,), rho (m,), n_pairs (m,))`: the binned empirical correlation of the residuals.
#[pyfunction]
#[pyo3(signature = (X, y, base_station, theta, bin_width = None))]
fn empirical_correlation<'py>(
    py: Python<'py>,
    X: Arr2<'py>,
    y: Arr1<'py>,
    base_station: Arr1<'py>,
    theta: Arr1<'py>,
    bin_width: Option<f64>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<i64>>)> {
    let (pts, y, bs) =
        (convert::points("X", &X)?, convert::vector("y", &y, None)?, pair("base_station", &base_station)?);
    let theta = pair("theta", &theta)?;
    let bins = core(py.detach(|| estimation::empirical_correlation(&pts, &y, bs, theta, bin_width)))?;
    let d = bins.iter().map(|b| b.d_m).collect();
    let rho = bins.iter().map(|b| b.rho_db2).collect();
    let n: Vec<i64> = bins.iter().map(|b| b.n_pairs as i64).collect();
    Ok((convert::to_py1(py, d), convert::to_py1(py, rho), PyArray1::from_vec(py, n)))
}

/// beta [m] maximising the profile likelihood (theta, alpha maximised out).
#[pyfunction]
#[pyo3(signature = (X, y, base_station, noise_var = 0.0))]
fn estimate_beta_ml(py: Python<'_>, X: Arr2<'_>, y: Arr1<'_>, base_station: Arr1<'_>, noise_var: f64) -> PyResult<f64> {
    let (pts, y, bs) =
        (convert::points("X", &X)?, convert::vector("y", &y, None)?, pair("base_station", &base_station)?);
    core(py.detach(|| estimation::estimate_beta_ml(&pts, &y, bs, noise_var)))
}

/// The concentrated log-likelihood of `beta` [m] (theta, alpha maximised out, constants included).
#[pyfunction]
#[pyo3(signature = (X, y, base_station, beta, noise_var = 0.0))]
fn profile_log_likelihood(
    py: Python<'_>,
    X: Arr2<'_>,
    y: Arr1<'_>,
    base_station: Arr1<'_>,
    beta: f64,
    noise_var: f64,
) -> PyResult<f64> {
    let (pts, y, bs) =
        (convert::points("X", &X)?, convert::vector("y", &y, None)?, pair("base_station", &base_station)?);
    core(py.detach(|| estimation::profile_log_likelihood(&pts, &y, bs, beta, noise_var)))
}

/// `(base_station (2,), theta (2,), alpha)`: q_b [m] jointly with theta and alpha
/// (Eq. 5 if `beta` is None, Eq. 4 otherwise). `bounds = ((x0, y0), (x1, y1))` limits the
/// search; `initial` adds a start.
#[pyfunction]
#[pyo3(signature = (X, y, beta = None, bounds = None, initial = None))]
fn estimate_base_station<'py>(
    py: Python<'py>,
    X: Arr2<'py>,
    y: Arr1<'py>,
    beta: Option<f64>,
    bounds: Option<Arr2<'py>>,
    initial: Option<Arr1<'py>>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>, f64)> {
    let (pts, y) = (convert::points("X", &X)?, convert::vector("y", &y, None)?);
    let bounds = match bounds {
        Some(b) => {
            let v = convert::matrix("bounds", &b, 2, 2)?;
            Some([[v[0], v[1]], [v[2], v[3]]])
        }
        None => None,
    };
    let initial = initial.as_ref().map(|a| pair("initial", a)).transpose()?;
    let (q, fit) = core(py.detach(|| estimation::estimate_base_station(&pts, &y, beta, bounds, initial)))?;
    Ok((PyArray1::from_slice(py, &q), PyArray1::from_slice(py, &fit.theta), fit.alpha_db2))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(estimate_path_loss, m)?)?;
    m.add_function(wrap_pyfunction!(estimate_beta, m)?)?;
    m.add_function(wrap_pyfunction!(empirical_correlation, m)?)?;
    m.add_function(wrap_pyfunction!(estimate_beta_ml, m)?)?;
    m.add_function(wrap_pyfunction!(profile_log_likelihood, m)?)?;
    m.add_function(wrap_pyfunction!(estimate_base_station, m)?)
}
