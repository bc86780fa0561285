//! Scenarios: every parameter of an environment in one validated struct.
//!
//! A [`Scenario`] is plain data: the workspace, the channel, the link threshold, the robot, the
//! target and the sensing model, the predictor's knowledge, and the reward. It is built from a
//! preset ([`Scenario::preset`], the numbers and the reasons for them in `sim/presets.rs`) and
//! keyword overrides ([`Scenario::with_overrides`]), and it can only be used once
//! [`Scenario::validated`] accepted it: every bad key or value is an
//! [`CoreError::InvalidParameter`] naming the key (the checks that need more than a range live
//! in `sim/validation.rs`).
//!
//! Each override key is named once, in the table of the `keys!` macro below: it gives
//! [`Scenario::KEYS`], [`Scenario::set`], [`Scenario::get`] and [`Scenario::to_values`].
use crate::channel::{ChannelParams, Fading, MIN_BS_DISTANCE_M};
use crate::error::{CoreError, Result, check_non_negative, check_positive};
use crate::geometry::{Point, Workspace, dist};
use crate::planning::GammaSchedule;
use crate::tracking::{Mat2, SensingModel};

pub use super::presets::{BASE_PRESET, PRESETS};
pub use super::validation::{
    MAX_BATCH_BYTES, MAX_BETA_CELLS, MAX_FILTER_COND, MAX_STRUCTURE_BYTES, MAX_TARGET_RANGE_M, edit_distance,
};
use super::validation::{check_sym_psd, unknown_key};
pub use super::value::Value;
use super::value::{float_list, opt_float_value, rects};

/// Which environment the scenario drives: decides the reward and the observation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Task {
    /// Sec. III-A: learn the channel (reward: decrease of the averaged prediction variance).
    ChannelLearning,
    /// Sec. III-B: track the target over the packet-dropping link (reward: information innovation).
    TargetTracking,
    /// Sec. III-C: J_tot = J_tgt + gamma(t) J_chnl.
    CommAware,
}

impl Task {
    /// Every task, in a fixed order.
    pub const ALL: [Self; 3] = [Self::ChannelLearning, Self::TargetTracking, Self::CommAware];

    /// The name used in configs: `channel_learning`, `target_tracking`, `comm_aware`.
    pub fn name(self) -> &'static str {
        match self {
            Self::ChannelLearning => "channel_learning",
            Self::TargetTracking => "target_tracking",
            Self::CommAware => "comm_aware",
        }
    }

    /// Parses [`Task::name`].
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name).ok_or_else(|| {
            CoreError::invalid(
                "task",
                format!("unknown task {name:?}, expected one of {:?}", names(&Self::ALL, Self::name)),
            )
        })
    }

    /// Whether the observation carries the target estimate.
    pub fn has_target(self) -> bool {
        !matches!(self, Self::ChannelLearning)
    }
}

/// The action space of the environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionType {
    /// `Box(-1, 1, (2,))`, mapped into the disk ||u|| <= u_max (see `sim::action_to_control`).
    Continuous,
    /// `Discrete(1 + n_headings * n_speeds)`: 0 stays, the others are heading x speed.
    Discrete,
}

impl ActionType {
    /// `continuous` or `discrete`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Continuous => "continuous",
            Self::Discrete => "discrete",
        }
    }

    /// Parses [`ActionType::name`].
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "continuous" => Ok(Self::Continuous),
            "discrete" => Ok(Self::Discrete),
            _ => {
                Err(CoreError::invalid("action_type", format!("must be \"continuous\" or \"discrete\", got {name:?}")))
            }
        }
    }
}

/// How the reward is computed (ARCHITECTURE.md sec. 5; per task in `sim::reward`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RewardMode {
    /// The expected quantity the greedy planner maximises: tracking tr E{I_x(t+1)} (Eq. 18-19),
    /// channel learning the decrease of the averaged prediction variance.
    Expected,
    /// What really happened: tracking lambda(t+1) tr(Lambda^-1), channel learning the decrease of
    /// the realised squared prediction error against the truth.
    Realized,
    /// Minus the base station's tr P(t+1|t+1) [m^2] (tracking and comm-aware only).
    NegTraceP,
}

impl RewardMode {
    /// Every mode, in a fixed order.
    pub const ALL: [Self; 3] = [Self::Expected, Self::Realized, Self::NegTraceP];

    /// `expected`, `realized` or `neg_trace_p`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Expected => "expected",
            Self::Realized => "realized",
            Self::NegTraceP => "neg_trace_p",
        }
    }

    /// Parses [`RewardMode::name`].
    pub fn from_name(name: &str) -> Result<Self> {
        Self::ALL.into_iter().find(|m| m.name() == name).ok_or_else(|| {
            CoreError::invalid(
                "reward_mode",
                format!("unknown reward mode {name:?}, expected one of {:?}", names(&Self::ALL, Self::name)),
            )
        })
    }
}

fn names<T: Copy>(all: &[T], name: fn(T) -> &'static str) -> Vec<&'static str> {
    all.iter().map(|t| name(*t)).collect()
}

/// A user-supplied ground truth: SNR [dB] on an `ny` x `nx` grid over the scenario's workspace.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthMap {
    /// Rows.
    pub ny: usize,
    /// Columns.
    pub nx: usize,
    /// Row-major SNR [dB], x fastest (row 0 at the lowest y).
    pub snr_db: Vec<f64>,
}

/// Every parameter of an environment. Fields are public plain data; build one with
/// [`Scenario::preset`] + [`Scenario::with_overrides`] and use it only after [`Scenario::validated`].
#[derive(Debug, Clone, PartialEq)]
#[allow(clippy::struct_excessive_bools)] // independent switches of a config, not states
pub struct Scenario {
    /// Which environment (reward, observation).
    pub task: Task,
    /// Workspace x bounds [m].
    pub x_m: (f64, f64),
    /// Workspace y bounds [m].
    pub y_m: (f64, f64),
    /// Cell side of the ground-truth grid [m] (unused when `truth` is given).
    pub resolution_m: f64,
    /// Rectangular obstacles `[x0, y0, x1, y1]` [m].
    pub obstacles: Vec<[f64; 4]>,
    /// Belief-map (observation) grid `(H, W)` = (rows, columns).
    pub map_shape: (usize, usize),
    /// Base station q_b [m].
    pub base_station: Point,
    /// Channel of the simulated ground truth (Eq. 1-2), and the predictor's known parameters.
    pub channel: ChannelParams,
    /// Packet-dropping threshold Upsilon_dB,T [dB] (Eq. 14).
    pub threshold_db: f64,
    /// Fraction of the truth cells measured at t = 0 (random free cells).
    pub prior_fraction: f64,
    /// Largest step ||u|| <= u_max [m].
    pub u_max_m: f64,
    /// Continuous or discrete actions.
    pub action_type: ActionType,
    /// Discrete actions: number of headings.
    pub n_headings: usize,
    /// Discrete actions: number of speeds (u_max / n_speeds, ..., u_max).
    pub n_speeds: usize,
    /// Episode length (the registered `max_episode_steps`; the native vector env truncates here).
    pub max_episode_steps: usize,
    /// Re-estimate the predictor's unknown parameters every this many steps (0 = only at reset).
    pub refit_every: usize,
    /// Predictor nugget [dB^2] (default 0, see the module docs); `None` = the multipath variance
    /// sigma_omega^2 of `channel.fading`.
    pub noise_var_db2: Option<f64>,
    /// Whether the predictor estimates theta (GLS, Eq. 4) instead of knowing it.
    pub estimate_theta: bool,
    /// Whether the predictor estimates alpha (Eq. 4).
    pub estimate_alpha: bool,
    /// Whether the predictor estimates beta (at reset and every `refit_every` steps).
    pub estimate_beta: bool,
    /// Sensing: eta of g(r) = eta (r - r_s)^2 + eps [1/m^2 * m^2 = m^2 / m^2].
    pub eta: f64,
    /// Sensing: eps of g(r) [m^2].
    pub eps: f64,
    /// Sensing: rho, the cross-range to range variance ratio.
    pub rho: f64,
    /// Sensing: sweet-spot radius r_s [m].
    pub r_s_m: f64,
    /// Target dynamics A (row-major 2x2): x(t+1) = A x(t) + zeta.
    pub target_a: [f64; 4],
    /// Process noise covariance Theta [m^2] (row-major 2x2).
    pub process_cov: [f64; 4],
    /// Mean of the target's initial state, and the base station's x^(0|0) [m].
    pub target_x0: Point,
    /// Covariance of the initial state, and the base station's P(0|0) [m^2] (row-major 2x2).
    pub target_p0: [f64; 4],
    /// Reward mode.
    pub reward_mode: RewardMode,
    /// gamma(0) of J_tot = J_tgt + gamma(t) J_chnl (normalised terms, see `planning::Objective`).
    pub gamma: f64,
    /// Kind of gamma(t): `constant`, `exponential` (gamma gamma_decay^t) or `step` (gamma until
    /// step `gamma_switch`, then `gamma_final`).
    pub gamma_schedule: String,
    /// Factor per step of the exponential schedule, in (0, 1].
    pub gamma_decay: f64,
    /// gamma after the switch of the step schedule.
    pub gamma_final: f64,
    /// First step with `gamma_final` (step schedule).
    pub gamma_switch: usize,
    /// Robot start [m]; `None` = a random free truth cell per episode.
    pub robot_start: Option<Point>,
    /// User-supplied ground truth; `None` = simulate `channel` per episode.
    pub truth: Option<TruthMap>,
    /// Greedy planner: headings of the candidate controls.
    pub planner_headings: usize,
    /// Greedy planner: radii of the candidate controls (u_max / n, ..., u_max).
    pub planner_radii: usize,
    /// Greedy planner: refine the best candidate continuously (compass search).
    pub planner_refine: bool,
}

/// The override keys, each named once: `"key": |scenario, key, value| how the value sets the field
/// (types checked here, ranges by [`Scenario::validated`]), |scenario| the field's value (`None`:
/// the key does not apply, e.g. `rician_k` without Rician fading);`. Expands to
/// [`Scenario::KEYS`], [`Scenario::set`], [`Scenario::get`] and [`Scenario::to_values`].
macro_rules! keys {
    ($($key:literal: |$s:ident, $k:ident, $v:ident| $set:expr, |$g:ident| $get:expr;)+) => {
        impl Scenario {
            /// Every override key, in the order of [`Scenario::to_values`].
            pub const KEYS: [&'static str; [$($key),+].len()] = [$($key),+];

            /// Sets one field by its override key; the type is checked here, ranges by
            /// [`Scenario::validated`].
            pub fn set(&mut self, key: &str, v: &Value) -> Result<()> {
                match key {
                    $($key => {
                        let ($s, $k, $v) = (&mut *self, $key, v);
                        $set;
                    })+
                    _ => return Err(unknown_key(key, &Self::KEYS)),
                }
                Ok(())
            }

            /// The value of one key; `None` where it does not apply to this scenario (`rician_k`
            /// and `nakagami_m` apply only to their fading).
            pub fn get(&self, key: &str) -> Result<Option<Value>> {
                match key {
                    $($key => {
                        let $g = self;
                        Ok($get)
                    })+
                    _ => Err(unknown_key(key, &Self::KEYS)),
                }
            }

            /// Every field that applies as `(key, value)`, in [`Scenario::KEYS`] order:
            /// `Scenario::preset(p)?.with_overrides(s.to_values())` rebuilds `s` exactly.
            pub fn to_values(&self) -> Vec<(&'static str, Value)> {
                let mut out = Vec::with_capacity(Self::KEYS.len());
                $(
                    let $g = self;
                    if let Some(v) = $get {
                        out.push(($key, v));
                    }
                )+
                out
            }
        }
    };
}

keys! {
    "task": |s, k, v| s.task = Task::from_name(v.string(k)?)?, |s| Some(Value::Str(s.task.name().into()));
    "x": |s, k, v| s.x_m = pair(v.fixed::<2>(k)?), |s| Some(float_list(&[s.x_m.0, s.x_m.1]));
    "y": |s, k, v| s.y_m = pair(v.fixed::<2>(k)?), |s| Some(float_list(&[s.y_m.0, s.y_m.1]));
    "resolution": |s, k, v| s.resolution_m = v.float(k)?, |s| Some(Value::Float(s.resolution_m));
    "obstacles": |s, k, v| s.obstacles = rects(k, v)?,
        |s| Some(Value::List(s.obstacles.iter().map(|o| float_list(o)).collect()));
    "map_shape": |s, k, v| s.map_shape = v.pair_usize(k)?,
        |s| Some(Value::List(vec![Value::Int(s.map_shape.0 as i64), Value::Int(s.map_shape.1 as i64)]));
    "base_station": |s, k, v| s.base_station = v.fixed::<2>(k)?, |s| Some(float_list(&s.base_station));
    "k_db": |s, k, v| s.channel.k_db = v.float(k)?, |s| Some(Value::Float(s.channel.k_db));
    "n_pl": |s, k, v| s.channel.n_pl = v.float(k)?, |s| Some(Value::Float(s.channel.n_pl));
    "alpha": |s, k, v| s.channel.alpha_db2 = v.float(k)?, |s| Some(Value::Float(s.channel.alpha_db2));
    "beta": |s, k, v| s.channel.beta_m = v.float(k)?, |s| Some(Value::Float(s.channel.beta_m));
    "fading": |s, k, v| s.channel.fading = match v.string(k)? {
            "none" => Fading::None,
            "rician" => Fading::Rician { k: Fading::DEFAULT_RICIAN_K },
            "nakagami" => Fading::Nakagami { m: Fading::DEFAULT_NAKAGAMI_M },
            other => {
                return Err(CoreError::invalid(k, format!("must be \"none\", \"rician\" or \"nakagami\", got {other:?}")));
            }
        },
        |s| Some(Value::Str(s.channel.fading.name().into()));
    "rician_k": |s, k, v| match s.channel.fading {
            Fading::Rician { .. } => s.channel.fading = Fading::Rician { k: v.float(k)? },
            _ => return Err(CoreError::invalid(k, "needs fading=\"rician\" (set fading first)")),
        },
        |s| if let Fading::Rician { k } = s.channel.fading { Some(Value::Float(k)) } else { None };
    "nakagami_m": |s, k, v| match s.channel.fading {
            Fading::Nakagami { .. } => s.channel.fading = Fading::Nakagami { m: v.float(k)? },
            _ => return Err(CoreError::invalid(k, "needs fading=\"nakagami\" (set fading first)")),
        },
        |s| if let Fading::Nakagami { m } = s.channel.fading { Some(Value::Float(m)) } else { None };
    "threshold_db": |s, k, v| s.threshold_db = v.float(k)?, |s| Some(Value::Float(s.threshold_db));
    "prior_fraction": |s, k, v| s.prior_fraction = v.float(k)?, |s| Some(Value::Float(s.prior_fraction));
    "u_max": |s, k, v| s.u_max_m = v.float(k)?, |s| Some(Value::Float(s.u_max_m));
    "action_type": |s, k, v| s.action_type = ActionType::from_name(v.string(k)?)?,
        |s| Some(Value::Str(s.action_type.name().into()));
    "n_headings": |s, k, v| s.n_headings = v.count(k)?, |s| Some(Value::Int(s.n_headings as i64));
    "n_speeds": |s, k, v| s.n_speeds = v.count(k)?, |s| Some(Value::Int(s.n_speeds as i64));
    "max_episode_steps": |s, k, v| s.max_episode_steps = v.count(k)?,
        |s| Some(Value::Int(s.max_episode_steps as i64));
    "refit_every": |s, k, v| s.refit_every = v.count(k)?, |s| Some(Value::Int(s.refit_every as i64));
    "noise_var": |s, k, v| s.noise_var_db2 = v.opt_float(k)?, |s| Some(opt_float_value(s.noise_var_db2));
    "estimate_theta": |s, k, v| s.estimate_theta = v.boolean(k)?, |s| Some(Value::Bool(s.estimate_theta));
    "estimate_alpha": |s, k, v| s.estimate_alpha = v.boolean(k)?, |s| Some(Value::Bool(s.estimate_alpha));
    "estimate_beta": |s, k, v| s.estimate_beta = v.boolean(k)?, |s| Some(Value::Bool(s.estimate_beta));
    "eta": |s, k, v| s.eta = v.float(k)?, |s| Some(Value::Float(s.eta));
    "eps": |s, k, v| s.eps = v.float(k)?, |s| Some(Value::Float(s.eps));
    "rho": |s, k, v| s.rho = v.float(k)?, |s| Some(Value::Float(s.rho));
    "r_s": |s, k, v| s.r_s_m = v.float(k)?, |s| Some(Value::Float(s.r_s_m));
    "target_a": |s, k, v| s.target_a = v.fixed::<4>(k)?, |s| Some(float_list(&s.target_a));
    "process_cov": |s, k, v| s.process_cov = v.fixed::<4>(k)?, |s| Some(float_list(&s.process_cov));
    "target_x0": |s, k, v| s.target_x0 = v.fixed::<2>(k)?, |s| Some(float_list(&s.target_x0));
    "target_p0": |s, k, v| s.target_p0 = v.fixed::<4>(k)?, |s| Some(float_list(&s.target_p0));
    "reward_mode": |s, k, v| s.reward_mode = RewardMode::from_name(v.string(k)?)?,
        |s| Some(Value::Str(s.reward_mode.name().into()));
    "gamma": |s, k, v| s.gamma = v.float(k)?, |s| Some(Value::Float(s.gamma));
    "gamma_schedule": |s, k, v| v.string(k)?.clone_into(&mut s.gamma_schedule),
        |s| Some(Value::Str(s.gamma_schedule.clone()));
    "gamma_decay": |s, k, v| s.gamma_decay = v.float(k)?, |s| Some(Value::Float(s.gamma_decay));
    "gamma_final": |s, k, v| s.gamma_final = v.float(k)?, |s| Some(Value::Float(s.gamma_final));
    "gamma_switch": |s, k, v| s.gamma_switch = v.count(k)?, |s| Some(Value::Int(s.gamma_switch as i64));
    "robot_start": |s, k, v| s.robot_start = v.opt_point(k)?,
        |s| Some(s.robot_start.map_or(Value::None, |p| float_list(&p)));
    "truth_snr_db": |s, k, v| s.truth = truth_map(k, v)?,
        |s| Some(s.truth.as_ref().map_or(Value::None, |t| Value::Array { shape: vec![t.ny, t.nx], data: t.snr_db.clone() }));
    "planner_headings": |s, k, v| s.planner_headings = v.count(k)?, |s| Some(Value::Int(s.planner_headings as i64));
    "planner_radii": |s, k, v| s.planner_radii = v.count(k)?, |s| Some(Value::Int(s.planner_radii as i64));
    "planner_refine": |s, k, v| s.planner_refine = v.boolean(k)?, |s| Some(Value::Bool(s.planner_refine));
}

/// `truth_snr_db`: `None`, or a 2-D array (ny, nx) of SNR [dB].
fn truth_map(key: &str, v: &Value) -> Result<Option<TruthMap>> {
    if *v == Value::None {
        return Ok(None);
    }
    let (shape, data) = v.floats(key)?;
    let &[ny, nx] = shape.as_slice() else {
        return Err(CoreError::invalid(key, format!("must be a 2-D array (ny, nx), got shape {shape:?}")));
    };
    Ok(Some(TruthMap { ny, nx, snr_db: data }))
}

impl Scenario {
    /// Applies `key = value` overrides in order, then validates.
    pub fn with_overrides<K: AsRef<str>>(mut self, overrides: impl IntoIterator<Item = (K, Value)>) -> Result<Self> {
        for (k, v) in overrides {
            self.set(k.as_ref(), &v)?;
        }
        self.validated()
    }

    /// The ground-truth grid: `resolution` cells, or the shape of the user's `truth_snr_db`.
    pub fn truth_workspace(&self) -> Result<Workspace> {
        match &self.truth {
            None => Workspace::new(self.x_m, self.y_m, self.resolution_m, &self.obstacles),
            Some(t) => Workspace::with_cells(self.x_m, self.y_m, t.nx, t.ny, &self.obstacles),
        }
    }

    /// The belief-map grid `(H, W)` over the same region and obstacles.
    pub fn belief_workspace(&self) -> Result<Workspace> {
        self.truth_workspace()?.regrid(self.map_shape.1, self.map_shape.0)
    }

    /// Number of prior measurements at t = 0: `round(prior_fraction * N)`, N the truth cells.
    pub fn n_prior(&self) -> Result<usize> {
        Ok((self.prior_fraction * self.truth_workspace()?.n_cells() as f64).round() as usize)
    }

    /// The predictor's nugget [dB^2]: `noise_var`, or sigma_omega^2 of the fading.
    pub fn predictor_noise_var_db2(&self) -> f64 {
        self.noise_var_db2.unwrap_or_else(|| self.channel.fading.db_variance())
    }

    /// The schedule gamma(t) of J_tot (Sec. III-C).
    pub fn gamma_schedule(&self) -> Result<GammaSchedule> {
        check_non_negative("gamma", self.gamma)?;
        let schedule = match self.gamma_schedule.as_str() {
            "constant" => GammaSchedule::Constant(self.gamma),
            "exponential" => {
                if !(self.gamma_decay > 0.0 && self.gamma_decay <= 1.0) {
                    return Err(CoreError::invalid(
                        "gamma_decay",
                        format!("must be in (0, 1], got {}", self.gamma_decay),
                    ));
                }
                GammaSchedule::Exponential { g0: self.gamma, decay: self.gamma_decay }
            }
            "step" => {
                check_non_negative("gamma_final", self.gamma_final)?;
                GammaSchedule::Step { g0: self.gamma, g1: self.gamma_final, t_switch: self.gamma_switch }
            }
            other => {
                return Err(CoreError::invalid(
                    "gamma_schedule",
                    format!("must be \"constant\", \"exponential\" or \"step\", got {other:?}"),
                ));
            }
        };
        schedule.validated()
    }

    /// The sensing model Lambda(q, x) (Sec. III-B).
    pub fn sensing(&self) -> SensingModel {
        SensingModel { eta: self.eta, eps: self.eps, rho: self.rho, r_s_m: self.r_s_m }
    }

    /// A, Theta and P0 as matrices.
    pub fn target_matrices(&self) -> (Mat2, Mat2, Mat2) {
        (mat2(self.target_a), mat2(self.process_cov), mat2(self.target_p0))
    }

    /// Number of discrete actions, `1 + n_headings * n_speeds` (0 = stay).
    pub fn n_discrete_actions(&self) -> usize {
        1 + self.n_headings * self.n_speeds
    }

    /// Checks every field; an invalid scenario never reaches the simulator.
    pub fn validated(self) -> Result<Self> {
        self.check_memory()?;
        let truth_ws = self.truth_workspace()?;
        let (h, w) = self.map_shape;
        if !(2..=256).contains(&h) || !(2..=256).contains(&w) {
            return Err(CoreError::invalid(
                "map_shape",
                format!("must be (H, W) with 2 <= H, W <= 256, got ({h}, {w})"),
            ));
        }
        let belief_ws = self.belief_workspace()?;
        if !self.base_station.iter().all(|v| v.is_finite()) {
            return Err(CoreError::invalid("base_station", format!("must be finite, got {:?}", self.base_station)));
        }
        for ws in [&truth_ws, &belief_ws] {
            let near =
                (0..ws.n_cells()).map(|i| dist(ws.cell_center(i), self.base_station)).fold(f64::INFINITY, f64::min);
            if !(near >= MIN_BS_DISTANCE_M) {
                return Err(CoreError::invalid(
                    "base_station",
                    format!("{:?} lies on a cell centre", self.base_station),
                ));
            }
        }
        self.channel.validated()?;
        let cell = truth_ws.dx().min(truth_ws.dy());
        if self.channel.beta_m > MAX_BETA_CELLS * cell {
            return Err(CoreError::invalid(
                "beta",
                format!(
                    "must be <= {MAX_BETA_CELLS:e} truth cells ({} m here), got {} m: measurements one cell apart \
                     would be correlated so closely (1 - e^(-d/beta) ~ d/beta) that the predictor's factor is \
                     singular to rounding",
                    MAX_BETA_CELLS * cell,
                    self.channel.beta_m
                ),
            ));
        }
        crate::channel::check_db("threshold_db", self.threshold_db)?;
        check_positive("prior_fraction", self.prior_fraction)?;
        if self.prior_fraction > 1.0 {
            return Err(CoreError::invalid(
                "prior_fraction",
                format!("must be in (0, 1], got {}", self.prior_fraction),
            ));
        }
        let n_free = truth_ws.free_mask().iter().filter(|f| **f).count();
        if n_free < 3 {
            return Err(CoreError::invalid(
                "obstacles",
                format!("leave {n_free} free truth cells of {}; at least 3 must be free", truth_ws.n_cells()),
            ));
        }
        let n_prior = self.n_prior()?;
        if n_prior < 3 || n_prior > n_free {
            return Err(CoreError::invalid(
                "prior_fraction",
                format!(
                    "gives {n_prior} prior measurements of {} cells; need 3 <= n <= {n_free} (free cells)",
                    truth_ws.n_cells()
                ),
            ));
        }
        check_positive("u_max", self.u_max_m)?;
        for (key, n) in [
            ("n_headings", self.n_headings),
            ("n_speeds", self.n_speeds),
            ("max_episode_steps", self.max_episode_steps),
            ("planner_headings", self.planner_headings),
            ("planner_radii", self.planner_radii),
        ] {
            if n == 0 {
                return Err(CoreError::invalid(key, "must be >= 1, got 0"));
            }
        }
        if self.n_discrete_actions() > 4097 {
            return Err(CoreError::invalid("n_headings", "n_headings * n_speeds must be <= 4096"));
        }
        if self.planner_headings * self.planner_radii > 100_000 {
            return Err(CoreError::invalid("planner_headings", "planner_headings * planner_radii must be <= 100000"));
        }
        if let Some(v) = self.noise_var_db2 {
            check_non_negative("noise_var", v)?;
        }
        self.sensing().validated()?;
        crate::error::check_all_finite("target_a", &self.target_a)?;
        check_sym_psd("process_cov", self.process_cov, true)?;
        crate::error::check_all_finite("target_x0", &self.target_x0)?;
        check_sym_psd("target_p0", self.target_p0, true)?;
        if self.reward_mode == RewardMode::NegTraceP && self.task == Task::ChannelLearning {
            return Err(CoreError::invalid("reward_mode", "\"neg_trace_p\" needs a target (not channel_learning)"));
        }
        self.gamma_schedule()?;
        self.check_target_growth(&truth_ws)?;
        if let Some(p) = self.robot_start {
            truth_ws.check_free("robot_start", p)?;
            if dist(p, self.base_station) < MIN_BS_DISTANCE_M {
                return Err(CoreError::invalid("robot_start", "is at the base station"));
            }
        }
        if let Some(t) = &self.truth {
            if t.ny < 2 || t.nx < 2 || t.snr_db.len() != t.nx * t.ny {
                return Err(CoreError::invalid(
                    "truth_snr_db",
                    format!("must be a (ny, nx) array with ny, nx >= 2, got ({}, {})", t.ny, t.nx),
                ));
            }
            crate::channel::check_all_db("truth_snr_db", &t.snr_db)?;
        }
        Ok(self)
    }
}

fn mat2(m: [f64; 4]) -> Mat2 {
    [[m[0], m[1]], [m[2], m[3]]]
}

fn pair(v: [f64; 2]) -> (f64, f64) {
    (v[0], v[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_round_trip_through_to_values() {
        let s = Scenario::preset("paper_tracking")
            .unwrap()
            .with_overrides([
                ("task", Value::Str("comm_aware".into())),
                ("alpha", Value::Int(3)),
                ("obstacles", Value::List(vec![float_list(&[1.0, 1.0, 5.0, 5.0])])),
                ("robot_start", float_list(&[20.0, 20.0])),
                (
                    "truth_snr_db",
                    Value::Array { shape: vec![20, 25], data: (0..500).map(|i| -40.0 - f64::from(i) / 50.0).collect() },
                ),
                ("prior_fraction", Value::Float(0.02)),
                ("fading", Value::Str("nakagami".into())),
                ("nakagami_m", Value::Float(2.0)),
                ("target_p0", Value::List(vec![float_list(&[2.0, 0.5]), float_list(&[0.5, 1.0])])),
            ])
            .unwrap();
        assert_eq!(s.channel.alpha_db2, 3.0);
        assert_eq!(s.target_p0, [2.0, 0.5, 0.5, 1.0]);
        assert_eq!(s.truth_workspace().unwrap().nx(), 25);
        let back = Scenario::preset("paper_learning").unwrap().with_overrides(s.to_values()).unwrap();
        assert_eq!(back, s);
        let keys: Vec<&str> = s.to_values().iter().map(|(k, _)| *k).collect();
        assert!(keys.iter().all(|k| Scenario::KEYS.contains(k)));
    }

    #[test]
    fn get_set_and_to_values_read_one_key_table() {
        for preset in PRESETS {
            let s = Scenario::preset(preset).unwrap();
            let values = s.to_values();
            // Every key but the parameters of the other fading models, in KEYS order.
            let keys: Vec<&str> = values.iter().map(|(k, _)| *k).collect();
            let applicable: Vec<&str> = Scenario::KEYS.into_iter().filter(|k| s.get(k).unwrap().is_some()).collect();
            assert_eq!(keys, applicable);
            let absent: Vec<&str> = Scenario::KEYS.into_iter().filter(|k| !keys.contains(k)).collect();
            assert!(absent.iter().all(|k| ["rician_k", "nakagami_m"].contains(k)), "{preset}: {absent:?}");
            for (k, v) in values {
                assert_eq!(s.get(k).unwrap(), Some(v.clone()), "{k}");
                let mut t = Scenario::preset("paper_fig2").unwrap();
                t.set("fading", &s.get("fading").unwrap().unwrap()).unwrap();
                t.set(k, &v).unwrap();
                assert_eq!(t.get(k).unwrap(), Some(v), "{k}");
            }
        }
        let e = Scenario::preset("paper_learning").unwrap().get("alhpa").unwrap_err().to_string();
        assert!(e.contains("did you mean \"alpha\"?"), "{e}");
    }

    #[test]
    fn bad_keys_and_values_name_the_key() {
        let base = || Scenario::preset("paper_learning").unwrap();
        let err = |k: &str, v: Value| base().with_overrides([(k, v)]).unwrap_err().to_string();
        assert!(err("alhpa", Value::Float(1.0)).contains("alhpa"));
        assert!(err("alpha", Value::Float(-1.0)).contains("alpha"));
        assert!(err("alpha", Value::Str("x".into())).contains("alpha"));
        assert!(err("beta", Value::Float(f64::NAN)).contains("beta"));
        assert!(err("u_max", Value::Float(0.0)).contains("u_max"));
        assert!(err("map_shape", Value::Int(1)).contains("map_shape"));
        assert!(err("prior_fraction", Value::Float(1e-5)).contains("prior_fraction"));
        assert!(err("prior_fraction", Value::Float(1.5)).contains("prior_fraction"));
        assert!(err("n_headings", Value::Int(-1)).contains("n_headings"));
        assert!(err("n_headings", Value::Float(2.0)).contains("n_headings"));
        assert!(err("target_p0", float_list(&[1.0, 0.0, 0.0, -1.0])).contains("target_p0"));
        assert!(err("process_cov", float_list(&[1.0, 0.3, 0.0, 1.0])).contains("process_cov"));
        assert!(err("target_a", float_list(&[1.0, 0.0])).contains("target_a"));
        assert!(err("robot_start", float_list(&[60.0, 1.0])).contains("robot_start"));
        assert!(err("base_station", float_list(&[0.25, 0.25])).contains("base_station"));
        assert!(err("reward_mode", Value::Str("best".into())).contains("reward_mode"));
        assert!(err("reward_mode", Value::Str("neg_trace_p".into())).contains("reward_mode"));
        assert!(err("rician_k", Value::Float(-1.0)).contains("rician_k"));
        assert!(err("resolution", Value::Float(0.3)).contains("resolution"));
        assert!(err("action_type", Value::Str("both".into())).contains("action_type"));
        assert!(err("truth_snr_db", float_list(&[1.0, 2.0])).contains("truth_snr_db"));
        assert!(err("estimate_beta", Value::Int(1)).contains("estimate_beta"));
        assert!(Scenario::preset("paper_x").unwrap_err().to_string().contains("scenario"));
    }

    #[test]
    fn unknown_keys_suggest_the_nearest_valid_key() {
        let err = |k: &str| Scenario::preset("paper_learning").unwrap().with_overrides([(k, Value::Float(1.0))]);
        let msg = err("alhpa").unwrap_err().to_string();
        assert!(msg.contains("did you mean \"alpha\"?"), "{msg}");
        assert!(!msg.contains("planner_refine"), "lists every key: {msg}");
        assert!(err("Beta_").unwrap_err().to_string().contains("did you mean \"beta\"?"));
        assert!(err("max_episode_step").unwrap_err().to_string().contains("\"max_episode_steps\""));
        assert!(err("mapshape").unwrap_err().to_string().contains("\"map_shape\""));
        let far = err("zzzzzzzzzz").unwrap_err().to_string();
        assert!(
            far.contains("zzzzzzzzzz") && far.contains("Scenario.keys()") && !far.contains("did you mean"),
            "{far}"
        );
        assert!(!err("q").unwrap_err().to_string().contains("did you mean"), "one letter matches anything");
    }

    #[test]
    fn gamma_schedules() {
        let mut s = Scenario::preset("paper_tracking").unwrap();
        s.gamma = 2.0;
        s.gamma_decay = 0.5;
        assert_eq!(s.gamma_schedule().unwrap().gamma(2), 0.5);
        s.gamma_schedule = "step".into();
        s.gamma_switch = 3;
        s.gamma_final = 0.25;
        let g = s.gamma_schedule().unwrap();
        assert_eq!((g.gamma(2), g.gamma(3)), (2.0, 0.25));
        s.gamma_schedule = "constant".into();
        assert_eq!(s.gamma_schedule().unwrap().gamma(1000), 2.0);
        let err = |k: &str, v: Value| Scenario::preset("paper_tracking").unwrap().with_overrides([(k, v)]).unwrap_err();
        assert!(err("gamma_decay", Value::Float(1.5)).to_string().contains("gamma_decay"));
        assert!(err("gamma_schedule", Value::Str("cosine".into())).to_string().contains("gamma_schedule"));
        assert!(err("gamma", Value::Float(-1.0)).to_string().contains("gamma"));
    }
}
