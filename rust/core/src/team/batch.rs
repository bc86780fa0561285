//! [`BatchTeam`]: M teams stepped in one call, in parallel (the [`crate::sim::BatchSim`]
//! pattern: the calling thread and the batch's own rayon pool, started on first use in each
//! process; every team has its own random streams, so team k's results are those of one
//! [`Team`] on the same seeds, bit for bit, for any number of threads).
//!
//! Autoreset is "same step", as `BatchSim`'s: a team that reaches `max_episode_steps` is reset
//! inside the same [`BatchTeam::step`] call with its next seed; the step's own observations and
//! infos are returned as the final ones ([`BatchTeamStep::last`]).

use super::{Team, TeamInfo, TeamObservation, TeamScenario, TeamStep};
use crate::error::{CoreError, Result};
use crate::sim::batch::MAX_ENVS;
use crate::sim::{Action, Info, Workers, default_num_threads, par_map};

/// What [`Team::reset`] returns: the robots' observations and infos, the station's info.
pub type TeamReset = (Vec<TeamObservation>, Vec<Info>, TeamInfo);

/// One team's result of [`BatchTeam::step`].
#[derive(Debug, Clone, PartialEq)]
pub struct BatchTeamStep {
    /// The step; when the episode ended, `obs` and `infos` are those of the reset that followed
    /// it (`last` holds the ended episode's).
    pub step: TeamStep,
    /// Whether the episode ended (truncation at `max_episode_steps`: teams never terminate).
    pub truncated: bool,
    /// The last observations, infos and station info of the ended episode (`None` when it goes on).
    pub last: Option<TeamReset>,
}

/// M teams of one team scenario, stepped in parallel.
pub struct BatchTeam {
    teams: Vec<Team>,
    num_threads: usize,
    workers: Option<Workers>,
    max_episode_steps: usize,
}

impl std::fmt::Debug for BatchTeam {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchTeam")
            .field("num_teams", &self.teams.len())
            .field("num_threads", &self.num_threads)
            .finish_non_exhaustive()
    }
}

impl BatchTeam {
    /// `num_teams` teams of `scenario`, stepped by `num_threads` threads (`None`: one per core,
    /// or `RAYON_NUM_THREADS`). Teams truncate at the scenario's `max_episode_steps`.
    pub fn new(scenario: TeamScenario, num_teams: usize, num_threads: Option<usize>) -> Result<Self> {
        if !(1..=MAX_ENVS).contains(&num_teams) {
            return Err(CoreError::invalid("num_teams", format!("must be in 1..={MAX_ENVS}, got {num_teams}")));
        }
        if num_threads == Some(0) {
            return Err(CoreError::invalid("num_threads", "must be >= 1 (or None for one per core)"));
        }
        let first = Team::new(scenario)?;
        first.scenario().scenario.check_batch_memory(num_teams)?;
        let max_episode_steps = first.scenario().scenario.max_episode_steps;
        let mut teams: Vec<Team> = (1..num_teams).map(|_| first.replicate()).collect();
        teams.insert(0, first);
        let num_threads = num_threads.unwrap_or_else(default_num_threads);
        Ok(Self { teams, num_threads, workers: None, max_episode_steps })
    }

    /// Number of teams M.
    pub fn num_teams(&self) -> usize {
        self.teams.len()
    }

    /// Robots per team N.
    pub fn n_robots(&self) -> usize {
        self.teams[0].n_robots()
    }

    /// Threads that step the batch (the calling thread and `num_threads - 1` pool threads).
    pub fn num_threads(&self) -> usize {
        self.num_threads
    }

    /// Team `k`.
    pub fn team(&self, k: usize) -> Result<&Team> {
        self.teams.get(k).ok_or_else(|| CoreError::invalid("index", format!("must be < {}, got {k}", self.teams.len())))
    }

    fn check_len(&self, name: &str, n: usize, per_team: usize) -> Result<()> {
        let want = self.teams.len() * per_team;
        if n == want {
            Ok(())
        } else {
            Err(CoreError::invalid(name, format!("must have {want} entries ({per_team} per team), got {n}")))
        }
    }

    /// Resets team k with `seeds[k]`, in parallel.
    pub fn reset(&mut self, seeds: &[u64]) -> Result<Vec<TeamReset>> {
        self.check_len("seeds", seeds.len(), 1)?;
        par_map(&mut self.workers, self.num_threads, &mut self.teams, |k, t| t.reset(seeds[k]))?.into_iter().collect()
    }

    /// Steps team k with `actions[k N .. (k + 1) N]` (robot order), in parallel; a team reaching
    /// `max_episode_steps` is reset with `next_seeds[k]` in the same call. Every action is
    /// validated first (`actions[k N + i]` named in the error), so a bad one leaves every team
    /// unchanged.
    pub fn step(&mut self, actions: &[Action], next_seeds: &[u64]) -> Result<Vec<BatchTeamStep>> {
        let n = self.n_robots();
        self.check_len("actions", actions.len(), n)?;
        self.check_len("next_seeds", next_seeds.len(), 1)?;
        for (k, t) in self.teams.iter().enumerate() {
            for (i, a) in actions[k * n..(k + 1) * n].iter().enumerate() {
                t.sim().control(*a).map_err(|e| match e {
                    CoreError::InvalidParameter { reason, .. } => {
                        CoreError::invalid(format!("actions[{}]", k * n + i), reason)
                    }
                    e => e,
                })?;
            }
            t.station()?; // "call reset before step"
        }
        let max = self.max_episode_steps;
        let out = par_map(&mut self.workers, self.num_threads, &mut self.teams, |k, t| {
            let mut step = t.step(&actions[k * n..(k + 1) * n])?;
            if t.t() < max {
                return Ok(BatchTeamStep { step, truncated: false, last: None });
            }
            let (obs, infos, team) = t.reset(next_seeds[k])?;
            let last = (
                std::mem::replace(&mut step.obs, obs),
                std::mem::replace(&mut step.infos, infos),
                std::mem::replace(&mut step.team, team),
            );
            Ok(BatchTeamStep { step, truncated: true, last: Some(last) })
        })?;
        out.into_iter().collect() // the first error in team order
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, RngExt, SeedableRng};

    use super::super::tests::small;
    use super::*;
    use crate::sim::Value;

    /// `team::tests`' small scenario (dead zones at T = -40 dB: backlogs build and drain) with
    /// short episodes (autoreset within the test).
    fn scenario(n: usize, discrete: bool) -> TeamScenario {
        let mut extra = vec![("max_episode_steps", Value::Int(7))];
        if discrete {
            extra.push(("action_type", Value::Str("discrete".into())));
        }
        TeamScenario { scenario: small("target_tracking", &extra), n_robots: n, robot_starts: None }
    }

    fn actions(m: usize, n: usize, discrete: bool, rng: &mut impl Rng) -> Vec<Action> {
        (0..m * n)
            .map(|_| {
                if discrete {
                    Action::Discrete(rng.random_range(0..9))
                } else {
                    Action::Continuous([rng.random_range(-1.5..1.5), rng.random_range(-1.5..1.5)])
                }
            })
            .collect()
    }

    #[test]
    fn autotraits() {
        fn has<T: Send + Sync>() {}
        has::<BatchTeam>();
    }

    #[test]
    fn every_team_is_a_separate_team_on_the_same_seeds_on_any_threads() {
        // 4 teams of 3 robots, 16 steps (two autoresets each), on 1, 2, 3 and 5 threads (uneven
        // chunks, more threads than teams); against 4 separate `Team`s reset by hand at the same
        // steps.
        let (m, n) = (4, 3);
        for discrete in [false, true] {
            let seeds: Vec<u64> = (0..m as u64).map(|k| 100 + k).collect();
            let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
            let acts: Vec<Vec<Action>> = (0..16).map(|_| actions(m, n, discrete, &mut rng)).collect();
            let next: Vec<Vec<u64>> = (0..16).map(|t| (0..m as u64).map(|k| 1000 * t + k).collect()).collect();
            let mut teams: Vec<Team> = (0..m).map(|_| Team::new(scenario(n, discrete)).unwrap()).collect();
            let first: Vec<TeamReset> = teams.iter_mut().zip(&seeds).map(|(t, s)| t.reset(*s).unwrap()).collect();
            let mut separate = Vec::new();
            for (a, nx) in acts.iter().zip(&next) {
                let mut row = Vec::new();
                for (k, t) in teams.iter_mut().enumerate() {
                    let mut step = t.step(&a[k * n..(k + 1) * n]).unwrap();
                    let (truncated, last) = if t.t() == 7 {
                        let (o, i, tt) = t.reset(nx[k]).unwrap();
                        let last = (
                            std::mem::replace(&mut step.obs, o),
                            std::mem::replace(&mut step.infos, i),
                            std::mem::replace(&mut step.team, tt),
                        );
                        (true, Some(last))
                    } else {
                        (false, None)
                    };
                    row.push(BatchTeamStep { step, truncated, last });
                }
                separate.push(row);
            }
            assert!(separate.iter().flatten().any(|s| s.step.team.n_received < n), "some packets drop");
            assert_eq!(separate.iter().flatten().filter(|s| s.truncated).count(), 2 * m);
            for threads in [1, 2, 3, 5] {
                let mut b = BatchTeam::new(scenario(n, discrete), m, Some(threads)).unwrap();
                assert_eq!(b.reset(&seeds).unwrap(), first, "{threads} threads");
                for (t, (a, nx)) in acts.iter().zip(&next).enumerate() {
                    assert_eq!(b.step(a, nx).unwrap(), separate[t], "{threads} threads, step {t}");
                }
            }
        }
    }

    #[test]
    fn bad_input_names_the_parameter_and_changes_nothing() {
        let (m, n) = (3, 2);
        let mut b = BatchTeam::new(scenario(n, false), m, Some(2)).unwrap();
        let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(1);
        let a = actions(m, n, false, &mut rng);
        let err = b.step(&a, &[0, 1, 2]).unwrap_err().to_string();
        assert!(err.contains("reset"), "{err}");
        b.reset(&[1, 2, 3]).unwrap();
        let before: Vec<usize> = (0..m).map(|k| b.team(k).unwrap().t()).collect();
        for (bad, name) in [
            (a[..5].to_vec(), "actions"),
            (
                {
                    let mut x = a.clone();
                    x[3] = Action::Continuous([f64::NAN, 0.0]);
                    x
                },
                "actions[3]",
            ),
            (
                {
                    let mut x = a.clone();
                    x[5] = Action::Discrete(0);
                    x
                },
                "actions[5]",
            ),
        ] {
            let err = b.step(&bad, &[0, 1, 2]).unwrap_err();
            assert!(matches!(&err, CoreError::InvalidParameter { name: got, .. } if got == name), "{err}");
        }
        let err = b.step(&a, &[0, 1]).unwrap_err();
        assert!(err.to_string().contains("next_seeds"), "{err}");
        assert!(b.reset(&[1]).unwrap_err().to_string().contains("seeds"));
        assert_eq!((0..m).map(|k| b.team(k).unwrap().t()).collect::<Vec<_>>(), before);
        assert!(BatchTeam::new(scenario(n, false), 0, None).unwrap_err().to_string().contains("num_teams"));
        assert!(BatchTeam::new(scenario(n, false), 2, Some(0)).unwrap_err().to_string().contains("num_threads"));
        assert!(b.team(3).is_err());
    }
}
