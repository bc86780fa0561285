//! Bindings of `commaware_core::planning`: `plan_step`, `objective_values`,
//! `planner_candidates`, `GammaSchedule` (Sec. III, Eq. 12-13, 19-21), `LeafValue` (the beam
//! search's learned leaf value).

use commaware_core::planning::{
    self, GammaSchedule, LEAF_FEATURES, LeafValue, N_LEAF_FEATURES, Objective, PlanContext, PlannerConfig,
};
use commaware_core::tracking::SensingModel;
use numpy::{AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayLike2};
use pyo3::prelude::*;

use crate::convert;
use crate::error::{core, invalid};
use crate::geometry::PyWorkspace;
use crate::prediction::PyChannelPredictor;
use crate::tracking::PySensingModel;

type Vec2<'py> = PyArrayLike1<'py, f64, AllowTypeChange>;

fn vec2(name: &str, a: &Vec2<'_>) -> PyResult<[f64; 2]> {
    let v = convert::vector(name, a, Some(2))?;
    Ok([v[0], v[1]])
}

/// A Python int as a count or step index (negative values are a `ValueError` naming it).
fn count(name: &str, v: i64) -> PyResult<usize> {
    usize::try_from(v).map_err(|_| invalid(name, format!("must be >= 0, got {v}")))
}

/// A validated planner configuration; `None` fields take `PlannerConfig::DEFAULT`.
fn config(u_max: f64, n_headings: Option<i64>, n_radii: Option<i64>, refine: bool) -> PyResult<PlannerConfig> {
    let d = PlannerConfig::DEFAULT;
    core(
        PlannerConfig {
            u_max_m: u_max,
            n_headings: n_headings.map(|v| count("n_headings", v)).transpose()?.unwrap_or(d.n_headings),
            n_radii: n_radii.map(|v| count("n_radii", v)).transpose()?.unwrap_or(d.n_radii),
            refine,
        }
        .validated(),
    )
}

/// Runs `f` on a context built from the Python arguments.
fn with_context<T>(
    workspace: &PyWorkspace,
    predictor: &PyChannelPredictor,
    robot: [f64; 2],
    target: Option<Vec2<'_>>,
    threshold_db: Option<f64>,
    sensing: Option<&PySensingModel>,
    at_cell_centres: bool,
    f: impl FnOnce(&PlanContext<'_>) -> PyResult<T>,
) -> PyResult<T> {
    let target_pred = target.as_ref().map(|t| vec2("target", t)).transpose()?;
    let sensing: SensingModel = sensing.map_or(SensingModel::DEFAULT, |s| s.inner);
    let ctx = PlanContext {
        workspace: &workspace.inner,
        predictor: &predictor.inner,
        robot,
        target_pred,
        sensing: &sensing,
        threshold_db: threshold_db.unwrap_or(planning::DEFAULT_THRESHOLD_DB),
        cells: at_cell_centres.then_some(&workspace.inner),
        target_a: None,
    };
    f(&ctx)
}

/// One greedy planner decision: the control `u` `(2,)` [m], `||u|| <= u_max`, maximising
/// `objective` (`"chnl"`, `"tgt"`, `"tot"`, `"unaware"`, `"chnl_optimal"`) at `robot + u`
/// in the free space, and the objective's normalised value there. `at_cell_centres`: read
/// the belief at the centre of the workspace cell containing each position (where a per-cell
/// truth decides reception), not at the position.
#[pyfunction]
#[pyo3(signature = (
    workspace, predictor, robot, objective, u_max, target = None, threshold_db = None, gamma = None,
    sensing = None, n_headings = None, n_radii = None, refine = true, at_cell_centres = false
))]
fn plan_step<'py>(
    py: Python<'py>,
    workspace: PyRef<'py, PyWorkspace>,
    predictor: PyRef<'py, PyChannelPredictor>,
    robot: Vec2<'py>,
    objective: &str,
    u_max: f64,
    target: Option<Vec2<'py>>,
    threshold_db: Option<f64>,
    gamma: Option<f64>,
    sensing: Option<PyRef<'py, PySensingModel>>,
    n_headings: Option<i64>,
    n_radii: Option<i64>,
    refine: bool,
    at_cell_centres: bool,
) -> PyResult<(Bound<'py, PyArray1<f64>>, f64)> {
    let objective = core(Objective::from_name(objective, gamma))?;
    let cfg = config(u_max, n_headings, n_radii, refine)?;
    let robot = vec2("robot", &robot)?;
    let plan = with_context(
        &workspace,
        &predictor,
        robot,
        target,
        threshold_db,
        sensing.as_deref(),
        at_cell_centres,
        |ctx| core(py.detach(|| planning::plan(ctx, objective, &cfg))),
    )?;
    Ok((convert::to_py1(py, plan.u.to_vec()), plan.value))
}

/// The objective at each row of `points` `(m, 2)` [m], `(m,)` float64: normalised (what
/// `plan_step` maximises) or, with `raw=True`, in the paper's units; `at_cell_centres` as
/// for `plan_step`.
#[pyfunction]
#[pyo3(signature = (
    workspace, predictor, points, objective, target = None, threshold_db = None, gamma = None, sensing = None,
    raw = false, at_cell_centres = false
))]
fn objective_values<'py>(
    py: Python<'py>,
    workspace: PyRef<'py, PyWorkspace>,
    predictor: PyRef<'py, PyChannelPredictor>,
    points: PyArrayLike2<'py, f64, AllowTypeChange>,
    objective: &str,
    target: Option<Vec2<'py>>,
    threshold_db: Option<f64>,
    gamma: Option<f64>,
    sensing: Option<PyRef<'py, PySensingModel>>,
    raw: bool,
    at_cell_centres: bool,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let objective = core(Objective::from_name(objective, gamma))?;
    let pts = convert::points("points", &points)?;
    let (t, s) = (threshold_db, sensing.as_deref());
    let values = with_context(&workspace, &predictor, [f64::NAN; 2], target, t, s, at_cell_centres, |ctx| {
        core(py.detach(|| planning::objective_values(ctx, objective, &pts)))
    })?;
    Ok(convert::to_py1(py, values.iter().map(|v| if raw { v.raw } else { v.normalized }).collect()))
}

/// The planner's candidate controls `(1 + n_headings * n_radii, 2)` [m] in tie-breaking
/// order: stay, then rings of radius `u_max (i + 1) / n_radii`, headings `2 pi j / n_headings`.
#[pyfunction]
#[pyo3(signature = (u_max, n_headings = None, n_radii = None))]
fn planner_candidates(
    py: Python<'_>,
    u_max: f64,
    n_headings: Option<i64>,
    n_radii: Option<i64>,
) -> PyResult<Bound<'_, PyArray2<f64>>> {
    let cfg = config(u_max, n_headings, n_radii, false)?;
    Ok(convert::points_to_py(py, &planning::candidate_controls(&cfg)))
}

/// gamma(t) >= 0 of J_tot = J_tgt + gamma(t) J_chnl (Eq. 21): `kind` is `"constant"`
/// (gamma = g0), `"exponential"` (g0 decay^t, needs `decay` in (0, 1]) or `"step"` (g0 before
/// step `t_switch`, g1 from it on). Call it with the step t.
#[pyclass(name = "GammaSchedule", module = "commaware._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyGammaSchedule {
    pub inner: GammaSchedule,
}

#[pymethods]
impl PyGammaSchedule {
    #[new]
    #[pyo3(signature = (kind, g0, decay = None, g1 = None, t_switch = None))]
    fn new(kind: &str, g0: f64, decay: Option<f64>, g1: Option<f64>, t_switch: Option<i64>) -> PyResult<Self> {
        let t_switch = t_switch.map(|v| count("t_switch", v)).transpose()?;
        Ok(Self { inner: core(GammaSchedule::from_spec(kind, g0, decay, g1, t_switch))? })
    }

    /// gamma(t) at step `t` >= 0.
    fn __call__(&self, t: i64) -> PyResult<f64> {
        Ok(self.inner.gamma(count("t", t)?))
    }

    /// `"constant"`, `"exponential"` or `"step"`.
    #[getter]
    fn kind(&self) -> &'static str {
        self.inner.kind()
    }

    fn __getnewargs__(&self) -> (&'static str, f64, Option<f64>, Option<f64>, Option<usize>) {
        match self.inner {
            GammaSchedule::Constant(g) => ("constant", g, None, None, None),
            GammaSchedule::Exponential { g0, decay } => ("exponential", g0, Some(decay), None, None),
            GammaSchedule::Step { g0, g1, t_switch } => ("step", g0, None, Some(g1), Some(t_switch)),
        }
    }

    fn __repr__(&self) -> String {
        let (kind, g0, decay, g1, t_switch) = self.__getnewargs__();
        match kind {
            "exponential" => format!("GammaSchedule({kind:?}, g0={g0:?}, decay={:?})", decay.unwrap_or_default()),
            "step" => format!(
                "GammaSchedule({kind:?}, g0={g0:?}, g1={:?}, t_switch={})",
                g1.unwrap_or_default(),
                t_switch.unwrap_or_default()
            ),
            _ => format!("GammaSchedule({kind:?}, g0={g0:?})"),
        }
    }
}

/// A learned leaf value V(features) of the beam search (`planning::value`): an MLP with tanh
/// hidden layers and a linear output, `V = out_offset + out_scale * mlp((f - feature_mean) /
/// feature_std)`. `weights[i]` has shape (n_out, n_in) (the first n_in = len(LEAF_FEATURES),
/// the last n_out = 1), `biases[i]` shape (n_out,). Every number must be finite.
#[pyclass(name = "LeafValue", module = "commaware._core", frozen)]
pub struct PyLeafValue {
    pub inner: LeafValue,
}

/// The entries of an array-like as f64, unchecked (the core checks finiteness and names it).
fn raw2(a: &PyArrayLike2<'_, f64, AllowTypeChange>) -> (Vec<f64>, usize, usize) {
    let v = a.as_array();
    (v.iter().copied().collect(), v.nrows(), v.ncols())
}

#[pymethods]
impl PyLeafValue {
    #[new]
    #[pyo3(signature = (weights, biases, feature_mean, feature_std, out_scale = 1.0, out_offset = 0.0))]
    fn new(
        weights: Vec<PyArrayLike2<'_, f64, AllowTypeChange>>,
        biases: Vec<PyArrayLike1<'_, f64, AllowTypeChange>>,
        feature_mean: PyArrayLike1<'_, f64, AllowTypeChange>,
        feature_std: PyArrayLike1<'_, f64, AllowTypeChange>,
        out_scale: f64,
        out_offset: f64,
    ) -> PyResult<Self> {
        if weights.len() != biases.len() {
            return Err(invalid(
                "biases",
                format!("must have one entry per layer ({}), got {}", weights.len(), biases.len()),
            ));
        }
        let layers = weights
            .iter()
            .zip(&biases)
            .map(|(w, b)| {
                let (w, rows, cols) = raw2(w);
                (w, rows, cols, b.as_array().to_vec())
            })
            .collect();
        let inner = core(LeafValue::new(
            layers,
            feature_mean.as_array().to_vec(),
            feature_std.as_array().to_vec(),
            out_scale,
            out_offset,
        ))?;
        Ok(Self { inner })
    }

    /// The constant value `c` (changes no decision).
    #[staticmethod]
    fn constant(c: f64) -> PyResult<Self> {
        Ok(Self { inner: core(LeafValue::constant(c))? })
    }

    /// V of each row of `features`, shape (n, len(LEAF_FEATURES)) -> (n,).
    fn __call__<'py>(
        &self,
        py: Python<'py>,
        features: PyArrayLike2<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (f, rows, cols) = raw2(&features);
        if cols != N_LEAF_FEATURES {
            return Err(invalid("features", format!("must have shape (n, {N_LEAF_FEATURES}), got ({rows}, {cols})")));
        }
        if let Some(i) = f.iter().position(|x| !x.is_finite()) {
            return Err(invalid("features", format!("must be finite, entry {i} is {}", f[i])));
        }
        let out = f
            .chunks_exact(N_LEAF_FEATURES)
            .map(|r| self.inner.eval(r.try_into().expect("rows of N_LEAF_FEATURES")))
            .collect();
        Ok(convert::to_py1(py, out))
    }

    /// The layers' (n_out, n_in).
    #[getter]
    fn shapes(&self) -> Vec<(usize, usize)> {
        self.inner.shapes()
    }

    fn __repr__(&self) -> String {
        format!("LeafValue(shapes={:?})", self.inner.shapes())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyGammaSchedule>()?;
    m.add_class::<PyLeafValue>()?;
    m.add("LEAF_FEATURES", LEAF_FEATURES.to_vec())?;
    m.add_function(wrap_pyfunction!(plan_step, m)?)?;
    m.add_function(wrap_pyfunction!(objective_values, m)?)?;
    m.add_function(wrap_pyfunction!(planner_candidates, m)?)?;
    Ok(())
}
