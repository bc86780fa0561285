//! [`BatchSim`]: many [`Sim`]s stepped in parallel, the calling thread taking a share.
//!
//! Every sub-environment has its own random streams, so the results are bit-identical for
//! any number of threads. Autoreset is "same step": a sub-env that reaches
//! `max_episode_steps` is reset inside the same [`BatchSim::step`] call with its next seed,
//! and the step's own observation and info are returned as the final ones.
//!
//! # Threads and `fork`
//! With `num_threads = n`, the sub-envs are split into n contiguous chunks; the calling
//! thread steps the first and `n - 1` threads of the batch's own rayon pool the others, and
//! whoever finishes first helps with the rest (claims are atomic, one per sub-env). `n = 1`
//! runs on the calling thread with no pool. The pool is started on the first parallel call
//! in each process: a batch inherited across `fork` (whose pool threads do not exist in the
//! child) starts a new one and never touches the old (docs/design.md).

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use rayon::{ThreadPool, ThreadPoolBuilder};

use super::{Action, Info, Observation, Scenario, Sim, Step};
use crate::error::{CoreError, Result};
use crate::planning::{HorizonConfig, LeafValue, N_LEAF_FEATURES};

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
    num_threads: usize,
    workers: Option<Workers>,
    max_episode_steps: usize,
}

/// The batch's pool threads and the process that started them.
pub(crate) struct Workers {
    pid: u32,
    pool: ThreadPool,
}

impl std::fmt::Debug for BatchSim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchSim")
            .field("num_envs", &self.sims.len())
            .field("num_threads", &self.num_threads)
            .finish_non_exhaustive()
    }
}

/// rayon's default: `RAYON_NUM_THREADS` if set and positive, else one per core.
pub(crate) fn default_num_threads() -> usize {
    std::env::var("RAYON_NUM_THREADS")
        .ok()
        .and_then(|v| v.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, std::num::NonZero::get))
}

/// The pool of `threads` threads of this process, started on first use.
///
/// A pool inherited across `fork` is forgotten, never dropped nor used: its threads do not
/// exist in the child, so a job sent to it never runs. Dropping it would not wait for them
/// (rayon never joins its threads), but it would tell each worker to terminate, which locks
/// that worker's sleep mutex, and one held by a vanished thread at the fork stays locked. The
/// registry is kept alive by the (vanished) workers anyway; forgetting leaks only the handle.
fn pool(workers: &mut Option<Workers>, threads: usize) -> Result<&ThreadPool> {
    let pid = std::process::id();
    if workers.as_ref().is_some_and(|w| w.pid != pid) {
        std::mem::forget(workers.take());
    }
    if workers.is_none() {
        let pool = ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("commaware-batch-{i}"))
            .build()
            .map_err(|e| CoreError::InvalidState(format!("cannot start the thread pool: {e}")))?;
        *workers = Some(Workers { pid, pool });
    }
    Ok(&workers.as_ref().expect("started above").pool)
}

/// `f(i, &mut items[i])` for every item on `num_threads` threads (the calling one and a pool
/// in `workers`, started on first use), results in item order (see the module docs): item i's
/// result depends on item i only, so it is the same for any number of threads.
pub(crate) fn par_map<E, T, F>(
    workers: &mut Option<Workers>,
    num_threads: usize,
    items: &mut [E],
    f: F,
) -> Result<Vec<T>>
where
    E: Send,
    T: Send,
    F: Fn(usize, &mut E) -> T + Sync,
{
    let n = items.len();
    let threads = num_threads.min(n);
    if threads <= 1 {
        return Ok(items.iter_mut().enumerate().map(|(i, s)| f(i, s)).collect());
    }
    let pool = pool(workers, threads - 1)?;
    // Participant p steps chunk p, then helps with chunks p + 1, p + 2, ... (mod threads).
    let chunk = n.div_ceil(threads);
    let claims: Vec<(AtomicUsize, usize)> =
        (0..threads).map(|c| (AtomicUsize::new(c * chunk), ((c + 1) * chunk).min(n))).collect();
    let items: Vec<Mutex<&mut E>> = items.iter_mut().map(Mutex::new).collect();
    let results: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
    let work = |p: usize| {
        for (next, end) in (0..threads).map(|j| &claims[(p + j) % threads]) {
            loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= *end {
                    break;
                }
                // Uncontended: item i is claimed once.
                let r = f(i, &mut items[i].lock().expect("claimed once"));
                *results[i].lock().expect("claimed once") = Some(r);
            }
        }
    };
    let work = &work;
    pool.in_place_scope(|scope| {
        for p in 1..threads {
            scope.spawn(move |_| work(p));
        }
        work(0); // on the calling thread
    });
    Ok(results.into_iter().map(|r| r.into_inner().expect("no panic").expect("every item ran")).collect())
}

impl BatchSim {
    /// `num_envs` copies of `scenario`, stepped by `num_threads` threads (`None`: one per core,
    /// or `RAYON_NUM_THREADS`). Sub-envs truncate at `scenario.max_episode_steps`.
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
        let num_threads = num_threads.unwrap_or_else(default_num_threads);
        Ok(Self { sims, num_threads, workers: None, max_episode_steps })
    }

    /// `f(i, sub-env i)` for every sub-env, results in sub-env order (see the module docs).
    fn map_sims<T, F>(&mut self, f: F) -> Result<Vec<T>>
    where
        T: Send,
        F: Fn(usize, &mut Sim) -> T + Sync,
    {
        par_map(&mut self.workers, self.num_threads, &mut self.sims, f)
    }

    /// Number of sub-environments.
    pub fn num_envs(&self) -> usize {
        self.sims.len()
    }

    /// Threads that step the batch (the calling thread and `num_threads - 1` pool threads).
    pub fn num_threads(&self) -> usize {
        self.num_threads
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
        self.map_sims(|i, s| s.reset(seeds[i]))?.into_iter().collect()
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
        let out = self.map_sims(|i, s| {
            let mut step = s.step(actions[i])?;
            if s.t() < max {
                return Ok(BatchStep { step, last: None });
            }
            let (obs, info) = s.reset(next_seeds[i])?;
            step.truncated = true;
            let last = (std::mem::replace(&mut step.obs, obs), std::mem::replace(&mut step.info, info));
            Ok(BatchStep { step, last: Some(last) })
        })?;
        out.into_iter().collect() // the first error in sub-env order
    }

    /// [`Sim::planner_action_valued`] (with `value` `None`: [`Sim::planner_action_horizon`]) of
    /// sub-env `indices[j]` for every j (every sub-env with `None`), in parallel on the batch's
    /// threads; the sub-envs are not changed. Results are those of the one-sub-env call,
    /// whatever the number of threads.
    pub fn planner_actions(
        &mut self,
        objective: &str,
        gamma: Option<f64>,
        hz: &HorizonConfig,
        value: Option<&LeafValue>,
        indices: Option<&[usize]>,
    ) -> Result<Vec<Action>> {
        self.plan_each(indices, |s| s.planner_action_valued(objective, gamma, hz, value))
    }

    /// [`Sim::planner_leaves`] of sub-env `indices[j]` for every j (every sub-env with `None`),
    /// in parallel as [`Self::planner_actions`]: per sub-env the action and the chosen leaf's
    /// features ([`crate::planning::LEAF_FEATURES`]).
    pub fn planner_leaves(
        &mut self,
        objective: &str,
        gamma: Option<f64>,
        hz: &HorizonConfig,
        value: Option<&LeafValue>,
        indices: Option<&[usize]>,
    ) -> Result<Vec<(Action, [f64; N_LEAF_FEATURES])>> {
        self.plan_each(indices, |s| {
            s.planner_leaves(objective, gamma, hz, value).map(|(a, leaves, chosen)| (a, leaves[chosen].0.features))
        })
    }

    /// `plan` of sub-env `indices[j]` for every j (every sub-env with `None`), in parallel on the
    /// batch's threads; the first error in sub-env order.
    fn plan_each<T, F>(&mut self, indices: Option<&[usize]>, plan: F) -> Result<Vec<T>>
    where
        T: Send + Copy,
        F: Fn(&Sim) -> Result<T> + Sync,
    {
        let n = self.sims.len();
        let mut wanted = vec![indices.is_none(); n];
        for (j, &i) in indices.unwrap_or_default().iter().enumerate() {
            if i >= n {
                return Err(CoreError::invalid(format!("indices[{j}]"), format!("must be < {n}, got {i}")));
            }
            wanted[i] = true;
        }
        let per_env = self.map_sims(|i, s| wanted[i].then(|| plan(s)))?;
        let per_env = per_env.into_iter().map(Option::transpose).collect::<Result<Vec<_>>>()?;
        Ok(match indices {
            None => per_env.into_iter().map(|a| a.expect("every sub-env planned")).collect(),
            Some(idx) => idx.iter().map(|&i| per_env[i].expect("planned above")).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use std::time::{Duration, Instant};

    use super::*;
    use crate::sim::Value;

    fn scenario() -> Scenario {
        Scenario::preset("paper_tracking")
            .unwrap()
            .with_overrides(vec![("map_shape", Value::Int(8)), ("max_episode_steps", Value::Int(3))])
            .unwrap()
    }

    #[test]
    fn batched_planner_actions_are_those_of_each_sub_env_on_any_threads() {
        let hz = HorizonConfig { horizon: 2, beam_width: 4 };
        let seeds: Vec<u64> = (0..5).collect();
        for threads in 1..=3 {
            let mut b = BatchSim::new(scenario(), 5, Some(threads)).unwrap();
            assert!(b.planner_actions("tgt", None, &hz, None, None).is_err(), "before reset");
            b.reset(&seeds).unwrap();
            for obj in ["tgt", "tot"] {
                let one: Vec<Action> =
                    (0..5).map(|i| b.sim(i).unwrap().planner_action_horizon(obj, None, &hz).unwrap()).collect();
                assert_eq!(b.planner_actions(obj, None, &hz, None, None).unwrap(), one, "{obj}, {threads} threads");
                let some = b.planner_actions(obj, None, &hz, None, Some(&[3, 1, 3])).unwrap();
                assert_eq!(some, vec![one[3], one[1], one[3]]);
            }
            let err = b.planner_actions("tgt", None, &hz, None, Some(&[0, 5])).unwrap_err().to_string();
            assert!(err.contains("indices[1]"), "{err}");
            assert!(b.planner_actions("best", None, &hz, None, None).is_err());
        }
    }

    #[test]
    fn every_split_of_the_sub_envs_gives_the_one_thread_results() {
        // 5 sub-envs on 1..=6 threads: uneven chunks, an empty one, more threads than envs.
        let seeds: Vec<u64> = (0..5).collect();
        let next: Vec<u64> = (10..15).collect();
        let a: Vec<Action> = (0..5).map(|i| Action::Continuous([0.3 * f64::from(i) - 0.6, 0.7])).collect();
        let run = |threads| {
            let mut b = BatchSim::new(scenario(), 5, Some(threads)).unwrap();
            let first = b.reset(&seeds).unwrap();
            (first, (0..4).map(|_| b.step(&a, &next).unwrap()).collect::<Vec<_>>())
        };
        let one = run(1);
        for threads in 2..=6 {
            assert!(run(threads) == one, "{threads} threads");
        }
    }

    #[test]
    fn a_pool_started_by_another_process_is_replaced_not_used() {
        let scenario = scenario();
        let (seeds, next, a) = ([1, 2, 3], [4, 5, 6], [Action::Continuous([0.5, 0.5]); 3]);
        let mut b = BatchSim::new(scenario.clone(), 3, Some(3)).unwrap();
        assert!(b.workers.is_none(), "the pool starts on first use");
        let first = b.reset(&seeds).unwrap();
        assert_eq!(b.workers.as_ref().unwrap().pid, std::process::id());
        // As after a fork: a pool from another process, here one whose only thread is busy
        // for 20 s, so a step sent to it would take that long.
        let (tx, rx) = std::sync::mpsc::channel::<()>();
        let stale = ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        stale.spawn(move || {
            let _ = rx.recv_timeout(Duration::from_secs(20));
        });
        b.workers = Some(Workers { pid: std::process::id().wrapping_add(1), pool: stale });
        let t0 = Instant::now();
        let steps: Vec<Vec<BatchStep>> = (0..4).map(|_| b.step(&a, &next).unwrap()).collect();
        assert!(t0.elapsed() < Duration::from_secs(10), "the stale pool was used");
        assert_eq!(b.workers.as_ref().unwrap().pid, std::process::id());
        drop(tx);
        // Same results as on one thread (no pool at all).
        let mut one = BatchSim::new(scenario, 3, Some(1)).unwrap();
        assert_eq!(one.reset(&seeds).unwrap(), first);
        assert_eq!((0..4).map(|_| one.step(&a, &next).unwrap()).collect::<Vec<_>>(), steps);
        assert!(one.workers.is_none());
    }
}
