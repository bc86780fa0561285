//! The scenario presets: the paper's (Figs. 2-9) and two tracking benchmarks, the one place
//! where the scenario numbers live (the base preset takes the channel, the threshold, the
//! sensing model and the planner's candidates from the library defaults, which are the paper's).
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
use super::scenario::{ActionType, RewardMode, Scenario, Task};
use crate::channel::{ChannelParams, Fading};
use crate::error::{CoreError, Result};
use crate::planning::{DEFAULT_THRESHOLD_DB, PlannerConfig};
use crate::tracking::SensingModel;

/// The preset a [`Scenario`] starts from when none is named, and the base of the others.
pub const BASE_PRESET: &str = "paper_learning";

impl Task {
    /// The preset an environment of this task uses when none is named: `paper_learning`
    /// (Figs. 3-6) for channel learning, `paper_tracking` (Figs. 7-9) for the tracking tasks.
    pub fn default_preset(self) -> &'static str {
        match self {
            Self::ChannelLearning => BASE_PRESET,
            Self::TargetTracking | Self::CommAware => "paper_tracking",
        }
    }
}

/// Names of the presets, in a fixed order.
pub const PRESETS: [&str; 5] = ["paper_fig2", "paper_learning", "paper_tracking", "tracking_wall", "tracking_orbit"];

impl Scenario {
    /// The paper's learning scenario (Figs. 3-6), the base of the other presets. Its channel,
    /// threshold, sensing model and planner candidates are the library defaults
    /// (`ChannelParams::DEFAULT`, `DEFAULT_THRESHOLD_DB`, `SensingModel::DEFAULT`,
    /// `PlannerConfig::DEFAULT`), which are the paper's values.
    fn paper_learning() -> Self {
        Self {
            task: Task::ChannelLearning,
            x_m: (0.0, 50.0),
            y_m: (0.0, 50.0),
            resolution_m: 0.5,
            obstacles: Vec::new(),
            map_shape: (32, 32),
            base_station: [30.0, 30.0],
            channel: ChannelParams::DEFAULT,
            threshold_db: DEFAULT_THRESHOLD_DB,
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
            eta: SensingModel::DEFAULT.eta,
            eps: SensingModel::DEFAULT.eps,
            rho: SensingModel::DEFAULT.rho,
            r_s_m: SensingModel::DEFAULT.r_s_m,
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
            planner_headings: PlannerConfig::DEFAULT.n_headings,
            planner_radii: PlannerConfig::DEFAULT.n_radii,
            planner_refine: PlannerConfig::DEFAULT.refine,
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::dist;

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
    fn every_task_has_a_default_preset() {
        assert_eq!(Scenario::preset(BASE_PRESET).unwrap(), Scenario::paper_learning());
        for task in Task::ALL {
            let s = Scenario::preset(task.default_preset()).unwrap();
            assert_eq!(s.task.has_target(), task.has_target(), "{task:?}");
        }
    }

    #[test]
    fn the_tracking_target_starts_just_outside_the_connected_disc() {
        let t = Scenario::preset("paper_tracking").unwrap();
        let r_conn = 10f64.powf((t.channel.k_db - t.threshold_db) / (10.0 * t.channel.n_pl));
        assert!((r_conn - 25.3).abs() < 0.1);
        let d = dist(t.target_x0, t.base_station);
        assert!(d > r_conn && d < r_conn + 1.0, "target at {d} m, disc radius {r_conn} m");
    }
}
