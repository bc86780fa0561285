//! The environment transition (Sec. III): [`Scenario`] (config + the paper's presets),
//! [`Sim::reset`], [`Sim::step`], the observation and the rewards; [`BatchSim`] steps many
//! in parallel.
//!
//! # One step (ARCHITECTURE.md sec. 3)
//!
//! 1. The action becomes a control u in the disk ||u|| <= u_max ([`Sim::control`]); the robot
//!    moves to q' = q + u (holonomic, Sec. III-A). If q' is not in the free space W_f (or is at
//!    the base station) the robot stays at q (`Info::moved` is false).
//! 2. Before measuring, the robot's belief gives the objectives of the decision at q': the
//!    predicted mean and variance (Eq. 7, 10/11), the connection probability
//!    Q((T - mean) / std) and J_tgt = Prob{connected} tr(Lambda^-1(q', x^(t+1|t))) (Eq. 19).
//!    The belief is read where the truth is: at the centre c(q') of the truth cell containing
//!    q' (the point whose SNR decides reception and where the measurement is stored), so a
//!    measured cell is known exactly (no nugget) and its P(connected) is 0 or 1; the sensing
//!    term uses q' itself. The planners read it at the same points (`PlanContext::cells`).
//! 3. The robot measures the TRUE channel at q'. The truth is one value per truth cell (the
//!    multipath term is drawn per cell), so the measurement is recorded at the centre of the
//!    truth cell containing q'; re-measuring a cell would repeat the identical value, which
//!    carries no information, so it is skipped (`Info::n_measurements` does not grow).
//!    Otherwise `ChannelPredictor::add` (O(k^2 + kM)); every `refit_every` steps a refit.
//! 4. The target moves, x(t+1) = A x(t) + zeta; the robot senses z = x + v,
//!    v ~ N(0, Lambda(q', x(t+1))); the packet is received iff the true SNR at q' is >= T
//!    (Eq. 14).
//! 5. The base station's Kalman filter steps (Eq. 15) with lambda = received and the true
//!    Lambda(q', x(t+1)) (the robot knows its sensing covariance). The robot keeps an exact
//!    copy of this filter (it learns lambda from the acknowledgement), so x^(t+1|t) in the
//!    observation and in the planners is the base station's.
//! 6. Reward ([`Sim::step`]), info and the observation maps read from the predictor, O(M).
//!
//! The truth (channel map, target state) never enters the observation or the planners.
//! Randomness: `rng::stream(seed, ...)` of the episode's seed: Field and Multipath (the
//! simulated truth), Prior (which cells are known at t = 0), Episode (the robot start),
//! Target (initial state and zeta), Sensing (v).

pub(crate) mod batch;
mod lawnmower;
mod presets;
pub mod scenario;
pub(crate) mod validation;
pub(crate) mod value;

use rand::RngExt;
use rand::rngs::ChaCha8Rng;

pub use batch::{BatchSim, BatchStep};
pub(crate) use batch::{Workers, default_num_threads, par_map};
pub use lawnmower::LawnmowerPolicy;
pub use scenario::{ActionType, BASE_PRESET, PRESETS, RewardMode, Scenario, Task, TruthMap, Value};

use std::sync::Arc;

use crate::channel::{ChannelMap, ChannelSimulator, MIN_BS_DISTANCE_M};
use crate::error::{CoreError, Result};
use crate::geometry::{Point, Workspace, dist};
use crate::planning::{
    self, GammaSchedule, HorizonConfig, Leaf, LeafContext, LeafValue, Objective, PlanContext, PlannerConfig,
};
use crate::prediction::{ChannelPredictor, PredictorConfig, probability_above, probability_above_f32_into};
use crate::rng::{Stream, stream};
use crate::simd::multiversion;
use crate::tracking::{Mat2, PacketDropKalman, SensingModel, TargetModel, sample_observation};

/// Number of observation map channels: predicted SNR, std, connection probability, free
/// space, measured cells.
pub const N_MAPS: usize = 5;
/// maps[0] = (Y^(q) - T) / SNR_SCALE_DB, clipped to +-SNR_CLIP.
pub const SNR_SCALE_DB: f64 = 10.0;
/// Bound of the normalised predicted SNR.
pub const SNR_CLIP: f32 = 10.0;
/// Upper bound of maps[1] = sigma(q) / sqrt(alpha).
pub const STD_CLIP: f32 = 10.0;
/// Bound of the normalised target position x^(t+1|t) (it may leave W).
pub const TARGET_POS_CLIP: f32 = 3.0;
/// Upper bound of the target standard deviations divided by the half extent of W.
pub const TARGET_STD_CLIP: f32 = 3.0;
/// Bound of the target estimate relative to the robot, (x^(t+1|t) - q) / half extent of W.
pub const TARGET_REL_CLIP: f32 = 4.0;
/// Length of the target vector: x^(t+1|t) (2), std (2), correlation (1), x^(t+1|t) - q (2).
pub const TARGET_LEN: usize = 7;
/// Upper bound of the `gamma` entry (comm-aware): gamma(t) clipped to [0, GAMMA_CLIP].
pub const GAMMA_CLIP: f32 = 10.0;

/// An action in the environment's action space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// A point of `Box(-1, 1, (2,))` (any finite value; mapped radially into the unit disk).
    Continuous([f64; 2]),
    /// An index of `Discrete(1 + n_headings * n_speeds)`.
    Discrete(i64),
}

/// The observation (see the module docs of the Python envs for the table).
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    /// (N_MAPS, H, W) channel-first, row-major; row 0 at the lowest y.
    pub maps: Vec<f32>,
    /// Robot position normalised to [-1, 1] per axis.
    pub robot: [f32; 2],
    /// Target estimate (tracking tasks): x^(t+1|t) normalised, std / half extent, correlation,
    /// and x^(t+1|t) - q divided by the half extent of W (per axis).
    pub target: Option<[f32; TARGET_LEN]>,
    /// The elapsed fraction of the episode, t / max_episode_steps, clipped to [0, 1].
    pub time: [f32; 1],
    /// gamma(t) of J_tot (comm-aware only), clipped to [0, GAMMA_CLIP].
    pub gamma: Option<[f32; 1]>,
}

/// Shape and bounds of one observation entry.
#[derive(Debug, Clone, PartialEq)]
pub struct ObsBounds {
    /// Key in the observation Dict.
    pub name: &'static str,
    /// Shape.
    pub shape: Vec<usize>,
    /// Lower bounds, row-major.
    pub low: Vec<f32>,
    /// Upper bounds, row-major.
    pub high: Vec<f32>,
}

/// Diagnostics of one step (the same fields every step and at reset).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Info {
    /// lambda(t+1): the packet reached the base station (true SNR at q >= T).
    pub received: bool,
    /// tr P_x(t+1|t+1) at the base station [m^2].
    pub trace_p: f64,
    /// tr E{I_x(t+1)} = p_connect tr(Lambda^-1(q', x^(t+1|t))) (Eq. 18-19) [m^-2]; 0 at reset.
    pub expected_innovation: f64,
    /// tr I_x(t+1) = lambda(t+1) tr(Lambda^-1(q', x(t+1))) [m^-2]; 0 at reset.
    pub realized_innovation: f64,
    /// Predicted connection probability Q((T - mean) / std) at the centre of the truth cell of
    /// the robot's new position, before measuring it (0 or 1 in a measured cell without nugget).
    pub p_connect: f64,
    /// ANMSE (Sec. II-C) over the free belief cells: sum sigma^2(q) / sum Y_dB(q)^2, with the
    /// predictor's variance sigma^2 (Eq. 10/11) and the true SNR.
    pub anmse: f64,
    /// The same with the realised squared error: sum (Y^(q) - Y(q))^2 / sum Y(q)^2.
    pub anmse_realized: f64,
    /// Mean over the free belief cells of (Y^(q) - Y(q))^2 [dB^2].
    pub prediction_mse: f64,
    /// Channel measurements k (prior + own).
    pub n_measurements: usize,
    /// Whether the robot moved (false: infeasible target position, or the "stay" action).
    pub moved: bool,
}

/// What [`Sim::step`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// The next observation.
    pub obs: Observation,
    /// The reward (see [`Sim::step`]).
    pub reward: f64,
    /// Always false: the episodes have no terminal state.
    pub terminated: bool,
    /// Always false here: time limits are the wrapper's (or [`BatchSim`]'s).
    pub truncated: bool,
    /// Diagnostics.
    pub info: Info,
}

/// Everything needed to draw the state (the truth included: rendering is for humans).
#[derive(Debug, Clone, PartialEq)]
pub struct RenderState {
    /// The truth grid.
    pub truth_workspace: Workspace,
    /// True SNR [dB] on the truth grid, row-major (ny, nx).
    pub truth_snr_db: Vec<f64>,
    /// Belief map shape (H, W).
    pub map_shape: (usize, usize),
    /// Predicted mean [dB], std [dB], connection probability on the belief grid.
    pub mean_db: Vec<f64>,
    /// Predicted standard deviation [dB].
    pub std_db: Vec<f64>,
    /// Connection probability.
    pub p_connect: Vec<f64>,
    /// Robot positions q(0..=t) [m].
    pub trajectory: Vec<Point>,
    /// Measurement positions (prior + own) [m].
    pub measurements: Vec<Point>,
    /// True target x(t) [m].
    pub target: Point,
    /// Base station's x^(t|t) [m] and P(t|t) [m^2].
    pub target_estimate: Point,
    /// P(t|t) [m^2].
    pub target_cov: Mat2,
    /// Step t.
    pub t: usize,
    /// The predictor's theta (estimated or given), alpha [dB^2], beta [m] and nugget [dB^2].
    pub predictor_theta: [f64; 2],
    /// alpha [dB^2] of the predictor.
    pub predictor_alpha_db2: f64,
    /// beta [m] of the predictor.
    pub predictor_beta_m: f64,
    /// Nugget [dB^2] of the predictor.
    pub predictor_noise_var_db2: f64,
}

/// The state of one episode (not `Clone`: the random generators are not).
#[derive(Debug)]
pub(crate) struct Episode {
    pub(crate) truth: ChannelMap,
    /// True SNR at the belief cell centres [dB].
    pub(crate) truth_on_belief: Vec<f64>,
    /// sum over free belief cells of Y^2 [dB^2].
    pub(crate) truth_sq_sum: f64,
    pub(crate) predictor: ChannelPredictor,
    pub(crate) measured_truth: Vec<bool>,
    pub(crate) measured_belief: Vec<bool>,
    pub(crate) robot: Point,
    pub(crate) trajectory: Vec<Point>,
    pub(crate) target: Point,
    pub(crate) kf: PacketDropKalman,
    pub(crate) t: usize,
    pub(crate) target_rng: ChaCha8Rng,
    pub(crate) sensing_rng: ChaCha8Rng,
    /// sigma^2_ave and the realised MSE over the free belief cells after the last step.
    pub(crate) avg_var_db2: f64,
    pub(crate) mse_db2: f64,
}

/// Belief-map statistics computed with the observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct MapStats {
    pub(crate) avg_var_db2: f64,
    pub(crate) mse_db2: f64,
    pub(crate) anmse: f64,
    pub(crate) anmse_realized: f64,
}

/// One environment: scenario, ground truth, the robot's belief, the target and the filter.
#[derive(Debug)]
pub struct Sim {
    pub(crate) scenario: Scenario,
    pub(crate) truth_ws: Workspace,
    pub(crate) belief_ws: Workspace,
    pub(crate) belief_points: Vec<Point>,
    pub(crate) free_belief: Vec<bool>,
    pub(crate) n_free_belief: usize,
    pub(crate) free_truth_cells: Vec<usize>,
    pub(crate) sensing: SensingModel,
    pub(crate) target_model: TargetModel,
    pub(crate) planner: PlannerConfig,
    /// gamma(t) of J_tot (the scenario's schedule, validated once).
    pub(crate) gamma: GammaSchedule,
    /// Where each episode's ground truth comes from (shared by the sims of a batch).
    truth_source: Arc<TruthSource>,
    pub(crate) ep: Option<Episode>,
}

/// The ground truth of an episode: simulated from the seed, or the user's map.
#[derive(Debug)]
enum TruthSource {
    /// The channel simulator, set up once (path loss, shadowing embedding).
    Simulated(ChannelSimulator),
    /// A user-supplied map (measured, ray-traced ...), the same every episode.
    User(ChannelMap),
}

/// The target and the filter after step `t` are finite, else the error naming the unstable `target_a`.
/// Unreachable within max_episode_steps (`Scenario::validated` bounds the growth); an episode run past
/// it with an unstable A ends here instead of in NaNs.
pub(crate) fn check_target_finite(
    target: Point,
    kf: &PacketDropKalman,
    t: usize,
    max_episode_steps: usize,
) -> Result<()> {
    if target.iter().all(|v| v.is_finite()) && kf.trace_p().is_finite() {
        return Ok(());
    }
    Err(CoreError::InvalidState(format!(
        "the target state overflowed at step {t}: target_a is unstable for an episode this long \
         (max_episode_steps = {max_episode_steps})"
    )))
}

#[inline(always)]
pub(crate) fn clip(v: f64, lo: f32, hi: f32) -> f32 {
    (v as f32).clamp(lo, hi)
}

multiversion! {
    /// The normalised predicted-SNR and standard-deviation maps (class docs), vectorised.
    fn fill_snr_std_maps(mean: &[f64], var: &[f64], threshold_db: f64, inv_sd: f64, snr: &mut [f32], sd: &mut [f32]) {
        for (((mu, v), o_snr), o_sd) in mean.iter().zip(var).zip(snr.iter_mut()).zip(sd.iter_mut()) {
            *o_snr = clip((mu - threshold_db) / SNR_SCALE_DB, -SNR_CLIP, SNR_CLIP);
            *o_sd = clip(v.sqrt() * inv_sd, 0.0, STD_CLIP);
        }
    }
}

impl Sim {
    /// A simulator for `scenario` (validated here); call [`Sim::reset`] before stepping.
    pub fn new(scenario: Scenario) -> Result<Self> {
        let scenario = scenario.validated()?;
        let truth_ws = scenario.truth_workspace()?;
        let belief_ws = scenario.belief_workspace()?;
        let belief_points = belief_ws.grid_points();
        let free_belief = belief_ws.free_mask();
        let n_free_belief = free_belief.iter().filter(|f| **f).count();
        if n_free_belief == 0 {
            return Err(CoreError::invalid("obstacles", "cover every belief-map cell"));
        }
        let free_truth_cells = truth_ws.free_mask().iter().enumerate().filter(|(_, f)| **f).map(|(i, _)| i).collect();
        let (a, theta, _) = scenario.target_matrices();
        let target_model = TargetModel::new(a, theta)?;
        let planner = PlannerConfig {
            u_max_m: scenario.u_max_m,
            n_headings: scenario.planner_headings,
            n_radii: scenario.planner_radii,
            refine: scenario.planner_refine,
        }
        .validated()?;
        let truth_source = Arc::new(match &scenario.truth {
            Some(t) => TruthSource::User(
                ChannelMap::from_snr_db(&truth_ws, scenario.base_station, t.snr_db.clone()).map_err(|e| match e {
                    CoreError::InvalidParameter { reason, .. } => CoreError::invalid("truth_snr_db", reason),
                    e => e,
                })?,
            ),
            None => TruthSource::Simulated(ChannelSimulator::new(&truth_ws, scenario.base_station, &scenario.channel)?),
        });
        Ok(Self {
            sensing: scenario.sensing(),
            gamma: scenario.gamma_schedule()?,
            scenario,
            truth_ws,
            belief_ws,
            belief_points,
            free_belief,
            n_free_belief,
            free_truth_cells,
            target_model,
            planner,
            truth_source,
            ep: None,
        })
    }

    /// A fresh simulator of the same scenario (no episode), sharing the truth source.
    pub(crate) fn replicate(&self) -> Self {
        Self {
            scenario: self.scenario.clone(),
            truth_ws: self.truth_ws.clone(),
            belief_ws: self.belief_ws.clone(),
            belief_points: self.belief_points.clone(),
            free_belief: self.free_belief.clone(),
            n_free_belief: self.n_free_belief,
            free_truth_cells: self.free_truth_cells.clone(),
            sensing: self.sensing,
            target_model: self.target_model,
            planner: self.planner,
            gamma: self.gamma,
            truth_source: Arc::clone(&self.truth_source),
            ep: None,
        }
    }

    /// The (validated) scenario.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The truth grid (the workspace W with its obstacles).
    pub fn workspace(&self) -> &Workspace {
        &self.truth_ws
    }

    /// Steps since the last reset (0 before any).
    pub fn t(&self) -> usize {
        self.ep.as_ref().map_or(0, |e| e.t)
    }

    /// The robot's channel predictor (its belief), if an episode has started.
    pub fn predictor(&self) -> Option<&ChannelPredictor> {
        self.ep.as_ref().map(|e| &e.predictor)
    }

    /// The true target position x(t) [m] (what an episode record keeps per step; `render_state`
    /// also builds the belief maps). Without a target (channel learning) the target stays at its
    /// start.
    pub fn target(&self) -> Result<Point> {
        Ok(self.episode()?.target)
    }

    /// The robot's positions q(0..t) [m].
    pub fn trajectory(&self) -> Result<&[Point]> {
        Ok(&self.episode()?.trajectory)
    }

    fn episode(&self) -> Result<&Episode> {
        self.ep.as_ref().ok_or_else(|| CoreError::InvalidState("call reset before step".into()))
    }

    /// Starts an episode from `seed`: ground truth (simulated, or the user's map), prior
    /// measurements, predictor fit, robot start, target and filter.
    pub fn reset(&mut self, seed: u64) -> Result<(Observation, Info)> {
        let s = &self.scenario;
        let truth = match self.truth_source.as_ref() {
            TruthSource::User(t) => t.clone(),
            TruthSource::Simulated(sim) => sim.sample(seed),
        };
        let snr = truth.snr_db();
        // Prior: n distinct free truth cells (partial Fisher-Yates).
        let mut cells = self.free_truth_cells.clone();
        let n_prior = s.n_prior()?;
        let mut rng = stream(seed, Stream::Prior);
        for i in 0..n_prior {
            let j = rng.random_range(i..cells.len());
            cells.swap(i, j);
        }
        let prior = &cells[..n_prior];
        let points: Vec<Point> = prior.iter().map(|&c| self.truth_ws.cell_center(c)).collect();
        let values: Vec<f64> = prior.iter().map(|&c| snr[c]).collect();
        let mut predictor = ChannelPredictor::new(PredictorConfig {
            base_station: s.base_station,
            theta: (!s.estimate_theta).then(|| s.channel.theta()),
            alpha_db2: (!s.estimate_alpha).then_some(s.channel.alpha_db2),
            beta_m: (!s.estimate_beta).then_some(s.channel.beta_m),
            noise_var_db2: s.predictor_noise_var_db2(),
        })?;
        predictor.set_belief_grid(self.belief_points.clone())?;
        predictor.fit(&points, &values)?;
        // Room for one measurement per step: no re-layout of the belief rows mid-episode.
        predictor.reserve(s.max_episode_steps);
        let mut measured_truth = vec![false; self.truth_ws.n_cells()];
        let mut measured_belief = vec![false; self.belief_ws.n_cells()];
        for (&c, p) in prior.iter().zip(&points) {
            measured_truth[c] = true;
            if let Some(b) = self.belief_ws.cell_of(*p) {
                measured_belief[b] = true;
            }
        }
        let robot = if let Some(p) = s.robot_start {
            p
        } else {
            let n = self.free_truth_cells.len();
            self.truth_ws.cell_center(self.free_truth_cells[stream(seed, Stream::Episode).random_range(0..n)])
        };
        let (a, theta, p0) = s.target_matrices();
        let mut target_rng = stream(seed, Stream::Target);
        let target = sample_observation(s.target_x0, p0, &mut target_rng)?;
        let kf = PacketDropKalman::new(a, theta, s.target_x0, p0)?;
        let truth_on_belief = truth.at_points("belief grid", &self.belief_points)?;
        let truth_sq_sum =
            truth_on_belief.iter().zip(&self.free_belief).filter(|(_, f)| **f).map(|(y, _)| y * y).sum::<f64>();
        let robot_cell = self.truth_cell(robot);
        let received = snr[robot_cell] >= s.threshold_db;
        let (mean, var) = predictor.predict(self.truth_ws.cell_center(robot_cell))?;
        let p_connect = probability_above(mean, var, s.threshold_db);
        self.ep = Some(Episode {
            truth,
            truth_on_belief,
            truth_sq_sum,
            predictor,
            measured_truth,
            measured_belief,
            robot,
            trajectory: vec![robot],
            target,
            kf,
            t: 0,
            target_rng,
            sensing_rng: stream(seed, Stream::Sensing),
            avg_var_db2: f64::NAN,
            mse_db2: f64::NAN,
        });
        let (obs, stats) = self.observe_with_stats()?;
        let ep = self.ep.as_mut().expect("set above");
        (ep.avg_var_db2, ep.mse_db2) = (stats.avg_var_db2, stats.mse_db2);
        let info = Info {
            received,
            trace_p: ep.kf.trace_p(),
            expected_innovation: 0.0,
            realized_innovation: 0.0,
            p_connect,
            anmse: stats.anmse,
            anmse_realized: stats.anmse_realized,
            prediction_mse: stats.mse_db2,
            n_measurements: ep.predictor.n_measurements(),
            moved: false,
        };
        Ok((obs, info))
    }

    pub(crate) fn truth_cell(&self, q: Point) -> usize {
        self.truth_ws.cell_of(q).expect("the robot is always inside the workspace")
    }

    /// The control u [m] of `action`: continuous `a` -> `u_max a` if ||a|| <= 1, else
    /// `u_max a / ||a||` (radial clipping of the square into the disk); discrete 0 -> stay,
    /// `1 + h n_speeds + s` -> speed `u_max (s + 1) / n_speeds` at heading `2 pi h / n_headings`.
    pub fn control(&self, action: Action) -> Result<[f64; 2]> {
        let s = &self.scenario;
        match (s.action_type, action) {
            (ActionType::Continuous, Action::Continuous(a)) => {
                if !(a[0].is_finite() && a[1].is_finite()) {
                    return Err(CoreError::invalid("action", format!("must be finite, got {a:?}")));
                }
                let n = a[0].hypot(a[1]);
                let k = if n > 1.0 { s.u_max_m / n } else { s.u_max_m };
                Ok([k * a[0], k * a[1]])
            }
            (ActionType::Discrete, Action::Discrete(i)) => {
                let n = s.n_discrete_actions();
                if !(0..n as i64).contains(&i) {
                    return Err(CoreError::invalid("action", format!("must be in 0..{n}, got {i}")));
                }
                Ok(discrete_control(s, i as usize))
            }
            (ActionType::Continuous, Action::Discrete(_)) => {
                Err(CoreError::invalid("action", "must be a float array of shape (2,) (action_type=\"continuous\")"))
            }
            (ActionType::Discrete, Action::Continuous(_)) => {
                Err(CoreError::invalid("action", "must be an integer (action_type=\"discrete\")"))
            }
        }
    }

    /// One step (see the module docs). Rewards, by task and `reward_mode`:
    ///
    /// | task | `expected` (default) | `realized` | `neg_trace_p` |
    /// |---|---|---|---|
    /// | channel learning | (sigma^2_ave,k - sigma^2_ave,k+1) / alpha^ | (MSE_k - MSE_k+1) / alpha^ | - |
    /// | target tracking | J_tgt / tr_max (Eq. 19) | lambda tr(Lambda^-1) / tr_max | -tr P(t+1\|t+1) |
    /// | comm-aware | the tracking term + gamma(t) sigma^2_k(q') / alpha^ (J_tot, Eq. 21) | | |
    ///
    /// sigma^2_ave over the free belief cells; MSE the realised squared error against the truth
    /// there; alpha^ the predictor's alpha before the step; tr_max = (1 + 1/rho) / eps. The
    /// J terms are the planner's normalised objectives at the chosen q' (`planning::Objective`).
    pub fn step(&mut self, action: Action) -> Result<Step> {
        let u = self.control(action)?;
        let s = &self.scenario;
        let ep = self.ep.as_ref().ok_or_else(|| CoreError::InvalidState("call reset before step".into()))?;
        let q = ep.robot;
        let cand = [q[0] + u[0], q[1] + u[1]];
        let moved = (u[0] != 0.0 || u[1] != 0.0)
            && self.truth_ws.is_free(cand)
            && dist(cand, s.base_station) >= MIN_BS_DISTANCE_M;
        let q_next = if moved { cand } else { q };
        let alpha_hat = ep.predictor.alpha_db2();
        let (x_pred, _) = ep.kf.predict();
        let tr_max = planning::max_info_trace(&self.sensing);
        let gamma = self.gamma.gamma(ep.t);
        let (avg_before, mse_before) = (ep.avg_var_db2, ep.mse_db2);

        // The decision's objectives from the belief before measuring, read at the centre c of
        // q''s truth cell, then the measurement of the true channel there (a cell already
        // measured is not re-added).
        let cell = self.truth_cell(q_next);
        let c = self.truth_ws.cell_center(cell);
        let ep = self.ep.as_mut().expect("checked above");
        let y = ep.truth.snr_db()[cell];
        let new_cell = !ep.measured_truth[cell];
        let (mean, var) = ep.predictor.predict_then_add(c, new_cell.then_some((c, y)))?;
        let p_connect = probability_above(mean, var, s.threshold_db);
        let expected_innovation = p_connect * self.sensing.info_trace(q_next, x_pred);
        if new_cell {
            ep.measured_truth[cell] = true;
            if let Some(b) = self.belief_ws.cell_of(c) {
                ep.measured_belief[b] = true;
            }
        }
        if s.refit_every > 0 && (ep.t + 1) % s.refit_every == 0 {
            ep.predictor.refit()?;
        }
        ep.target = self.target_model.step(ep.target, &mut ep.target_rng);
        let lambda = self.sensing.noise_cov(q_next, ep.target);
        let z = sample_observation(ep.target, lambda, &mut ep.sensing_rng)?;
        let received = y >= s.threshold_db;
        ep.kf.step(z, lambda, received)?;
        check_target_finite(ep.target, &ep.kf, ep.t + 1, s.max_episode_steps)?;
        let realized_innovation = if received { self.sensing.info_trace(q_next, ep.target) } else { 0.0 };
        ep.robot = q_next;
        ep.trajectory.push(q_next);
        ep.t += 1;
        let trace_p = ep.kf.trace_p();
        let n_measurements = ep.predictor.n_measurements();

        let (obs, stats) = self.observe_with_stats()?;
        let ep = self.ep.as_mut().expect("checked above");
        (ep.avg_var_db2, ep.mse_db2) = (stats.avg_var_db2, stats.mse_db2);
        let tracking = match s.reward_mode {
            RewardMode::Expected => expected_innovation / tr_max,
            RewardMode::Realized => realized_innovation / tr_max,
            RewardMode::NegTraceP => -trace_p,
        };
        let reward = match s.task {
            Task::ChannelLearning => match s.reward_mode {
                RewardMode::Realized => (mse_before - stats.mse_db2) / alpha_hat,
                _ => (avg_before - stats.avg_var_db2) / alpha_hat,
            },
            Task::TargetTracking => tracking,
            Task::CommAware => tracking + gamma * var / alpha_hat,
        };
        let info = Info {
            received,
            trace_p,
            expected_innovation,
            realized_innovation,
            p_connect,
            anmse: stats.anmse,
            anmse_realized: stats.anmse_realized,
            prediction_mse: stats.mse_db2,
            n_measurements,
            moved,
        };
        Ok(Step { obs, reward, terminated: false, truncated: false, info })
    }

    /// The current observation, O(M).
    pub fn observe(&self) -> Result<Observation> {
        Ok(self.observe_with_stats()?.0)
    }

    fn observe_with_stats(&self) -> Result<(Observation, MapStats)> {
        let ep = self.episode()?;
        let (maps, stats) = self.belief_maps(&ep.predictor, &ep.measured_belief, &ep.truth_on_belief, ep.truth_sq_sum);
        Ok((self.observation(maps, ep.robot, &ep.kf, ep.t), stats))
    }

    /// The observation maps of a belief (`predictor` and its measured belief cells) and their
    /// statistics against the truth, O(M).
    pub(crate) fn belief_maps(
        &self,
        predictor: &ChannelPredictor,
        measured_belief: &[bool],
        truth_on_belief: &[f64],
        truth_sq_sum: f64,
    ) -> (Vec<f32>, MapStats) {
        let m = self.belief_points.len();
        let (mut mean, mut var) = (Vec::with_capacity(m), Vec::with_capacity(m));
        predictor.belief_maps_into(&mut mean, &mut var);
        self.maps_of(&mean, &var, measured_belief, truth_on_belief, truth_sq_sum)
    }

    /// [`Sim::belief_maps`] from the belief's mean [dB] and variance [dB^2] maps.
    pub(crate) fn maps_of(
        &self,
        mean: &[f64],
        var: &[f64],
        measured_belief: &[bool],
        truth_on_belief: &[f64],
        truth_sq_sum: f64,
    ) -> (Vec<f32>, MapStats) {
        let s = &self.scenario;
        let m = self.belief_points.len();
        let mut maps = vec![0f32; N_MAPS * m];
        let inv_sd = 1.0 / s.channel.alpha_db2.sqrt();
        let (snr_std, rest) = maps.split_at_mut(2 * m);
        let (snr_map, std_map) = snr_std.split_at_mut(m);
        fill_snr_std_maps(mean, var, s.threshold_db, inv_sd, snr_map, std_map);
        probability_above_f32_into(mean, var, s.threshold_db, &mut rest[..m]);
        for i in 0..m {
            maps[3 * m + i] = f32::from(u8::from(self.free_belief[i]));
            maps[4 * m + i] = f32::from(u8::from(measured_belief[i]));
        }
        (maps, self.map_stats(mean, var, truth_on_belief, truth_sq_sum))
    }

    /// The statistics of a belief's mean [dB] and variance [dB^2] maps against the truth over
    /// the free belief cells, O(M).
    pub(crate) fn map_stats(&self, mean: &[f64], var: &[f64], truth_on_belief: &[f64], truth_sq_sum: f64) -> MapStats {
        let (mut sum_var, mut sum_err2) = (0.0, 0.0);
        for (i, (&mu, &v)) in mean.iter().zip(var).enumerate() {
            if self.free_belief[i] {
                let e = mu - truth_on_belief[i];
                sum_var += v;
                sum_err2 += e * e;
            }
        }
        let n = self.n_free_belief as f64;
        MapStats {
            avg_var_db2: sum_var / n,
            mse_db2: sum_err2 / n,
            anmse: sum_var / truth_sq_sum,
            anmse_realized: sum_err2 / truth_sq_sum,
        }
    }

    /// The observation of a robot at `robot` after `t` steps with the maps of its belief and
    /// the base station's filter `kf`.
    pub(crate) fn observation(&self, maps: Vec<f32>, robot: Point, kf: &PacketDropKalman, t: usize) -> Observation {
        let s = &self.scenario;
        let (x0, x1) = self.truth_ws.x_bounds();
        let (y0, y1) = self.truth_ws.y_bounds();
        let r = self.normalised(robot);
        let robot_n = [clip(r[0], -1.0, 1.0), clip(r[1], -1.0, 1.0)];
        let target = s.task.has_target().then(|| {
            let (x, p) = kf.predict();
            let t = self.normalised(x);
            let (sx, sy) = (p[0][0].sqrt(), p[1][1].sqrt());
            let corr = if sx > 0.0 && sy > 0.0 { p[0][1] / (sx * sy) } else { 0.0 };
            [
                clip(t[0], -TARGET_POS_CLIP, TARGET_POS_CLIP),
                clip(t[1], -TARGET_POS_CLIP, TARGET_POS_CLIP),
                clip(sx / (0.5 * (x1 - x0)), 0.0, TARGET_STD_CLIP),
                clip(sy / (0.5 * (y1 - y0)), 0.0, TARGET_STD_CLIP),
                clip(corr, -1.0, 1.0),
                clip(2.0 * (x[0] - robot[0]) / (x1 - x0), -TARGET_REL_CLIP, TARGET_REL_CLIP),
                clip(2.0 * (x[1] - robot[1]) / (y1 - y0), -TARGET_REL_CLIP, TARGET_REL_CLIP),
            ]
        });
        let time = [clip(t as f64 / s.max_episode_steps as f64, 0.0, 1.0)];
        let gamma = if s.task == Task::CommAware { Some([clip(self.gamma.gamma(t), 0.0, GAMMA_CLIP)]) } else { None };
        Observation { maps, robot: robot_n, target, time, gamma }
    }

    /// `p` [m] mapped affinely from W onto [-1, 1]^2 (unclipped).
    pub(crate) fn normalised(&self, p: Point) -> [f64; 2] {
        let (x0, x1) = self.truth_ws.x_bounds();
        let (y0, y1) = self.truth_ws.y_bounds();
        [2.0 * (p[0] - x0) / (x1 - x0) - 1.0, 2.0 * (p[1] - y0) / (y1 - y0) - 1.0]
    }

    /// The shape and bounds of each observation entry, in the order of the Dict.
    pub fn observation_bounds(&self) -> Vec<ObsBounds> {
        let (h, w) = self.scenario.map_shape;
        let per = |v: [f32; N_MAPS]| v.iter().flat_map(|x| std::iter::repeat_n(*x, h * w)).collect::<Vec<f32>>();
        let maps = ObsBounds {
            name: "maps",
            shape: vec![N_MAPS, h, w],
            low: per([-SNR_CLIP, 0.0, 0.0, 0.0, 0.0]),
            high: per([SNR_CLIP, STD_CLIP, 1.0, 1.0, 1.0]),
        };
        let robot = ObsBounds { name: "robot", shape: vec![2], low: vec![-1.0; 2], high: vec![1.0; 2] };
        let mut out = vec![maps, robot];
        if self.scenario.task.has_target() {
            out.push(ObsBounds {
                name: "target",
                shape: vec![TARGET_LEN],
                low: vec![-TARGET_POS_CLIP, -TARGET_POS_CLIP, 0.0, 0.0, -1.0, -TARGET_REL_CLIP, -TARGET_REL_CLIP],
                high: vec![
                    TARGET_POS_CLIP,
                    TARGET_POS_CLIP,
                    TARGET_STD_CLIP,
                    TARGET_STD_CLIP,
                    1.0,
                    TARGET_REL_CLIP,
                    TARGET_REL_CLIP,
                ],
            });
        }
        out.push(ObsBounds { name: "time", shape: vec![1], low: vec![0.0], high: vec![1.0] });
        if self.scenario.task == Task::CommAware {
            out.push(ObsBounds { name: "gamma", shape: vec![1], low: vec![0.0], high: vec![GAMMA_CLIP] });
        }
        out
    }

    /// The greedy planner's decision for the current state, from the robot's belief only (its
    /// predictor and the filter's x^(t+1|t), never the truth), as an action: continuous
    /// u / u_max (clamped to [-1, 1]), discrete the nearest action (ties: the lower index).
    /// `objective` is a `planning::Objective` name; `"tot"` uses `gamma`, or the scenario's
    /// gamma(t) when `None`. The belief is read at truth-cell centres (module docs, step 2).
    pub fn planner_action(&self, objective: &str, gamma: Option<f64>) -> Result<Action> {
        self.planner_action_horizon(objective, gamma, &HorizonConfig::GREEDY)
    }

    /// [`Sim::planner_action`] of the receding-horizon planner ([`planning::plan_horizon`]):
    /// `horizon` steps looked ahead with the target predicted by the scenario's A, a beam of
    /// `beam_width` paths; horizon 1 is the greedy planner.
    pub fn planner_action_horizon(&self, objective: &str, gamma: Option<f64>, hz: &HorizonConfig) -> Result<Action> {
        let (ctx, objective) = self.plan_context(objective, gamma)?;
        let u = planning::plan_horizon(&ctx, objective, &self.planner, hz)?.u;
        Ok(action_for_control(&self.scenario, u))
    }

    /// [`Sim::planner_action_horizon`], or with a leaf `value` the action of the search that
    /// adds it to the final paths' objectives ([`Sim::planner_leaves`]'s): the one entry of
    /// the bindings and the batch, so that "value or not" is decided here once.
    pub fn planner_action_valued(
        &self,
        objective: &str,
        gamma: Option<f64>,
        hz: &HorizonConfig,
        value: Option<&LeafValue>,
    ) -> Result<Action> {
        match value {
            None => self.planner_action_horizon(objective, gamma, hz),
            Some(v) => Ok(self.planner_leaves(objective, gamma, hz, Some(v))?.0),
        }
    }

    /// The clairvoyant reference's action ([`planning::plan_horizon_clairvoyant`]): the beam
    /// search of [`Sim::planner_action_horizon`] given the truth ([`Sim::clairvoyance`]): the
    /// true P(connected) with `channel`, the target's true path with `target` (the belief's
    /// without). An analysis tool, not a policy: it reads the truth. It draws nothing from the
    /// episode's generators, so the episode is unchanged.
    pub fn clairvoyant_action(
        &self,
        objective: &str,
        gamma: Option<f64>,
        hz: &HorizonConfig,
        channel: bool,
        target: bool,
    ) -> Result<Action> {
        let hz = hz.validated()?;
        let (connected, targets) = self.clairvoyance(hz.horizon)?;
        let (ctx, objective) = self.plan_context(objective, gamma)?;
        let truth = planning::Clairvoyance {
            connected: channel.then_some(&connected[..]),
            targets: target.then_some(&targets[..]),
        };
        let u = planning::plan_horizon_clairvoyant(&ctx, objective, &self.planner, &hz, &truth)?.u;
        Ok(action_for_control(&self.scenario, u))
    }

    /// The truth of the next `horizon` steps, what decides them in [`Sim::step`]: per truth cell
    /// (row-major) whether a packet sent from it is received, 1{Y_dB(c) >= T} (deterministic
    /// given the true SNR, Eq. 14), and the target's true positions x(t+1), ..., x(t+horizon)
    /// [m]. The target's path is drawn step by step from the episode's target generator, here
    /// from a copy of it at the same position (`ChaCha8Rng` is not `Clone`: its serialised state,
    /// seed, stream and word position; the generator itself is not advanced), so it is exactly
    /// the path the episode's next steps will take, whatever the robot does.
    pub fn clairvoyance(&self, horizon: usize) -> Result<(Vec<bool>, Vec<Point>)> {
        let ep = self.episode()?;
        let threshold = self.scenario.threshold_db;
        let connected = ep.truth.snr_db().iter().map(|y| *y >= threshold).collect();
        let mut rng = ChaCha8Rng::deserialize_state(&ep.target_rng.serialize_state());
        let mut x = ep.target;
        let targets = (0..horizon)
            .map(|_| {
                x = self.target_model.step(x, &mut rng);
                x
            })
            .collect();
        Ok((connected, targets))
    }

    /// The planner's view of the current state (the robot's belief, read at truth-cell centres)
    /// and the named objective; `"tot"` with `gamma` `None` takes the scenario's gamma(t).
    fn plan_context(&self, objective: &str, gamma: Option<f64>) -> Result<(PlanContext<'_>, Objective)> {
        let ep = self.episode()?;
        let gamma = match (objective, gamma) {
            ("tot", None) => Some(self.gamma.gamma(ep.t)),
            (_, g) => g,
        };
        let objective = Objective::from_name(objective, gamma)?;
        Ok((self.belief_context(&ep.predictor, ep.robot, ep.kf.predict().0), objective))
    }

    /// The planners' context of a robot at `robot` [m] with the belief `predictor` (read at
    /// truth-cell centres) and the target prediction x^(t+1|t) `target_pred` [m], predicted on
    /// by the scenario's A: this sim's and every team robot's ([`crate::team`]).
    pub(crate) fn belief_context<'a>(
        &'a self,
        predictor: &'a ChannelPredictor,
        robot: Point,
        target_pred: Point,
    ) -> PlanContext<'a> {
        PlanContext {
            workspace: &self.truth_ws,
            predictor,
            robot,
            target_pred: Some(target_pred),
            sensing: &self.sensing,
            threshold_db: self.scenario.threshold_db,
            cells: Some(&self.truth_ws),
            target_a: Some(self.scenario.target_matrices().0),
        }
    }

    /// [`Sim::planner_action_horizon`] with the final paths' leaves
    /// ([`planning::plan_horizon_leaves`]): the action (of the best objective + `value`, or of
    /// the best objective without a value, bit for bit [`Sim::planner_action_horizon`]'s), the
    /// leaves in beam order with their first controls as actions, and the chosen leaf's index.
    pub fn planner_leaves(
        &self,
        objective: &str,
        gamma: Option<f64>,
        hz: &HorizonConfig,
        value: Option<&LeafValue>,
    ) -> Result<PlannerLeaves> {
        let (ctx, objective) = self.plan_context(objective, gamma)?;
        let ep = self.episode()?;
        let s = &self.scenario;
        let (_, process_cov, _) = s.target_matrices();
        let leaf = LeafContext {
            value,
            target_cov: ep.kf.p(),
            target_info: ep.kf.information(),
            process_cov,
            t: ep.t,
            max_steps: s.max_episode_steps,
        };
        let (plan, leaves, chosen) = planning::plan_horizon_leaves(&ctx, objective, &self.planner, hz, &leaf)?;
        let leaves = leaves.into_iter().map(|l| (l, action_for_control(s, l.u))).collect();
        Ok((action_for_control(s, plan.u), leaves, chosen))
    }

    /// The state for rendering.
    pub fn render_state(&self) -> Result<RenderState> {
        let ep = self.episode()?;
        let s = &self.scenario;
        let (mean, var) = ep.predictor.belief_maps()?;
        let p_connect = mean.iter().zip(&var).map(|(m, v)| probability_above(*m, *v, s.threshold_db)).collect();
        Ok(RenderState {
            truth_workspace: self.truth_ws.clone(),
            truth_snr_db: ep.truth.snr_db().to_vec(),
            map_shape: s.map_shape,
            std_db: var.iter().map(|v| v.sqrt()).collect(),
            mean_db: mean,
            p_connect,
            trajectory: ep.trajectory.clone(),
            measurements: ep.predictor.measurements().0.to_vec(),
            target: ep.target,
            target_estimate: ep.kf.x(),
            target_cov: ep.kf.p(),
            t: ep.t,
            predictor_theta: ep.predictor.theta(),
            predictor_alpha_db2: ep.predictor.alpha_db2(),
            predictor_beta_m: ep.predictor.beta_m(),
            predictor_noise_var_db2: ep.predictor.noise_var_db2(),
        })
    }
}

/// [`Sim::planner_leaves`]' result: the action, the final paths with their first controls as
/// actions, the chosen path's index.
pub type PlannerLeaves = (Action, Vec<(Leaf, Action)>, usize);

/// The action of the control `u` [m] (`||u|| <= u_max`): continuous u / u_max (clamped to
/// [-1, 1]), discrete the action whose control ([`Sim::control`]) is nearest u (ties: the lower
/// index).
pub(crate) fn action_for_control(s: &Scenario, u: [f64; 2]) -> Action {
    match s.action_type {
        ActionType::Continuous => {
            Action::Continuous([(u[0] / s.u_max_m).clamp(-1.0, 1.0), (u[1] / s.u_max_m).clamp(-1.0, 1.0)])
        }
        ActionType::Discrete => {
            let mut best = (0, f64::INFINITY);
            for i in 0..s.n_discrete_actions() {
                let c = discrete_control(s, i);
                let d = (c[0] - u[0]).hypot(c[1] - u[1]);
                if d < best.1 {
                    best = (i, d);
                }
            }
            Action::Discrete(best.0 as i64)
        }
    }
}

fn discrete_control(s: &Scenario, i: usize) -> [f64; 2] {
    if i == 0 {
        return [0.0, 0.0];
    }
    let (h, k) = ((i - 1) / s.n_speeds, (i - 1) % s.n_speeds);
    let speed = s.u_max_m * (k + 1) as f64 / s.n_speeds as f64;
    let angle = std::f64::consts::TAU * h as f64 / s.n_headings as f64;
    [speed * angle.cos(), speed * angle.sin()]
}

#[cfg(test)]
mod tests;
