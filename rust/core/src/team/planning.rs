//! The team's baseline planners: every robot decides from its own belief (the station's plus
//! its backlog, module docs of [`super`]), replanning every step.
//!
//! | planner | robot i maximises | knows of the others |
//! |---|---|---|
//! | [`TeamPlanner::Independent`] | the single-robot objective (`planning::plan_horizon`, any objective and horizon) | nothing |
//! | [`TeamPlanner::Sequential`] | the team objective given robots 0..i-1's chosen next positions | their next positions and P(connected) |
//! | [`TeamPlanner::Sequential`], `"trace_p"`, horizon H > 1 | the team objective summed over H steps given robots 0..i-1's chosen H-step paths (`planning::plan_horizon_trace_p`) | their H-step paths and P(connected) along them |
//!
//! The objective `"trace_p"` is the team's: minus tr(E{J_x(t+1|t+1)}^-1) [m^2] with
//! `E{J(t+1|t+1)} = J(t+1|t) + sum_j p_j Lambda_j^-1(q_j, x^(t+1|t))` (Eq. 17-18 summed over
//! the robots; exact by linearity of expectation, whatever the correlation of the links),
//! p_j the connection probability at q_j from robot j's belief. Its inverse's trace is a lower
//! bound of E{tr P(t+1|t+1)} (Jensen). Robots blind to each other (`Independent`) take the sum
//! over j = i only; in turn (`Sequential`) robot i adds robots 0..i-1's chosen terms.
//! Unlike tr E{I} (J_tgt, Eq. 19), whose traces add, so that knowing the others changes no
//! robot's choice, tr(E{J}^-1) rewards complementary views: with rho > 1 a second line of
//! sight at right angles to the first removes more variance than a parallel one.
//!
//! Sequential `"chnl"` and `"tot"` score J_chnl as the variance at the candidate *after* the
//! earlier robots' chosen cells are measured (`ChannelPredictor::variance_after_path`: kriging
//! variances do not depend on the values, so this is exact); `"tgt"` and `"unaware"` add over
//! the robots and are the independent planner's; sequential planning with them is greedy
//! (horizon 1).
//!
//! **The receding-horizon team planner** (`"trace_p"` with horizon H > 1): in robot order, robot
//! i runs the beam search of the single-robot planner over its own H-step paths, scoring
//! `sum over h = 1..H of -tr(J_h^-1)` with `J_h = (A J_(h-1)^-1 A^T + Theta)^-1 + sum_j p_j^(h)
//! Lambda_j^-1(q_j^(h), x^(t+h|t))` (Eq. 16-18 summed over robots j <= i, J_0 = J_x(t|t), the
//! prediction of step 1 the filter's J_x(t+1|t)), p_j^(h) from robot j's belief at its planned
//! cell: j < i over the earlier robots' chosen paths (`Sequential`), j = i only (`Independent`).
//! Each robot takes the first move of its path; every robot replans at the next step. With
//! H = 1 the planners are the greedy ones above, bit for bit.
use super::Team;
use crate::channel::MIN_BS_DISTANCE_M;
use crate::error::{CoreError, Result};
use crate::geometry::{Point, dist};
use crate::planning::value::{add_scaled, trace_inv2};
use crate::planning::{
    self, HorizonConfig, Objective, TeamPath, TeamTrace, greedy_batch, max_info_trace, plan_horizon_trace_p,
};
use crate::prediction::{ChannelPredictor, probability_above};
use crate::sim::{Action, action_for_control};

/// How the robots of a team plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TeamPlanner {
    /// Each robot alone, blind to the others.
    Independent,
    /// In robot order, each conditioning on the earlier robots' chosen next positions.
    Sequential,
}

impl TeamPlanner {
    /// Parses `"independent"` or `"sequential"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "independent" => Ok(Self::Independent),
            "sequential" => Ok(Self::Sequential),
            _ => Err(CoreError::invalid("team", format!("must be \"independent\" or \"sequential\", got {name:?}"))),
        }
    }
}

impl Team {
    /// Every robot's action from `planner` with `objective` (a `planning::Objective` name, or
    /// `"trace_p"`, module docs); `"tot"` takes `gamma` or the scenario's gamma(t); `hz` the
    /// receding-horizon settings (horizon > 1: the independent single-robot planners, and
    /// `"trace_p"`'s receding-horizon team planner, module docs; sequential with another
    /// objective: horizon 1 only). With `Independent` and a single-robot objective robot i's
    /// action is `Sim::planner_action_horizon`'s on its belief (N = 1: `Sim`'s, bit for bit).
    pub fn planner_actions(
        &self,
        planner: TeamPlanner,
        objective: &str,
        gamma: Option<f64>,
        hz: &HorizonConfig,
    ) -> Result<Vec<Action>> {
        let ep = self.episode()?;
        let sim = &self.sim;
        let s = &sim.scenario;
        let hz = hz.validated()?;
        let gamma = match (objective, gamma) {
            ("tot", None) => Some(sim.gamma.gamma(ep.t)),
            (_, g) => g,
        };
        let trace_p = objective == "trace_p";
        if trace_p && !s.task.has_target() {
            return Err(CoreError::invalid("objective", "\"trace_p\" needs a target (not channel_learning)"));
        }
        let single = if trace_p { None } else { Some(Objective::from_name(objective, gamma)?) };
        let sequential = planner == TeamPlanner::Sequential
            && matches!(single, None | Some(Objective::Chnl | Objective::Tot { .. }));
        if sequential && !trace_p && hz.horizon != 1 {
            return Err(CoreError::invalid(
                "horizon",
                format!("the {objective:?} team planner is greedy: horizon must be 1, got {}", hz.horizon),
            ));
        }
        if planner == TeamPlanner::Sequential && single == Some(Objective::ChnlOptimal) {
            return Err(CoreError::invalid("objective", "\"chnl_optimal\" has no sequential team planner"));
        }
        let x_pred = ep.kf.predict().0;
        let j_pred = ep.kf.predicted_information();
        let (_, process_cov, _) = s.target_matrices();
        let tr_max = max_info_trace(&sim.sensing);
        let bs = s.base_station;
        let admissible = |q: Point| sim.truth_ws.is_free(q) && dist(q, bs) >= MIN_BS_DISTANCE_M;
        let centre = |q: Point| sim.truth_ws.cell_center(sim.truth_cell(q));
        // Robots 0..i-1's chosen next positions and their connection probabilities.
        let mut chosen: Vec<(Point, f64)> = Vec::with_capacity(self.n_robots());
        // With "trace_p" and horizon > 1: robots 0..i-1's chosen H-step paths (sequential only).
        let mut paths: Vec<TeamPath> = Vec::with_capacity(self.n_robots());
        let mut out = Vec::with_capacity(self.n_robots());
        for i in 0..self.n_robots() {
            let (belief, _) = ep.belief(i);
            let robot = ep.robots[i].pos;
            let p_connect = |pred: &ChannelPredictor, qs: &[Point]| -> Result<Vec<f64>> {
                let cs: Vec<Point> = qs.iter().map(|q| centre(*q)).collect();
                let (mean, var) = pred.predict_many(&cs)?;
                Ok(mean.iter().zip(&var).map(|(m, v)| probability_above(*m, *v, s.threshold_db)).collect())
            };
            let ctx = sim.belief_context(belief, robot, x_pred);
            let u = if trace_p && hz.horizon > 1 {
                let others = if planner == TeamPlanner::Sequential { &paths[..] } else { &[] };
                let team = TeamTrace { predicted_info: j_pred, process_cov, others };
                let (plan, path) = plan_horizon_trace_p(&ctx, &sim.planner, &hz, &team)?;
                paths.push(path);
                plan.u
            } else if trace_p {
                let mut base = j_pred;
                if planner == TeamPlanner::Sequential {
                    for &(q, p) in &chosen {
                        base = add_scaled(&base, &sim.sensing.noise_info(q, x_pred), p);
                    }
                }
                greedy_batch(robot, &sim.planner, admissible, |qs| {
                    let p = p_connect(belief, qs)?;
                    Ok(qs
                        .iter()
                        .zip(&p)
                        .map(|(q, p)| -trace_inv2(&add_scaled(&base, &sim.sensing.noise_info(*q, x_pred), *p)))
                        .collect())
                })?
                .u
            } else if sequential && !chosen.is_empty() {
                let obj = single.expect("not trace_p");
                let alpha = belief.alpha_db2();
                let path_points: Vec<Point> = chosen.iter().map(|(q, _)| centre(*q)).collect();
                greedy_batch(robot, &sim.planner, admissible, |qs| {
                    let cs: Vec<Point> = path_points.iter().copied().chain(qs.iter().map(|q| centre(*q))).collect();
                    let pbs = belief.point_beliefs(&cs)?;
                    let (path, cands) = pbs.split_at(path_points.len());
                    let path: Vec<_> = path.iter().collect();
                    Ok(qs
                        .iter()
                        .zip(cands)
                        .map(|(q, pb)| {
                            let var = belief.variance_after_path(pb, &path);
                            match obj {
                                Objective::Tot { gamma } => {
                                    probability_above(pb.mean_db, pb.var_db2, s.threshold_db)
                                        * sim.sensing.info_trace(*q, x_pred)
                                        / tr_max
                                        + gamma * var / alpha
                                }
                                _ => var / alpha,
                            }
                        })
                        .collect())
                })?
                .u
            } else {
                planning::plan_horizon(&ctx, single.expect("not trace_p"), &sim.planner, &hz)?.u
            };
            let next = [robot[0] + u[0], robot[1] + u[1]];
            let p = if s.task.has_target() { p_connect(belief, &[next])?[0] } else { 0.0 };
            chosen.push((next, p));
            out.push(action_for_control(s, u));
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::super::TeamScenario;
    use super::*;

    /// The receding-horizon team planner is the composition of its pieces: robot 0 plans as if
    /// alone (the independent planner's choice), robot 1 is `plan_horizon_trace_p` given robot
    /// 0's chosen path; horizon 1 is the greedy team planner for any beam; replanned every step,
    /// the same seed gives the same rollout.
    #[test]
    fn the_horizon_team_planner_conditions_robot_one_on_robot_zeros_path() {
        let run = |seed: u64| {
            let mut team = Team::new(TeamScenario::preset("team_tracking").unwrap()).unwrap();
            team.reset(seed).unwrap();
            let hz = HorizonConfig { horizon: 4, beam_width: 4 };
            let mut out = Vec::new();
            for _ in 0..12 {
                let seq = team.planner_actions(TeamPlanner::Sequential, "trace_p", None, &hz).unwrap();
                let ind = team.planner_actions(TeamPlanner::Independent, "trace_p", None, &hz).unwrap();
                assert_eq!(seq[0], ind[0]);
                let greedy = team.planner_actions(TeamPlanner::Sequential, "trace_p", None, &HorizonConfig::GREEDY);
                for b in [1, 7] {
                    let one = HorizonConfig { horizon: 1, beam_width: b };
                    assert_eq!(
                        team.planner_actions(TeamPlanner::Sequential, "trace_p", None, &one).unwrap(),
                        *greedy.as_ref().unwrap()
                    );
                }
                // Robot 1 by hand: robot 0's path, then robot 1's search given it.
                let ep = team.ep.as_ref().unwrap();
                let sim = &team.sim;
                let (_, theta, _) = sim.scenario.target_matrices();
                let ctx = |i: usize| sim.belief_context(ep.belief(i).0, ep.robots[i].pos, ep.kf.predict().0);
                let j = ep.kf.predicted_information();
                let alone = TeamTrace { predicted_info: j, process_cov: theta, others: &[] };
                let (_, path0) = plan_horizon_trace_p(&ctx(0), &sim.planner, &hz, &alone).unwrap();
                let others = [path0];
                let given = TeamTrace { predicted_info: j, process_cov: theta, others: &others };
                let (plan1, _) = plan_horizon_trace_p(&ctx(1), &sim.planner, &hz, &given).unwrap();
                assert_eq!(seq[1], action_for_control(&sim.scenario, plan1.u));
                out.push((seq.clone(), team.step(&seq).unwrap()));
            }
            out
        };
        assert_eq!(run(2), run(2));
    }
}
