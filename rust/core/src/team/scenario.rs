//! [`TeamScenario`]: a [`Scenario`] plus the team (how many robots, where they start), and the
//! team presets.
//!
//! | preset | base | robots | what it tests |
//! |---|---|---|---|
//! | `team_tracking` | `paper_tracking` | 2, deployed together at (27, 20) and (27, 21) m | target at (20, 20), well inside the connected disc: only the view geometry matters |
//! | `team_split` | `tracking_orbit`, q_b moved to (8.1, 0.1) m | 2, at (10, +-0.5) m | the target's orbit crosses the dead zone on the far side of q_b |
//! | `team_learning` | `paper_learning` | 3, random starts | channel learning: three robots share one map |
//!
//! Why (the presets were designed before any team planner was measured on them):
//! - `team_tracking`: the paper's channel and sensing model (Fig. 7: eta 0.05, eps 0.01 m^2,
//!   rho = 5). rho = 5 makes the sensing anisotropic: one observation from the sweet spot
//!   carries information 1 / eps = 100 m^-2 along the line of sight and 20 m^-2 across it, so two
//!   robots side by side (parallel lines of sight) add 200 and 40, two at right angles 120 and
//!   120; with Theta = 0.04 I m^2 the steady-state tr P of the first is 0.0219 m^2, of the second
//!   0.0142 m^2 (35 % less; one robot: 0.0373 m^2). The target starts 14 m from q_b, so the whole
//!   sweet-spot ring (5 m around it, at most 19 m from q_b against the 25 m connected disc) is
//!   connected on average: the question is only where on the ring each robot sits. The robots
//!   are deployed together, 7 m from the target, so that the approach (where tr P is large and
//!   no planner can do much) is short and the same for every planner: planners blind to each
//!   other then head for the same point of the ring.
//! - `team_split`: `tracking_orbit`'s orbit (15 m around the origin), slowed to 0.05 rad per
//!   step (0.75 m per step, below u_max = 1 m, so a robot can follow), with the base station
//!   moved off the orbit's centre to (8.1, 0.1): the orbit passes 6.9 m from q_b on the near
//!   side and 23.1 m on the far side, beyond the ~17 m connected disc of T = -50 dB, so for
//!   about half of each 126-step period the target is in a dead zone. A robot that follows it
//!   there is disconnected (its observations are lost); one that holds a connected view sees it
//!   from further away (larger g(r)). Which split pays is what the preset asks.
//! - `team_learning`: `paper_learning` (Figs. 3-6) with three robots from random free cells
//!   (robot 0 starts where the single robot of `paper_learning` starts on the same seed), so
//!   that N = 3 and N = 1 compare on the same seeds; 200 steps, the paper's horizon.
use crate::error::{CoreError, Result};
use crate::geometry::{Point, dist};
use crate::sim::scenario::{Scenario, Task, Value};
use crate::sim::validation::unknown_key;
use crate::sim::value::float_list;

/// The largest team.
pub const MAX_ROBOTS: usize = 8;

/// Names of the team presets (every single-robot preset is also a team preset, with one robot).
pub const TEAM_PRESETS: [&str; 3] = ["team_tracking", "team_split", "team_learning"];

/// The keys of a team beyond [`Scenario::KEYS`].
pub const TEAM_KEYS: [&str; 2] = ["n_robots", "robot_starts"];

/// A team's scenario: the single-robot [`Scenario`] (workspace, channel, target, sensing, robot
/// dynamics, shared by every robot) and the team.
#[derive(Debug, Clone, PartialEq)]
pub struct TeamScenario {
    /// Everything but the team.
    pub scenario: Scenario,
    /// Number of robots N, 1..=[`MAX_ROBOTS`].
    pub n_robots: usize,
    /// Start of each robot [m]; `None`: robot 0 at the scenario's `robot_start` (or a random free
    /// cell, as the single robot), the others in random free cells (each its own stream).
    pub robot_starts: Option<Vec<Point>>,
}

impl TeamScenario {
    /// A preset by name: one of [`TEAM_PRESETS`] (module docs), or a single-robot preset with
    /// `n_robots = 1`.
    pub fn preset(name: &str) -> Result<Self> {
        let team = |base: &str, n: usize, starts: Option<Vec<Point>>| -> Result<Self> {
            Ok(Self { scenario: Scenario::preset(base)?, n_robots: n, robot_starts: starts })
        };
        match name {
            "team_tracking" => {
                let mut t = team("paper_tracking", 2, Some(vec![[27.0, 20.0], [27.0, 21.0]]))?;
                t.scenario.target_x0 = [20.0, 20.0];
                Ok(t)
            }
            "team_split" => {
                let mut t = team("tracking_orbit", 2, Some(vec![[10.0, 0.5], [10.0, -0.5]]))?;
                t.scenario.base_station = [8.1, 0.1];
                let (sin, cos) = 0.05f64.sin_cos();
                t.scenario.target_a = [cos, -sin, sin, cos];
                Ok(t)
            }
            "team_learning" => team("paper_learning", 3, None),
            _ => Scenario::preset(name).map(|s| Self { scenario: s, n_robots: 1, robot_starts: None }).map_err(|e| {
                match e {
                    CoreError::InvalidParameter { name: n, reason } => {
                        CoreError::invalid(n, format!("{reason} or one of the team presets {TEAM_PRESETS:?}"))
                    }
                    e => e,
                }
            }),
        }
    }

    /// Applies `key = value` overrides in order ([`TEAM_KEYS`] and [`Scenario::KEYS`]), then
    /// validates.
    pub fn with_overrides<K: AsRef<str>>(mut self, overrides: impl IntoIterator<Item = (K, Value)>) -> Result<Self> {
        for (k, v) in overrides {
            self.set(k.as_ref(), &v)?;
        }
        self.validated()
    }

    /// Sets one key.
    pub fn set(&mut self, key: &str, v: &Value) -> Result<()> {
        match key {
            "n_robots" => self.n_robots = v.count(key)?,
            "robot_starts" => {
                self.robot_starts = if *v == Value::None {
                    None
                } else {
                    let (shape, data) = v.floats(key)?;
                    if shape.len() != 2 || shape[1] != 2 {
                        return Err(CoreError::invalid(key, format!("must be N points (N, 2), got shape {shape:?}")));
                    }
                    Some(data.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
                }
            }
            _ if Scenario::KEYS.contains(&key) => self.scenario.set(key, v)?,
            _ => {
                let all: Vec<&str> = TEAM_KEYS.iter().chain(Scenario::KEYS.iter()).copied().collect();
                return Err(unknown_key(key, &all));
            }
        }
        Ok(())
    }

    /// Every field as `(key, value)`: the scenario's, then the team's.
    pub fn to_values(&self) -> Vec<(&'static str, Value)> {
        let mut out = self.scenario.to_values();
        out.push(("n_robots", Value::Int(self.n_robots as i64)));
        out.push((
            "robot_starts",
            self.robot_starts.as_ref().map_or(Value::None, |s| Value::List(s.iter().map(|p| float_list(p)).collect())),
        ));
        out
    }

    /// Checks every field (the scenario's by [`Scenario::validated`]).
    pub fn validated(self) -> Result<Self> {
        let scenario = self.scenario.validated()?;
        if !(1..=MAX_ROBOTS).contains(&self.n_robots) {
            return Err(CoreError::invalid("n_robots", format!("must be in 1..={MAX_ROBOTS}, got {}", self.n_robots)));
        }
        if let Some(starts) = &self.robot_starts {
            if starts.len() != self.n_robots {
                return Err(CoreError::invalid(
                    "robot_starts",
                    format!("must have one start per robot ({}), got {}", self.n_robots, starts.len()),
                ));
            }
            let ws = scenario.truth_workspace()?;
            for (i, p) in starts.iter().enumerate() {
                ws.check_free(&format!("robot_starts[{i}]"), *p)?;
                if dist(*p, scenario.base_station) < crate::channel::MIN_BS_DISTANCE_M {
                    return Err(CoreError::invalid(format!("robot_starts[{i}]"), "is at the base station"));
                }
            }
        }
        Ok(Self { scenario, ..self })
    }

    /// The task of the team's scenario.
    pub fn task(&self) -> Task {
        self.scenario.task
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn team_presets_validate_and_round_trip() {
        for name in TEAM_PRESETS.iter().chain(["paper_tracking"].iter()) {
            let t = TeamScenario::preset(name).unwrap().validated().unwrap();
            let back = TeamScenario::preset("paper_learning").unwrap().with_overrides(t.to_values()).unwrap();
            assert_eq!(back, t, "{name}");
        }
        let t = TeamScenario::preset("team_tracking").unwrap();
        assert_eq!((t.n_robots, t.scenario.rho, t.scenario.channel.alpha_db2), (2, 5.0, 2.0));
        // The whole sweet-spot ring lies inside the connected disc (25.3 m).
        assert!(dist(t.scenario.target_x0, t.scenario.base_station) + t.scenario.r_s_m < 25.0);
        let s = TeamScenario::preset("team_split").unwrap().scenario;
        let r_conn = 10f64.powf((s.channel.k_db - s.threshold_db) / (10.0 * s.channel.n_pl));
        let (near, far) = (dist([15.0, 0.0], s.base_station), dist([-15.0, 0.0], s.base_station));
        assert!(near < r_conn && far > r_conn + 5.0, "{near} {far} {r_conn}");
        assert_eq!(TeamScenario::preset("team_learning").unwrap().n_robots, 3);
    }

    #[test]
    fn bad_team_keys_are_named() {
        let base = || TeamScenario::preset("team_tracking").unwrap();
        let err = |k: &str, v: Value| base().with_overrides([(k, v)]).unwrap_err().to_string();
        assert!(err("n_robots", Value::Int(0)).contains("n_robots"));
        assert!(err("n_robots", Value::Int(9)).contains("n_robots"));
        assert!(err("n_robots", Value::Int(3)).contains("robot_starts")); // two starts for three robots
        assert!(err("robot_starts", float_list(&[1.0, 2.0, 3.0])).contains("robot_starts"));
        assert!(
            err("robot_starts", Value::List(vec![float_list(&[1.0, 2.0]), float_list(&[60.0, 2.0])]))
                .contains("robot_starts[1]")
        );
        assert!(err("n_robot", Value::Int(2)).contains("did you mean \"n_robots\"?"));
        assert!(err("alpha", Value::Float(-1.0)).contains("alpha"));
        assert!(TeamScenario::preset("team_x").unwrap_err().to_string().contains("team_tracking"));
    }
}
