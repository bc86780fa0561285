//! Bindings of `commaware_core::tracking`: `SensingModel`, `sensing_noise_cov`,
//! `sensing_info_trace`, `PacketDropKalman` (Sec. III-B, Eq. 14-18).

use commaware_core::geometry::Point;
use commaware_core::tracking::{self, Mat2, PacketDropKalman, SensingModel};
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;

use crate::convert;
use crate::error::core;

type Vec2<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;
type Mat<'py> = PyArrayLike2<'py, f64, AllowTypeChange>;

fn vec2(name: &str, a: &Vec2<'_>) -> PyResult<Point> {
    let v = convert::vector(name, a, Some(2))?;
    Ok([v[0], v[1]])
}

fn mat2(name: &str, a: &Mat<'_>) -> PyResult<Mat2> {
    let v = convert::matrix(name, a, 2, 2)?;
    Ok([[v[0], v[1]], [v[2], v[3]]])
}

fn mat2_to_py(py: Python<'_>, m: Mat2) -> Bound<'_, PyArray2<f64>> {
    convert::to_py2(py, vec![m[0][0], m[0][1], m[1][0], m[1][1]], 2, 2)
}

fn vec2_to_py(py: Python<'_>, v: Point) -> Bound<'_, PyArray1<f64>> {
    convert::to_py1(py, v.to_vec())
}

/// A validated model; `None` fields take `SensingModel::DEFAULT` (the paper's values).
fn model(eta: Option<f64>, eps: Option<f64>, rho: Option<f64>, r_s: Option<f64>) -> PyResult<SensingModel> {
    let d = SensingModel::DEFAULT;
    core(
        SensingModel {
            eta: eta.unwrap_or(d.eta),
            eps: eps.unwrap_or(d.eps),
            rho: rho.unwrap_or(d.rho),
            r_s_m: r_s.unwrap_or(d.r_s_m),
        }
        .validated(),
    )
}

/// Sensing noise model: variance g(r) = eta (r - r_s)^2 + eps [m^2] along the line of sight
/// robot-target, rho g(r) across it. Defaults are the paper's (eta 0.05, eps 0.01 m^2,
/// rho 5, r_s 5 m).
#[pyclass(name = "SensingModel", module = "commaware._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PySensingModel {
    pub inner: SensingModel,
}

#[pymethods]
impl PySensingModel {
    #[new]
    #[pyo3(signature = (eta = None, eps = None, rho = None, r_s = None))]
    fn new(eta: Option<f64>, eps: Option<f64>, rho: Option<f64>, r_s: Option<f64>) -> PyResult<Self> {
        Ok(Self { inner: model(eta, eps, rho, r_s)? })
    }

    /// eta [-].
    #[getter]
    fn eta(&self) -> f64 {
        self.inner.eta
    }

    /// eps [m^2].
    #[getter]
    fn eps(&self) -> f64 {
        self.inner.eps
    }

    /// rho [-].
    #[getter]
    fn rho(&self) -> f64 {
        self.inner.rho
    }

    /// r_s [m].
    #[getter]
    fn r_s(&self) -> f64 {
        self.inner.r_s_m
    }

    /// g(r) [m^2], the range noise variance at range `r` [m].
    fn range_variance(&self, r: f64) -> PyResult<f64> {
        core(commaware_core::error::check_non_negative("r", r))?;
        Ok(self.inner.range_variance(r))
    }

    /// Lambda(robot, target), `(2, 2)` float64 [m^2].
    fn noise_cov<'py>(
        &self,
        py: Python<'py>,
        robot: Vec2<'py>,
        target: Vec2<'py>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let lam = core(self.inner.checked_noise_cov(vec2("robot", &robot)?, vec2("target", &target)?))?;
        Ok(mat2_to_py(py, lam))
    }

    /// tr(Lambda^-1) = (1 + 1 / rho) / g(r) [m^-2].
    fn info_trace(&self, robot: Vec2<'_>, target: Vec2<'_>) -> PyResult<f64> {
        core(self.inner.checked_info_trace(vec2("robot", &robot)?, vec2("target", &target)?))
    }

    fn __repr__(&self) -> String {
        let m = self.inner;
        format!("SensingModel(eta={:?}, eps={:?}, rho={:?}, r_s={:?})", m.eta, m.eps, m.rho, m.r_s_m)
    }

    fn __getnewargs__(&self) -> (f64, f64, f64, f64) {
        let m = self.inner;
        (m.eta, m.eps, m.rho, m.r_s_m)
    }
}

/// Lambda = T^T L T [m^2], `(2, 2)` float64: g(r) along robot - target, rho g(r) across.
#[pyfunction]
#[pyo3(signature = (robot, target, eta = None, eps = None, rho = None, r_s = None))]
fn sensing_noise_cov<'py>(
    py: Python<'py>,
    robot: Vec2<'py>,
    target: Vec2<'py>,
    eta: Option<f64>,
    eps: Option<f64>,
    rho: Option<f64>,
    r_s: Option<f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let m = model(eta, eps, rho, r_s)?;
    Ok(mat2_to_py(py, core(m.checked_noise_cov(vec2("robot", &robot)?, vec2("target", &target)?))?))
}

/// tr(Lambda^-1) = (1 + 1 / rho) / g(r) [m^-2].
#[pyfunction]
#[pyo3(signature = (robot, target, eta = None, eps = None, rho = None, r_s = None))]
fn sensing_info_trace(
    robot: Vec2<'_>,
    target: Vec2<'_>,
    eta: Option<f64>,
    eps: Option<f64>,
    rho: Option<f64>,
    r_s: Option<f64>,
) -> PyResult<f64> {
    let m = model(eta, eps, rho, r_s)?;
    core(m.checked_info_trace(vec2("robot", &robot)?, vec2("target", &target)?))
}

/// Kalman filter at the base station over a packet-dropping link (Eq. 15), with the
/// information form (Eq. 16) alongside.
#[pyclass(name = "PacketDropKalman", module = "commaware._core")]
#[derive(Clone)]
pub struct PyPacketDropKalman {
    pub inner: PacketDropKalman,
}

#[pymethods]
impl PyPacketDropKalman {
    #[new]
    #[pyo3(signature = (A, process_cov, x0, P0))]
    #[allow(non_snake_case)]
    fn new(A: Mat<'_>, process_cov: Mat<'_>, x0: Vec2<'_>, P0: Mat<'_>) -> PyResult<Self> {
        let inner = PacketDropKalman::new(
            mat2("A", &A)?,
            mat2("process_cov", &process_cov)?,
            vec2("x0", &x0)?,
            mat2("P0", &P0)?,
        );
        Ok(Self { inner: core(inner)? })
    }

    /// One step of Eq. 15: predict, then update with `z` `(2,)` [m] and `meas_cov` `(2, 2)`
    /// [m^2] iff `received` (lambda(t+1), Eq. 14). Returns (x_hat `(2,)`, P `(2, 2)`).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        z: Vec2<'py>,
        meas_cov: Mat<'py>,
        received: bool,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)> {
        let (x, p) = core(self.inner.step(vec2("z", &z)?, mat2("meas_cov", &meas_cov)?, received))?;
        Ok((vec2_to_py(py, x), mat2_to_py(py, p)))
    }

    /// (x_hat(t+1|t) `(2,)`, P(t+1|t) `(2, 2)`) without changing the filter.
    fn predict<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>) {
        let (x, p) = self.inner.predict();
        (vec2_to_py(py, x), mat2_to_py(py, p))
    }

    /// E{I_x(t+1)} = p_connect Lambda^-1 (Eq. 18), `(2, 2)` [m^-2].
    #[allow(clippy::unused_self)] // a method in the Python API, although Eq. 18 needs no filter state
    fn expected_innovation<'py>(
        &self,
        py: Python<'py>,
        meas_cov: Mat<'py>,
        p_connect: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(mat2_to_py(py, core(tracking::expected_innovation(mat2("meas_cov", &meas_cov)?, p_connect))?))
    }

    /// E{J_x(t+1|t+1)} = J_x(t+1|t) + p_connect Lambda^-1 (Eq. 17), `(2, 2)` [m^-2].
    fn expected_information<'py>(
        &self,
        py: Python<'py>,
        meas_cov: Mat<'py>,
        p_connect: f64,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        Ok(mat2_to_py(py, core(self.inner.expected_information(mat2("meas_cov", &meas_cov)?, p_connect))?))
    }

    /// x_hat(t|t), `(2,)` [m] (a fresh array).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec2_to_py(py, self.inner.x())
    }

    /// P(t|t), `(2, 2)` [m^2] (a fresh array).
    #[getter(P)]
    fn p<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat2_to_py(py, self.inner.p())
    }

    /// tr P(t|t) [m^2].
    #[getter]
    fn trace_p(&self) -> f64 {
        self.inner.trace_p()
    }

    /// J(t|t) (Eq. 16), `(2, 2)` [m^-2] (a fresh array).
    #[getter]
    fn information<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat2_to_py(py, self.inner.information())
    }

    /// A, `(2, 2)`.
    #[getter(A)]
    fn a<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat2_to_py(py, self.inner.a())
    }

    /// Theta, `(2, 2)` [m^2].
    #[getter]
    fn process_cov<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat2_to_py(py, self.inner.process_cov())
    }

    fn __repr__(&self) -> String {
        format!("PacketDropKalman(x={:?}, P={:?})", self.inner.x(), self.inner.p())
    }

    fn __getnewargs__<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)
    {
        (self.a(py), self.process_cov(py), self.x(py), self.p(py))
    }

    /// The information matrix J, which is propagated separately from P (Eq. 16).
    fn __getstate__<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        self.information(py)
    }

    fn __setstate__(&mut self, state: Mat<'_>) -> PyResult<()> {
        let k = &self.inner;
        let j = mat2("information", &state)?;
        self.inner = core(PacketDropKalman::from_state(k.a(), k.process_cov(), k.x(), k.p(), j))?;
        Ok(())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySensingModel>()?;
    m.add_class::<PyPacketDropKalman>()?;
    m.add_function(wrap_pyfunction!(sensing_noise_cov, m)?)?;
    m.add_function(wrap_pyfunction!(sensing_info_trace, m)?)?;
    Ok(())
}
