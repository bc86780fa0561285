"""The computations behind the paper's figures: every number comes from commaware's public API and the one episode
runner of ``baselines`` (ARCHITECTURE.md sec. 9: the figures are a user of the library, no second implementation).

- :func:`sensitivity` (Fig. 2): the ANMSE of Eq. 7 with one parameter perturbed, the others exact, over channel
  realisations of the ``paper_fig2`` preset. Eq. 8 is the conditional expectation of the squared prediction error
  given the (erroneous) parameters; averaged over realisations (field and sample positions) it is the mean of the
  realised squared error of Eq. 7, which is what we average (commaware's ``ChannelPredictor`` with the perturbed
  parameter given, and the true field from the preset's simulator). Eq. 8 is not re-implemented.
- :func:`episodes` (Figs. 4, 5, 7-9, beyond the paper): policies x scenarios x seeds through
  ``baselines.runner.plan_chunks`` and ``baselines.evaluate.run_chunks``; paired seeds.
- :func:`snapshot_run` (Figs. 4, 6): one episode with the belief (``render_state``) kept at given times.
- :func:`connectivity` (Fig. 3) and :func:`beta_estimators` (beyond the paper): statistics of the preset's worlds.

Every Monte-Carlo function runs its chunks of seeds on a :class:`~baselines.backends.Backend` (``backend``;
default: the local one with ``workers`` processes), with a progress bar; results do not depend on it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import commaware as ca
import numpy as np

from baselines.backends import Backend, LocalBackend, run_jobs
from baselines.evaluate import run_chunks
from baselines.policies import Policy, make_policy, parse_policy
from baselines.runner import EpisodeRecord, ScenarioSpec, chunk_size_for, make_env, plan_chunks, run_episode
from baselines.seeds import DEV, seeds_from
from baselines.stats import Estimate, mean_ci

__all__ = [
    "FIG2_ERRORS",
    "FIG2_PARAMS",
    "KNOWLEDGE",
    "LEARNING",
    "LEARNING_POLICIES",
    "SEED0",
    "TRACKING",
    "TRACKING_POLICIES",
    "BetaEstimates",
    "Connectivity",
    "Sensitivity",
    "beta_estimators",
    "by_policy",
    "connectivity",
    "episodes",
    "sensitivity",
    "snapshot_run",
]

LEARNING = "commaware/ChannelLearning-v0"
TRACKING = "commaware/TargetTracking-v0"
#: First seed of every Monte-Carlo run: the start of the dev split (``baselines.seeds``: the figures compare the
#: paper's fixed planners, and the test split is kept for the final rows of learned agents); the single-run
#: figures use this seed (the first world, not a selected one).
SEED0 = DEV.start

#: Fig. 2: the perturbed parameters (ChannelParams / Scenario names) and the % errors.
FIG2_PARAMS = ("alpha", "beta", "k_db", "n_pl")
FIG2_ERRORS = (-50, -40, -30, -20, -10, -5, 0, 5, 10, 20, 30, 40, 50)

#: Fig. 5: policy spec -> label.
LEARNING_POLICIES: Mapping[str, str] = {
    "greedy_chnl": "J_chnl (Eq. 13)",
    "chnl_optimal": "optimal next position",
    "random": "random walk",
    "lawnmower": "lawnmower sweep",
}
#: Figs. 7-9: policy spec -> label.
TRACKING_POLICIES: Mapping[str, str] = {
    "greedy_tgt": "comm-aware J_tgt (Eq. 20)",
    "unaware": "comm-unaware",
}
#: Beyond the paper: what the predictor knows -> scenario overrides (alpha, beta ML-estimated; refits every 20 steps).
KNOWLEDGE: Mapping[str, Mapping[str, Any]] = {
    "theta, alpha, beta known": {"estimate_theta": False},
    "theta estimated (preset)": {},
    "theta, alpha estimated": {"estimate_alpha": True},
    "theta, alpha, beta estimated": {"estimate_alpha": True, "estimate_beta": True, "refit_every": 20},
}


def _map(
    fn: Callable[[Any], Any],
    seeds: Sequence[int],
    workers: int,
    backend: Backend | None,
    desc: str,
    progress: bool,
    per_chunk: int = 8,
) -> list[Any]:
    """``fn(chunk)`` over the seeds cut into chunks (tuples), on ``backend`` (default: local, ``workers``
    processes), in order, with a bar over seeds."""
    backend = backend or LocalBackend(workers)
    chunks = _split(seeds, backend.workers, per_chunk)
    return run_jobs(backend, fn, chunks, units=[len(c) for c in chunks], desc=desc, unit="seed", progress=progress)


def _split(seeds: Sequence[int], workers: int, per_chunk: int = 8) -> list[tuple[int, ...]]:
    size = chunk_size_for(1, len(seeds), workers, most=per_chunk)
    return [tuple(seeds[i : i + size]) for i in range(0, len(seeds), size)]


def _world(env: Any, seed: int) -> tuple[dict[str, Any], Any, Any]:
    """``reset(seed)``; returns the scenario dict, the workspace and the true ``ChannelMap`` (public API)."""
    env.reset(seed=int(seed))
    state = env.unwrapped.render_state()
    sc = env.unwrapped.scenario.to_dict()
    ws = ca.Workspace(x=sc["x"], y=sc["y"], resolution=sc["resolution"], obstacles=list(sc["obstacles"]))
    truth = ca.ChannelMap.from_snr_db(ws, sc["base_station"], np.asarray(state["truth_snr_db"]))
    return state, ws, truth


# --- Fig. 2 ------------------------------------------------------------------------------------------------


@dataclass
class Sensitivity:
    """Fig. 2: ``anmse[i, j, l]`` on realisation ``seeds[i]`` with parameter ``params[j]`` off by ``errors[l]`` %."""

    seeds: np.ndarray
    params: tuple[str, ...]
    errors: np.ndarray
    anmse: np.ndarray
    truth: Mapping[str, float]

    def curve(self, param: str) -> Estimate:
        """Mean ANMSE per error level with its 95 % bootstrap band over realisations."""
        return mean_ci(self.anmse[:, self.params.index(param)])

    def ratio(self, param: str) -> Estimate:
        """Mean over realisations of ANMSE(error) / ANMSE(0) (paired), per level, with its band."""
        values = self.anmse[:, self.params.index(param)]
        zero = int(np.flatnonzero(self.errors == 0)[0])
        return mean_ci(values / values[:, zero : zero + 1])

    def increase(self, param: str, error: float) -> Estimate:
        """Paired relative increase of the ANMSE at +-``error`` % (the mean of both signs) over the exact one."""
        values = self.anmse[:, self.params.index(param)]
        zero = int(np.flatnonzero(self.errors == 0)[0])
        both = [int(np.flatnonzero(self.errors == s * error)[0]) for s in (-1, 1)]
        return mean_ci(values[:, both].mean(axis=1) / values[:, zero] - 1.0)


def _fig2_chunk(seeds: tuple[int, ...], errors: tuple[float, ...]) -> np.ndarray:
    env = make_env(LEARNING, "paper_fig2")
    try:
        sc = env.unwrapped.scenario.to_dict()
        bs = sc["base_station"]
        exact = {name: float(sc[name]) for name in FIG2_PARAMS}
        out = np.empty((len(seeds), len(FIG2_PARAMS), len(errors)))
        for i, seed in enumerate(seeds):
            state, ws, truth = _world(env, seed)
            q = ws.grid_points()
            y_true = truth.snr_db.ravel()
            denominator = float(np.sum(y_true**2))
            x = np.asarray(state["measurements"], dtype=np.float64)  # the preset's 0.2 % random cells
            y = truth.at(x)
            for j, name in enumerate(FIG2_PARAMS):
                for m, error in enumerate(errors):
                    p = dict(exact)
                    p[name] = exact[name] * (1.0 + error / 100.0)
                    predictor = ca.ChannelPredictor(bs, theta=(p["k_db"], p["n_pl"]), alpha=p["alpha"], beta=p["beta"])
                    predictor.fit(x, y)
                    mean, _ = predictor.predict(q)
                    out[i, j, m] = float(np.sum((mean - y_true) ** 2)) / denominator
        return out
    finally:
        env.close()


def sensitivity(
    n: int,
    seed0: int = SEED0,
    errors: Sequence[float] = FIG2_ERRORS,
    workers: int = 1,
    progress: bool = True,
    backend: Backend | None = None,
) -> Sensitivity:
    """Fig. 2 over ``n`` realisations of ``paper_fig2`` (seeds ``seed0 ..``): every parameter perturbed in turn on
    the same realisations (paired), the sample positions those of the preset (0.2 % of the cells, random)."""
    errors = tuple(float(e) for e in errors)
    if 0.0 not in errors:
        raise ValueError("errors must contain 0 (the exact parameters)")
    seeds = list(seeds_from(seed0, n))
    parts = _map(functools.partial(_fig2_chunk, errors=errors), seeds, workers, backend, "fig2", progress)
    sc = ca.Scenario("paper_fig2").to_dict()
    return Sensitivity(
        seeds=np.array(seeds),
        params=FIG2_PARAMS,
        errors=np.array(errors),
        anmse=np.concatenate(parts),
        truth={name: float(sc[name]) for name in FIG2_PARAMS},
    )


# --- episodes ------------------------------------------------------------------------------------------------


def episodes(
    env_id: str,
    policies: Sequence[str],
    n: int,
    *,
    scenarios: Sequence[ScenarioSpec],
    seed0: int = SEED0,
    workers: int = 1,
    progress: bool = True,
    world_seeds: Iterable[int] = (),
    backend: Backend | None = None,
) -> list[EpisodeRecord]:
    """``n`` paired episodes (seeds ``seed0 ..``) of every policy on every scenario through ``baselines``' runner
    (``plan_chunks`` + ``run_chunks`` on ``backend``, with its progress bar); records in chunk order."""
    backend = backend or LocalBackend(workers)
    specs = [parse_policy(p) for p in policies]
    seeds = list(seeds_from(seed0, n))
    groups = len(specs) * len(scenarios)
    chunk_size = chunk_size_for(groups, len(seeds), backend.workers)
    chunks = plan_chunks([env_id], list(scenarios), specs, seeds, chunk_size, world_seeds=world_seeds)
    return run_chunks(chunks, progress=progress, backend=backend)


def by_policy(records: Iterable[EpisodeRecord], scenario: str | None = None) -> dict[str, list[EpisodeRecord]]:
    """Policy label -> records (optionally of one scenario label), in first-seen order, sorted by seed."""
    out: dict[str, list[EpisodeRecord]] = {}
    for r in records:
        if scenario is None or r.scenario == scenario:
            out.setdefault(r.policy, []).append(r)
    return {k: sorted(v, key=lambda r: r.seed) for k, v in out.items()}


class _Snapshots(Policy):
    """Wraps a policy; keeps ``render_state()`` when ``predict`` is called at step t in ``times`` (before acting)."""

    def __init__(self, inner: Policy, env: Any, times: Iterable[int]):
        self.inner, self.env, self.times = inner, env, frozenset(int(t) for t in times)
        self.label = inner.label
        self.states: dict[int, dict[str, Any]] = {}
        self._t = 0

    def reset(self, seed: int | Sequence[int] | None = None) -> None:
        self.inner.reset(seed)
        self.states, self._t = {}, 0

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        if self._t in self.times:
            self.states[self._t] = self.env.unwrapped.render_state()
        self._t += 1
        return self.inner.predict(observation, state, episode_start, deterministic)


def snapshot_run(
    env_id: str,
    scenario: str,
    policy: str,
    seed: int = SEED0,
    times: Iterable[int] = (0,),
    overrides: Mapping[str, Any] | None = None,
) -> tuple[EpisodeRecord, dict[int, dict[str, Any]]]:
    """One episode through the runner's ``run_episode``, with ``render_state()`` at each of ``times`` (t = 0 is
    the state after ``reset``; the last step's is added after the episode). Returns the record (its world kept)."""
    env = make_env(env_id, scenario, overrides)
    try:
        snap = _Snapshots(make_policy(policy, env), env, times)
        record = run_episode(env, snap, seed, env_id=env_id, scenario=scenario, keep_world=True)
        states = dict(snap.states)
        states[record.n_steps] = env.unwrapped.render_state()
        return record, states
    finally:
        env.close()


# --- Fig. 3 and beyond: statistics of the worlds --------------------------------------------------------------


@dataclass
class Connectivity:
    """Fig. 3 over realisations: the connected fraction of the workspace (true SNR >= T), and the fraction of cells
    that the disc of the mean path loss (-12.89 - 30 log10 d >= T) classifies wrongly."""

    seeds: np.ndarray
    connected: np.ndarray
    disc_error: np.ndarray
    disc_radius: float


def _connectivity_chunk(seeds: tuple[int, ...]) -> tuple[list[float], list[float], float]:
    env = make_env(LEARNING, "paper_learning")
    try:
        sc = env.unwrapped.scenario.to_dict()
        radius = 10.0 ** ((sc["k_db"] - sc["threshold_db"]) / (10.0 * sc["n_pl"]))
        connected, wrong = [], []
        for seed in seeds:
            _, ws, truth = _world(env, seed)
            q = ws.grid_points()
            on = truth.snr_db.ravel() >= sc["threshold_db"]
            disc = np.linalg.norm(q - np.asarray(sc["base_station"]), axis=1) <= radius
            connected.append(float(np.mean(on)))
            wrong.append(float(np.mean(on != disc)))
        return connected, wrong, radius
    finally:
        env.close()


def connectivity(
    n: int, seed0: int = SEED0, workers: int = 1, progress: bool = True, backend: Backend | None = None
) -> Connectivity:
    """:class:`Connectivity` over ``n`` worlds of ``paper_learning`` (the worlds of Fig. 5)."""
    seeds = list(seeds_from(seed0, n))
    parts = _map(_connectivity_chunk, seeds, workers, backend, "fig3", progress, per_chunk=32)
    return Connectivity(
        seeds=np.array(seeds),
        connected=np.concatenate([p[0] for p in parts]),
        disc_error=np.concatenate([p[1] for p in parts]),
        disc_radius=float(parts[0][2]),
    )


@dataclass
class BetaEstimates:
    """beta from the 1 % prior of ``paper_learning`` by Eq. 6 (weighted, theta and alpha from Eq. 5) and by the
    profile likelihood (without a nugget, as the envs' ``estimate_beta``, and with the nugget sigma_omega^2 of the
    Rician fading), and the realised ANMSE of Eq. 7 (theta, alpha by GLS, Eq. 4) with each beta and the true one."""

    seeds: np.ndarray
    beta_true: float
    beta_eq6: np.ndarray
    beta_ml: np.ndarray
    beta_ml_nugget: np.ndarray
    nugget: float  #: sigma_omega^2 [dB^2] of the preset's fading
    alpha_gls: np.ndarray  #: alpha-hat by GLS (Eq. 4) with the true beta, from the same samples [dB^2]
    anmse: Mapping[str, np.ndarray]  #: "true", "eq6", "ml", "ml_nugget" -> (n,)


def _nugget(sc: Mapping[str, Any]) -> float:
    return float(ca.ChannelParams(fading=sc["fading"], rician_k=sc.get("rician_k")).multipath_db_var)


def _beta_chunk(seeds: tuple[int, ...]) -> dict[str, list[float]]:
    env = make_env(LEARNING, "paper_learning")
    try:
        sc = env.unwrapped.scenario.to_dict()
        bs = sc["base_station"]
        nugget = _nugget(sc)
        out: dict[str, list[float]] = {}
        for seed in seeds:
            state, ws, truth = _world(env, seed)
            x = np.asarray(state["measurements"], dtype=np.float64)
            y = truth.at(x)
            theta, alpha = ca.estimate_path_loss(x, y, bs)  # Eq. 5
            out.setdefault("alpha_gls", []).append(float(ca.estimate_path_loss(x, y, bs, beta=sc["beta"])[1]))
            betas = {
                "true": float(sc["beta"]),
                "eq6": float(ca.estimate_beta(x, y, bs, alpha, theta, weighted=True)),
                "ml": float(ca.estimate_beta_ml(x, y, bs)),
                "ml_nugget": float(ca.estimate_beta_ml(x, y, bs, noise_var=nugget)),
            }
            q = ws.grid_points()
            y_true = truth.snr_db.ravel()
            for name, beta in betas.items():
                if name != "true":
                    out.setdefault(name, []).append(beta)
                predictor = ca.ChannelPredictor(bs, beta=beta)
                predictor.fit(x, y)
                mean, _ = predictor.predict(q)
                out.setdefault(f"anmse_{name}", []).append(float(np.sum((mean - y_true) ** 2) / np.sum(y_true**2)))
        return out
    finally:
        env.close()


def beta_estimators(
    n: int, seed0: int = SEED0, workers: int = 1, progress: bool = True, backend: Backend | None = None
) -> BetaEstimates:
    """:class:`BetaEstimates` over ``n`` worlds of ``paper_learning`` (100 prior measurements each)."""
    seeds = list(seeds_from(seed0, n))
    parts = _map(_beta_chunk, seeds, workers, backend, "beta", progress)

    def cat(key: str) -> np.ndarray:
        return np.array([v for p in parts for v in p[key]])

    return BetaEstimates(
        seeds=np.array(seeds),
        beta_true=float(ca.Scenario("paper_learning").to_dict()["beta"]),
        beta_eq6=cat("eq6"),
        beta_ml=cat("ml"),
        beta_ml_nugget=cat("ml_nugget"),
        nugget=_nugget(ca.Scenario("paper_learning").to_dict()),
        alpha_gls=cat("alpha_gls"),
        anmse={k: cat(f"anmse_{k}") for k in ("true", "eq6", "ml", "ml_nugget")},
    )
