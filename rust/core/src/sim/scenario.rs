//! Scenarios: every parameter of an environment in one validated struct, and the paper's presets.
//!
//! A [`Scenario`] is plain data: the workspace, the channel, the link threshold, the robot, the
//! target and the sensing model, the predictor's knowledge, and the reward. It is built from a
//! preset ([`Scenario::preset`]) and keyword overrides ([`Scenario::with_overrides`]), and it
//! can only be used once [`Scenario::validated`] accepted it: every bad key or value is an
//! [`CoreError::InvalidParameter`] naming the key.
//!
//! # Presets (the one place where the scenario numbers live)
//!
//! | preset | paper | workspace | q_b [m] | channel | other |
//! |---|---|---|---|---|---|
//! | `paper_fig2` | Fig. 2 | [-5, 5]^2 m, 0.1 m cells | (20, 20) | theta = (-12.89, 3.0), alpha 4 dB^2, beta 10 m, no fading | 0.2 % of the cells sampled |
//! | `paper_learning` | Figs. 3-6 | [0, 50]^2 m, 0.5 m cells | (30, 30) | alpha 4 dB^2, beta 10 m, Rician K = 5 | T = -55 dB, 1 % known at t = 0, 200 steps |
//! | `paper_tracking` | Figs. 7-9 | as `paper_learning` | (30, 30) | alpha 2 dB^2, beta 10 m, Rician K = 5 | eta 0.05, eps 0.01, rho 5, r_s 5 m |
//! | `tracking_wall` | - | as `paper_tracking`, a wall [9, 21] x [33.5, 34.5] m | (30, 30) | as `paper_tracking` | robot starts at (24, 26), target at (15, 42) behind the wall |
//! | `tracking_orbit` | - | [-25, 25]^2 m, 0.5 m cells | (0.1, 0.1) | as `paper_tracking` | T = -50 dB (connected within ~17 m), target circling q_b at 15 m, 1.5 m per step |
//!
//! The two `tracking_*` presets are not in the paper: they are scenarios where one-step greedy
//! planning is myopic, so that a benchmark can tell planners (and learned policies) apart.
//! - `tracking_wall`: the straight line from the robot's start to the target crosses a 12 m
//!   wall (an obstacle) 1.2 m from its right end. The greedy planner walks towards the target
//!   and stops at the wall, where every move along it first increases the distance; the sweet
//!   spot (5 m from the target) lies beyond the wall's end, about 7 steps away.
//! - `tracking_orbit`: the target circles the base station on a 15 m orbit, 0.1 rad per step
//!   (A a rotation; 1.5 m per step against the robot's u_max = 1 m), so chasing the next
//!   predicted position falls behind; a planner that predicts the target several steps ahead
//!   (x^(t+h|t) = A^(h-1) x^(t+1|t)) can cut across the orbit and wait where it will pass. The
//!   connected disc (~17 m) covers the inside of the orbit, where the sweet spot 5 m inside it
//!   is connected and the one 5 m outside is not.
//!
//! The paper does not give u_max, the start positions, nor the target's A and Theta. Our
//! choices, made so that the paper's effects are visible:
//! - u_max = 1 m per step: two truth cells, so every move samples a new cell, and 200 steps
//!   (the paper's horizon) cover the 50 m workspace several times.
//! - The mean SNR -12.89 - 30 log10(d) crosses T = -55 dB at d = 10^(42.11 / 30) = 25.3 m, so
//!   the connected region is roughly a disc of radius 25 m around q_b = (30, 30). The target
//!   starts at x0 = (12, 12), 25.5 m from q_b, just outside it: a robot at the sweet spot r_s on
//!   the side of q_b is connected (about 20.5 m from q_b), one on the far side (30.5 m) is not,
//!   which is the comm-aware / unaware difference of Figs. 8-9.
//! - A = I and Theta = 0.04 I m^2 (a slow random walk: 0.2 m per step, about 3 m in 200 steps),
//!   P0 = I m^2, the target's initial state drawn from N(x0, P0) (the base station's prior is
//!   honest). The robot starts in a random free cell unless `robot_start` is given.
//! - The predictor estimates theta (GLS, Eq. 4, updated incrementally; the variance is Eq. 10)
//!   and knows alpha and beta (Fig. 2: errors in the shadowing parameters matter much less than
//!   in theta).
//! - The predictor has no nugget (`noise_var = 0`): as in the paper, "we neglect Omega_k when
//!   predicting the channel" (Sec. II-B), so Eq. 7 interpolates the measurements exactly. The
//!   ground truth is one value per cell (the multipath term included) and does not change in
//!   time, so a measured cell is then known exactly, and its connection probability is 0 or 1.
//!   With the nugget sigma_omega^2 of the fading instead (`noise_var=None`; 8.47 dB^2 for Rician
//!   K = 5) the predictor estimates the smooth field without multipath and its connection
//!   probability ignores a measured cell's multipath: a greedy tracker then parks in a cell it
//!   believes connected while every packet from it is dropped (in `paper_tracking` from the far
//!   side of the target over 6 seeds, 200 steps: 6 % of the packets received instead of 79 %).
//!   Estimating alpha as well (`estimate_alpha=True`) with that nugget often has no positive
//!   solution from ~100 prior measurements, and `reset` reports it (ValueError naming
//!   `noise_var`).
use std::fmt;

use crate::channel::{ChannelParams, Fading, MIN_BS_DISTANCE_M};
use crate::error::{CoreError, Result, check_non_negative, check_positive};
use crate::geometry::{Point, Workspace, dist};
use crate::planning::GammaSchedule;
use crate::tracking::{Mat2, SensingModel};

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

/// A dynamically typed override value (what a Python keyword argument converts to).
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `None`.
    None,
    /// A boolean.
    Bool(bool),
    /// An integer.
    Int(i64),
    /// A float.
    Float(f64),
    /// A string.
    Str(String),
    /// A sequence (tuple, list).
    List(Vec<Value>),
    /// A float array with its shape (row-major), e.g. a 2-D SNR map.
    Array {
        /// The shape.
        shape: Vec<usize>,
        /// Row-major entries.
        data: Vec<f64>,
    },
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::None => write!(f, "None"),
            Self::Bool(b) => write!(f, "{}", if *b { "True" } else { "False" }),
            Self::Int(i) => write!(f, "{i}"),
            Self::Float(x) => write!(f, "{x}"),
            Self::Str(s) => write!(f, "{s:?}"),
            Self::List(v) => {
                write!(f, "(")?;
                for (i, x) in v.iter().enumerate() {
                    if i > 0 {
                        write!(f, ", ")?;
                    }
                    write!(f, "{x}")?;
                }
                write!(f, ")")
            }
            Self::Array { shape, .. } => write!(f, "array of shape {shape:?}"),
        }
    }
}

impl Value {
    fn float(&self, key: &str) -> Result<f64> {
        match *self {
            Self::Float(x) => Ok(x),
            Self::Int(i) => Ok(i as f64),
            _ => Err(type_error(key, "a number", self)),
        }
    }

    fn opt_float(&self, key: &str) -> Result<Option<f64>> {
        if *self == Self::None { Ok(None) } else { self.float(key).map(Some) }
    }

    fn count(&self, key: &str) -> Result<usize> {
        match *self {
            Self::Int(i) if i >= 0 => Ok(i as usize),
            Self::Int(i) => Err(CoreError::invalid(key, format!("must be >= 0, got {i}"))),
            _ => Err(type_error(key, "an integer", self)),
        }
    }

    fn boolean(&self, key: &str) -> Result<bool> {
        match *self {
            Self::Bool(b) => Ok(b),
            _ => Err(type_error(key, "a bool", self)),
        }
    }

    fn string(&self, key: &str) -> Result<&str> {
        match self {
            Self::Str(s) => Ok(s),
            _ => Err(type_error(key, "a string", self)),
        }
    }

    /// All numbers of a (possibly nested) list or array, row-major, with the outer shape.
    fn floats(&self, key: &str) -> Result<(Vec<usize>, Vec<f64>)> {
        match self {
            Self::Array { shape, data } => Ok((shape.clone(), data.clone())),
            Self::List(items) => {
                let mut data = Vec::new();
                let mut inner: Option<Vec<usize>> = None;
                for item in items {
                    let (s, d) = match item {
                        Self::Float(_) | Self::Int(_) => (Vec::new(), vec![item.float(key)?]),
                        _ => item.floats(key)?,
                    };
                    if inner.get_or_insert_with(|| s.clone()) != &s {
                        return Err(CoreError::invalid(key, format!("ragged sequence {self}")));
                    }
                    data.extend(d);
                }
                let mut shape = vec![items.len()];
                shape.extend(inner.unwrap_or_default());
                Ok((shape, data))
            }
            _ => Err(type_error(key, "a sequence of numbers", self)),
        }
    }

    /// Exactly `n` numbers (any nesting with `n` entries, e.g. a 2x2 matrix as 4 numbers).
    fn fixed<const N: usize>(&self, key: &str) -> Result<[f64; N]> {
        let (shape, data) = self.floats(key)?;
        <[f64; N]>::try_from(data)
            .map_err(|_| CoreError::invalid(key, format!("must have {N} entries, got shape {shape:?}")))
    }

    fn opt_point(&self, key: &str) -> Result<Option<Point>> {
        if *self == Self::None { Ok(None) } else { self.fixed::<2>(key).map(Some) }
    }

    fn pair_usize(&self, key: &str) -> Result<(usize, usize)> {
        match self {
            Self::List(v) if v.len() == 2 => Ok((v[0].count(key)?, v[1].count(key)?)),
            Self::Int(_) => {
                let n = self.count(key)?;
                Ok((n, n))
            }
            _ => Err(type_error(key, "an integer or a pair of integers (H, W)", self)),
        }
    }
}

fn type_error(key: &str, expected: &str, got: &Value) -> CoreError {
    CoreError::invalid(key, format!("must be {expected}, got {got}"))
}

fn float_list(v: &[f64]) -> Value {
    Value::List(v.iter().map(|x| Value::Float(*x)).collect())
}

fn opt_float_value(v: Option<f64>) -> Value {
    v.map_or(Value::None, Value::Float)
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

/// The most memory one structure of an environment may need: 4 GiB. [`Scenario::validated`]
/// refuses a scenario whose truth grid (`resolution` / `truth_snr_db`), belief state or Cholesky
/// factor (`max_episode_steps`: the predictor reserves room for the prior measurements plus one
/// per step at reset) would be larger, with an error that says how much it would need.
pub const MAX_STRUCTURE_BYTES: u64 = 4 << 30;

/// The most memory a batch of environments ([`Scenario::check_batch_memory`]) may need: 16 GiB.
pub const MAX_BATCH_BYTES: u64 = 16 << 30;

/// Largest range of the target (and of the workspace) [m] a scenario may reach within an
/// episode (see [`Scenario::validated`]): Lambda, P and the observation stay finite below it.
pub const MAX_TARGET_RANGE_M: f64 = 1e50;

/// Largest beta, in truth cells (1e4): neighbouring measurements have a correlation of at most
/// e^(-1e-4), so that the predictor's pivots (about 2 d / beta relative) stay far above rounding.
pub const MAX_BETA_CELLS: f64 = 1e4;

/// Largest condition number of the target filter's P(t|t) a scenario may reach within an episode
/// (with every packet dropped): the filter needs P numerically positive definite (pivot 1e-12).
pub const MAX_FILTER_COND: f64 = 1e10;

/// Upper estimate of the bytes per truth cell: the channel map's four components, the path
/// loss, the free and measured masks, and the circulant embedding (about 4 N complex values
/// while a field is drawn, and its N-sized spectrum).
const TRUTH_BYTES_PER_CELL: f64 = 160.0;

/// `37.2 GiB`, `512.0 MiB`, `12 B`.
fn format_bytes(b: f64) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{v:.0} B")
    } else if v < 1e6 {
        format!("{v:.1} {}", UNITS[u])
    } else {
        format!("{v:.3e} {}", UNITS[u])
    }
}

/// Names of the presets, in a fixed order.
pub const PRESETS: [&str; 5] = ["paper_fig2", "paper_learning", "paper_tracking", "tracking_wall", "tracking_orbit"];

impl Scenario {
    /// Every override key, in the order of [`Scenario::to_values`].
    pub const KEYS: [&'static str; 45] = [
        "task",
        "x",
        "y",
        "resolution",
        "obstacles",
        "map_shape",
        "base_station",
        "k_db",
        "n_pl",
        "alpha",
        "beta",
        "fading",
        "rician_k",
        "nakagami_m",
        "threshold_db",
        "prior_fraction",
        "u_max",
        "action_type",
        "n_headings",
        "n_speeds",
        "max_episode_steps",
        "refit_every",
        "noise_var",
        "estimate_theta",
        "estimate_alpha",
        "estimate_beta",
        "eta",
        "eps",
        "rho",
        "r_s",
        "target_a",
        "process_cov",
        "target_x0",
        "target_p0",
        "reward_mode",
        "gamma",
        "gamma_schedule",
        "gamma_decay",
        "gamma_final",
        "gamma_switch",
        "robot_start",
        "truth_snr_db",
        "planner_headings",
        "planner_radii",
        "planner_refine",
    ];

    /// The paper's learning scenario (Figs. 3-6), the base of the other presets.
    fn paper_learning() -> Self {
        Self {
            task: Task::ChannelLearning,
            x_m: (0.0, 50.0),
            y_m: (0.0, 50.0),
            resolution_m: 0.5,
            obstacles: Vec::new(),
            map_shape: (32, 32),
            base_station: [30.0, 30.0],
            channel: ChannelParams {
                k_db: -12.89,
                n_pl: 3.0,
                alpha_db2: 4.0,
                beta_m: 10.0,
                fading: Fading::Rician { k: 5.0 },
            },
            threshold_db: -55.0,
            prior_fraction: 0.01,
            u_max_m: 1.0,
            action_type: ActionType::Continuous,
            n_headings: 8,
            n_speeds: 2,
            max_episode_steps: 200,
            refit_every: 0,
            noise_var_db2: Some(0.0),
            estimate_theta: true,
            estimate_alpha: false,
            estimate_beta: false,
            eta: 0.05,
            eps: 0.01,
            rho: 5.0,
            r_s_m: 5.0,
            target_a: [1.0, 0.0, 0.0, 1.0],
            process_cov: [0.04, 0.0, 0.0, 0.04],
            target_x0: [12.0, 12.0],
            target_p0: [1.0, 0.0, 0.0, 1.0],
            reward_mode: RewardMode::Expected,
            gamma: 1.0,
            gamma_schedule: "exponential".into(),
            gamma_decay: 0.98,
            gamma_final: 0.0,
            gamma_switch: 100,
            robot_start: None,
            truth: None,
            planner_headings: 16,
            planner_radii: 4,
            planner_refine: true,
        }
    }

    /// A preset by name (see the module docs). Its task is `target_tracking` for `paper_tracking`,
    /// `channel_learning` otherwise; the environment classes set their own.
    pub fn preset(name: &str) -> Result<Self> {
        let mut s = Self::paper_learning();
        match name {
            "paper_learning" => {}
            "paper_fig2" => {
                s.x_m = (-5.0, 5.0);
                s.y_m = (-5.0, 5.0);
                s.resolution_m = 0.1;
                s.base_station = [20.0, 20.0];
                s.channel.fading = Fading::None;
                s.prior_fraction = 0.002;
                s.u_max_m = 0.2;
                s.target_x0 = [0.0, 0.0];
            }
            "paper_tracking" => {
                s.task = Task::TargetTracking;
                s.channel.alpha_db2 = 2.0;
            }
            "tracking_wall" => {
                s.task = Task::TargetTracking;
                s.channel.alpha_db2 = 2.0;
                s.obstacles = vec![[9.0, 33.5, 21.0, 34.5]];
                s.robot_start = Some([24.0, 26.0]);
                s.target_x0 = [15.0, 42.0];
            }
            "tracking_orbit" => {
                s.task = Task::TargetTracking;
                s.channel.alpha_db2 = 2.0;
                s.x_m = (-25.0, 25.0);
                s.y_m = (-25.0, 25.0);
                s.base_station = [0.1, 0.1];
                s.threshold_db = -50.0;
                let (sin, cos) = 0.1f64.sin_cos();
                s.target_a = [cos, -sin, sin, cos];
                s.target_x0 = [15.0, 0.0];
            }
            _ => {
                return Err(CoreError::invalid(
                    "scenario",
                    format!("unknown preset {name:?}, expected one of {PRESETS:?}"),
                ));
            }
        }
        Ok(s)
    }

    /// Applies `key = value` overrides in order, then validates.
    pub fn with_overrides<K: AsRef<str>>(mut self, overrides: impl IntoIterator<Item = (K, Value)>) -> Result<Self> {
        for (k, v) in overrides {
            self.set(k.as_ref(), &v)?;
        }
        self.validated()
    }

    /// Sets one field by its override key; the type is checked here, ranges by [`Scenario::validated`].
    pub fn set(&mut self, key: &str, v: &Value) -> Result<()> {
        match key {
            "task" => self.task = Task::from_name(v.string(key)?)?,
            "x" => self.x_m = pair(v.fixed::<2>(key)?),
            "y" => self.y_m = pair(v.fixed::<2>(key)?),
            "resolution" => self.resolution_m = v.float(key)?,
            "obstacles" => self.obstacles = rects(key, v)?,
            "map_shape" => self.map_shape = v.pair_usize(key)?,
            "base_station" => self.base_station = v.fixed::<2>(key)?,
            "k_db" => self.channel.k_db = v.float(key)?,
            "n_pl" => self.channel.n_pl = v.float(key)?,
            "alpha" => self.channel.alpha_db2 = v.float(key)?,
            "beta" => self.channel.beta_m = v.float(key)?,
            "fading" => {
                self.channel.fading = match v.string(key)? {
                    "none" => Fading::None,
                    "rician" => Fading::Rician { k: Fading::DEFAULT_RICIAN_K },
                    "nakagami" => Fading::Nakagami { m: Fading::DEFAULT_NAKAGAMI_M },
                    other => {
                        return Err(CoreError::invalid(
                            key,
                            format!("must be \"none\", \"rician\" or \"nakagami\", got {other:?}"),
                        ));
                    }
                }
            }
            "rician_k" => match self.channel.fading {
                Fading::Rician { .. } => self.channel.fading = Fading::Rician { k: v.float(key)? },
                _ => return Err(CoreError::invalid(key, "needs fading=\"rician\" (set fading first)")),
            },
            "nakagami_m" => match self.channel.fading {
                Fading::Nakagami { .. } => self.channel.fading = Fading::Nakagami { m: v.float(key)? },
                _ => return Err(CoreError::invalid(key, "needs fading=\"nakagami\" (set fading first)")),
            },
            "threshold_db" => self.threshold_db = v.float(key)?,
            "prior_fraction" => self.prior_fraction = v.float(key)?,
            "u_max" => self.u_max_m = v.float(key)?,
            "action_type" => self.action_type = ActionType::from_name(v.string(key)?)?,
            "n_headings" => self.n_headings = v.count(key)?,
            "n_speeds" => self.n_speeds = v.count(key)?,
            "max_episode_steps" => self.max_episode_steps = v.count(key)?,
            "refit_every" => self.refit_every = v.count(key)?,
            "noise_var" => self.noise_var_db2 = v.opt_float(key)?,
            "estimate_theta" => self.estimate_theta = v.boolean(key)?,
            "estimate_alpha" => self.estimate_alpha = v.boolean(key)?,
            "estimate_beta" => self.estimate_beta = v.boolean(key)?,
            "eta" => self.eta = v.float(key)?,
            "eps" => self.eps = v.float(key)?,
            "rho" => self.rho = v.float(key)?,
            "r_s" => self.r_s_m = v.float(key)?,
            "target_a" => self.target_a = v.fixed::<4>(key)?,
            "process_cov" => self.process_cov = v.fixed::<4>(key)?,
            "target_x0" => self.target_x0 = v.fixed::<2>(key)?,
            "target_p0" => self.target_p0 = v.fixed::<4>(key)?,
            "reward_mode" => self.reward_mode = RewardMode::from_name(v.string(key)?)?,
            "gamma" => self.gamma = v.float(key)?,
            "gamma_schedule" => v.string(key)?.clone_into(&mut self.gamma_schedule),
            "gamma_decay" => self.gamma_decay = v.float(key)?,
            "gamma_final" => self.gamma_final = v.float(key)?,
            "gamma_switch" => self.gamma_switch = v.count(key)?,
            "robot_start" => self.robot_start = v.opt_point(key)?,
            "truth_snr_db" => {
                self.truth = if *v == Value::None {
                    None
                } else {
                    let (shape, data) = v.floats(key)?;
                    let &[ny, nx] = shape.as_slice() else {
                        return Err(CoreError::invalid(
                            key,
                            format!("must be a 2-D array (ny, nx), got shape {shape:?}"),
                        ));
                    };
                    Some(TruthMap { ny, nx, snr_db: data })
                };
            }
            "planner_headings" => self.planner_headings = v.count(key)?,
            "planner_radii" => self.planner_radii = v.count(key)?,
            "planner_refine" => self.planner_refine = v.boolean(key)?,
            _ => return Err(unknown_key(key)),
        }
        Ok(())
    }

    /// Every field as `(key, value)`, in [`Scenario::KEYS`] order: `Scenario::preset(p)?
    /// .with_overrides(s.to_values())` rebuilds `s` exactly.
    pub fn to_values(&self) -> Vec<(&'static str, Value)> {
        let (fading, fading_param) = match self.channel.fading {
            Fading::None => ("none", None),
            Fading::Rician { k } => ("rician", Some(("rician_k", k))),
            Fading::Nakagami { m } => ("nakagami", Some(("nakagami_m", m))),
        };
        let mut out = vec![
            ("task", Value::Str(self.task.name().into())),
            ("x", float_list(&[self.x_m.0, self.x_m.1])),
            ("y", float_list(&[self.y_m.0, self.y_m.1])),
            ("resolution", Value::Float(self.resolution_m)),
            ("obstacles", Value::List(self.obstacles.iter().map(|o| float_list(o)).collect())),
            ("map_shape", Value::List(vec![Value::Int(self.map_shape.0 as i64), Value::Int(self.map_shape.1 as i64)])),
            ("base_station", float_list(&self.base_station)),
            ("k_db", Value::Float(self.channel.k_db)),
            ("n_pl", Value::Float(self.channel.n_pl)),
            ("alpha", Value::Float(self.channel.alpha_db2)),
            ("beta", Value::Float(self.channel.beta_m)),
            ("fading", Value::Str(fading.into())),
        ];
        // rician_k / nakagami_m only for the active fading (the other key would be rejected).
        out.extend(fading_param.map(|(k, v)| (k, Value::Float(v))));
        out.extend([
            ("threshold_db", Value::Float(self.threshold_db)),
            ("prior_fraction", Value::Float(self.prior_fraction)),
            ("u_max", Value::Float(self.u_max_m)),
            ("action_type", Value::Str(self.action_type.name().into())),
            ("n_headings", Value::Int(self.n_headings as i64)),
            ("n_speeds", Value::Int(self.n_speeds as i64)),
            ("max_episode_steps", Value::Int(self.max_episode_steps as i64)),
            ("refit_every", Value::Int(self.refit_every as i64)),
            ("noise_var", opt_float_value(self.noise_var_db2)),
            ("estimate_theta", Value::Bool(self.estimate_theta)),
            ("estimate_alpha", Value::Bool(self.estimate_alpha)),
            ("estimate_beta", Value::Bool(self.estimate_beta)),
            ("eta", Value::Float(self.eta)),
            ("eps", Value::Float(self.eps)),
            ("rho", Value::Float(self.rho)),
            ("r_s", Value::Float(self.r_s_m)),
            ("target_a", float_list(&self.target_a)),
            ("process_cov", float_list(&self.process_cov)),
            ("target_x0", float_list(&self.target_x0)),
            ("target_p0", float_list(&self.target_p0)),
            ("reward_mode", Value::Str(self.reward_mode.name().into())),
            ("gamma", Value::Float(self.gamma)),
            ("gamma_schedule", Value::Str(self.gamma_schedule.clone())),
            ("gamma_decay", Value::Float(self.gamma_decay)),
            ("gamma_final", Value::Float(self.gamma_final)),
            ("gamma_switch", Value::Int(self.gamma_switch as i64)),
            ("robot_start", self.robot_start.map_or(Value::None, |p| float_list(&p))),
            (
                "truth_snr_db",
                self.truth
                    .as_ref()
                    .map_or(Value::None, |t| Value::Array { shape: vec![t.ny, t.nx], data: t.snr_db.clone() }),
            ),
            ("planner_headings", Value::Int(self.planner_headings as i64)),
            ("planner_radii", Value::Int(self.planner_radii as i64)),
            ("planner_refine", Value::Bool(self.planner_refine)),
        ]);
        out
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

    /// The number of truth cells N (from `x`, `y`, `resolution` or the user's map) and the key
    /// that sets it, computed in f64 from the raw fields (no overflow; unvalidated input gives
    /// any number, NaN included).
    fn truth_cells_estimate(&self) -> (f64, &'static str) {
        if let Some(t) = &self.truth {
            ((t.nx as f64) * (t.ny as f64), "truth_snr_db")
        } else {
            let n = |(lo, hi): (f64, f64)| ((hi - lo) / self.resolution_m).round().max(1.0);
            (n(self.x_m) * n(self.y_m), "resolution")
        }
    }

    /// The most measurements of an episode: the prior ones plus one per step.
    fn k_max_estimate(&self) -> f64 {
        (self.prior_fraction * self.truth_cells_estimate().0).round().max(0.0) + self.max_episode_steps as f64
    }

    /// The memory [bytes] of the largest structures of one environment of this scenario, as
    /// `(key to blame, what, bytes, how)`; [`Scenario::check_memory`] compares each with
    /// [`MAX_STRUCTURE_BYTES`]. Non-finite sizes (unvalidated nonsense) are left out.
    pub fn memory_needs(&self) -> Vec<(&'static str, &'static str, f64, String)> {
        let (n, key) = self.truth_cells_estimate();
        let (h, w) = self.map_shape;
        let m = (h as f64) * (w as f64);
        let m_pad = (m / 16.0).ceil() * 16.0; // the belief rows are stored in blocks of 16 cells
        let k = self.k_max_estimate();
        let steps = self.max_episode_steps as f64;
        // Blame the larger part of k_max.
        let k_key = if k - steps > steps { "prior_fraction" } else { "max_episode_steps" };
        let kdesc = format!("k_max = {k:.0}: {:.0} prior measurements + max_episode_steps {steps:.0}", k - steps);
        [
            (key, "the truth grid", n * TRUTH_BYTES_PER_CELL, format!("N x 160 B, N = {n:.0} cells")),
            (k_key, "the belief state", k * m_pad * 8.0, format!("k_max x M x 8 B, {kdesc}, M = {m:.0}")),
            (k_key, "the Cholesky factor", k * (k + 1.0) * 4.0, format!("k_max^2 / 2 x 8 B, {kdesc}")),
        ]
        .into_iter()
        .filter(|x| x.2.is_finite())
        .collect()
    }

    /// Errors (naming the key, with the size) if one structure would need more than
    /// [`MAX_STRUCTURE_BYTES`]: refused up front instead of an out-of-memory kill mid-reset.
    pub fn check_memory(&self) -> Result<()> {
        for (key, what, bytes, how) in self.memory_needs() {
            if bytes > MAX_STRUCTURE_BYTES as f64 {
                return Err(CoreError::invalid(
                    key,
                    format!(
                        "needs {} for {what} ({how}); the limit is {} per structure",
                        format_bytes(bytes),
                        format_bytes(MAX_STRUCTURE_BYTES as f64)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Errors (naming `num_envs`) if `num_envs` environments of this scenario would need more
    /// than [`MAX_BATCH_BYTES`] together (the sum of [`Scenario::memory_needs`] per env).
    pub fn check_batch_memory(&self, num_envs: usize) -> Result<()> {
        let per_env: f64 = self.memory_needs().iter().map(|n| n.2).sum();
        let total = per_env * num_envs as f64;
        if !(total <= MAX_BATCH_BYTES as f64) {
            return Err(CoreError::invalid(
                "num_envs",
                format!(
                    "{num_envs} environments need {} ({} each); the limit is {}",
                    format_bytes(total),
                    format_bytes(per_env),
                    format_bytes(MAX_BATCH_BYTES as f64)
                ),
            ));
        }
        Ok(())
    }

    /// Errors unless the target stays representable for `max_episode_steps` steps: a bound of
    /// its range, `max(1, ||A||_2)^T (|x0| + 10 sqrt(tr P0) + 10 T sqrt(tr Theta))` (a 10-sigma
    /// bound of every draw), and the workspace extent must stay below [`MAX_TARGET_RANGE_M`],
    /// so that the state, P(t|t) and Lambda(q, x) are finite (an unstable A with a long episode,
    /// or an absurd noise, is refused here instead of a NaN observation mid-episode).
    fn check_target_growth(&self, ws: &Workspace) -> Result<()> {
        let t = self.max_episode_steps as f64;
        // The spectral norm ||A||_2: sqrt of the largest eigenvalue of A^T A (1 for a rotation),
        // of A scaled to max |a_ij| = 1 so that no square overflows (1e300 entries once passed
        // as a NaN norm).
        let scale = self.target_a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let a = self.target_a.map(|v| if scale > 0.0 { v / scale } else { 0.0 });
        let (p, q, r) = (a[0] * a[0] + a[2] * a[2], a[0] * a[1] + a[2] * a[3], a[1] * a[1] + a[3] * a[3]);
        let norm_a = scale * (0.5 * (p + r) + (0.25 * (p - r) * (p - r) + q * q).sqrt()).sqrt();
        let x0 = self.target_x0[0].abs().max(self.target_x0[1].abs());
        let p0 = 10.0 * (self.target_p0[0] + self.target_p0[3]).max(0.0).sqrt();
        let theta = 10.0 * t * (self.process_cov[0] + self.process_cov[3]).max(0.0).sqrt();
        let (x_lo, x_hi) = ws.x_bounds();
        let (y_lo, y_hi) = ws.y_bounds();
        let extent = [x_lo, x_hi, y_lo, y_hi].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let log10_range = t * norm_a.max(1.0).log10() + (x0 + p0 + theta + extent).max(1.0).log10();
        // The filter's P(t|t) with every packet dropped grows like ||A||^(2t) (tr P0 + t tr Theta)
        // while staying >= lambda_min(Theta): its condition number must stay far below the
        // 1e12 at which it is no longer numerically positive definite (the filter errors).
        let th = self.process_cov;
        let lam_min = 0.5 * (th[0] + th[3]) - (0.25 * (th[0] - th[3]) * (th[0] - th[3]) + th[1] * th[1]).sqrt();
        let log10_cond = 2.0 * t * norm_a.max(1.0).log10()
            + ((self.target_p0[0] + self.target_p0[3]).max(0.0) + t * (th[0] + th[3])).max(f64::MIN_POSITIVE).log10()
            - lam_min.max(f64::MIN_POSITIVE).log10();
        if norm_a.is_finite() && log10_range <= MAX_TARGET_RANGE_M.log10() && log10_cond <= MAX_FILTER_COND.log10() {
            return Ok(());
        }
        if norm_a.is_finite() && log10_range <= MAX_TARGET_RANGE_M.log10() {
            let key = if norm_a > 1.0 && t * norm_a.log10() > 1.0 { "target_a" } else { "process_cov" };
            return Err(CoreError::invalid(
                key,
                format!(
                    "the filter's covariance could reach a condition number of 1e{log10_cond:.0} within \
                     max_episode_steps = {} steps with every packet dropped (||A||_2 = {norm_a}, P0, Theta); it must \
                     stay below {MAX_FILTER_COND:e}: use a stable A (||A|| <= 1), fewer steps or a larger Theta",
                    self.max_episode_steps
                ),
            ));
        }
        let key = if norm_a > 1.0 && t * norm_a.log10() > 1.0 {
            "target_a"
        } else if theta >= p0.max(x0) {
            "process_cov"
        } else if p0 >= x0 {
            "target_p0"
        } else {
            "target_x0"
        };
        Err(CoreError::invalid(
            key,
            format!(
                "the target could reach 1e{log10_range:.0} m within max_episode_steps = {} steps (||A||_2 = {norm_a}, \
                 x0, P0, Theta); the state must stay below {MAX_TARGET_RANGE_M:e} m: use a stable A (||A|| <= 1) or \
                 fewer steps",
                self.max_episode_steps
            ),
        ))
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

/// The error of an unknown override key: names the nearest valid key ("did you mean ...?") when
/// one is within edit distance 3 (and less than the key's length), else points to
/// `Scenario.keys()`.
fn unknown_key(key: &str) -> CoreError {
    let best = Scenario::KEYS.iter().map(|k| (edit_distance(key, k), *k)).min_by_key(|(d, _)| *d);
    let hint = match best {
        Some((d, k)) if d <= 3 && d < key.chars().count() => format!("did you mean {k:?}?"),
        _ => "see Scenario.keys() for the valid keys".to_owned(),
    };
    CoreError::invalid(key, format!("unknown scenario key {key:?}; {hint}"))
}

/// Levenshtein distance (insertions, deletions, substitutions; an adjacent transposition counts
/// as one edit), case-insensitive, O(|a| |b|).
pub fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    // Three rows of the optimal-string-alignment table: i - 2, i - 1, i.
    let mut prev2: Vec<usize> = vec![0; b.len() + 1];
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for i in 1..=a.len() {
        cur[0] = i;
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            let mut d = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
            if i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1] {
                d = d.min(prev2[j - 2] + 1);
            }
            cur[j] = d;
        }
        std::mem::swap(&mut prev2, &mut prev);
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

fn mat2(m: [f64; 4]) -> Mat2 {
    [[m[0], m[1]], [m[2], m[3]]]
}

fn pair(v: [f64; 2]) -> (f64, f64) {
    (v[0], v[1])
}

fn rects(key: &str, v: &Value) -> Result<Vec<[f64; 4]>> {
    match v {
        Value::List(items) if items.is_empty() => Ok(Vec::new()),
        _ => {
            let (shape, data) = v.floats(key)?;
            if shape.len() != 2 || shape[1] != 4 {
                return Err(CoreError::invalid(
                    key,
                    format!("must be a list of (x0, y0, x1, y1), got shape {shape:?}"),
                ));
            }
            Ok(data.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect())
        }
    }
}

/// Checks a row-major 2x2 matrix is finite, symmetric and positive semi-definite (definite if `strict`).
/// Theta must be definite: the information form (Eq. 16) needs an invertible P(t+1|t).
fn check_sym_psd(name: &str, m: [f64; 4], strict: bool) -> Result<()> {
    crate::error::check_all_finite(name, &m)?;
    let [a, b, c, d] = m;
    if (b - c).abs() > 1e-12 * (a.abs() + d.abs()).max(1.0) {
        return Err(CoreError::invalid(name, format!("must be symmetric, got {m:?}")));
    }
    let det = a * d - b * c;
    let ok = if strict { a > 0.0 && det > 0.0 } else { a >= 0.0 && d >= 0.0 && det >= -1e-15 * (a * d).abs() };
    if ok {
        Ok(())
    } else {
        let what = if strict { "positive definite" } else { "positive semi-definite" };
        Err(CoreError::invalid(name, format!("must be {what}, got {m:?}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_with_the_papers_numbers() {
        for name in PRESETS {
            let s = Scenario::preset(name).unwrap().validated().unwrap();
            assert_eq!(s.channel.theta(), [-12.89, 3.0]);
            assert_eq!(s.channel.beta_m, 10.0);
        }
        let f2 = Scenario::preset("paper_fig2").unwrap();
        assert_eq!((f2.x_m, f2.y_m, f2.base_station), ((-5.0, 5.0), (-5.0, 5.0), [20.0, 20.0]));
        assert_eq!((f2.channel.alpha_db2, f2.channel.fading), (4.0, Fading::None));
        assert_eq!(f2.n_prior().unwrap(), 20); // 0.2 % of 100 x 100
        let l = Scenario::preset("paper_learning").unwrap();
        assert_eq!(
            (l.base_station, l.threshold_db, l.channel.fading),
            ([30.0, 30.0], -55.0, Fading::Rician { k: 5.0 })
        );
        assert_eq!(l.truth_workspace().unwrap().n_cells(), 100 * 100);
        assert_eq!(l.n_prior().unwrap(), 100);
        let t = Scenario::preset("paper_tracking").unwrap();
        assert_eq!((t.channel.alpha_db2, t.eta, t.eps, t.rho, t.r_s_m), (2.0, 0.05, 0.01, 5.0, 5.0));
    }

    #[test]
    fn the_tracking_target_starts_just_outside_the_connected_disc() {
        let t = Scenario::preset("paper_tracking").unwrap();
        let r_conn = 10f64.powf((t.channel.k_db - t.threshold_db) / (10.0 * t.channel.n_pl));
        assert!((r_conn - 25.3).abs() < 0.1);
        let d = dist(t.target_x0, t.base_station);
        assert!(d > r_conn && d < r_conn + 1.0, "target at {d} m, disc radius {r_conn} m");
    }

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
    fn edit_distance_is_levenshtein_with_transpositions() {
        assert_eq!(edit_distance("", ""), 0);
        assert_eq!(edit_distance("abc", ""), 3);
        assert_eq!(edit_distance("", "ab"), 2);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("alhpa", "alpha"), 1);
        assert_eq!(edit_distance("ALPHA", "alpha"), 0);
        assert_eq!(edit_distance("beta", "betas"), 1);
        for k in Scenario::KEYS {
            assert_eq!(edit_distance(k, k), 0);
        }
    }

    #[test]
    fn memory_hungry_scenarios_are_refused_up_front_with_the_size() {
        let err = |over: Vec<(&str, Value)>| {
            Scenario::preset("paper_tracking").unwrap().with_overrides(over).unwrap_err().to_string()
        };
        // 10^7 steps x (32 x 32) cells x 8 B = 76 GiB of belief rows.
        let msg = err(vec![("max_episode_steps", Value::Int(10_000_000))]);
        assert!(msg.contains("max_episode_steps") && msg.contains("GiB") && msg.contains("belief state"), "{msg}");
        assert!(msg.contains("limit is 4.0 GiB"), "{msg}");
        // A 50 km workspace at 1 cm: 2.5e13 cells.
        let msg = err(vec![("x", float_list(&[0.0, 50_000.0])), ("resolution", Value::Float(0.01))]);
        assert!(msg.starts_with("invalid resolution: needs") && msg.contains("truth grid"), "{msg}");
        // Too many prior measurements: their factor is the problem.
        let msg = err(vec![("resolution", Value::Float(0.05)), ("prior_fraction", Value::Float(0.5))]);
        assert!(msg.starts_with("invalid prior_fraction: needs") && msg.contains("Cholesky"), "{msg}");
        // The largest episode length that fits: fine.
        Scenario::preset("paper_tracking")
            .unwrap()
            .with_overrides([("max_episode_steps", Value::Int(30_000))])
            .unwrap();
        // A batch: 16 GiB in all.
        let s = Scenario::preset("paper_tracking").unwrap().with_overrides([("max_episode_steps", Value::Int(20_000))]);
        let s = s.unwrap();
        s.check_batch_memory(4).unwrap();
        let msg = s.check_batch_memory(64).unwrap_err().to_string();
        assert!(msg.contains("num_envs") && msg.contains("GiB"), "{msg}");
        assert_eq!(format_bytes(512.0), "512 B");
        assert_eq!(format_bytes(1.5 * 1024.0 * 1024.0), "1.5 MiB");
    }

    #[test]
    fn an_unstable_target_is_refused_when_it_would_overflow_within_an_episode() {
        let with = |a: f64, steps: i64| {
            Scenario::preset("paper_tracking")
                .unwrap()
                .with_overrides([("target_a", float_list(&[a, 0.0, 0.0, a])), ("max_episode_steps", Value::Int(steps))])
        };
        with(1.0, 30_000).unwrap(); // a random walk: fine for any length
        with(1.01, 200).unwrap(); // 1.01^200 = 7.3: fine
        let e = with(2.0, 1000).unwrap_err().to_string();
        assert!(e.starts_with("invalid target_a:") && e.contains("1e304 m"), "{e}");
        // Huge noise is named too.
        let e = Scenario::preset("paper_tracking")
            .unwrap()
            .with_overrides([("process_cov", float_list(&[1e200, 0.0, 0.0, 1e200]))])
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("invalid process_cov:"), "{e}");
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
