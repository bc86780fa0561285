//! A team: N robots (1 <= N <= 8) over one base station's belief (the paper's "mobile
//! network", Sec. II-B: measurements "gathered ... cooperatively by a number of robots").
//!
//! # The information model
//! - **Links.** Every robot has its own link to the base station q_b: its packet of step t is
//!   received iff the true SNR at its position is >= T (Eq. 14), independently of the others'.
//! - **The station** keeps one channel predictor (kriging, Eq. 7-11) and one Kalman filter
//!   (Eq. 15). Only received packets reach it. A robot's packet carries its target observation
//!   z_i = x + v_i of the step and every channel measurement it has not delivered yet (its
//!   backlog, oldest first: the channel does not change in time, so a late measurement is as
//!   good as a fresh one; each is one incremental `ChannelPredictor::add`, in robot order, a
//!   cell the station already holds skipped). A dropped packet's target observation is lost
//!   (it describes x(t), which the filter has moved past). The filter fuses the step's received
//!   observations in information form (`PacketDropKalman::step_many`: the received robots'
//!   Lambda_i^-1 add).
//! - **The robots** hear the station without loss (the acknowledgement of Sec. III-B, here a
//!   broadcast; the station transmits with more power than a robot, so the uplink is the link
//!   that fails): each knows the station's filter and measurements. Robot i's belief is the
//!   station's predictor plus its own backlog: the station's predictor itself while the backlog
//!   is empty, otherwise the station's factor extended by the backlog as a block
//!   (`prediction::Extension`: the station's rows shared, not copied; each measurement the station
//!   receives is a rank-one downdate of the block, O(b M) for a backlog of b, instead of an `add`
//!   to a copy, O(k M)), dropped when its packet gets through. With one robot, and in scenarios
//!   that refit, the backlog belief is a private copy of the station's predictor (made when the
//!   first measurement is not delivered, then given every measurement the station receives and
//!   its own): one robot is then `Sim` bit for bit, and a refit re-estimates on the robot's own
//!   data. The two agree to rounding (a test). Its target belief is the station's filter
//!   (x^(t+1|t)). Its planner, its observation maps and its connection probabilities read this
//!   belief, never the truth nor the other robots' backlogs.
//! - **One step** (every robot acts at once, `Team::step`): each robot moves (as `Sim::step`,
//!   no collisions: point robots), reads its belief at its new truth cell (P(connected), the
//!   variance; before anything is delivered this step), measures the truth there; then the
//!   packets are delivered in robot order; then the target moves, every robot observes it, and
//!   the filter steps with the received observations.
//!
//! With N = 1 this is `Sim` bit for bit: the robot's belief (station + backlog) holds exactly the
//! robot's measurements in the same order, and the station adds the backlog in that order when
//! the packet gets through (a test; a scenario with `refit_every > 0` refits the station on what
//! it holds, so there the station may differ from the robot's belief, not the robot from `Sim`).
//!
//! # Rewards
//! The shared reward is the team's objective: target tracking and comm-aware the sum over the
//! robots of `Sim`'s per-robot terms (expected or realised information innovation: traces of
//! information add) or, with `neg_trace_p`, minus the station's tr P; channel learning the
//! decrease of the station's averaged variance over alpha^ (what the team knows is what the
//! station holds). The per-robot terms (`TeamStep::terms`) are `Sim`'s reward of each robot on
//! its own belief.
//!
//! Randomness: `rng::robot_stream(seed, ...)`: robot 0 draws its start (Episode) and sensing
//! noise (Sensing) from `Sim`'s streams, robot i > 0 from its own; the truth, the prior and the
//! target are `Sim`'s.

mod batch;
mod planning;
pub mod scenario;

use std::sync::OnceLock;

use rand::RngExt;
use rand::rngs::ChaCha8Rng;

pub use batch::{BatchTeam, BatchTeamStep, TeamReset};
pub use planning::TeamPlanner;
pub use scenario::{MAX_ROBOTS, TEAM_KEYS, TEAM_PRESETS, TeamScenario};

use crate::channel::{ChannelMap, MIN_BS_DISTANCE_M};
use crate::error::{CoreError, Result};
use crate::geometry::{Point, dist};
use crate::planning::max_info_trace;
use crate::prediction::{ChannelPredictor, Extension, probability_above};
use crate::rng::{Stream, robot_stream};
use crate::sim::{Action, Info, MapStats, Observation, RenderState, RewardMode, Sim, Task, check_target_finite, clip};
use crate::tracking::{Mat2, PacketDropKalman, sample_observation};

/// One robot's observation: `Sim`'s (maps of its belief, its position, the station's target
/// estimate relative to it, time, gamma) and the other robots' positions.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamObservation {
    /// As `Sim`'s observation, from this robot's belief.
    pub obs: Observation,
    /// The other robots' positions normalised to [-1, 1] per axis, in robot order without this
    /// one: (N - 1, 2) row-major.
    pub others: Vec<f32>,
}

/// The team's diagnostics of one step (the station's belief).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TeamInfo {
    /// tr P_x(t+1|t+1) at the station [m^2].
    pub trace_p: f64,
    /// ANMSE of the station's predictor over the free belief cells (as `Info::anmse`).
    pub anmse: f64,
    /// The realised ANMSE of the station's predictor.
    pub anmse_realized: f64,
    /// Mean squared prediction error of the station's predictor [dB^2].
    pub prediction_mse: f64,
    /// Channel measurements at the station.
    pub n_measurements: usize,
    /// Packets received this step.
    pub n_received: usize,
}

/// What [`Team::step`] returns.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamStep {
    /// One observation per robot.
    pub obs: Vec<TeamObservation>,
    /// The shared reward (module docs).
    pub reward: f64,
    /// Each robot's own term (`Sim`'s reward on its belief).
    pub terms: Vec<f64>,
    /// Each robot's `Sim` info (`anmse`, `n_measurements` of its own belief; `trace_p` the station's).
    pub infos: Vec<Info>,
    /// The station's.
    pub team: TeamInfo,
}

/// A channel measurement: truth cell, its centre [m], SNR [dB].
type Measurement = (usize, Point, f64);

/// A robot's belief while its backlog is not empty: the station's measurements plus the backlog.
#[derive(Debug)]
#[allow(clippy::large_enum_variant)] // at most one per robot
enum Private {
    /// A copy of the station's predictor made when the robot lost its link, given every
    /// measurement the station receives after that and the robot's own (one robot, and scenarios
    /// that refit: there the robot refits its own copy).
    Copy { predictor: ChannelPredictor, measured_belief: Vec<bool> },
    /// The station's predictor plus the backlog as a block of its factor (`Extension`: no copy,
    /// O(b M) per measurement the station receives instead of a full `add`). The whole belief as
    /// one predictor is made only when asked for (`Team::belief`, the planners) and then kept up:
    /// the private copy, bit for bit (the station's first `k0` measurements, then `log`, what the
    /// copy was given in its order), so the planners decide as on the copy.
    Block {
        ext: Extension,
        measured_belief: Vec<bool>,
        k0: usize,
        log: Vec<(Point, f64)>,
        /// The copy and the entries of `log` it holds.
        whole: OnceLock<(ChannelPredictor, usize)>,
    },
}

#[derive(Debug)]
struct Robot {
    pos: Point,
    trajectory: Vec<Point>,
    sensing_rng: ChaCha8Rng,
    backlog: Vec<Measurement>,
    private: Option<Private>,
    /// Statistics of its belief after the last step (its reward's "before").
    stats: MapStats,
}

#[derive(Debug)]
struct Episode {
    truth: ChannelMap,
    truth_on_belief: Vec<f64>,
    truth_sq_sum: f64,
    station: ChannelPredictor,
    measured_truth: Vec<bool>,
    measured_belief: Vec<bool>,
    stats: MapStats,
    robots: Vec<Robot>,
    target: Point,
    kf: PacketDropKalman,
    t: usize,
    target_rng: ChaCha8Rng,
}

impl Episode {
    /// Robot i's belief: predictor and its measured belief cells (a backlog block is made into one
    /// predictor on first use after each change).
    fn belief(&self, i: usize) -> (&ChannelPredictor, &[bool]) {
        match &self.robots[i].private {
            Some(Private::Copy { predictor, measured_belief }) => (predictor, measured_belief),
            Some(Private::Block { measured_belief, k0, log, whole, .. }) => {
                // Cannot fail: the copy's measurements, added as they were to the copy.
                let (p, _) = whole.get_or_init(|| {
                    let mut p = self.station.leading(*k0).expect("the station held k0 measurements");
                    for (q, y) in log {
                        p.add(*q, *y).expect("as to the copy");
                    }
                    (p, log.len())
                });
                (p, measured_belief)
            }
            None => (&self.station, &self.measured_belief),
        }
    }

    /// alpha of robot i's belief [dB^2].
    fn alpha_of(&self, i: usize) -> Result<f64> {
        match &self.robots[i].private {
            Some(Private::Copy { predictor, .. }) => Ok(predictor.alpha_db2()),
            Some(Private::Block { ext, .. }) => ext.alpha_db2(&self.station),
            None => Ok(self.station.alpha_db2()),
        }
    }

    /// Measurements of robot i's belief.
    fn n_measurements_of(&self, i: usize) -> usize {
        match &self.robots[i].private {
            Some(Private::Copy { predictor, .. }) => predictor.n_measurements(),
            Some(Private::Block { ext, .. }) => self.station.n_measurements() + ext.len(),
            None => self.station.n_measurements(),
        }
    }

    /// Whether robot i's belief holds truth cell `cell`.
    fn knows(&self, i: usize, cell: usize) -> bool {
        self.measured_truth[cell] || self.robots[i].backlog.iter().any(|m| m.0 == cell)
    }
}

/// One robot's move of a step, before any delivery.
struct Move {
    q: Point,
    moved: bool,
    m: Measurement,
    new: bool,
    var: f64,
    alpha_hat: f64,
    p_connect: f64,
    received: bool,
    /// `L^-1 r'(S, q)` of a block belief's prediction at q (`Extension::push_solved`).
    solved: Vec<f64>,
}

/// A generator that is never drawn from (it fills the moved-out slot of the single-robot episode).
fn stream_placeholder() -> ChaCha8Rng {
    rand::SeedableRng::seed_from_u64(0)
}

/// N robots, one base station (module docs). Build with [`Team::new`], start with [`Team::reset`].
#[derive(Debug)]
pub struct Team {
    /// The single-robot simulator of the scenario: its configuration, its reset (truth, prior,
    /// predictor, target, filter), its observation and control code.
    sim: Sim,
    scenario: TeamScenario,
    ep: Option<Episode>,
    /// Private beliefs as copies of the station's predictor (`Private::Copy`) rather than blocks
    /// over it: one robot (the single-robot `Sim` bit for bit) and scenarios that refit.
    private_copies: bool,
}

impl Team {
    /// A team for `scenario` (validated here).
    pub fn new(scenario: TeamScenario) -> Result<Self> {
        let scenario = scenario.validated()?;
        let sim = Sim::new(scenario.scenario.clone())?;
        let private_copies = scenario.n_robots == 1 || scenario.scenario.refit_every > 0;
        Ok(Self { sim, scenario, ep: None, private_copies })
    }

    /// A team of the same scenario with no episode (the workspaces and the truth source shared
    /// with `self`, as `Sim::replicate`).
    pub(crate) fn replicate(&self) -> Self {
        Self {
            sim: self.sim.replicate(),
            scenario: self.scenario.clone(),
            ep: None,
            private_copies: self.private_copies,
        }
    }

    /// The (validated) team scenario.
    pub fn scenario(&self) -> &TeamScenario {
        &self.scenario
    }

    /// The single-robot simulator of the scenario (configuration only: no episode).
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Number of robots N.
    pub fn n_robots(&self) -> usize {
        self.scenario.n_robots
    }

    /// Steps since the last reset.
    pub fn t(&self) -> usize {
        self.ep.as_ref().map_or(0, |e| e.t)
    }

    fn episode(&self) -> Result<&Episode> {
        self.ep.as_ref().ok_or_else(|| CoreError::InvalidState("call reset before step".into()))
    }

    /// The station's channel predictor.
    pub fn station(&self) -> Result<&ChannelPredictor> {
        Ok(&self.episode()?.station)
    }

    /// The station's filter.
    pub fn filter(&self) -> Result<&PacketDropKalman> {
        Ok(&self.episode()?.kf)
    }

    /// Robot `i`'s channel belief (the station's predictor while its backlog is empty).
    pub fn belief(&self, i: usize) -> Result<&ChannelPredictor> {
        self.check_robot(i)?;
        Ok(self.episode()?.belief(i).0)
    }

    /// Robot `i`'s undelivered measurements.
    pub fn backlog_len(&self, i: usize) -> Result<usize> {
        self.check_robot(i)?;
        Ok(self.episode()?.robots[i].backlog.len())
    }

    fn check_robot(&self, i: usize) -> Result<()> {
        if i >= self.n_robots() {
            return Err(CoreError::invalid("robot", format!("must be in 0..{}, got {i}", self.n_robots())));
        }
        Ok(())
    }

    /// The state for rendering: the truth, the station's belief maps, measurements and filter
    /// (`RenderState::trajectory` is robot 0's; every robot's is [`Team::trajectory`]).
    pub fn render_state(&self) -> Result<RenderState> {
        let ep = self.episode()?;
        let s = &self.sim.scenario;
        let (mean, var) = ep.station.belief_maps()?;
        let p_connect = mean.iter().zip(&var).map(|(m, v)| probability_above(*m, *v, s.threshold_db)).collect();
        Ok(RenderState {
            truth_workspace: self.sim.truth_ws.clone(),
            truth_snr_db: ep.truth.snr_db().to_vec(),
            map_shape: s.map_shape,
            std_db: var.iter().map(|v| v.sqrt()).collect(),
            mean_db: mean,
            p_connect,
            trajectory: ep.robots[0].trajectory.clone(),
            measurements: ep.station.measurements().0.to_vec(),
            target: ep.target,
            target_estimate: ep.kf.x(),
            target_cov: ep.kf.p(),
            t: ep.t,
            predictor_theta: ep.station.theta(),
            predictor_alpha_db2: ep.station.alpha_db2(),
            predictor_beta_m: ep.station.beta_m(),
            predictor_noise_var_db2: ep.station.noise_var_db2(),
        })
    }

    /// The robots' positions q_i(t) [m].
    pub fn positions(&self) -> Result<Vec<Point>> {
        Ok(self.episode()?.robots.iter().map(|r| r.pos).collect())
    }

    /// Robot `i`'s positions q_i(0..=t) [m].
    pub fn trajectory(&self, i: usize) -> Result<&[Point]> {
        self.check_robot(i)?;
        Ok(&self.episode()?.robots[i].trajectory)
    }

    /// The true target position x(t) [m].
    pub fn target(&self) -> Result<Point> {
        Ok(self.episode()?.target)
    }

    /// Starts an episode from `seed`: `Sim::reset` (truth, prior, predictor, robot 0, target,
    /// filter), then the other robots. Returns the observations, the robots' infos and the
    /// station's.
    pub fn reset(&mut self, seed: u64) -> Result<(Vec<TeamObservation>, Vec<Info>, TeamInfo)> {
        let n = self.n_robots();
        self.sim.reset(seed)?;
        let mut sim_ep = self.sim.ep.take().expect("reset just set it");
        let mut sensing_rng0 = Some(std::mem::replace(&mut sim_ep.sensing_rng, stream_placeholder()));
        // Sim's reset reserved one row per step. With backlog blocks (no private copies) the station
        // reserves N rows per step, so that it never re-lays out its belief rows within an episode
        // (pages of the reserve are mapped only when written); with private copies it grows by
        // doubling (a reserve of N rows per step would make every copy N times larger).
        let mut station = sim_ep.predictor;
        if !self.private_copies {
            station.reserve((n - 1) * self.sim.scenario.max_episode_steps);
        }
        let free = &self.sim.free_truth_cells;
        let mut robots = Vec::with_capacity(n);
        for i in 0..n {
            let pos = match (&self.scenario.robot_starts, i) {
                (Some(s), _) => s[i],
                (None, 0) => sim_ep.robot,
                (None, _) => self
                    .sim
                    .truth_ws
                    .cell_center(free[robot_stream(seed, Stream::Episode, i).random_range(0..free.len())]),
            };
            let sensing_rng = match sensing_rng0.take() {
                Some(r) => r,
                None => robot_stream(seed, Stream::Sensing, i),
            };
            robots.push(Robot {
                pos,
                trajectory: vec![pos],
                sensing_rng,
                backlog: Vec::new(),
                private: None,
                stats: MapStats { avg_var_db2: f64::NAN, mse_db2: f64::NAN, anmse: f64::NAN, anmse_realized: f64::NAN },
            });
        }
        let mut ep = Episode {
            truth: sim_ep.truth,
            truth_on_belief: sim_ep.truth_on_belief,
            truth_sq_sum: sim_ep.truth_sq_sum,
            station,
            measured_truth: sim_ep.measured_truth,
            measured_belief: sim_ep.measured_belief,
            stats: MapStats { avg_var_db2: f64::NAN, mse_db2: f64::NAN, anmse: f64::NAN, anmse_realized: f64::NAN },
            robots,
            target: sim_ep.target,
            kf: sim_ep.kf,
            t: 0,
            target_rng: sim_ep.target_rng,
        };
        let s = &self.sim.scenario;
        let mut infos = Vec::with_capacity(n);
        for r in &ep.robots {
            let cell = self.sim.truth_cell(r.pos);
            let (mean, var) = ep.station.predict(self.sim.truth_ws.cell_center(cell))?;
            infos.push(Info {
                received: ep.truth.snr_db()[cell] >= s.threshold_db,
                trace_p: ep.kf.trace_p(),
                expected_innovation: 0.0,
                realized_innovation: 0.0,
                p_connect: probability_above(mean, var, s.threshold_db),
                anmse: f64::NAN,
                anmse_realized: f64::NAN,
                prediction_mse: f64::NAN,
                n_measurements: ep.station.n_measurements(),
                moved: false,
            });
        }
        let (obs, team) = self.observe_all(&mut ep, &mut infos, 0)?;
        self.ep = Some(ep);
        Ok((obs, infos, team))
    }

    /// Every robot's observation, the beliefs' statistics (stored as the next step's
    /// "before"), and the station's info; fills the infos' belief fields.
    fn observe_all(
        &self,
        ep: &mut Episode,
        infos: &mut [Info],
        n_received: usize,
    ) -> Result<(Vec<TeamObservation>, TeamInfo)> {
        let sim = &self.sim;
        // The station's maps where a robot reads them, else only their statistics (the station's info).
        let (station_maps, station_stats) = if ep.robots.iter().any(|r| r.private.is_none()) {
            let (maps, stats) = sim.belief_maps(&ep.station, &ep.measured_belief, &ep.truth_on_belief, ep.truth_sq_sum);
            (Some(maps), stats)
        } else {
            let (mut mean, mut var) = (Vec::new(), Vec::new());
            ep.station.belief_maps_into(&mut mean, &mut var);
            (None, sim.map_stats(&mean, &var, &ep.truth_on_belief, ep.truth_sq_sum))
        };
        ep.stats = station_stats;
        let normalised: Vec<[f32; 2]> = ep
            .robots
            .iter()
            .map(|r| {
                let p = sim.normalised(r.pos);
                [clip(p[0], -1.0, 1.0), clip(p[1], -1.0, 1.0)]
            })
            .collect();
        let mut out = Vec::with_capacity(ep.robots.len());
        for (i, info) in infos.iter_mut().enumerate() {
            let (maps, stats) = match &ep.robots[i].private {
                Some(Private::Copy { predictor, measured_belief }) => {
                    sim.belief_maps(predictor, measured_belief, &ep.truth_on_belief, ep.truth_sq_sum)
                }
                Some(Private::Block { ext, measured_belief, .. }) => {
                    let (mut mean, mut var) = (Vec::new(), Vec::new());
                    ext.belief_maps_into(&ep.station, &mut mean, &mut var)?;
                    sim.maps_of(&mean, &var, measured_belief, &ep.truth_on_belief, ep.truth_sq_sum)
                }
                None => (station_maps.clone().expect("made where a robot reads the station"), station_stats),
            };
            info.n_measurements = ep.n_measurements_of(i);
            let r = &mut ep.robots[i];
            r.stats = stats;
            info.anmse = stats.anmse;
            info.anmse_realized = stats.anmse_realized;
            info.prediction_mse = stats.mse_db2;
            let others = normalised.iter().enumerate().filter(|(j, _)| *j != i).flat_map(|(_, p)| *p).collect();
            out.push(TeamObservation { obs: sim.observation(maps, r.pos, &ep.kf, ep.t), others });
        }
        let team = TeamInfo {
            trace_p: ep.kf.trace_p(),
            anmse: station_stats.anmse,
            anmse_realized: station_stats.anmse_realized,
            prediction_mse: station_stats.mse_db2,
            n_measurements: ep.station.n_measurements(),
            n_received,
        };
        Ok((out, team))
    }

    /// One step of every robot (`actions[i]` is robot i's, as `Sim::step`'s); see the module docs.
    pub fn step(&mut self, actions: &[Action]) -> Result<TeamStep> {
        let n = self.n_robots();
        if actions.len() != n {
            return Err(CoreError::invalid(
                "actions",
                format!("must have one action per robot ({n}), got {}", actions.len()),
            ));
        }
        let us = actions.iter().map(|a| self.sim.control(*a)).collect::<Result<Vec<_>>>()?;
        let mut ep = self.ep.take().ok_or_else(|| CoreError::InvalidState("call reset before step".into()))?;
        let out = self.step_episode(&mut ep, &us);
        if out.is_ok() {
            self.ep = Some(ep);
        }
        // On error the episode is dropped: its state is partly stepped (call reset).
        out
    }

    fn step_episode(&self, ep: &mut Episode, us: &[[f64; 2]]) -> Result<TeamStep> {
        let sim = &self.sim;
        let s = &sim.scenario;
        let n = us.len();
        let (x_pred, _) = ep.kf.predict();
        let tr_max = max_info_trace(&sim.sensing);
        let gamma = sim.gamma.gamma(ep.t);
        let station_alpha = ep.station.alpha_db2();
        let station_before = ep.stats;

        // Each robot moves, reads its belief at its new cell (before any delivery of this
        // step) and measures the truth there.
        let mut moves = Vec::with_capacity(n);
        for (i, u) in us.iter().enumerate() {
            let q = ep.robots[i].pos;
            let cand = [q[0] + u[0], q[1] + u[1]];
            let moved = (u[0] != 0.0 || u[1] != 0.0)
                && sim.truth_ws.is_free(cand)
                && dist(cand, s.base_station) >= MIN_BS_DISTANCE_M;
            let q = if moved { cand } else { q };
            let cell = sim.truth_cell(q);
            let c = sim.truth_ws.cell_center(cell);
            let y = ep.truth.snr_db()[cell];
            moves.push(Move {
                q,
                moved,
                m: (cell, c, y),
                new: !ep.knows(i, cell),
                var: f64::NAN,
                alpha_hat: ep.alpha_of(i)?,
                p_connect: f64::NAN,
                received: y >= s.threshold_db,
                solved: Vec::new(),
            });
        }
        // The first robot to deliver, if it reads the station's belief and brings a new
        // measurement, predicts and adds in one pass over the factor (`predict_then_add`, the
        // results of the two calls bit for bit), as `Sim::step`. The other robots that read the
        // station's belief predict in one call (one pass for up to four points), before any
        // delivery; those with a private belief each on its own.
        let first = moves.iter().position(|m| m.received).filter(|&i| ep.robots[i].private.is_none() && moves[i].new);
        let on_station: Vec<usize> = (0..n).filter(|&i| ep.robots[i].private.is_none() && Some(i) != first).collect();
        let centres: Vec<Point> = on_station.iter().map(|&i| moves[i].m.1).collect();
        let mut predicted = vec![(f64::NAN, f64::NAN); n];
        if !centres.is_empty() {
            // With the solves kept: a robot whose packet drops goes on with its own in its first
            // backlog block (one solve, as `Sim`'s).
            let ((mean, var), ws) = ep.station.predict_solved(&centres)?;
            for ((k, &i), w) in on_station.iter().enumerate().zip(ws) {
                predicted[i] = (mean[k], var[k]);
                moves[i].solved = w;
            }
        }
        for (i, p) in predicted.iter_mut().enumerate() {
            match &ep.robots[i].private {
                Some(Private::Copy { predictor, .. }) => *p = predictor.predict(moves[i].m.1)?,
                Some(Private::Block { ext, .. }) => {
                    // Its solve goes on to its own add after the deliveries (one solve, as `Sim`'s).
                    let (out, ws) = ext.predict_solved(&ep.station, moves[i].m.1)?;
                    *p = out;
                    moves[i].solved = ws;
                }
                None => {}
            }
        }

        // The packets, in robot order: a received one delivers the backlog and the new
        // measurement to the station.
        let mut delivered: Vec<Measurement> = Vec::new();
        for (i, mv) in moves.iter().enumerate() {
            if !mv.received {
                continue;
            }
            let r = &mut ep.robots[i];
            let mut packet = std::mem::take(&mut r.backlog);
            r.private = None;
            if Some(i) == first {
                let (_, c, y) = mv.m;
                predicted[i] = ep.station.predict_then_add(c, Some((c, y)))?;
                ep.measured_truth[mv.m.0] = true;
                if let Some(b) = sim.belief_ws.cell_of(c) {
                    ep.measured_belief[b] = true;
                }
                delivered.push(mv.m);
                continue;
            }
            if mv.new {
                packet.push(mv.m);
            }
            for m in packet {
                if !ep.measured_truth[m.0] {
                    ep.station.add(m.1, m.2)?;
                    ep.measured_truth[m.0] = true;
                    if let Some(b) = sim.belief_ws.cell_of(m.1) {
                        ep.measured_belief[b] = true;
                    }
                    delivered.push(m);
                }
            }
        }
        for (mv, &(mean, var)) in moves.iter_mut().zip(&predicted) {
            mv.var = var;
            mv.p_connect = probability_above(mean, var, s.threshold_db);
        }
        // A robot whose packet was dropped: its belief gets what the station received and its
        // own new measurement, which joins its backlog.
        for (i, mv) in moves.iter_mut().enumerate() {
            if mv.received {
                continue;
            }
            let (measured_truth, measured_belief, station) = (&ep.measured_truth, &ep.measured_belief, &ep.station);
            let r = &mut ep.robots[i];
            match &mut r.private {
                Some(Private::Copy { predictor, measured_belief }) => {
                    for m in &delivered {
                        if !r.backlog.iter().any(|b| b.0 == m.0) {
                            predictor.add(m.1, m.2)?;
                            if let Some(b) = sim.belief_ws.cell_of(m.1) {
                                measured_belief[b] = true;
                            }
                        }
                    }
                }
                Some(Private::Block { ext, log, .. }) => {
                    ext.sync(station)?;
                    log.extend(delivered.iter().filter(|m| !r.backlog.iter().any(|b| b.0 == m.0)).map(|m| (m.1, m.2)));
                }
                None => {}
            }
            // Not new any more if another robot delivered the same cell this step.
            if mv.new && !measured_truth[mv.m.0] {
                if r.private.is_none() {
                    r.private = Some(if self.private_copies {
                        Private::Copy { predictor: station.clone(), measured_belief: measured_belief.clone() }
                    } else {
                        let (ext, k0) = (Extension::new(station)?, station.n_measurements());
                        let (measured_belief, log, whole) = (Vec::new(), Vec::new(), OnceLock::new());
                        Private::Block { ext, measured_belief, k0, log, whole }
                    });
                }
                match r.private.as_mut().expect("set above") {
                    Private::Copy { predictor, measured_belief } => {
                        predictor.add(mv.m.1, mv.m.2)?;
                        if let Some(b) = sim.belief_ws.cell_of(mv.m.1) {
                            measured_belief[b] = true;
                        }
                    }
                    Private::Block { ext, log, .. } => {
                        ext.push_solved(station, mv.m.1, mv.m.2, std::mem::take(&mut mv.solved))?;
                        log.push((mv.m.1, mv.m.2));
                    }
                }
                r.backlog.push(mv.m);
            }
            if let Some(Private::Block { measured_belief: mine, log, whole, .. }) = &mut r.private {
                // The station's cells and the backlog's.
                mine.clone_from(measured_belief);
                for m in &r.backlog {
                    if let Some(b) = sim.belief_ws.cell_of(m.1) {
                        mine[b] = true;
                    }
                }
                // A copy once asked for is kept up, as the copy was.
                if let Some((p, applied)) = whole.get_mut() {
                    for (q, y) in &log[*applied..] {
                        p.add(*q, *y)?;
                    }
                    *applied = log.len();
                }
            }
        }
        if s.refit_every > 0 && (ep.t + 1) % s.refit_every == 0 {
            ep.station.refit()?;
            for r in &mut ep.robots {
                match &mut r.private {
                    Some(Private::Copy { predictor, .. }) => predictor.refit()?,
                    Some(Private::Block { .. }) => unreachable!("a scenario that refits keeps private copies"),
                    None => {}
                }
            }
        }

        // The target moves; every robot observes it; the station fuses the received observations.
        ep.target = sim.target_model.step(ep.target, &mut ep.target_rng);
        let mut observations: Vec<(Point, Mat2, bool)> = Vec::with_capacity(n);
        for (r, mv) in ep.robots.iter_mut().zip(&moves) {
            let lambda = sim.sensing.noise_cov(mv.q, ep.target);
            observations.push((sample_observation(ep.target, lambda, &mut r.sensing_rng)?, lambda, mv.received));
        }
        ep.kf.step_many(&observations)?;
        check_target_finite(ep.target, &ep.kf, ep.t + 1, s.max_episode_steps)?;
        for (r, mv) in ep.robots.iter_mut().zip(&moves) {
            r.pos = mv.q;
            r.trajectory.push(mv.q);
        }
        ep.t += 1;
        let trace_p = ep.kf.trace_p();

        let befores: Vec<MapStats> = ep.robots.iter().map(|r| r.stats).collect();
        let mut infos: Vec<Info> = moves
            .iter()
            .map(|mv| Info {
                received: mv.received,
                trace_p,
                expected_innovation: mv.p_connect * sim.sensing.info_trace(mv.q, x_pred),
                realized_innovation: if mv.received { sim.sensing.info_trace(mv.q, ep.target) } else { 0.0 },
                p_connect: mv.p_connect,
                anmse: f64::NAN,
                anmse_realized: f64::NAN,
                prediction_mse: f64::NAN,
                n_measurements: 0,
                moved: mv.moved,
            })
            .collect();
        let n_received = moves.iter().filter(|m| m.received).count();
        let (obs, team) = self.observe_all(ep, &mut infos, n_received)?;
        let terms: Vec<f64> = (0..n)
            .map(|i| {
                let (mv, info, before, after) = (&moves[i], &infos[i], &befores[i], &ep.robots[i].stats);
                let tracking = match s.reward_mode {
                    RewardMode::Expected => info.expected_innovation / tr_max,
                    RewardMode::Realized => info.realized_innovation / tr_max,
                    RewardMode::NegTraceP => -trace_p,
                };
                match s.task {
                    Task::ChannelLearning => match s.reward_mode {
                        RewardMode::Realized => (before.mse_db2 - after.mse_db2) / mv.alpha_hat,
                        _ => (before.avg_var_db2 - after.avg_var_db2) / mv.alpha_hat,
                    },
                    Task::TargetTracking => tracking,
                    Task::CommAware => tracking + gamma * mv.var / mv.alpha_hat,
                }
            })
            .collect();
        let reward = match (s.task, s.reward_mode) {
            (Task::ChannelLearning, RewardMode::Realized) => {
                (station_before.mse_db2 - ep.stats.mse_db2) / station_alpha
            }
            (Task::ChannelLearning, _) => (station_before.avg_var_db2 - ep.stats.avg_var_db2) / station_alpha,
            // Minus the station's tr P once, plus the robots' comm-aware channel terms.
            (_, RewardMode::NegTraceP) => -trace_p + terms.iter().map(|t| t + trace_p).sum::<f64>(),
            _ => terms.iter().sum(),
        };
        Ok(TeamStep { obs, reward, terms, infos, team })
    }
}

#[cfg(test)]
mod tests;
