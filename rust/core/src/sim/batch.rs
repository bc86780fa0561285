//! [`BatchSim`]: many [`Sim`]s stepped in parallel on an owned rayon pool.
//!
//! Every sub-environment has its own random streams, so the results are bit-identical for
//! any number of threads. Autoreset is "same step": a sub-env that reaches
//! `max_episode_steps` is reset inside the same [`BatchSim::step`] call with its next seed,
//! and the step's own observation and info are returned as the final ones.

use rayon::prelude::*;
use rayon::{ThreadPool, ThreadPoolBuilder};

use super::{Action, Info, Observation, Scenario, Sim, Step};
use crate::error::{CoreError, Result};

/// Largest batch.
pub const MAX_ENVS: usize = 1 << 16;

/// One sub-env's result of [`BatchSim::step`].
#[derive(Debug, Clone, PartialEq)]
pub struct BatchStep {
    /// The step; when the episode ended, `obs` and `info` are those of the reset that
    /// followed it, and `truncated` is true.
    pub step: Step,
    /// The last observation and info of the ended episode (`None` when it goes on).
    pub last: Option<(Observation, Info)>,
}

/// `n` environments of one scenario, stepped in parallel.
pub struct BatchSim {
    sims: Vec<Sim>,
    pool: ThreadPool,
    max_episode_steps: usize,
}

impl std::fmt::Debug for BatchSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchSim")
            .field("num_envs", &self.sims.len())
            .field("num_threads", &self.pool.current_num_threads())
            .finish_non_exhaustive()
    }
}

impl BatchSim {
    /// `num_envs` copies of `scenario` on a pool of `num_threads` threads (`None`: one per core).
    /// Sub-envs truncate at `scenario.max_episode_steps`.
    pub fn new(scenario: Scenario, num_envs: usize, num_threads: Option<usize>) -> Result<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(CoreError::invalid("num_envs", format!("must be in 1..={MAX_ENVS}, got {num_envs}")));
        }
        if num_threads == Some(0) {
            return Err(CoreError::invalid("num_threads", "must be >= 1 (or None for one per core)"));
        }
        let first = Sim::new(scenario)?;
        let max_episode_steps = first.scenario().max_episode_steps;
        let mut sims: Vec<Sim> = (1..num_envs).map(|_| first.replicate()).collect();
        sims.insert(0, first);
        let pool = ThreadPoolBuilder::new()
            .num_threads(num_threads.unwrap_or(0))
            .build()
            .map_err(|e| CoreError::InvalidState(format!("cannot start the thread pool: {e}")))?;
        Ok(Self { sims, pool, max_episode_steps })
    }

    /// Number of sub-environments.
    pub fn num_envs(&self) -> usize {
        self.sims.len()
    }

    /// Threads of the pool.
    pub fn num_threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// Sub-environment `i`.
    pub fn sim(&self, i: usize) -> Result<&Sim> {
        self.sims.get(i).ok_or_else(|| CoreError::invalid("index", format!("must be < {}, got {i}", self.sims.len())))
    }

    fn check_len(&self, name: &str, n: usize) -> Result<()> {
        if n == self.sims.len() {
            Ok(())
        } else {
            Err(CoreError::invalid(name, format!("must have one entry per sub-env ({}), got {n}", self.sims.len())))
        }
    }

    /// Resets sub-env i with `seeds[i]`, in parallel.
    pub fn reset(&mut self, seeds: &[u64]) -> Result<Vec<(Observation, Info)>> {
        self.check_len("seeds", seeds.len())?;
        let sims = &mut self.sims;
        self.pool.install(|| sims.par_iter_mut().zip(seeds).map(|(s, &seed)| s.reset(seed)).collect())
    }

    /// Steps sub-env i with `actions[i]`, in parallel; a sub-env reaching `max_episode_steps`
    /// is reset with `next_seeds[i]` in the same call. All actions are validated first, so a
    /// bad one leaves every sub-env unchanged.
    pub fn step(&mut self, actions: &[Action], next_seeds: &[u64]) -> Result<Vec<BatchStep>> {
        self.check_len("actions", actions.len())?;
        self.check_len("next_seeds", next_seeds.len())?;
        for (i, (s, a)) in self.sims.iter().zip(actions).enumerate() {
            s.control(*a).map_err(|e| match e {
                CoreError::InvalidParameter { reason, .. } => CoreError::invalid(format!("actions[{i}]"), reason),
                e => e,
            })?;
            if s.t() == 0 && s.predictor().is_none() {
                return Err(CoreError::InvalidState("call reset before step".into()));
            }
        }
        let max = self.max_episode_steps;
        let sims = &mut self.sims;
        self.pool.install(|| {
            sims.par_iter_mut()
                .zip(actions)
                .zip(next_seeds)
                .map(|((s, a), &seed)| {
                    let mut step = s.step(*a)?;
                    if s.t() < max {
                        return Ok(BatchStep { step, last: None });
                    }
                    let (obs, info) = s.reset(seed)?;
                    step.truncated = true;
                    let last = (std::mem::replace(&mut step.obs, obs), std::mem::replace(&mut step.info, info));
                    Ok(BatchStep { step, last: Some(last) })
                })
                .collect()
        })
    }
}
