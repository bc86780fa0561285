//! The lawnmower planner ([`planning::lawnmower`](crate::planning::lawnmower)) of a scenario,
//! driven by observations as a policy is: the robot's position read from the observation's
//! `robot` entry, a new sweep at each episode's start (`time` = 0), the control mapped into the
//! action space ([`action_for_control`]). One planner per sub-environment of a batch.

use super::{Action, Scenario, action_for_control};
use crate::error::{CoreError, Result};
use crate::geometry::Point;
use crate::planning::{Lawnmower, LawnmowerConfig, Sweep};

/// The lawnmower policy of `num_envs` robots of one scenario.
#[derive(Debug, Clone)]
pub struct LawnmowerPolicy {
    scenario: Scenario,
    mowers: Vec<Lawnmower>,
}

impl LawnmowerPolicy {
    /// The sweep of `scenario`: its workspace bounds, u_max and the path budget
    /// `max_episode_steps * u_max`.
    pub fn config(scenario: &Scenario) -> LawnmowerConfig {
        LawnmowerConfig {
            x_m: scenario.x_m,
            y_m: scenario.y_m,
            u_max_m: scenario.u_max_m,
            budget_m: scenario.max_episode_steps as f64 * scenario.u_max_m,
        }
    }

    /// A policy for `num_envs` >= 1 robots of the (validated) `scenario`.
    pub fn new(scenario: &Scenario, num_envs: usize) -> Result<Self> {
        let scenario = scenario.clone().validated()?;
        if num_envs == 0 {
            return Err(CoreError::invalid("num_envs", "must be >= 1, got 0"));
        }
        let mower = Lawnmower::new(Self::config(&scenario))?;
        Ok(Self { scenario, mowers: vec![mower; num_envs] })
    }

    /// Number of robots.
    pub fn num_envs(&self) -> usize {
        self.mowers.len()
    }

    /// Forgets every sweep (the next actions plan new ones).
    pub fn reset(&mut self) {
        self.mowers.iter_mut().for_each(Lawnmower::reset);
    }

    /// The sweep's waypoints from `start` [m] (the first is `start`).
    pub fn plan(&self, start: Point) -> Result<Vec<Point>> {
        Ok(Sweep::plan(&Self::config(&self.scenario), start)?.waypoints().to_vec())
    }

    /// The actions of the robots from their observations: `robot[i]` the normalised position,
    /// `time[i]` the elapsed fraction of the episode (0 starts a new sweep).
    pub fn actions(&mut self, robot: &[[f64; 2]], time: &[f64]) -> Result<Vec<Action>> {
        let n = self.mowers.len();
        if robot.len() != n {
            return Err(CoreError::invalid("robot", format!("must hold {n} positions, got {}", robot.len())));
        }
        if time.len() != n {
            return Err(CoreError::invalid("time", format!("must hold {n} values, got {}", time.len())));
        }
        let mut out = Vec::with_capacity(n);
        for ((mower, r), t) in self.mowers.iter_mut().zip(robot).zip(time) {
            let u = mower.control(position(&self.scenario, *r), *t == 0.0)?;
            out.push(action_for_control(&self.scenario, u));
        }
        Ok(out)
    }
}

/// The position [m] of an observation's `robot` entry r = 2 (q - lo) / (hi - lo) - 1:
/// q = lo + (r + 1) / 2 (hi - lo), per axis.
fn position(s: &Scenario, r: [f64; 2]) -> Point {
    let (x, y) = (s.x_m, s.y_m);
    [x.0 + 0.5 * (r[0] + 1.0) * (x.1 - x.0), y.0 + 0.5 * (r[1] + 1.0) * (y.1 - y.0)]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Sim;

    #[test]
    fn the_policy_sweeps_an_episode_of_the_sim() {
        let s = Scenario::preset("paper_learning")
            .unwrap()
            .with_overrides([("max_episode_steps", crate::sim::Value::Int(60))]);
        let s = s.unwrap();
        let mut sim = Sim::new(s.clone()).unwrap();
        let mut policy = LawnmowerPolicy::new(&s, 1).unwrap();
        let (mut obs, _) = sim.reset(7).unwrap();
        let mut moved = 0;
        for _ in 0..60 {
            let robot = [f64::from(obs.robot[0]), f64::from(obs.robot[1])];
            let a = policy.actions(&[robot], &[f64::from(obs.time[0])]).unwrap()[0];
            let Action::Continuous(u) = a else { panic!("{a:?}") };
            assert!(u[0].hypot(u[1]) <= 1.0 + 1e-12);
            let st = sim.step(a).unwrap();
            moved += usize::from(st.info.moved);
            obs = st.obs;
        }
        assert!(moved > 55, "{moved}");
        let e = policy.actions(&[[0.0, 0.0]; 2], &[0.0; 2]).unwrap_err().to_string();
        assert!(e.contains("robot"), "{e}");
        let e = policy.actions(&[[0.0, 0.0]], &[]).unwrap_err().to_string();
        assert!(e.contains("time"), "{e}");
        assert!(LawnmowerPolicy::new(&s, 0).unwrap_err().to_string().contains("num_envs"));
        assert_eq!(policy.plan([5.0, 5.0]).unwrap()[0], [5.0, 5.0]);
    }
}
