//! Bindings of `commaware_core::sim`: `Scenario`, `Sim`, `BatchSim` (conversion only).

use commaware_core::sim::{PRESETS, Scenario, Value};
use numpy::{PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::error::{core, invalid};

/// Converts one keyword value to a [`Value`]; `key` names it in errors.
fn to_value(key: &str, v: &Bound<'_, PyAny>) -> PyResult<Value> {
    if v.is_none() {
        return Ok(Value::None);
    }
    if v.is_instance_of::<PyBool>() || v.get_type().name()?.to_string() == "bool" {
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

fn from_value<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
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
        Ok((("paper_learning",), self.to_dict(py)?))
    }

    fn __repr__(&self) -> String {
        format!("Scenario(task={:?}, ...)", self.inner.task.name())
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyScenario>()
}
