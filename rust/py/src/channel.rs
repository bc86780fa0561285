//! Bindings of `commaware_core::channel`: `ChannelParams`, `ChannelMap`, `simulate_channel`.

use commaware_core::CoreError;
use commaware_core::channel::{self, ChannelMap, ChannelParams, Fading};
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;

use crate::convert::{self, Seed};
use crate::error::core;
use crate::geometry::PyWorkspace;

/// Channel model parameters (Eq. 1-2): theta = (k_db [dB], n_pl), shadowing variance alpha
/// [dB^2], decorrelation distance beta [m], multipath fading ("rician" with rician_k,
/// "nakagami" with nakagami_m, or "none"). Every None is the library default.
#[pyclass(name = "ChannelParams", module = "commaware._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyChannelParams {
    pub inner: ChannelParams,
}

#[pymethods]
impl PyChannelParams {
    #[new]
    #[pyo3(signature = (k_db = None, n_pl = None, alpha = None, beta = None, fading = None, rician_k = None, nakagami_m = None))]
    fn new(
        k_db: Option<f64>,
        n_pl: Option<f64>,
        alpha: Option<f64>,
        beta: Option<f64>,
        fading: Option<&str>,
        rician_k: Option<f64>,
        nakagami_m: Option<f64>,
    ) -> PyResult<Self> {
        Ok(Self { inner: core(ChannelParams::from_options(k_db, n_pl, alpha, beta, fading, rician_k, nakagami_m))? })
    }

    /// K_dB [dB].
    #[getter]
    fn k_db(&self) -> f64 {
        self.inner.k_db
    }

    /// Path-loss exponent n_pl.
    #[getter]
    fn n_pl(&self) -> f64 {
        self.inner.n_pl
    }

    /// Shadowing variance alpha [dB^2].
    #[getter]
    fn alpha(&self) -> f64 {
        self.inner.alpha_db2
    }

    /// Shadowing decorrelation distance beta [m].
    #[getter]
    fn beta(&self) -> f64 {
        self.inner.beta_m
    }

    /// "rician", "nakagami" or "none".
    #[getter]
    fn fading(&self) -> &'static str {
        self.inner.fading.name()
    }

    /// Rician K-factor (linear), None unless fading == "rician".
    #[getter]
    fn rician_k(&self) -> Option<f64> {
        match self.inner.fading {
            Fading::Rician { k } => Some(k),
            _ => None,
        }
    }

    /// Nakagami m, None unless fading == "nakagami".
    #[getter]
    fn nakagami_m(&self) -> Option<f64> {
        match self.inner.fading {
            Fading::Nakagami { m } => Some(m),
            _ => None,
        }
    }

    /// theta = [k_db, n_pl], shape (2,).
    #[getter]
    fn theta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.inner.theta())
    }

    /// sigma_omega^2 = Var{10 log10 Upsilon_mp} [dB^2].
    #[getter]
    fn multipath_db_var(&self) -> f64 {
        self.inner.fading.db_variance()
    }

    /// 10 E{log10 Upsilon_mp} [dB].
    #[getter]
    fn multipath_db_mean(&self) -> f64 {
        self.inner.fading.db_mean()
    }

    fn __repr__(&self) -> String {
        let p = &self.inner;
        let extra = match (self.rician_k(), self.nakagami_m()) {
            (Some(k), _) => format!(", rician_k={k:?}"),
            (_, Some(m)) => format!(", nakagami_m={m:?}"),
            _ => String::new(),
        };
        format!(
            "ChannelParams(k_db={:?}, n_pl={:?}, alpha={:?}, beta={:?}, fading='{}'{extra})",
            p.k_db,
            p.n_pl,
            p.alpha_db2,
            p.beta_m,
            p.fading.name()
        )
    }

    fn __getnewargs__(&self) -> (f64, f64, f64, f64, &'static str, Option<f64>, Option<f64>) {
        let p = &self.inner;
        (p.k_db, p.n_pl, p.alpha_db2, p.beta_m, p.fading.name(), self.rician_k(), self.nakagami_m())
    }
}

/// A channel map on a workspace grid: received SNR and its components [dB], each (ny, nx).
#[pyclass(name = "ChannelMap", module = "commaware._core", frozen)]
pub struct PyChannelMap {
    pub inner: ChannelMap,
}

impl PyChannelMap {
    fn grid<'py>(&self, py: Python<'py>, name: &str, values: &[f64]) -> PyResult<Bound<'py, PyArray2<f64>>> {
        if values.is_empty() {
            return core(Err(CoreError::InvalidState(format!(
                "{name} is unknown for a map made by ChannelMap.from_snr_db (only snr_db is)"
            ))));
        }
        let ws = self.inner.workspace();
        Ok(convert::to_py2(py, values.to_vec(), ws.ny(), ws.nx()))
    }
}

#[pymethods]
impl PyChannelMap {
    /// A map from a given SNR [dB] of shape (ny, nx) = ws.shape (measured, ray-traced ...);
    /// its components are unknown (their properties raise InvalidStateError).
    #[staticmethod]
    fn from_snr_db(
        ws: PyRef<'_, PyWorkspace>,
        base_station: PyArrayLike1<'_, f64, AllowTypeChange>,
        snr_db: PyArrayLike2<'_, f64, AllowTypeChange>,
    ) -> PyResult<Self> {
        let bs = base_station_point(&base_station)?;
        let snr = convert::matrix("snr_db", &snr_db, ws.inner.ny(), ws.inner.nx())?;
        Ok(Self { inner: core(ChannelMap::from_snr_db(&ws.inner, bs, snr))? })
    }

    /// Received SNR Y_dB [dB], (ny, nx).
    #[getter]
    fn snr_db<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.grid(py, "snr_db", self.inner.snr_db())
    }

    /// Path loss K_dB - 10 n_pl log10 d [dB], (ny, nx).
    #[getter]
    fn path_loss_db<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.grid(py, "path_loss_db", self.inner.path_loss_db())
    }

    /// Shadowing xi [dB], (ny, nx).
    #[getter]
    fn shadowing_db<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.grid(py, "shadowing_db", self.inner.shadowing_db())
    }

    /// Multipath omega [dB], (ny, nx).
    #[getter]
    fn multipath_db<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.grid(py, "multipath_db", self.inner.multipath_db())
    }

    /// The workspace of the map.
    #[getter]
    fn workspace(&self) -> PyWorkspace {
        PyWorkspace { inner: self.inner.workspace().clone() }
    }

    /// Base station position q_b [m].
    #[getter]
    fn base_station(&self) -> (f64, f64) {
        let b = self.inner.base_station();
        (b[0], b[1])
    }

    /// SNR [dB] of the grid cell containing each point of `points` (k, 2): (k,) float64.
    fn at<'py>(
        &self,
        py: Python<'py>,
        points: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let pts = convert::points("points", &points)?;
        Ok(convert::to_py1(py, core(self.inner.at_points("points", &pts))?))
    }

    fn __repr__(&self) -> String {
        let ws = self.inner.workspace();
        let b = self.inner.base_station();
        let (lo, hi) =
            self.inner.snr_db().iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| (l.min(*v), h.max(*v)));
        format!(
            "ChannelMap(shape=({}, {}), base_station=({:?}, {:?}), snr_db in [{lo:.2}, {hi:.2}] dB)",
            ws.ny(),
            ws.nx(),
            b[0],
            b[1]
        )
    }
}

fn base_station_point(a: &PyArrayLike1<'_, f64, AllowTypeChange>) -> PyResult<[f64; 2]> {
    let v = convert::vector("base_station", a, Some(2))?;
    Ok([v[0], v[1]])
}

/// Simulates the ground-truth channel (Eq. 1-2) on `ws`'s grid: path loss, exactly
/// exponentially correlated shadowing, i.i.d. multipath. Same seed, same map.
#[pyfunction]
#[pyo3(signature = (ws, base_station, params = None, seed = Seed(0)), text_signature = "(ws, base_station, params=None, seed=0)")]
fn simulate_channel(
    py: Python<'_>,
    ws: PyRef<'_, PyWorkspace>,
    base_station: PyArrayLike1<'_, f64, AllowTypeChange>,
    params: Option<PyRef<'_, PyChannelParams>>,
    seed: Seed,
) -> PyResult<PyChannelMap> {
    let bs = base_station_point(&base_station)?;
    let params = params.map_or(ChannelParams::DEFAULT, |p| p.inner);
    let Seed(seed) = seed;
    let ws = ws.inner.clone();
    let inner = core(py.detach(|| channel::simulate(&ws, bs, &params, seed)))?;
    Ok(PyChannelMap { inner })
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyChannelParams>()?;
    m.add_class::<PyChannelMap>()?;
    m.add_function(wrap_pyfunction!(simulate_channel, m)?)
}
