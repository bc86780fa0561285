//! Bindings of `commaware_core::geometry`: `Workspace`.

use commaware_core::geometry::Workspace;
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike2};
use pyo3::prelude::*;

use crate::convert;
use crate::error::core;

/// The workspace W: bounds [m], a grid of cells, rectangular obstacles `(x0, y0, x1, y1)`.
#[pyclass(name = "Workspace", module = "commaware._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyWorkspace {
    pub inner: Workspace,
}

#[pymethods]
impl PyWorkspace {
    #[new]
    #[pyo3(signature = (x, y, resolution, obstacles = Vec::new()))]
    fn new(x: (f64, f64), y: (f64, f64), resolution: f64, obstacles: Vec<(f64, f64, f64, f64)>) -> PyResult<Self> {
        let obs: Vec<[f64; 4]> = obstacles.into_iter().map(|o| [o.0, o.1, o.2, o.3]).collect();
        Ok(Self { inner: core(Workspace::new(x, y, resolution, &obs))? })
    }

    /// `(ny, nx)`: the numpy shape of maps on this grid.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.inner.ny(), self.inner.nx())
    }

    /// x bounds [m].
    #[getter]
    fn x(&self) -> (f64, f64) {
        self.inner.x_bounds()
    }

    /// y bounds [m].
    #[getter]
    fn y(&self) -> (f64, f64) {
        self.inner.y_bounds()
    }

    /// Cell side [m] along x.
    #[getter]
    fn resolution(&self) -> f64 {
        self.inner.dx()
    }

    /// Obstacles as `(x0, y0, x1, y1)` tuples.
    #[getter]
    fn obstacles(&self) -> Vec<(f64, f64, f64, f64)> {
        self.inner.obstacles().iter().map(|o| (o.x0, o.y0, o.x1, o.y1)).collect()
    }

    /// Cell centres, `(N, 2)` float64, x varies fastest.
    fn grid_points<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::points_to_py(py, &self.inner.grid_points())
    }

    /// Whether each cell centre is free, `(ny, nx)` bool.
    fn free_mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        use numpy::IntoPyArray;
        numpy::ndarray::Array2::from_shape_vec((self.inner.ny(), self.inner.nx()), self.inner.free_mask())
            .expect("free_mask has ny * nx cells")
            .into_pyarray(py)
    }

    /// Whether each point of `points` `(k, 2)` lies in the free space W_f, `(k,)` bool.
    fn is_free<'py>(
        &self,
        py: Python<'py>,
        points: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let pts = convert::points("points", &points)?;
        Ok(PyArray1::from_vec(py, pts.iter().map(|p| self.inner.is_free(*p)).collect()))
    }

    fn __repr__(&self) -> String {
        format!(
            "Workspace(x={:?}, y={:?}, resolution={}, obstacles={:?})",
            self.inner.x_bounds(),
            self.inner.y_bounds(),
            self.inner.dx(),
            self.obstacles()
        )
    }

    fn __getnewargs__(&self) -> ((f64, f64), (f64, f64), f64, Vec<(f64, f64, f64, f64)>) {
        (self.inner.x_bounds(), self.inner.y_bounds(), self.inner.dx(), self.obstacles())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyWorkspace>()
}
