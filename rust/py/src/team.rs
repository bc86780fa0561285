//! Bindings of `commaware_core::team`: `Team` (conversion only).

use commaware_core::sim::{ActionType, Info};
use commaware_core::team::{
    BatchTeam, TEAM_KEYS, TEAM_PRESETS, Team, TeamInfo, TeamObservation, TeamPlanner, TeamReset, TeamScenario,
};
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::convert;
use crate::error::{Named, core, exclusive, shared};
use crate::sim::{
    ObsShapes, PyScenario, actions, actions_to_py, f32_array, from_value, horizon_config, info_arrays, info_dict,
    obs_dict, render_state_dict, seeds, shapes, to_value,
};

fn team_scenario_from(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<TeamScenario> {
    let mut pairs = Vec::new();
    if let Some(kw) = overrides {
        for (k, v) in kw.iter() {
            let key: String = k.extract()?;
            let value = to_value(&key, &v)?;
            pairs.push((key, value));
        }
    }
    core(TeamScenario::preset(preset).and_then(|s| s.with_overrides(pairs)))
}

fn team_obs<'py>(py: Python<'py>, obs: &[TeamObservation], sh: &ObsShapes, n: usize) -> PyResult<Bound<'py, PyList>> {
    let items = obs
        .iter()
        .map(|o| {
            let d = obs_dict(py, &[&o.obs], sh)?;
            d.set_item("others", f32_array(py, vec![n - 1, 2], o.others.clone())?)?;
            Ok(d)
        })
        .collect::<PyResult<Vec<_>>>()?;
    PyList::new(py, items)
}

fn infos_list<'py>(py: Python<'py>, infos: &[Info]) -> PyResult<Bound<'py, PyList>> {
    PyList::new(py, infos.iter().map(|i| info_dict(py, i)).collect::<PyResult<Vec<_>>>()?)
}

fn team_info<'py>(py: Python<'py>, t: &TeamInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("trace_p", t.trace_p)?;
    d.set_item("anmse", t.anmse)?;
    d.set_item("anmse_realized", t.anmse_realized)?;
    d.set_item("prediction_mse", t.prediction_mse)?;
    d.set_item("n_measurements", t.n_measurements)?;
    d.set_item("n_received", t.n_received)?;
    Ok(d)
}

/// `{key: (low, high)}` of one robot's observation of `team` (`others` included).
fn bounds<'py>(py: Python<'py>, team: &Team) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for b in team.sim().observation_bounds() {
        d.set_item(b.name, (f32_array(py, b.shape.clone(), b.low)?, f32_array(py, b.shape, b.high)?))?;
    }
    let m = 2 * (team.n_robots() - 1);
    let shape = vec![team.n_robots() - 1, 2];
    d.set_item("others", (f32_array(py, shape.clone(), vec![-1.0; m])?, f32_array(py, shape, vec![1.0; m])?))?;
    Ok(d)
}

/// N robots over one base station (`commaware_core::team`): `Team(preset="team_tracking", **overrides)`
/// with the keys of `Scenario` plus `n_robots` and `robot_starts`.
#[pyclass(name = "Team", module = "commaware._core")]
pub struct PyTeam {
    inner: Team,
}

impl Named for PyTeam {
    const WHAT: (&'static str, &'static str) = ("team", "commaware._core.Team");
}

type PyTeamStep<'py> = (Bound<'py, PyList>, f64, Vec<f64>, Bound<'py, PyList>, Bound<'py, PyDict>);

#[pymethods]
impl PyTeam {
    #[new]
    #[pyo3(signature = (preset = "team_tracking", **overrides))]
    fn new(preset: &str, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        Ok(Self { inner: core(Team::new(team_scenario_from(preset, overrides)?))? })
    }

    /// Names of the team presets (every `Scenario` preset is one too, with one robot).
    #[staticmethod]
    fn presets() -> Vec<&'static str> {
        TEAM_PRESETS.to_vec()
    }

    /// The keys beyond `Scenario.keys()`.
    #[staticmethod]
    fn team_keys() -> Vec<&'static str> {
        TEAM_KEYS.to_vec()
    }

    /// The single-robot scenario every robot shares.
    #[getter]
    fn scenario(slf: &Bound<'_, Self>) -> PyResult<PyScenario> {
        Ok(PyScenario { inner: shared(slf)?.inner.scenario().scenario.clone() })
    }

    /// Every field (the scenario's and the team's) as a dict of plain values.
    fn to_dict<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let d = PyDict::new(py);
        for (k, v) in shared(slf)?.inner.scenario().to_values() {
            d.set_item(k, from_value(py, &v)?)?;
        }
        Ok(d)
    }

    /// Number of robots N.
    #[getter]
    fn n_robots(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.n_robots())
    }

    /// Steps since the last reset.
    #[getter]
    fn t(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.t())
    }

    /// Starts an episode from `seed`; returns `(observations, infos, team_info)`, one
    /// observation dict (`Sim`'s keys plus `others`, (N - 1, 2)) and one info dict per robot.
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        seed: u64,
    ) -> PyResult<(Bound<'py, PyList>, Bound<'py, PyList>, Bound<'py, PyDict>)> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let team = &mut this.inner;
        let (obs, infos, t) = core(py.detach(|| team.reset(seed)))?;
        let n = this.inner.n_robots();
        let sh = shapes(&this.inner.scenario().scenario, false);
        Ok((team_obs(py, &obs, &sh, n)?, infos_list(py, &infos)?, team_info(py, &t)?))
    }

    /// One step of every robot: `actions` float (N, 2), or int (N,) for discrete actions.
    /// Returns `(observations, reward, terms, infos, team_info)`: the shared reward, each robot's
    /// own term, per-robot infos and the station's.
    fn step<'py>(slf: &Bound<'py, Self>, actions: &Bound<'py, PyAny>) -> PyResult<PyTeamStep<'py>> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let n = this.inner.n_robots();
        let discrete = this.inner.scenario().scenario.action_type == ActionType::Discrete;
        let a = self::actions("actions", actions, discrete, Some(n))?;
        let team = &mut this.inner;
        let st = core(py.detach(|| team.step(&a)))?;
        let sh = shapes(&this.inner.scenario().scenario, false);
        Ok((team_obs(py, &st.obs, &sh, n)?, st.reward, st.terms, infos_list(py, &st.infos)?, team_info(py, &st.team)?))
    }

    /// `{key: (low, high)}` of one robot's observation (`others` included).
    fn observation_bounds<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        bounds(slf.py(), &shared(slf)?.inner)
    }

    /// Every robot's planner action: `team` `"independent"` or `"sequential"`, `objective` a
    /// `planner_action` objective or `"trace_p"` (the team's A-optimal objective); `horizon` > 1
    /// (with `beam_width`): the receding-horizon planners (`"trace_p"`: the team's, robots in turn
    /// conditioning on the earlier robots' H-step paths when sequential); float32 (N, 2) or int64 (N,).
    #[pyo3(signature = (team, objective, gamma = None, horizon = None, beam_width = None))]
    fn planner_actions<'py>(
        slf: &Bound<'py, Self>,
        team: &str,
        objective: &str,
        gamma: Option<f64>,
        horizon: Option<i64>,
        beam_width: Option<i64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let py = slf.py();
        let hz = horizon_config(horizon, beam_width)?;
        let planner = core(TeamPlanner::from_name(team))?;
        let this = shared(slf)?;
        let discrete = this.inner.scenario().scenario.action_type == ActionType::Discrete;
        let inner = &this.inner;
        let out = core(py.detach(|| inner.planner_actions(planner, objective, gamma, &hz)))?;
        actions_to_py(py, &out, discrete)
    }

    /// The robots' positions q_i(t) [m], shape (N, 2).
    fn positions<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let p = core(shared(slf)?.inner.positions())?;
        Ok(convert::points_to_py(slf.py(), &p).into_any())
    }

    /// Robot `robot`'s positions q(0..t) [m], shape (t + 1, 2).
    fn trajectory<'py>(slf: &Bound<'py, Self>, robot: usize) -> PyResult<Bound<'py, PyAny>> {
        let this = shared(slf)?;
        Ok(convert::points_to_py(slf.py(), core(this.inner.trajectory(robot))?).into_any())
    }

    /// The true target position x(t) [m], shape (2,) (the truth: for records, never for a policy).
    fn target<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        let p = core(shared(slf)?.inner.target())?;
        Ok(convert::to_py1(slf.py(), p.to_vec()).into_any())
    }

    /// The state for rendering: `Sim.render_state()`'s keys from the station's belief (`trajectory`
    /// robot 0's) plus `trajectories`, every robot's positions q_i(0..t), shape (N, t + 1, 2) [m].
    fn render_state<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        let py = slf.py();
        let this = shared(slf)?;
        let inner = &this.inner;
        let d = render_state_dict(py, core(inner.render_state())?, &inner.scenario().scenario)?;
        let paths = (0..inner.n_robots()).map(|i| inner.trajectory(i)).collect::<Result<Vec<_>, _>>();
        d.set_item("trajectories", convert::paths_to_py(py, &core(paths)?))?;
        Ok(d)
    }

    /// Undelivered channel measurements of robot `robot`.
    fn backlog(slf: &Bound<'_, Self>, robot: usize) -> PyResult<usize> {
        core(shared(slf)?.inner.backlog_len(robot))
    }
}

/// The observations of many robots (teams in order, robots in order) as one batched dict: `Sim`'s
/// keys with a leading (M N) axis plus `others` (M N, N - 1, 2).
fn batch_obs<'py>(py: Python<'py>, obs: &[&TeamObservation], sh: &ObsShapes, n: usize) -> PyResult<Bound<'py, PyDict>> {
    let single: Vec<_> = obs.iter().map(|o| &o.obs).collect();
    let d = obs_dict(py, &single, sh)?;
    let others: Vec<f32> = obs.iter().flat_map(|o| o.others.iter().copied()).collect();
    d.set_item("others", f32_array(py, vec![obs.len(), n - 1, 2], others)?)?;
    Ok(d)
}

/// The station's infos of many teams as a dict of (M,) arrays.
fn team_info_arrays<'py>(py: Python<'py>, t: &[&TeamInfo]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let f = |g: fn(&TeamInfo) -> f64| PyArray1::from_vec(py, t.iter().map(|i| g(i)).collect());
    let u = |g: fn(&TeamInfo) -> usize| PyArray1::from_vec(py, t.iter().map(|i| g(i) as i64).collect());
    d.set_item("trace_p", f(|i| i.trace_p))?;
    d.set_item("anmse", f(|i| i.anmse))?;
    d.set_item("anmse_realized", f(|i| i.anmse_realized))?;
    d.set_item("prediction_mse", f(|i| i.prediction_mse))?;
    d.set_item("n_measurements", u(|i| i.n_measurements))?;
    d.set_item("n_received", u(|i| i.n_received))?;
    Ok(d)
}

/// `(obs, infos, team_infos)` of many team resets, batched (robots in rows, teams in order).
fn batch_reset<'py>(
    py: Python<'py>,
    out: &[TeamReset],
    sh: &ObsShapes,
    n: usize,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let obs: Vec<&TeamObservation> = out.iter().flat_map(|o| &o.0).collect();
    let infos: Vec<&Info> = out.iter().flat_map(|o| &o.1).collect();
    let teams: Vec<&TeamInfo> = out.iter().map(|o| &o.2).collect();
    Ok((batch_obs(py, &obs, sh, n)?, info_arrays(py, &infos)?, team_info_arrays(py, &teams)?))
}

/// `num_teams` teams of one team scenario stepped in parallel (`commaware_core::team::BatchTeam`: rayon,
/// GIL released): `BatchTeam(num_teams, preset="team_tracking", num_threads=None, **overrides)`.
#[pyclass(name = "BatchTeam", module = "commaware._core")]
pub struct PyBatchTeam {
    inner: BatchTeam,
}

impl Named for PyBatchTeam {
    const WHAT: (&'static str, &'static str) = ("team batch", "commaware._core.BatchTeam");
}

type PyBatchTeamOut<'py> = (
    Bound<'py, PyDict>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyDict>,
    Bound<'py, PyDict>,
    Vec<(usize, Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>)>,
);

#[pymethods]
impl PyBatchTeam {
    #[new]
    #[pyo3(signature = (num_teams, preset = "team_tracking", num_threads = None, **overrides))]
    fn new(
        num_teams: usize,
        preset: &str,
        num_threads: Option<usize>,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        Ok(Self { inner: core(BatchTeam::new(team_scenario_from(preset, overrides)?, num_teams, num_threads))? })
    }

    /// Number of teams M.
    #[getter]
    fn num_teams(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.num_teams())
    }

    /// Robots per team N.
    #[getter]
    fn n_robots(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.n_robots())
    }

    /// Threads that step the batch (the calling one included).
    #[getter]
    fn num_threads(slf: &Bound<'_, Self>) -> PyResult<usize> {
        Ok(shared(slf)?.inner.num_threads())
    }

    /// The single-robot scenario every robot shares.
    #[getter]
    fn scenario(slf: &Bound<'_, Self>) -> PyResult<PyScenario> {
        Ok(PyScenario { inner: core(shared(slf)?.inner.team(0))?.scenario().scenario.clone() })
    }

    /// Steps since the last reset, per team, (M,).
    fn t<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let this = shared(slf)?;
        let t = (0..this.inner.num_teams()).map(|k| this.inner.team(k).map(|t| t.t() as i64));
        Ok(PyArray1::from_vec(slf.py(), core(t.collect())?))
    }

    /// Resets team k with `seeds[k]`; returns `(obs, infos, team_infos)`: `obs` the robots' observations
    /// batched (row k N + i is robot i of team k; `others` (M N, N - 1, 2)), `infos` a dict of (M N,)
    /// arrays, `team_infos` the stations' as a dict of (M,) arrays.
    fn reset<'py>(
        slf: &Bound<'py, Self>,
        seeds: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let s = self::seeds("seeds", seeds, this.inner.num_teams())?;
        let batch = &mut this.inner;
        let out = core(py.detach(|| batch.reset(&s)))?;
        let n = this.inner.n_robots();
        let sh = shapes(&core(this.inner.team(0))?.scenario().scenario, true);
        batch_reset(py, &out, &sh, n)
    }

    /// Steps every team: `actions` float (M N, 2), or int (M N,) for discrete actions (row k N + i: robot
    /// i of team k); teams reaching `max_episode_steps` reset with `next_seeds[k]` in the same call.
    /// Returns `(obs, rewards, terms, truncated, infos, team_infos, finals)`: `rewards` the shared
    /// rewards (M,), `terms` each robot's own term (M N,), `truncated` (M,), `finals` a list of
    /// `(k, last_obs, last_infos, last_team_info)` of the episodes that ended (N rows each).
    fn step<'py>(
        slf: &Bound<'py, Self>,
        actions: &Bound<'py, PyAny>,
        next_seeds: &Bound<'py, PyAny>,
    ) -> PyResult<PyBatchTeamOut<'py>> {
        let py = slf.py();
        let mut this = exclusive(slf)?;
        let (m, n) = (this.inner.num_teams(), this.inner.n_robots());
        let scenario = core(this.inner.team(0))?.scenario().scenario.clone();
        let a = self::actions("actions", actions, scenario.action_type == ActionType::Discrete, Some(m * n))?;
        let s = self::seeds("next_seeds", next_seeds, m)?;
        let batch = &mut this.inner;
        let out = core(py.detach(|| batch.step(&a, &s)))?;
        let obs: Vec<&TeamObservation> = out.iter().flat_map(|o| &o.step.obs).collect();
        let infos: Vec<&Info> = out.iter().flat_map(|o| &o.step.infos).collect();
        let teams: Vec<&TeamInfo> = out.iter().map(|o| &o.step.team).collect();
        let rewards = PyArray1::from_vec(py, out.iter().map(|o| o.step.reward).collect());
        let terms = PyArray1::from_vec(py, out.iter().flat_map(|o| o.step.terms.iter().copied()).collect());
        let trunc = PyArray1::from_vec(py, out.iter().map(|o| o.truncated).collect());
        let sh = shapes(&scenario, true);
        let finals = out
            .iter()
            .enumerate()
            .filter_map(|(k, o)| o.last.as_ref().map(|l| (k, l)))
            .map(|(k, l)| {
                let (o, i, _) = batch_reset(py, std::slice::from_ref(l), &sh, n)?;
                Ok((k, o, i, team_info(py, &l.2)?))
            })
            .collect::<PyResult<Vec<_>>>()?;
        let (obs, infos, teams) =
            (batch_obs(py, &obs, &sh, n)?, info_arrays(py, &infos)?, team_info_arrays(py, &teams)?);
        Ok((obs, rewards, terms, trunc, infos, teams, finals))
    }

    /// `{key: (low, high)}` of one robot's observation (`others` included), as `Team.observation_bounds`.
    fn observation_bounds<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyDict>> {
        bounds(slf.py(), core(shared(slf)?.inner.team(0))?)
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTeam>()?;
    m.add_class::<PyBatchTeam>()
}
