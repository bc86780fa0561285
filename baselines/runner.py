"""The one episode runner: (policy, env id, scenario, seeds) chunks -> per-episode records.

``run_chunk(chunk)`` is the unit of work of every backend (:mod:`baselines.backends`: the local process pool
or a Ray task, for ``baselines.evaluate`` and ``paper.figures``): it builds the env and the policy, runs one
episode per seed with ``env.reset(seed=seed)`` and returns plain picklable :class:`EpisodeRecord` s. A chunk's
result depends only on its seeds, never on the worker, the chunking, the backend or the order.

**Paired seeds.** ``env.reset(seed=s)`` fixes the ground-truth channel, the prior measurements, the robot's
start, the target's path and the sensing noise (independent Rust random streams), and the ``random``
policy is seeded from ``s`` too, so every policy meets the same world on the same seed and differences
between policies are paired.

**Seeds** come from the named splits of :mod:`baselines.seeds` (train, validation, dev, test); evaluation
worlds (dev, test) are never trained on.
"""

from __future__ import annotations

import contextlib
import math
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import commaware
import gymnasium as gym
import numpy as np

from baselines.policies import Policy, PolicySpec, make_policy, parse_policy, resolve_agent
from baselines.seeds import DEV, seeds_from

__all__ = [
    "EVAL_SEED0",
    "Chunk",
    "EpisodeRecord",
    "ScenarioSpec",
    "World",
    "build_scenario",
    "chunk_size_for",
    "default_preset",
    "make_env",
    "plan_chunks",
    "run_chunk",
    "run_episode",
    "seeds_from",
    "validate_env",
    "validate_scenario",
]

#: First seed of the dev split (the default evaluation seeds); training and validation use seeds below it.
EVAL_SEED0 = DEV.start


@dataclass(frozen=True)
class World:
    """What the seed fixed, read right after ``reset`` (``render_state()``): for pictures and pairing checks."""

    truth_snr_db: np.ndarray  #: (ny, nx) true SNR [dB], row 0 the lowest y
    x: tuple[float, float]  #: workspace x range [m]
    y: tuple[float, float]  #: workspace y range [m]
    threshold_db: float  #: connection threshold T [dB]
    base_station: tuple[float, float]  #: q_b [m]
    obstacles: tuple[tuple[float, float, float, float], ...]  #: (x0, y0, x1, y1) [m]
    prior_measurements: np.ndarray  #: (k0, 2) positions measured before t = 0 [m]


@dataclass(eq=False)
class EpisodeRecord:
    """One episode: identifiers, scalars and per-step traces (plain numpy data, picklable).

    Step t = 1..n_steps is the t-th ``env.step``; traces have one entry per step, ``positions`` and
    ``target`` one per time 0..n_steps.
    """

    env_id: str
    scenario: str
    policy: str
    seed: int
    n_steps: int
    mean_trace_p: float  #: time average of tr P(t|t) over the steps [m^2]
    delivery_ratio: float  #: packet delivery ratio, mean of info["received"]
    information: float  #: information delivered, sum of info["realized_innovation"] [m^-2]
    final_anmse: float  #: info["anmse"] at the last step
    episode_return: float  #: sum of rewards
    trace_p: np.ndarray  #: (n_steps,) tr P(t|t) [m^2]
    received: np.ndarray  #: (n_steps,) bool, packet delivered
    expected_innovation: np.ndarray  #: (n_steps,) [m^-2]
    realized_innovation: np.ndarray  #: (n_steps,) [m^-2]
    anmse: np.ndarray  #: (n_steps,) ANMSE of the predictor's variance (info["anmse"], the paper's definition)
    anmse_realized: np.ndarray  #: (n_steps,) ANMSE of the realised squared error against the truth
    reward: np.ndarray  #: (n_steps,)
    positions: np.ndarray  #: (n_steps + 1, 2) robot positions q(t) [m]
    target: np.ndarray  #: (n_steps + 1, 2) true target x(t) [m]; (0, 2) without a target
    world: World | None = None  #: kept for the chunk's ``world_seeds`` only
    #: (N, n_steps + 1, 2) every robot's positions [m] of a team's episode (``baselines.team``; ``positions`` is
    #: robot 0's, ``received`` the fraction of the robots' packets received); None for one robot
    robots: np.ndarray | None = None

    #: Names of the scalar fields (the columns of the per-episode CSV).
    SCALARS = ("n_steps", "mean_trace_p", "delivery_ratio", "information", "final_anmse", "episode_return")
    #: Names of the per-step traces.
    TRACES = ("trace_p", "received", "expected_innovation", "realized_innovation", "anmse", "anmse_realized", "reward")

    @classmethod
    def from_traces(
        cls,
        traces: Mapping[str, np.ndarray],
        *,
        positions: np.ndarray,
        targets: Sequence[Any],
        **identifiers: Any,
    ) -> EpisodeRecord:
        """The record of an episode from its per-step ``traces`` (every name of ``TRACES``), the path ``positions``,
        the true target at each time (``targets``, empty without a target) and the other fields (``identifiers``:
        env_id, scenario, policy, seed, world, robots); the scalars are computed from the traces."""
        return cls(
            n_steps=len(traces["reward"]),
            mean_trace_p=float(np.mean(traces["trace_p"])),
            delivery_ratio=float(np.mean(traces["received"])),
            information=float(np.sum(traces["realized_innovation"])),
            final_anmse=float(traces["anmse"][-1]),
            episode_return=float(np.sum(traces["reward"])),
            positions=positions,
            target=np.array(targets, dtype=np.float64).reshape(-1, 2),
            **identifiers,
            **traces,
        )


@dataclass(frozen=True)
class ScenarioSpec:
    """A scenario of an evaluation: a preset (``None``: the env's default) plus overrides, with its label."""

    preset: str | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    label: str | None = None

    def label_for(self, env_id: str) -> str:
        return self.label or self.preset or default_preset(env_id)


@dataclass(frozen=True)
class Chunk:
    """A unit of work: one policy on one env and scenario, one episode per seed.

    The run's inputs are built once, here, in the process that plans the run: ``policy`` is parsed into a
    :class:`~baselines.policies.PolicySpec` and ``built`` is the validated ``commaware.Scenario`` of the env's
    task (preset + overrides), handed straight to the env (``make_env``) in the worker.

    Args:
        env_id: a registered commaware id (``commaware.ENV_IDS``).
        policy: a policy spec (see :mod:`baselines.policies`); parsed on construction.
        seeds: one episode per seed.
        scenario: a preset name; ``None`` takes the env's default preset.
        overrides: scenario keys (``max_episode_steps`` also sets the time limit).
        scenario_label: names the scenario in records (default: the preset name).
        world_seeds: seeds whose records keep their :class:`World`.

    Raises:
        ValueError: an unknown env id, preset, key or value, or a bad policy spec (the message names it).
    """

    env_id: str
    policy: str | Mapping[str, Any] | PolicySpec
    seeds: tuple[int, ...]
    scenario: str | None = None
    overrides: Mapping[str, Any] = field(default_factory=dict)
    scenario_label: str | None = None
    world_seeds: frozenset[int] = frozenset()
    built: commaware.Scenario | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "policy", parse_policy(self.policy))
        if self.built is None:
            object.__setattr__(self, "built", build_scenario(self.env_id, self.scenario, self.overrides))

    @property
    def spec(self) -> PolicySpec:
        """The parsed policy."""
        assert isinstance(self.policy, PolicySpec)
        return self.policy

    @property
    def label(self) -> str:
        """The scenario's label in the records."""
        return self.scenario_label or self.scenario or default_preset(self.env_id)


def validate_env(env_id: str) -> None:
    """Raises ``ValueError`` naming ``env_id`` unless it is a commaware env id."""
    if env_id not in commaware.ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; valid: {', '.join(commaware.ENV_IDS)}")


def default_preset(env_id: str) -> str:
    """The preset an env id uses by default."""
    validate_env(env_id)
    return commaware.ENV_IDS[env_id][1]


def validate_scenario(preset: str | None, overrides: Mapping[str, Any] | None = None) -> None:
    """Raises ``ValueError`` naming an unknown preset (with the valid ones) or a bad override key/value."""
    presets = commaware.Scenario.presets()
    if preset is not None and preset not in presets:
        raise ValueError(f"unknown scenario preset {preset!r}; valid: {', '.join(presets)}")
    commaware.Scenario(preset or presets[0], **dict(overrides or {}))


def build_scenario(env_id: str, preset: str | None = None, overrides: Mapping[str, Any] | None = None):
    """The validated ``commaware.Scenario`` of ``env_id`` on ``preset`` (``None``: the env's default) with
    ``overrides``, built for the env's task so the env takes it as it is.

    Raises:
        ValueError: an unknown env id, preset (with the valid ones), key or value (the message names it).
    """
    from commaware.envs import build_scenario as env_scenario

    validate_env(env_id)
    preset = preset or default_preset(env_id)
    validate_scenario(preset, overrides)
    env_class = getattr(commaware.envs, f"{commaware.ENV_IDS[env_id][0]}Env")
    return env_scenario(env_class._task, preset, dict(overrides or {}))


def make_env(
    env_id: str, scenario: str | commaware.Scenario | None = None, overrides: Mapping[str, Any] | None = None
) -> gym.Env:
    """``gymnasium.make(env_id)`` on ``scenario`` (a ``commaware.Scenario``, handed to the env as it is, or a
    preset name with ``overrides``); the time limit is the scenario's ``max_episode_steps`` (so an override of it
    sets both the limit and the env's own key)."""
    if isinstance(scenario, commaware.Scenario):
        if overrides:
            raise ValueError("invalid overrides: give them with a preset name, not with a built Scenario")
        built = scenario
    else:
        built = build_scenario(env_id, scenario, overrides)
    return gym.make(env_id, max_episode_steps=built.to_dict()["max_episode_steps"], scenario=built)


def _world(state: Mapping[str, Any]) -> World:
    return World(
        truth_snr_db=np.array(state["truth_snr_db"], dtype=np.float64),
        x=tuple(map(float, state["x"])),
        y=tuple(map(float, state["y"])),
        threshold_db=float(state["threshold_db"]),
        base_station=tuple(map(float, state["base_station"])),
        obstacles=tuple(tuple(map(float, o)) for o in state["obstacles"]),
        prior_measurements=np.array(state["measurements"], dtype=np.float64).reshape(-1, 2),
    )


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int,
    *,
    env_id: str = "",
    scenario: str = "",
    keep_world: bool = False,
) -> EpisodeRecord:
    """Runs one episode of ``policy`` in ``env`` from ``env.reset(seed=seed)`` until it ends.

    Args:
        env: a single (wrapped) commaware env; the policy must be bound to it.
        policy: the policy; ``policy.reset(seed)`` is called first.
        seed: the episode seed (it fixes the world: see the module docs).
        env_id: identifier copied into the record.
        scenario: identifier copied into the record.
        keep_world: keep the :class:`World` in the record.
    """
    obs, _ = env.reset(seed=int(seed))
    policy.reset(int(seed))
    sim = env.unwrapped
    has_target = sim.has_target
    world = _world(sim.render_state()) if keep_world else None
    targets = [sim.true_target()] if has_target else []
    steps: dict[str, list[Any]] = {key: [] for key in EpisodeRecord.TRACES}
    state = None
    episode_start = np.ones(1, dtype=bool)
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        for key in EpisodeRecord.TRACES:
            if key != "reward":
                steps[key].append(info[key])
        steps["reward"].append(float(reward))
        if has_target:
            targets.append(sim.true_target())
        if terminated or truncated:
            break
    positions = sim.trajectory()
    traces = {key: np.asarray(values, dtype=np.float64) for key, values in steps.items()}
    traces["received"] = np.asarray(steps["received"], dtype=bool)
    return EpisodeRecord.from_traces(
        traces,
        positions=positions,
        targets=targets,
        env_id=env_id,
        scenario=scenario,
        policy=policy.label,
        seed=int(seed),
        world=world,
    )


@contextlib.contextmanager
def _one_torch_thread() -> Iterator[None]:
    """torch on one thread while the chunk runs (restored after), if the policy imported torch.

    The agents' networks see one observation per step: on 2 threads each forward pass paid the threads'
    synchronisation, 48-110 ms against 9-11 ms on one thread on this (loaded) 2-core machine. It also makes a
    chunk's results independent of the caller's torch thread count.
    """
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def run_chunk(chunk: Chunk) -> list[EpisodeRecord]:
    """Runs every seed of ``chunk`` (one fresh env, one policy) and returns one record per seed, in order."""
    env = make_env(chunk.env_id, chunk.built)
    try:
        policy = make_policy(chunk.spec, env)
        with _one_torch_thread():
            return [
                run_episode(
                    env, policy, seed, env_id=chunk.env_id, scenario=chunk.label, keep_world=seed in chunk.world_seeds
                )
                for seed in chunk.seeds
            ]
    finally:
        env.close()


def plan_chunks(
    envs: Sequence[str],
    scenarios: Sequence[ScenarioSpec],
    policies: Sequence[PolicySpec],
    seeds: Sequence[int],
    chunk_size: int,
    world_seeds: Iterable[int] = (),
) -> list[Chunk]:
    """The chunk plan of a run: every (env, scenario, policy) group's seeds cut into ``chunk_size`` pieces, each
    chunk carrying its group's scenario (built once per group) and parsed policy (``agent``: the committed agent
    of the scenario's preset)."""
    if chunk_size < 1:
        raise ValueError(f"invalid chunk_size: a positive integer, got {chunk_size}")
    keep = frozenset(int(s) for s in world_seeds)
    seeds = [int(s) for s in seeds]
    chunks = []
    for env_id in envs:
        for sc in scenarios:
            built = build_scenario(env_id, sc.preset, sc.overrides)
            for spec in policies:
                spec = resolve_agent(spec, env_id, sc.preset or default_preset(env_id))
                for i in range(0, len(seeds), chunk_size):
                    part = tuple(seeds[i : i + chunk_size])
                    chunks.append(
                        Chunk(
                            env_id=env_id,
                            policy=spec,
                            seeds=part,
                            scenario=sc.preset,
                            overrides=dict(sc.overrides),
                            scenario_label=sc.label_for(env_id),
                            world_seeds=keep & frozenset(part),
                            built=built,
                        )
                    )
    return chunks


def chunk_size_for(groups: int, n_seeds: int, workers: int, most: int = 16) -> int:
    """Episodes per chunk: about four chunks per worker over ``groups`` x ``n_seeds`` episodes, at most ``most``
    (small chunks balance the load and show progress; results do not depend on it)."""
    return max(1, min(most, n_seeds, math.ceil(groups * n_seeds / (4 * max(1, workers)))))
