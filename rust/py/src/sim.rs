//! Bindings of `commaware_core::sim`: `Scenario`, `Sim`, `BatchSim` (conversion only).

use commaware_core::planning::{HorizonConfig, N_LEAF_FEATURES};
use commaware_core::sim::{
    Action, ActionType, BASE_PRESET, BatchSim, Info, LawnmowerPolicy, N_MAPS, Observation, PRESETS, RenderState,
    Scenario, Sim, TARGET_LEN, Task, Value,
};
use numpy::{
    PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::convert;
use crate::error::{Named, core, exclusive, invalid, shared};
use crate::planning::PyLeafValue;

/// Converts one keyword value to a [`Value`]; `key` names it in errors.
pub(crate) fn to_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if v.is_none() {
        return Ok(Value::None);
    }
    if v.is_instance_of::<PyBool>() || v.get_type().name()? == "bool" {
        return Ok(Value::Bool(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(Value::Str(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return v.extract::<i64>().map(Value::Int).map_err(|_| invalid(key, "integer out of range"));
    }
    if let Ok(a) = v.cast::<PyUntypedArray>() {
        let kind = a.dtype().kind();
        if a.ndim() == 0 {
            return match kind {
                b'b' => Ok(Value::Bool(v.extract()?)),
                b'i' | b'u' => v.extract::<i64>().map(Value::Int).map_err(|_| invalid(key, "integer out of range")),
                b'f' => Ok(Value::Float(v.extract()?)),
                _ => Err(invalid(key, format!("unsupported dtype {}", a.dtype()))),
            };
        }
        if !matches!(kind, b'i' | b'u' | b'f') {
            return Err(invalid(key, format!("must be a numeric array, got dtype {}", a.dtype())));
        }
        let f = a.call_method1("astype", ("float64",))?;
        let f = f.cast::<PyArrayDyn<f64>>()?.readonly();
        let view = f.as_array();
        return Ok(Value::Array { shape: view.shape().to_vec(), data: view.iter().copied().collect() });
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        return v.try_iter()?.map(|item| to_value(key, &item?)).collect::<PyResult<Vec<_>>>().map(Value::List);
    }
    // numpy scalars (float32, int64, bool_) and other numbers
    let name = v.get_type().name()?.to_string();
    if name.starts_with("float") {
        return Ok(Value::Float(v.extract()?));
    }
    if name.starts_with("int") || name.starts_with("uint") {
        return v.extract::<i64>().map(Value::Int).map_err(|_| invalid(key, "integer out of range"));
    }
    Err(invalid(key, format!("unsupported value of type {name}")))
}

pub(crate) fn from_value<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::None => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Int(i) => i.into_pyobject(py)?.into_any(),
        Value::Float(x) => x.into_pyobject(py)?.into_any(),
        Value::Str(s) => s.into_pyobject(py)?.into_any(),
        Value::List(items) => {
            let items = items.iter().map(|x| from_value(py, x)).collect::<PyResult<Vec<_>>>()?;
            PyTuple::new(py, items)?.into_any()
        }
        Value::Array { shape, data } => {
            let a = numpy::ndarray::ArrayD::from_shape_vec(shape.clone(), data.clone())
                .map_err(|e| invalid("array", e.to_string()))?;
            numpy::IntoPyArray::into_pyarray(a, py).into_any()
        }
    })
}

/// Builds a validated scenario from a preset and keyword overrides.
pub fn scenario_from(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Scenario> {
    let mut pairs = Vec::new();
    if let Some(kw) = overrides {
        for (k, v) in kw.iter() {
            let key: String = k.extract()?;
            let value = to_value(&key, &v)?;
            pairs.push((key, value));
        }
    }
    core(Scenario::preset(preset).and_then(|s| s.with_overrides(pairs)))
}

/// A validated scenario: `Scenario(preset="paper_learning", **overrides)`.
#[pyclass(name = "Scenario", module = "commaware._core", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyScenario {
    pub inner: Scenario,
}

#[pymethods]
impl PyScenario {
    #[new]
    #[pyo3(signature = (preset = "paper_learning", **overrides))]
    fn new(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self { inner: scenario_from(preset, overrides)? })
    }

    /// Names of the presets.
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        PRESETS.to_vec()
    }

    /// The preset an environment of `task` uses when none is named.
    #[staticmethod]
    fn default_preset(task: &str) -> PyResult<&'static str> {
        Ok(core(Task::from_name(task))?.default_preset())
    }

    /// Every override key.
    #[staticmethod]
    fn keys() -> Vec<&'static str> {
        Scenario::KEYS.to_vec()
    }

    /// Every field as a dict of plain Python values (tuples, floats, ints, str, None, arrays);
    /// `Scenario(**s.to_dict())` rebuilds `s`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, v) in self.inner.to_values() {
            d.set_item(k, from_value(py, &v)?)?;
        }
        Ok(d)
    }

    /// Number of discrete actions, 1 + n_headings * n_speeds (0 = stay).
    #[getter]
    fn n_discrete_actions(&self) -> usize {
        self.inner.n_discrete_actions()
    }

    fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<((&'static str,), Bound<'py, PyDict>)> {
        Ok(((BASE_PRESET,), self.to_dict(py)?))
    }

    fn __repr__(&self) -> String {
        format!("Scenario(task={:?}, ...)", self.inner.task.name())
    }
}

// ---- Sim and BatchSim ----

/// `numpy.asarray(obj)` with its dtype kind (b'f', b'i', ...).
fn as_array<'py>(name: &str, obj: &Bound<'py, PyAny>) -> PyResult<(Bound<'py, PyUntypedArray>, u8)> {
    let np = obj.py().import("numpy")?;
    let a = np.call_method1("asarray", (obj,)).map_err(|_| invalid(name, "must be array-like"))?;
    let a = a.cast_into::<PyUntypedArray>().map_err(|_| invalid(name, "must be array-like"))?;
    let kind = a.dtype().kind();
    Ok((a, kind))
}

fn float64_data(a: &Bound<'_, PyUntypedArray>) -> PyResult<Vec<f64>> {
    let f = a.call_method1("astype", ("float64",))?;
    let f = f.cast::<PyArrayDyn<f64>>()?.readonly();
    Ok(f.as_array().iter().copied().collect())
}

fn int64_data(a: &Bound<'_, PyUntypedArray>) -> PyResult<Vec<i64>> {
    let f = a.call_method1("astype", ("int64",))?;
    let f = f.cast::<PyArrayDyn<i64>>()?.readonly();
    Ok(f.as_array().iter().copied().collect())
}

/// Converts the actions of `n` envs (`None`: one unbatched action) for `action_type`.
pub(crate) fn actions(name: &str, obj: &Bound<'_, PyAny>, discrete: bool, n: Option<usize>) -> PyResult<Vec<Action>> {
    let (a, kind) = as_array(name, obj)?;
    let shape = a.shape().to_vec();
    if discrete {
        let ok_shape = match n {
            None => shape.is_empty() || shape == [1],
            Some(n) => shape == [n],
        };
        if !matches!(kind, b'i' | b'u') {
            return Err(invalid(
                name,
                format!("must be an integer (action_type=\"discrete\"), got dtype {}", a.dtype()),
            ));
        }
        if !ok_shape {
            let want = n.map_or("()".to_owned(), |n| format!("({n},)"));
            return Err(invalid(name, format!("must have shape {want}, got {shape:?}")));
        }
        return Ok(int64_data(&a)?.into_iter().map(Action::Discrete).collect());
    }
    let want: Vec<usize> = n.map_or(vec![2], |n| vec![n, 2]);
    if !matches!(kind, b'f' | b'i' | b'u') {
        return Err(invalid(name, format!("must be a real (float) array, got dtype {}", a.dtype())));
    }
    if shape != want {
        return Err(invalid(name, format!("must have shape {want:?}, got {shape:?}")));
    }
    let v = float64_data(&a)?;
    Ok(v.chunks_exact(2).map(|c| Action::Continuous([c[0], c[1]])).collect())
}

pub(crate) fn obs_dict<'py>(py: Python<'py>, obs: &[&Observation], shapes: &ObsShapes) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let batch = obs.len();
    let lead: Vec<usize> = if shapes.batched { vec![batch] } else { Vec::new() };
    let with = |s: &[usize]| lead.iter().chain(s).copied().collect::<Vec<usize>>();
    let maps: Vec<f32> = obs.iter().flat_map(|o| o.maps.iter().copied()).collect();
    d.set_item("maps", f32_array(py, with(&shapes.maps), maps)?)?;
    let robot: Vec<f32> = obs.iter().flat_map(|o| o.robot).collect();
    d.set_item("robot", f32_array(py, with(&[2]), robot)?)?;
    if shapes.target {
        let target: Vec<f32> = obs.iter().flat_map(|o| o.target.unwrap_or_default()).collect();
        d.set_item("target", f32_array(py, with(&[TARGET_LEN]), target)?)?;
    }
    let time: Vec<f32> = obs.iter().flat_map(|o| o.time).collect();
    d.set_item("time", f32_array(py, with(&[1]), time)?)?;
    if shapes.gamma {
        let gamma: Vec<f32> = obs.iter().flat_map(|o| o.gamma.unwrap_or_default()).collect();
        d.set_item("gamma", f32_array(py, with(&[1]), gamma)?)?;
    }
    Ok(d)
}

pub(crate) fn f32_array(py: Python<'_>, shape: Vec<usize>, data: Vec<f32>) -> PyResult<Bound<'_, PyAny>> {
    let a = numpy::ndarray::ArrayD::from_shape_vec(shape, data).map_err(|e| invalid("observation", e.to_string()))?;
    Ok(numpy::IntoPyArray::into_pyarray(a, py).into_any())
}

/// The info of one step as a dict of Python scalars.
pub(crate) fn info_dict<'py>(py: Python<'py>, i: &Info) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("received", i.received)?;
    d.set_item("trace_p", i.trace_p)?;
    d.set_item("expected_innovation", i.expected_innovation)?;
    d.set_item("realized_innovation", i.realized_innovation)?;
    d.set_item("p_connect", i.p_connect)?;
    d.set_item("anmse", i.anmse)?;
    d.set_item("anmse_realized", i.anmse_realized)?;
    d.set_item("prediction_mse", i.prediction_mse)?;
    d.set_item("n_measurements", i.n_measurements)?;
    d.set_item("moved", i.moved)?;
    Ok(d)
}

/// The infos of a batch as a dict of (n,) arrays.
pub(crate) fn info_arrays<'py>(py: Python<'py>, infos: &[&Info]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let f = |g: fn(&Info) -> f64| PyArray1::from_vec(py, infos.iter().map(|i| g(i)).collect());
    let b = |g: fn(&Info) -> bool| PyArray1::from_vec(py, infos.iter().map(|i| g(i)).collect());
    d.set_item("received", b(|i| i.received))?;
    d.set_item("trace_p", f(|i| i.trace_p))?;
    d.set_item("expected_innovation", f(|i| i.expected_innovation))?;
    d.set_item("realized_innovation", f(|i| i.realized_innovation))?;
    d.set_item("p_connect", f(|i| i.p_connect))?;
    d.set_item("anmse", f(|i| i.anmse))?;
    d.set_item("anmse_realized", f(|i| i.anmse_realized))?;
    d.set_item("prediction_mse", f(|i| i.prediction_mse))?;
    d.set_item("n_measurements", PyArray1::from_vec(py, infos.iter().map(|i| i.n_measurements as i64).collect()))?;
    d.set_item("moved", b(|i| i.moved))?;
    Ok(d)
}

pub(crate) struct ObsShapes {
    maps: Vec<usize>,
    target: bool,
    gamma: bool,
    batched: bool,
}

pub(crate) fn shapes(s: &Scenario, batched: bool) -> ObsShapes {
    ObsShapes {
        maps: vec![N_MAPS, s.map_shape.0, s.map_shape.1],
        target: s.task.has_target(),
        gamma: s.task == Task::CommAware,
        batched,
    }
}

/// The receding-horizon settings of `planner_action`; `None` takes `HorizonConfig::GREEDY`'s
/// (horizon 1: the greedy planner).
pub(crate) fn horizon_config(horizon: Option<i64>, beam_width: Option<i64>) -> PyResult<HorizonConfig> {
    let d = HorizonConfig::GREEDY;
    let n = |name: &str, v: Option<i64>, default: usize| {
        v.map_or(Ok(default), |v| usize::try_from(v).map_err(|_| invalid(name, format!("must be >= 1, got {v}"))))
    };
    core(
        HorizonConfig {
            horizon: n("horizon", horizon, d.horizon)?,
            beam_width: n("beam_width", beam_width, d.beam_width)?,
        }
        .validated(),
    )
}

/// The settings of `planner_leaves`; `None` takes `HorizonConfig::DEFAULT`'s.
pub(crate) fn nonmyopic_config(horizon: Option<i64>, beam_width: Option<i64>) -> PyResult<HorizonConfig> {
    let d = HorizonConfig::DEFAULT;
    horizon_config(Some(horizon.unwrap_or(d.horizon as i64)), Some(beam_width.unwrap_or(d.beam_width as i64)))
}

/// `planner_action` of one sim (GIL released); with a leaf `value`, the search that adds it.
#[allow(clippy::too_many_arguments)]
fn plan_action<'py>(
    py: Python<'py>,
    sim: &Sim,
    objective: &str,
    gamma: Option<f64>,
    horizon: Option<i64>,
    beam_width: Option<i64>,
    value: Option<&PyLeafValue>,
) -> PyResult<Bound<'py, PyAny>> {
    let hz = horizon_config(horizon, beam_width)?;
    let value = value.map(|v| &v.inner);
    action_to_py(py, core(py.detach(|| sim.planner_action_valued(objective, gamma, &hz, value)))?)
}

/// `planner_leaves` of one sim (GIL released): a dict of the action, the final paths' first
/// actions, features, summed objectives and scores (beam order), and the chosen index.
fn leaves_dict<'py>(
    py: Python<'py>,
    sim: &Sim,
    objective: &str,
    gamma: Option<f64>,
    hz: &HorizonConfig,
    value: Option<&PyLeafValue>,
) -> PyResult<Bound<'py, PyDict>> {
    let (action, leaves, chosen) =
        core(py.detach(|| sim.planner_leaves(objective, gamma, hz, value.map(|v| &v.inner))))?;
    let n = leaves.len();
    let d = PyDict::new(py);
    d.set_item("action", action_to_py(py, action)?)?;
    let actions: Vec<Action> = leaves.iter().map(|(_, a)| *a).collect();
    d.set_item("actions", actions_to_py(py, &actions, matches!(action, Action::Discrete(_)))?)?;
    let features = leaves.iter().flat_map(|(l, _)| l.features).collect();
    d.set_item("features", convert::to_py2(py, features, n, N_LEAF_FEATURES))?;
    d.set_item("values", convert::to_py1(py, leaves.iter().map(|(l, _)| l.value).collect()))?;
    d.set_item("scores", convert::to_py1(py, leaves.iter().map(|(l, _)| l.score).collect()))?;
    d.set_item("chosen", chosen)?;
    Ok(d)
}

/// Sub-env indices: a 1-d array-like of non-negative integers.
fn indices(name: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<usize>> {
    let (a, kind) = as_array(name, obj)?;
    if !matches!(kind, b'i' | b'u') || a.ndim() != 1 {
        return Err(invalid(
            name,
            format!("must be a 1-d array of integers, got shape {:?} dtype {}", a.shape(), a.dtype()),
        ));
    }
    int64_data(&a)?
        .into_iter()
        .enumerate()
        .map(|(j, i)| {
            usize::try_from(i).map_err(|_| invalid(&format!("{name}[{j}]"), format!("must be >= 0, got {i}")))
        })
        .collect()
}

/// Actions of one action type as an array: float32 (m, 2) or int64 (m,).
pub(crate) fn actions_to_py<'py>(py: Python<'py>, actions: &[Action], discrete: bool) -> PyResult<Bound<'py, PyAny>> {
    if discrete {
        let v: Vec<i64> = actions.iter().map(|a| if let Action::Discrete(i) = a { *i } else { -1 }).collect();
        return Ok(PyArray1::from_vec(py, v).into_any());
    }
    let v: Vec<f32> = actions
        .iter()
        .flat_map(|a| if let Action::Continuous(u) = a { [u[0] as f32, u[1] as f32] } else { [f32::NAN; 2] })
        .collect();
    Ok(PyArray1::from_vec(py, v).reshape([actions.len(), 2])?.into_any())
}

fn bounds_dict<'py>(py: Python<'py>, sim: &Sim) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for b in sim.observation_bounds() {
        d.set_item(b.name, (f32_array(py, b.shape.clone(), b.low)?, f32_array(py, b.shape, b.high)?))?;
    }
    Ok(d)
}

fn action_to_py(py: Python<'_>, a: Action) -> PyResult<Bound<'_, PyAny>> {
    Ok(match a {
        Action::Continuous(u) => PyArray1::from_vec(py, vec![u[0] as f32, u[1] as f32]).into_any(),
        Action::Discrete(i) => i.into_pyobject(py)?.into_any(),
    })
}

fn render_dict<'py>(py: Python<'py>, sim: &Sim) -> PyResult<Bound<'py, PyDict>> {
    render_state_dict(py, core(sim.render_state())?, sim.scenario())
}

/// The dict of `render_state()` (`Sim`'s, `Team`'s).
pub(crate) fn render_state_dict<'py>(py: Python<'py>, r: RenderState, s: &Scenario) -> PyResult<Bound<'py, PyDict>> {
    let ws = &r.truth_workspace;
    let (h, w) = r.map_shape;
    let d = PyDict::new(py);
    d.set_item("task", s.task.name())?;
    d.set_item("has_target", s.task.has_target())?;
    d.set_item("x", ws.x_bounds())?;
    d.set_item("y", ws.y_bounds())?;
    d.set_item("obstacles", s.obstacles.iter().map(|o| (o[0], o[1], o[2], o[3])).collect::<Vec<_>>())?;
    d.set_item("base_station", (s.base_station[0], s.base_station[1]))?;
    d.set_item("threshold_db", s.threshold_db)?;
    d.set_item("truth_snr_db", convert::to_py2(py, r.truth_snr_db, ws.ny(), ws.nx()))?;
    d.set_item("mean_db", convert::to_py2(py, r.mean_db, h, w))?;
    d.set_item("std_db", convert::to_py2(py, r.std_db, h, w))?;
    d.set_item("p_connect", convert::to_py2(py, r.p_connect, h, w))?;
    d.set_item("trajectory", convert::points_to_py(py, &r.trajectory))?;
    d.set_item("measurements", convert::points_to_py(py, &r.measurements))?;
    d.set_item("target", convert::to_py1(py, r.target.to_vec()))?;
    d.set_item("target_estimate", convert::to_py1(py, r.target_estimate.to_vec()))?;
    let p = r.target_cov;
    d.set_item("target_cov", convert::to_py2(py, vec![p[0][0], p[0][1], p[1][0], p[1][1]], 2, 2))?;
    d.set_item("t", r.t)?;
    d.set_item("predictor_theta", (r.predictor_theta[0], r.predictor_theta[1]))?;
    d.set_item("predictor_alpha", r.predictor_alpha_db2)?;
    d.set_item("predictor_beta", r.predictor_beta_m)?;
    d.set_item("predictor_noise_var", r.predictor_noise_var_db2)?;
    Ok(d)
}

pub(crate) fn seeds(name: &str, obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<u64>> {
    let (a, kind) = as_array(name, obj)?;
    if !matches!(kind, b'i' | b'u') || a.shape() != [n] {
        return Err(invalid(
            name,
            format!("must be {n} non-negative integers, got shape {:?} dtype {}", a.shape(), a.dtype()),
        ));
    }
    let f = a.call_method1("astype", ("uint64",))?;
    let f = f.cast::<PyArrayDyn<u64>>()?.readonly();
    Ok(f.as_array().iter().copied().collect())
}

/// One environment (the transition of ARCHITECTURE.md sec. 3) over a `Scenario`.
#[pyclass(name = "Sim", module = "commaware._core")]
pub struct PySim {
    inner: Sim,
}

type PyStepOut<'py> = (Bound<'py, PyDict>, f64, bool, bool, Bound<'py, PyDict>);

#[pymethods]
impl PySim {
    #[new]
    fn new(scenario: &PyScenario) -> PyResult<Self> {
        Ok(Self { inner: core(Sim::new(scenario.inner.clone()))? })
    }

    /// The scenario.
    #[getter]
    fn scenario(slf: &Bound<'_, Self>) -> PyResult<PyScenario> {
        Ok(PyScenario { inner: shared(slf)?.inner.scenario().clone() })
    }

    /// Steps since the last reset.
    #[getter]
    fn t(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.t())
    }

    /// Starts an episode from `seed` (u64); returns `(obs, info)`.
    fn reset<'py>(slf: &Bound<'py, Self>, seed: u64) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let sim = &mut this.inner;
        let (obs, info) = core(py.detach(|| sim.reset(seed)))?;
        Ok((obs_dict(py, &[&obs], &shapes(this.inner.scenario(), false))?, info_dict(py, &info)?))
    }

    /// One step; `action` a float array of shape (2,) or an integer (discrete). Returns
    /// `(obs, reward, terminated, truncated, info)`.
    fn step<'py>(slf: &Bound<'py, Self>, action: &Bound<'py, PyAny>) -> PyResult<PyStepOut<'py>> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let discrete = this.inner.scenario().action_type == ActionType::Discrete;
        let a = actions("action", action, discrete, None)?[0];
        let sim = &mut this.inner;
        let st = core(py.detach(|| sim.step(a)))?;
        let obs = obs_dict(py, &[&st.obs], &shapes(this.inner.scenario(), false))?;
        Ok((obs, st.reward, st.terminated, st.truncated, info_dict(py, &st.info)?))
    }

    /// `{key: (low, high)}` float32 bounds of each observation entry.
    fn observation_bounds<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        bounds_dict(slf.py(), &shared(slf)?.inner)
    }

    /// The planner's action (from the robot's belief only), in the action space: greedy, or
    /// receding-horizon with `horizon > 1`; `None` takes `GREEDY_HORIZON` / `NONMYOPIC_BEAM_WIDTH`.
    /// `value`: a `LeafValue` added to the final paths' objectives (horizon >= 2).
    #[pyo3(signature = (objective, gamma = None, horizon = None, beam_width = None, value = None))]
    fn planner_action<'py>(
        slf: &Bound<'py, Self>,
        objective: &str,
        gamma: Option<f64>,
        horizon: Option<i64>,
        beam_width: Option<i64>,
        value: Option<PyRef<'py, PyLeafValue>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        plan_action(slf.py(), &shared(slf)?.inner, objective, gamma, horizon, beam_width, value.as_deref())
    }

    /// The receding-horizon planner's final paths (horizon >= 2, default `NONMYOPIC_HORIZON` /
    /// `NONMYOPIC_BEAM_WIDTH`), in beam order: a dict with `action` (the planner's, with
    /// `value` that of the best objective + V), `actions` (each path's first control),
    /// `features` (B, len(LEAF_FEATURES)), `values` (summed objectives), `scores` (objective +
    /// V, or the objective) and `chosen` (the index of `action`'s path).
    #[pyo3(signature = (objective, gamma = None, horizon = None, beam_width = None, value = None))]
    fn planner_leaves<'py>(
        slf: &Bound<'py, Self>,
        objective: &str,
        gamma: Option<f64>,
        horizon: Option<i64>,
        beam_width: Option<i64>,
        value: Option<PyRef<'py, PyLeafValue>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let hz = nonmyopic_config(horizon, beam_width)?;
        leaves_dict(slf.py(), &shared(slf)?.inner, objective, gamma, &hz, value.as_deref())
    }

    /// Everything the renderer draws, as a dict of arrays (the truth included).
    fn render_state<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        render_dict(slf.py(), &shared(slf)?.inner)
    }

    /// The clairvoyant reference's action: the beam search of `planner_action` (horizon, beam
    /// width default `NONMYOPIC_HORIZON` / `NONMYOPIC_BEAM_WIDTH`) with P(connected) (`channel`)
    /// and the target's path (`target`) from the truth (`clairvoyance`). An analysis tool, not a
    /// policy: it reads the truth. It leaves the episode unchanged.
    #[pyo3(signature = (objective, gamma = None, horizon = None, beam_width = None, channel = true, target = true))]
    #[allow(clippy::too_many_arguments)]
    fn clairvoyant_action<'py>(
        slf: &Bound<'py, Self>,
        objective: &str,
        gamma: Option<f64>,
        horizon: Option<i64>,
        beam_width: Option<i64>,
        channel: bool,
        target: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let hz = nonmyopic_config(horizon, beam_width)?;
        let sim = &shared(slf)?.inner;
        action_to_py(py, core(py.detach(|| sim.clairvoyant_action(objective, gamma, &hz, channel, target)))?)
    }

    /// The truth the clairvoyant reference plans with (the truth: for analysis, never for a
    /// policy): `connected`, bool (ny, nx) on the truth grid, whether the true SNR >= T (a packet
    /// from that cell is received), and `targets` (horizon, 2), x(t+1..t+horizon) [m], the
    /// target's path of the next steps (drawn from a copy of the episode's generator).
    fn clairvoyance<'py>(slf: &Bound<'py, Self>, horizon: i64) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let hz = nonmyopic_config(Some(horizon), None)?;
        let this = shared(slf)?;
        let (connected, targets) = core(this.inner.clairvoyance(hz.horizon))?;
        let ws = this.inner.workspace();
        let d = PyDict::new(py);
        let connected =
            numpy::ndarray::Array2::from_shape_vec((ws.ny(), ws.nx()), connected).expect("one entry per truth cell");
        d.set_item("connected", numpy::IntoPyArray::into_pyarray(connected, py))?;
        d.set_item("targets", convert::points_to_py(py, &targets))?;
        Ok(d)
    }

    /// The true target position x(t) [m], shape (2,) (the truth: for records, never for a policy).
    fn target<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let p = core(shared(slf)?.inner.target())?;
        Ok(convert::to_py1(slf.py(), p.to_vec()))
    }

    /// The robot's positions q(0..t) [m], shape (t + 1, 2).
    fn trajectory<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let this = shared(slf)?;
        Ok(convert::points_to_py(slf.py(), core(this.inner.trajectory())?))
    }
}

impl Named for PySim {
    const WHAT: (&'static str, &'static str) = ("environment", "commaware._core.Sim");
}

impl Named for PyBatchSim {
    const WHAT: (&'static str, &'static str) = ("vector environment", "commaware._core.BatchSim");
}

/// `num_envs` environments of one scenario stepped in parallel (rayon, GIL released).
#[pyclass(name = "BatchSim", module = "commaware._core")]
pub struct PyBatchSim {
    inner: BatchSim,
    scenario: Scenario,
}

type PyBatchOut<'py> = (
    Bound<'py, PyDict>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
    Vec<(usize, Bound<'py, PyDict>, Bound<'py, PyDict>)>,
);

#[pymethods]
impl PyBatchSim {
    #[new]
    #[pyo3(signature = (scenario, num_envs, num_threads = None))]
    fn new(scenario: &PyScenario, num_envs: usize, num_threads: Option<usize>) -> PyResult<Self> {
        core(scenario.inner.check_batch_memory(num_envs))?;
        Ok(Self {
            inner: core(BatchSim::new(scenario.inner.clone(), num_envs, num_threads))?,
            scenario: scenario.inner.clone(),
        })
    }

    /// Number of sub-environments.
    #[getter]
    fn num_envs(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.num_envs())
    }

    /// Threads that step the batch (the calling one included).
    #[getter]
    fn num_threads(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.num_threads())
    }

    /// Resets sub-env i with `seeds[i]`; returns batched `(obs, infos)`.
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        seeds: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let s = self::seeds("seeds", seeds, this.inner.num_envs())?;
        let batch = &mut this.inner;
        let out = core(py.detach(|| batch.reset(&s)))?;
        let obs: Vec<&Observation> = out.iter().map(|o| &o.0).collect();
        let infos: Vec<&Info> = out.iter().map(|o| &o.1).collect();
        Ok((obs_dict(py, &obs, &shapes(&this.scenario, true))?, info_arrays(py, &infos)?))
    }

    /// Steps every sub-env; those reaching `max_episode_steps` reset with `next_seeds[i]`.
    /// Returns `(obs, rewards, terminated, truncated, infos, finals)`, `finals` a list of
    /// `(i, last_obs, last_info)` of the episodes that ended.
    fn step<'py>(
        slf: &Bound<'py, Self>,
        actions: &Bound<'py, PyAny>,
        next_seeds: &Bound<'py, PyAny>,
    ) -> PyResult<PyBatchOut<'py>> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let n = this.inner.num_envs();
        let discrete = this.scenario.action_type == ActionType::Discrete;
        let a = self::actions("actions", actions, discrete, Some(n))?;
        let s = self::seeds("next_seeds", next_seeds, n)?;
        let this = &mut *this;
        let batch = &mut this.inner;
        let out = core(py.detach(|| batch.step(&a, &s)))?;
        let obs: Vec<&Observation> = out.iter().map(|o| &o.step.obs).collect();
        let infos: Vec<&Info> = out.iter().map(|o| &o.step.info).collect();
        let rewards = PyArray1::from_vec(py, out.iter().map(|o| o.step.reward).collect());
        let term = PyArray1::from_vec(py, out.iter().map(|o| o.step.terminated).collect());
        let trunc = PyArray1::from_vec(py, out.iter().map(|o| o.step.truncated).collect());
        let single = shapes(&this.scenario, false);
        let finals = out
            .iter()
            .enumerate()
            .filter_map(|(i, o)| o.last.as_ref().map(|l| (i, l)))
            .map(|(i, (o, inf))| Ok((i, obs_dict(py, &[o], &single)?, info_dict(py, inf)?)))
            .collect::<PyResult<Vec<_>>>()?;
        Ok((obs_dict(py, &obs, &shapes(&this.scenario, true))?, rewards, term, trunc, info_arrays(py, &infos)?, finals))
    }

    /// `{key: (low, high)}` of one sub-env's observation.
    fn observation_bounds<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        bounds_dict(slf.py(), core(shared(slf)?.inner.sim(0))?)
    }

    /// The planner's action of sub-env `index` (as `Sim.planner_action`).
    #[pyo3(signature = (index, objective, gamma = None, horizon = None, beam_width = None, value = None))]
    #[allow(clippy::too_many_arguments)]
    fn planner_action<'py>(
        slf: &Bound<'py, Self>,
        index: usize,
        objective: &str,
        gamma: Option<f64>,
        horizon: Option<i64>,
        beam_width: Option<i64>,
        value: Option<PyRef<'py, PyLeafValue>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let this = shared(slf)?;
        plan_action(slf.py(), core(this.inner.sim(index))?, objective, gamma, horizon, beam_width, value.as_deref())
    }

    /// The planner's action of every sub-env (or of `indices`, in that order), on the batch's
    /// threads with the GIL released: float32 (m, 2), or int64 (m,) for a discrete action space.
    /// Row j equals `planner_action(indices[j], ...)`.
    /// `value`: a `LeafValue` added to the final paths' objectives (as `Sim.planner_action`).
    #[pyo3(signature = (objective, gamma = None, horizon = None, beam_width = None, indices = None, value = None))]
    #[allow(clippy::too_many_arguments)]
    fn planner_actions<'py>(
        slf: &Bound<'py, Self>,
        objective: &str,
        gamma: Option<f64>,
        horizon: Option<i64>,
        beam_width: Option<i64>,
        indices: Option<&Bound<'py, PyAny>>,
        value: Option<PyRef<'py, PyLeafValue>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let hz = horizon_config(horizon, beam_width)?;
        let idx = indices.map(|i| self::indices("indices", i)).transpose()?;
        let mut this = exclusive(slf)?;
        let discrete = this.scenario.action_type == ActionType::Discrete;
        let batch = &mut this.inner;
        let value = value.as_deref().map(|v| &v.inner);
        let out = core(py.detach(|| batch.planner_actions(objective, gamma, &hz, value, idx.as_deref())))?;
        actions_to_py(py, &out, discrete)
    }

    /// The planner's action of every sub-env (or of `indices`) and the features of its chosen
    /// final path (as `Sim.planner_leaves`' `action` and `features[chosen]`), on the batch's
    /// threads: a dict with `actions` and `features` (m, len(LEAF_FEATURES)).
    #[pyo3(signature = (objective, gamma = None, horizon = None, beam_width = None, indices = None, value = None))]
    #[allow(clippy::too_many_arguments)]
    fn planner_leaves<'py>(
        slf: &Bound<'py, Self>,
        objective: &str,
        gamma: Option<f64>,
        horizon: Option<i64>,
        beam_width: Option<i64>,
        indices: Option<&Bound<'py, PyAny>>,
        value: Option<PyRef<'py, PyLeafValue>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let hz = nonmyopic_config(horizon, beam_width)?;
        let idx = indices.map(|i| self::indices("indices", i)).transpose()?;
        let mut this = exclusive(slf)?;
        let discrete = this.scenario.action_type == ActionType::Discrete;
        let batch = &mut this.inner;
        let v = value.as_deref().map(|v| &v.inner);
        let out = core(py.detach(|| batch.planner_leaves(objective, gamma, &hz, v, idx.as_deref())))?;
        let m = out.len();
        let d = PyDict::new(py);
        let actions: Vec<Action> = out.iter().map(|(a, _)| *a).collect();
        d.set_item("actions", actions_to_py(py, &actions, discrete)?)?;
        d.set_item("features", convert::to_py2(py, out.iter().flat_map(|(_, f)| *f).collect(), m, N_LEAF_FEATURES))?;
        Ok(d)
    }

    /// The render state of sub-env `index`.
    fn render_state<'py>(slf: &Bound<'py, Self>, index: usize) -> PyResult<Bound<'py, PyDict>> {
        render_dict(slf.py(), core(shared(slf)?.inner.sim(index))?)
    }
}

/// The lawnmower planner of `num_envs` robots of one scenario (`planning::lawnmower`), driven by
/// their observations: a boustrophedon sweep sized to the episode, planned at each episode start.
#[pyclass(name = "Lawnmower", module = "commaware._core")]
pub struct PyLawnmower {
    inner: LawnmowerPolicy,
    discrete: bool,
}

#[pymethods]
impl PyLawnmower {
    #[new]
    #[pyo3(signature = (scenario, num_envs = 1))]
    fn new(scenario: &PyScenario, num_envs: usize) -> PyResult<Self> {
        Ok(Self {
            inner: core(LawnmowerPolicy::new(&scenario.inner, num_envs))?,
            discrete: scenario.inner.action_type == ActionType::Discrete,
        })
    }

    /// Number of robots.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.num_envs()
    }

    /// Forgets every sweep: the next `actions` plan new ones.
    fn reset(&mut self) {
        self.inner.reset();
    }

    /// The sweep's waypoints from `start` (2,) [m]: float64 (k, 2), the first row `start`.
    fn plan<'py>(&self, py: Python<'py>, start: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (a, kind) = as_array("start", start)?;
        if !matches!(kind, b'f' | b'i' | b'u') || a.shape() != [2] {
            return Err(invalid("start", format!("must be a real array of shape (2,), got shape {:?}", a.shape())));
        }
        let v = float64_data(&a)?;
        let way = core(self.inner.plan([v[0], v[1]]))?;
        Ok(convert::points_to_py(py, &way).into_any())
    }

    /// The actions from the observations' `robot` (num_envs x 2 entries, any shape) and `time`
    /// (num_envs entries; 0 starts a new sweep): float32 (num_envs, 2), or int64 (num_envs,)
    /// for a discrete action space.
    fn actions<'py>(
        &mut self,
        py: Python<'py>,
        robot: &Bound<'py, PyAny>,
        time: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let n = self.inner.num_envs();
        let real = |name: &str, obj: &Bound<'py, PyAny>, len: usize| -> PyResult<Vec<f64>> {
            let (a, kind) = as_array(name, obj)?;
            if !matches!(kind, b'f' | b'i' | b'u') || a.len() != len {
                return Err(invalid(
                    name,
                    format!("must be {len} real numbers, got shape {:?} dtype {}", a.shape(), a.dtype()),
                ));
            }
            float64_data(&a)
        };
        let r = real("robot", robot, 2 * n)?;
        let t = real("time", time, n)?;
        let r: Vec<[f64; 2]> = r.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
        let out = core(self.inner.actions(&r, &t))?;
        actions_to_py(py, &out, self.discrete)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The planners' defaults, defined once in the core (`HorizonConfig::DEFAULT`, `::GREEDY`).
    m.add("NONMYOPIC_HORIZON", HorizonConfig::DEFAULT.horizon)?;
    m.add("NONMYOPIC_BEAM_WIDTH", HorizonConfig::DEFAULT.beam_width)?;
    m.add("GREEDY_HORIZON", HorizonConfig::GREEDY.horizon)?;
    m.add_class::<PyScenario>()?;
    m.add_class::<PySim>()?;
    m.add_class::<PyBatchSim>()?;
    m.add_class::<PyLawnmower>()
}
