//! Bindings of `commaware_core::prediction`: `ChannelPredictor` (Eq. 7-11).

use commaware_core::CoreError;
use commaware_core::prediction::{ChannelPredictor, PredictorConfig};
use numpy::{AllowTypeChange, PyArray1, PyArrayLike1, PyArrayLike2, PyReadonlyArrayDyn};
use pyo3::prelude::*;

use crate::convert;
use crate::error::{Named, core, exclusive, invalid, shared};
use crate::geometry::PyWorkspace;

/// Incremental kriging predictor of the SNR [dB] (Eq. 7; variance Eq. 11 if theta is given,
/// Eq. 10 if it is estimated). `None` parameters are estimated at `fit`.
#[pyclass(name = "ChannelPredictor", module = "commaware._core")]
#[derive(Clone)]
pub struct PyChannelPredictor {
    pub(crate) inner: ChannelPredictor,
    /// `(ny, nx)` when the belief grid came from a Workspace.
    grid_shape: Option<(usize, usize)>,
    /// The Workspace's free mask (the default cell selection of the averaged variance).
    grid_free: Option<Vec<bool>>,
}

impl PyChannelPredictor {
    fn mask(&self, mask: Option<PyReadonlyArrayDyn<'_, bool>>) -> Option<Vec<bool>> {
        match mask {
            Some(m) => Some(m.as_array().iter().copied().collect()),
            None => self.grid_free.clone(),
        }
    }

    fn fitted<T>(&self, v: T, estimated: bool) -> PyResult<T> {
        if estimated && !self.inner.is_fitted() {
            return core(Err(CoreError::InvalidState("the predictor has no measurements: call fit".into())));
        }
        Ok(v)
    }
}

#[pymethods]
impl PyChannelPredictor {
    #[new]
    #[pyo3(signature = (base_station, theta = None, alpha = None, beta = None, noise_var = 0.0))]
    fn new(
        base_station: PyArrayLike1<'_, f64, AllowTypeChange>,
        theta: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
        alpha: Option<f64>,
        beta: Option<f64>,
        noise_var: f64,
    ) -> PyResult<Self> {
        let bs = convert::vector("base_station", &base_station, Some(2))?;
        let theta = match theta {
            Some(t) => {
                let t = convert::vector("theta", &t, Some(2))?;
                Some([t[0], t[1]])
            }
            None => None,
        };
        let config = PredictorConfig {
            base_station: [bs[0], bs[1]],
            theta,
            alpha_db2: alpha,
            beta_m: beta,
            noise_var_db2: noise_var,
        };
        Ok(Self { inner: core(ChannelPredictor::new(config))?, grid_shape: None, grid_free: None })
    }

    /// Replaces the measurements: `X` `(k, 2)` positions [m], `y` `(k,)` SNR [dB]; estimates
    /// the parameters that were not given.
    #[allow(non_snake_case)]
    fn fit(
        slf: &Bound<'_, Self>,
        X: PyArrayLike2<'_, f64, AllowTypeChange>,
        y: PyArrayLike1<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        let py = slf.py();
        let pts = convert::points("X", &X)?;
        let y = convert::vector("y", &y, Some(pts.len()))?;
        let mut this = exclusive(slf)?;
        let inner = &mut this.inner;
        core(py.detach(|| inner.fit(&pts, &y)))
    }

    /// One more measurement `y_i` [dB] at `x` `(2,)` [m], incremental (beta held).
    fn add(slf: &Bound<'_, Self>, x: PyArrayLike1<'_, f64, AllowTypeChange>, y_i: f64) -> PyResult<()> {
        let py = slf.py();
        let q = convert::vector("x", &x, Some(2))?;
        let mut this = exclusive(slf)?;
        let inner = &mut this.inner;
        core(py.detach(|| inner.add([q[0], q[1]], y_i)))
    }

    /// Reserves memory for `n` more measurements, so that the next `n` adds do not re-lay out
    /// the belief state (a fit leaves room for about k / 2 more).
    fn reserve(&mut self, n: usize) {
        self.inner.reserve(n);
    }

    /// Re-estimates beta (if not given) and rebuilds the factorisation.
    fn refit(slf: &Bound<'_, Self>) -> PyResult<()> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let inner = &mut this.inner;
        core(py.detach(|| inner.refit()))
    }

    /// theta = [K_dB, n_pl], `(2,)`.
    #[getter]
    fn theta_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let t = self.fitted(self.inner.theta(), self.inner.theta_estimated())?;
        Ok(PyArray1::from_slice(py, &t))
    }

    /// alpha [dB^2].
    #[getter]
    fn alpha_(&self) -> PyResult<f64> {
        self.fitted(self.inner.alpha_db2(), self.inner.config().alpha_db2.is_none())
    }

    /// beta [m].
    #[getter]
    fn beta_(&self) -> PyResult<f64> {
        self.fitted(self.inner.beta_m(), self.inner.config().beta_m.is_none())
    }

    /// Number of measurements k.
    #[getter]
    fn n_measurements(&self) -> usize {
        self.inner.n_measurements()
    }

    /// Measurement-noise variance (nugget) [dB^2].
    #[getter]
    fn noise_var(&self) -> f64 {
        self.inner.noise_var_db2()
    }

    /// Whether theta is estimated (variance Eq. 10) rather than given (Eq. 11).
    #[getter]
    fn theta_estimated(&self) -> bool {
        self.inner.theta_estimated()
    }

    /// `(mean [dB], var [dB^2])`, each `(m,)`, at the points `Q` `(m, 2)`.
    #[allow(non_snake_case)]
    fn predict<'py>(
        slf: &Bound<'py, Self>,
        Q: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
        let py = slf.py();
        let pts = convert::points("Q", &Q)?;
        let this = shared(slf)?;
        let inner = &this.inner;
        let (m, v) = core(py.detach(|| inner.predict_many(&pts)))?;
        Ok((convert::to_py1(py, m), convert::to_py1(py, v)))
    }

    /// P(SNR(q) >= threshold_db) = Q((T - mean) / std) at the points `Q` `(m, 2)`, `(m,)`.
    #[allow(non_snake_case)]
    fn connection_probability<'py>(
        slf: &Bound<'py, Self>,
        Q: PyArrayLike2<'py, f64, AllowTypeChange>,
        threshold_db: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let py = slf.py();
        let pts = convert::points("Q", &Q)?;
        let this = shared(slf)?;
        let inner = &this.inner;
        let p = core(py.detach(|| inner.connection_probabilities(&pts, threshold_db)))?;
        Ok(convert::to_py1(py, p))
    }

    /// Sets the belief grid: a `Workspace` (its cell centres; maps come back `(ny, nx)`, the
    /// averaged variance defaults to its free cells) or an `(M, 2)` array of points.
    fn set_belief_grid(slf: &Bound<'_, Self>, grid: &Bound<'_, PyAny>) -> PyResult<()> {
        let py = slf.py();
        let (pts, shape, free) = if let Ok(ws) = grid.cast::<PyWorkspace>() {
            let ws = &ws.get().inner;
            (ws.grid_points(), Some((ws.ny(), ws.nx())), Some(ws.free_mask()))
        } else {
            let a: PyArrayLike2<'_, f64, AllowTypeChange> =
                grid.extract().map_err(|_| invalid("grid", "must be a Workspace or an (M, 2) array of points"))?;
            (convert::points("grid", &a)?, None, None)
        };
        let mut this = exclusive(slf)?;
        let inner = &mut this.inner;
        core(py.detach(|| inner.set_belief_grid(pts)))?;
        this.grid_shape = shape;
        this.grid_free = free;
        Ok(())
    }

    /// `(mean [dB], var [dB^2])` on the belief grid: `(ny, nx)` for a Workspace grid, else `(M,)`.
    fn belief_maps<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let py = slf.py();
        let this = shared(slf)?;
        let inner = &this.inner;
        let (m, v) = core(py.detach(|| inner.belief_maps()))?;
        Ok(match this.grid_shape {
            Some((ny, nx)) => (convert::to_py2(py, m, ny, nx).into_any(), convert::to_py2(py, v, ny, nx).into_any()),
            None => (convert::to_py1(py, m).into_any(), convert::to_py1(py, v).into_any()),
        })
    }

    /// sigma^2_{k+1,ave} for one more measurement at each of `points` `(m, 2)` (Sec. III-A),
    /// `(m,)`; averaged over `mask` (bool, one entry per cell), default: the Workspace's free
    /// cells, or all cells for a point grid.
    #[pyo3(signature = (points, mask = None))]
    fn averaged_variance_after<'py>(
        slf: &Bound<'py, Self>,
        points: PyArrayLike2<'py, f64, AllowTypeChange>,
        mask: Option<PyReadonlyArrayDyn<'py, bool>>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let py = slf.py();
        let pts = convert::points("points", &points)?;
        let this = shared(slf)?;
        let mask = this.mask(mask);
        let inner = &this.inner;
        let r = core(py.detach(|| inner.averaged_variance_after_many(&pts, mask.as_deref())))?;
        Ok(convert::to_py1(py, r))
    }

    /// sigma^2_{k,ave}: the belief variance averaged over `mask` (default as above) [dB^2].
    #[pyo3(signature = (mask = None))]
    fn averaged_variance(&self, mask: Option<PyReadonlyArrayDyn<'_, bool>>) -> PyResult<f64> {
        let mask = self.mask(mask);
        core(self.inner.try_averaged_variance(mask.as_deref()))
    }

    fn __repr__(&self) -> String {
        let c = self.inner.config();
        format!(
            "ChannelPredictor(base_station={:?}, theta={:?}, alpha={:?}, beta={:?}, noise_var={}, n_measurements={})",
            c.base_station,
            c.theta,
            c.alpha_db2,
            c.beta_m,
            c.noise_var_db2,
            self.inner.n_measurements()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyChannelPredictor>()
}

impl Named for PyChannelPredictor {
    const WHAT: (&'static str, &'static str) = ("predictor", "commaware._core.ChannelPredictor");
}
