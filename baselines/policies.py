"""Baseline policies with stable-baselines3's ``predict`` interface, and their registry.

Every policy has ``predict(observation, state=None, episode_start=None, deterministic=True) -> (actions, state)``
and works on a single env (one observation, one action) and on the native vector env of
``gymnasium.make_vec(id, num_envs=n, vectorization_mode="vector_entry_point")`` (a batch in, a batch out).
``reset(seed)`` is called by the episode runner at the start of each episode with the episode's seed.

| spec | policy |
|---|---|
| ``greedy_tgt`` | greedy planner, J_tgt (Eq. 19-20) |
| ``greedy_chnl`` | greedy planner, J_chnl (Eq. 12-13) |
| ``greedy_tot`` | greedy planner, J_tot = J_tgt + gamma(t) J_chnl (Eq. 21) with the scenario's gamma schedule |
| ``chnl_optimal`` | the next position minimising the averaged variance after one more measurement |
| ``unaware`` | communication-unaware planner (sensing quality alone) |
| ``random`` | uniform over the action space, seeded from the episode seed |
| ``lawnmower`` | a boustrophedon sweep of the workspace whose path length matches the episode's (deterministic) |
| ``nonmyopic`` | receding-horizon beam search; ``horizon``, ``beam_width`` (default: ``NONMYOPIC_DEFAULTS``), |
|  | ``objective``, ``gamma``; ``value=PATH``: a learned leaf value (:mod:`baselines.leaf_value`) added to the |
|  | final paths' objectives (``nonmyopic:value=train/agents/X,horizon=12,beam_width=16``) |
| ``clairvoyant`` | the clairvoyant reference: ``nonmyopic``'s search (same options, no ``value``) given the truth, |
|  | P(connected) = 1{true SNR >= T} (``channel=false``: the belief's) and the target's true path |
|  | (``target=false``: the prediction), ``Sim.clairvoyant_action``. An analysis tool: it reads the truth, so |
|  | it is never a baseline for agents |
| ``sb3:[algo:]path.zip`` | an SB3 checkpoint (algo: ``agent.json``'s, else ``ppo``), ``vecnormalize.pkl`` if present |
|  | (a residual agent over a planner when ``agent.json`` beside it says so: :mod:`baselines.residual`); |
|  | ``sb3:RUN_DIR``, a ``train.ppo`` run folder: its ``model.zip``, else its last ``checkpoint/model.zip`` |
| ``agent`` | the committed agent of the env and preset, ``train/agents/<Env>-v0_<preset>/`` (written by |
|  | ``python -m train.export``; an ``sb3:`` spec once the preset is known: :func:`committed_agent`; |
|  | ``baselines.evaluate`` resolves it per scenario); ``agent:variant=V``: ``<Env>-v0_<preset>_V/`` |
|  | (e.g. ``agent:variant=ppo``, PPO from scratch) |

Loading an SB3 checkpoint needs the ``train`` extra (torch, stable-baselines3, sb3-contrib) and, for the agents
of ``train/``, a checkout (their policy class lives in ``train.policies``): without them the spec fails at once
with one :class:`~baselines.backends.MissingExtraError` saying so (:func:`require_sb3`).

The planner policies are bound to their env: they read the robot's belief in Rust
(``env.unwrapped.planner_action`` / ``venv.planner_actions``), never the observation, so they do not depend on
the observation layout. Options follow the name: ``nonmyopic:horizon=8,beam_width=4``,
``greedy_tot:gamma=0.5``, or a mapping ``{"name": "nonmyopic", "horizon": 8}``.
"""

from __future__ import annotations

import abc
import ast
import copy
import importlib
import json
import pickle
import re
import sys
import zipfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import commaware
import numpy as np

from baselines.backends import MissingExtraError
from baselines.leaf_value import load_value
from baselines.residual import AGENT_FILE, PLANNER_KEY, Residual, read_agent_algo, read_agent_file

__all__ = [
    "NONMYOPIC_DEFAULTS",
    "OBJECTIVES",
    "POLICY_NAMES",
    "LawnmowerPolicy",
    "PlannerPolicy",
    "Policy",
    "PolicySpec",
    "RandomPolicy",
    "SB3Policy",
    "agent_name",
    "check_variant",
    "checkpoint_policy_module",
    "committed_agent",
    "make_policy",
    "parse_options",
    "parse_policy",
    "parse_value",
    "require_sb3",
    "resolve_agent",
    "split_policy_list",
]

#: The planner objectives of ``planner_action`` (ARCHITECTURE.md sec. 5).
OBJECTIVES = ("tgt", "chnl", "tot", "unaware", "chnl_optimal")

#: Greedy planner policies: name -> objective.
_GREEDY = {
    "greedy_tgt": "tgt",
    "greedy_chnl": "chnl",
    "greedy_tot": "tot",
    "chnl_optimal": "chnl_optimal",
    "unaware": "unaware",
}

#: Default objective of the non-myopic planner, by the env's task.
_TASK_OBJECTIVE = {"target_tracking": "tgt", "comm_aware": "tot", "channel_learning": "chnl"}

#: Default options of ``nonmyopic``: H and B of the Rust core (``commaware.NONMYOPIC_HORIZON``, ``_BEAM_WIDTH``).
NONMYOPIC_DEFAULTS: Mapping[str, int] = {
    "horizon": commaware.NONMYOPIC_HORIZON,
    "beam_width": commaware.NONMYOPIC_BEAM_WIDTH,
}

#: Every policy name ``make_policy`` knows.
POLICY_NAMES = (*_GREEDY, "random", "lawnmower", "nonmyopic", "clairvoyant", "sb3", "agent")

#: The committed agents (``train/agents`` of the checkout), one folder per env and preset.
AGENTS_DIR = Path(__file__).resolve().parents[1] / "train" / "agents"

#: Options each policy accepts.
_OPTIONS: dict[str, tuple[str, ...]] = {
    **{name: () for name in _GREEDY},
    "greedy_tot": ("gamma",),
    "random": (),
    "lawnmower": (),
    "nonmyopic": ("objective", "gamma", "horizon", "beam_width", "value"),
    "clairvoyant": ("objective", "gamma", "horizon", "beam_width", "channel", "target"),
    "sb3": ("algo", "path"),
    "agent": ("variant",),
}

#: An agent variant's name (the folder suffix of another trainer's agent of the same preset, e.g. ``ppo``).
_VARIANT = re.compile(r"[a-z0-9][a-z0-9_]*")

#: stable-baselines3 algorithms by lower-case name (sb3_contrib's, when installed, are added on use).
_SB3_CLASSES = {
    "a2c": "A2C",
    "ddpg": "DDPG",
    "dqn": "DQN",
    "ppo": "PPO",
    "sac": "SAC",
    "td3": "TD3",
    "ars": "ARS",
    "crossq": "CrossQ",
    "maskableppo": "MaskablePPO",
    "qrdqn": "QRDQN",
    "recurrentppo": "RecurrentPPO",
    "tqc": "TQC",
    "trpo": "TRPO",
}
_SB3_ALGOS = ("a2c", "ddpg", "dqn", "ppo", "sac", "td3")
_SB3_CONTRIB_ALGOS = ("ars", "crossq", "maskableppo", "qrdqn", "recurrentppo", "tqc", "trpo")


@dataclass(frozen=True)
class PolicySpec:
    """A parsed, validated policy spec: ``name`` plus ``options``; ``label`` names it in tables and files."""

    name: str
    options: Mapping[str, Any] = field(default_factory=dict)
    label: str = ""


def parse_value(text: str) -> Any:
    """An option value: a Python literal (``8``, ``0.5``, ``None``, ``(1, 2)``) or else the string itself."""
    lowered = text.strip().lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered in ("none", "null"):
        return None
    try:
        return ast.literal_eval(text.strip())
    except (ValueError, SyntaxError):
        return text.strip()


def split_policy_list(text: str) -> list[str]:
    """Splits ``"greedy_tot,nonmyopic:horizon=8,beam_width=4,random"`` into specs.

    A comma-separated piece of the form ``key=value`` (no ``:`` before the ``=``) continues the options of
    the spec before it; every other piece starts a new spec.
    """
    specs: list[str] = []
    for piece in (p.strip() for p in text.split(",")):
        if not piece:
            continue
        head = piece.split("=", 1)[0]
        if "=" in piece and ":" not in head and specs and ":" in specs[-1]:
            specs[-1] += "," + piece
        else:
            specs.append(piece)
    return specs


def _sb3_algos() -> tuple[str, ...]:
    return _SB3_ALGOS + _SB3_CONTRIB_ALGOS


def parse_options(policy: str, text: str) -> dict[str, Any]:
    """The ``key=value,key=value`` options of a policy spec (``horizon=8,beam_width=16``), each value through
    :func:`parse_value`; ``ValueError`` naming a malformed item and ``policy``."""
    options: dict[str, Any] = {}
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"invalid option {item!r} of policy {policy!r}: expected key=value")
        options[key.strip()] = parse_value(value)
    return options


def parse_policy(spec: str | Mapping[str, Any] | PolicySpec) -> PolicySpec:
    """Parses and validates a policy spec (no env needed; a missing checkpoint is found here).

    Raises:
        ValueError: unknown policy (the message lists the valid names), unknown option or bad option value.
        FileNotFoundError: an ``sb3:`` checkpoint that does not exist (the message names the path).
    """
    if isinstance(spec, PolicySpec):
        return spec
    if isinstance(spec, Mapping):
        options = dict(spec)
        if "name" not in options:
            raise ValueError(f"invalid policy spec {spec!r}: a mapping needs a 'name' key")
        name = str(options.pop("name"))
        label = str(options.pop("label", "")) or _label(name, options)
    elif isinstance(spec, str):
        text = spec.strip()
        name, _, rest = text.partition(":")
        if name == "sb3":
            algo, sep, path = rest.partition(":")
            options = {"algo": algo.lower(), "path": path} if sep and algo.lower() in _sb3_algos() else {"path": rest}
        else:
            options = parse_options(name, rest)
        label = text
    else:
        raise ValueError(f"invalid policy spec: expected a string or a mapping, got {type(spec).__name__}")
    if name not in POLICY_NAMES:
        raise ValueError(f"unknown policy {name!r}; valid policies: {', '.join(POLICY_NAMES)} (sb3 as sb3:<path.zip>)")
    unknown = sorted(set(options) - set(_OPTIONS[name]))
    if unknown:
        valid = ", ".join(_OPTIONS[name]) or "none"
        raise ValueError(f"unknown option(s) {', '.join(unknown)} of policy {name!r}; valid options: {valid}")
    if name in ("nonmyopic", "clairvoyant"):
        for key in ("horizon", "beam_width"):
            value = options.get(key, NONMYOPIC_DEFAULTS[key])
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"invalid {key} of policy {name!r}: a positive integer, got {value!r}")
        objective = options.get("objective")
        if objective is not None and objective not in OBJECTIVES:
            raise ValueError(f"invalid objective {objective!r} of policy {name!r}; valid: {', '.join(OBJECTIVES)}")
        for key in ("channel", "target"):
            if key in options and not isinstance(options[key], bool):
                raise ValueError(f"invalid {key} of policy {name!r}: true or false, got {options[key]!r}")
        if options.get("value") is not None:
            if options.get("horizon", NONMYOPIC_DEFAULTS["horizon"]) < 2:
                raise ValueError("invalid value of policy 'nonmyopic': a leaf value needs horizon >= 2")
            options["value"] = str(options["value"])
            load_value(options["value"])
    if name == "agent":
        check_variant(options.get("variant"))
    if "gamma" in options and options["gamma"] is not None:
        gamma = options["gamma"]
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)):
            raise ValueError(f"invalid gamma of policy {name!r}: a number or None, got {gamma!r}")
        options["gamma"] = float(gamma)
    if name == "sb3":
        options["path"] = str(_checkpoint_path(options.get("path", "")))
        require_sb3(options["path"])
        algo = options.get("algo")
        if algo is not None and algo not in _sb3_algos():
            raise ValueError(f"unknown sb3 algorithm {algo!r}; valid: {', '.join(_sb3_algos())}")
    return PolicySpec(name, options, label)


def check_variant(variant: str | None) -> str | None:
    """``variant`` if it is None or a variant name (lower-case letters, digits, ``_``), else a ValueError."""
    if variant is not None and not (isinstance(variant, str) and _VARIANT.fullmatch(variant)):
        raise ValueError(f"invalid variant {variant!r}: lower-case letters, digits and '_' (e.g. 'ppo')")
    return variant


def agent_name(env_id: str, preset: str, variant: str | None = None) -> str:
    """The folder of the committed agent of ``env_id`` on ``preset`` in ``train/agents``: ``<Env>-v0_<preset>``, or
    ``<Env>-v0_<preset>_<variant>`` for a variant (another trainer's agent of the preset, e.g. ``ppo``: PPO from
    scratch)."""
    base = f"{env_id.split('/')[-1]}_{preset}"
    return base if check_variant(variant) is None else f"{base}_{variant}"


def resolve_agent(spec: PolicySpec, env_id: str, preset: str) -> PolicySpec:
    """An ``agent`` spec as the ``sb3:`` spec of the committed agent (its variant's) of ``env_id`` on ``preset``,
    keeping its label; any other spec as it is."""
    if spec.name != "agent":
        return spec
    return committed_agent(env_id, preset, variant=spec.options.get("variant"), label=spec.label)


def committed_agent(
    env_id: str,
    preset: str,
    agents_dir: str | Path | None = None,
    variant: str | None = None,
    label: str = "agent",
) -> PolicySpec:
    """The ``agent`` policy of ``env_id`` on ``preset``: the ``sb3:`` spec of its committed agent (of ``variant``:
    the folder :func:`agent_name` names), labelled ``label``.

    The folder (in ``agents_dir``, default :data:`AGENTS_DIR`) is one ``python -m train.export`` wrote: its
    ``agent.json`` names the algorithm, env, preset and variant.

    Raises:
        FileNotFoundError: no agent is committed for that env and preset (the message lists those that are), or
            this install has no ``train/agents`` (the agents live in a checkout).
        ValueError: the folder's ``agent.json`` was not written by ``train.export`` or is of another env or preset.
        MissingExtraError: the ``train`` extra (or the checkout's ``train`` package) is missing.
    """
    agents_dir = Path(AGENTS_DIR if agents_dir is None else agents_dir)
    if not agents_dir.is_dir():
        raise FileNotFoundError(
            f"the committed agents live in train/agents of a checkout of commaware, and this one has none "
            f"({agents_dir} missing): {_TRAIN_EXTRA}"
        )
    folder = agents_dir / agent_name(env_id, preset, variant)
    if not (folder / "model.zip").is_file():
        have = sorted(p.name for p in agents_dir.glob("*") if (p / "model.zip").is_file())
        raise FileNotFoundError(
            f"no committed agent for {env_id} on {preset!r} ({folder / 'model.zip'} missing); committed: "
            f"{', '.join(have) or 'none'}"
        )
    agent = json.loads((folder / AGENT_FILE).read_text()) if (folder / AGENT_FILE).is_file() else {}
    missing = sorted({"algo", "env_id", "preset"} - set(agent))
    if missing:
        raise ValueError(
            f"{folder / AGENT_FILE} lacks {', '.join(missing)}: not an agent folder of train.export "
            f"(re-export it: python -m train.export {folder})"
        )
    if (agent["env_id"], agent["preset"], agent.get("variant")) != (env_id, preset, variant):
        raise ValueError(
            f"{folder / AGENT_FILE} is the agent of {agent['env_id']} on {agent['preset']!r} "
            f"(variant {agent.get('variant')!r})"
        )
    require_sb3(folder / "model.zip")
    return PolicySpec("sb3", {"path": str(folder / "model.zip")}, label)


#: How to get what loading an SB3 checkpoint needs.
_TRAIN_EXTRA = (
    "clone the repository, run `make setup-train` there (or `pip install -e '.[train]'`) and run from its root"
)


def checkpoint_policy_module(path: str | Path) -> str | None:
    """The module of the policy class pickled in the SB3 checkpoint ``path`` (``train.policies`` for the agents of
    ``train/``), or None if the file is not such a checkpoint (SB3 names that problem when it loads it)."""
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read("data"))
        return str(data["policy_class"]["__module__"])
    except (OSError, KeyError, TypeError, ValueError, zipfile.BadZipFile):
        return None


def require_sb3(path: str | Path) -> None:
    """Checks that the SB3 checkpoint ``path`` can be loaded here: torch, stable-baselines3 and the module of its
    policy class import.

    Raises:
        MissingExtraError: (an ImportError) one message: what cannot be imported, that the ``train`` extra and
            (for a policy class of ``train/``) a checkout are needed, and how to get them.
    """
    module = checkpoint_policy_module(path)
    for name in ("torch", "stable_baselines3", *([module] if module else [])):
        try:
            importlib.import_module(name)
        except ImportError as e:
            where = f"; its policy class is {module}'s" if module else ""
            raise MissingExtraError(
                f"loading the SB3 checkpoint {path} needs the `train` extra and a checkout of commaware{where}: "
                f"{_TRAIN_EXTRA} (cannot import {e.name or name})"
            ) from None


def _label(name: str, options: Mapping[str, Any]) -> str:
    if name == "sb3":
        algo = options.get("algo")
        return f"sb3:{algo}:{options.get('path', '')}" if algo else f"sb3:{options.get('path', '')}"
    return name + (":" + ",".join(f"{k}={v}" for k, v in options.items()) if options else "")


def _checkpoint_path(path: str) -> Path:
    """The checkpoint file: ``path``, ``path + ".zip"`` (as SB3 accepts), or the model of a ``train.ppo`` run folder:
    its ``model.zip``, else (a run stopped before its end) its last checkpoint, ``checkpoint/model.zip`` (said on
    stderr). A missing ``RUN/model.zip`` whose run has a checkpoint names the checkpoint."""
    if not path:
        raise ValueError("invalid policy 'sb3': expected sb3:<path.zip>, sb3:<algo>:<path.zip> or sb3:<run folder>")
    p = Path(path)
    checkpoint = (p if p.is_dir() else p.parent) / "checkpoint" / "model.zip"
    if p.is_dir():
        if (p / "model.zip").is_file():
            return p / "model.zip"
        if checkpoint.is_file():
            print(
                f"note: sb3:{path}: the run has no final model.zip (it stopped before its end); using its last "
                f"checkpoint {checkpoint} ({_steps(checkpoint)})",
                file=sys.stderr,
            )
            return checkpoint
        raise FileNotFoundError(
            f"sb3 checkpoint not found: the folder {path} has no model.zip nor checkpoint/model.zip"
        )
    if p.is_file():
        return p
    if p.suffix != ".zip" and p.with_name(p.name + ".zip").is_file():
        return p.with_name(p.name + ".zip")
    if p.name == "model.zip" and checkpoint.is_file():
        raise FileNotFoundError(
            f"sb3 checkpoint not found: {path}; the run in {p.parent} stopped before its end, its last checkpoint is "
            f"{checkpoint} ({_steps(checkpoint)}): evaluate that (sb3:{checkpoint}, or sb3:{p.parent}, the run "
            f"folder), or finish the run first (python -m train.ppo ... --out {p.parent} --resume)"
        )
    raise FileNotFoundError(f"sb3 checkpoint not found: {path}")


def _steps(checkpoint: Path) -> str:
    progress = checkpoint.with_name("progress.json")
    steps = json.loads(progress.read_text()).get("num_timesteps") if progress.is_file() else None
    return f"{steps:,} steps" if isinstance(steps, int) else "steps unknown"


def _bind(env: Any) -> tuple[Any, bool]:
    """The commaware env under ``env`` and whether it is a native vector env.

    Accepts a (wrapped) single env, a native vector env, or an SB3 VecEnv over one (``commaware.sb3``, also
    under SB3 VecEnv wrappers such as VecNormalize).
    """
    seen = env
    for _ in range(32):
        inner = getattr(seen, "unwrapped", seen)
        if hasattr(inner, "planner_actions"):
            return inner, True
        if hasattr(inner, "planner_action"):
            return inner, False
        if not hasattr(seen, "venv"):
            break
        seen = seen.venv
    raise ValueError(f"invalid env: expected a commaware env or native vector env, got {type(env).__name__}")


class Policy(abc.ABC):
    """A policy with stable-baselines3's ``predict``; ``reset(seed)`` starts an episode."""

    #: The spec's label (set by ``make_policy``).
    label: str = ""

    def reset(self, seed: int | Sequence[int] | None = None) -> None:  # noqa: B027 (deliberately a no-op)
        """Starts an episode seeded ``seed`` (a native vector env: sub-env i gets ``seed + i``, or a list)."""

    @abc.abstractmethod
    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        """The action (a batch of actions on a vector env) and the next recurrent state (None here)."""


class PlannerPolicy(Policy):
    """A planner of the Rust core, bound to its env: reads the robot's belief, not the observation.

    Args:
        env: a single env, a native vector env, or an SB3 VecEnv over one.
        objective: one of ``OBJECTIVES``.
        gamma: the weight of J_chnl for ``"tot"``; ``None`` uses the scenario's schedule.
        **options: passed on to ``planner_action`` (``horizon``, ``beam_width`` for the non-myopic planner).
    """

    def __init__(self, env: Any, objective: str, gamma: float | None = None, **options: Any):
        if objective not in OBJECTIVES:
            raise ValueError(f"invalid objective {objective!r}; valid: {', '.join(OBJECTIVES)}")
        self._env, self._vector = _bind(env)
        self.objective = objective
        self.gamma = gamma
        self.options = dict(options)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        method = self._env.planner_actions if self._vector else self._env.planner_action
        try:
            action = method(self.objective, self.gamma, **self.options)
        except TypeError as e:
            if not self.options:
                raise
            raise TypeError(
                f"{type(self._env).__name__}.{method.__name__} does not accept the options "
                f"{sorted(self.options)}: this commaware build has no non-myopic planner ({e})"
            ) from e
        return action, state


class ClairvoyantPolicy(PlannerPolicy):
    """The clairvoyant reference (``Sim.clairvoyant_action``): the ``nonmyopic`` beam search given the truth.

    An analysis tool, not a policy to compare agents with: it reads the true channel (P(connected) =
    1{true SNR >= T} per truth cell, what decides delivery) and the target's true path x(t+1..t+H): what the
    same search reaches with a perfect belief. Not a bound: the search stays a heuristic, and with a 0/1
    P(connected) a robot far from any connected cell sees J_tgt = 0 on every path, a blind beam
    (``planning::plan_horizon_clairvoyant``; benchmarks/frontier.md has the numbers). With ``chnl`` (ChannelLearning-v0)
    it is the planner itself: kriging variances do not depend on the values, so the truth adds nothing.
    Single envs only (a native vector env has no ``clairvoyant_action``).

    Args:
        env: a single (wrapped) commaware env.
        objective: one of ``OBJECTIVES``.
        gamma: the weight of J_chnl for ``"tot"``; ``None`` uses the scenario's schedule.
        **options: passed on to ``clairvoyant_action``: ``horizon``, ``beam_width`` (the search's H and B),
            ``channel`` (plan with the true P(connected), else the belief's), ``target`` (plan with the target's
            true path, else the prediction); each truth alone separates what the channel's truth and the
            target's are worth.
    """

    def __init__(self, env: Any, objective: str, gamma: float | None = None, **options: Any):
        native, vector = _bind(env)
        if vector or not hasattr(native, "clairvoyant_action"):
            raise ValueError("invalid env of policy 'clairvoyant': a single commaware env (not a vector env)")
        super().__init__(env, objective, gamma, **options)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        return self._env.clairvoyant_action(self.objective, self.gamma, **self.options), state


class RandomPolicy(Policy):
    """Uniform over the action space; ``reset(seed)`` seeds it from the episode seed (paired, reproducible).

    The stream is independent of the env's (a spawned ``SeedSequence`` of the seed), and on a native
    vector env sub-env i draws from the stream of seed ``seed + i``, as a single env reset with that seed.
    """

    #: Spawn key separating the policy's stream from the env's ``np_random`` of the same seed.
    _SPAWN_KEY = (0x72616E64,)

    def __init__(self, env: Any):
        native, vector = _bind(env)
        self._vector = vector
        self._n = native.num_envs if vector else 1
        self._single = native.single_action_space if vector else native.action_space
        self._spaces: list[Any] = []
        self.reset(None)

    def reset(self, seed: int | Sequence[int] | None = None) -> None:
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds: list[int | None] = [None if seed is None else int(seed) + i for i in range(self._n)]
        else:
            seeds = [None if s is None else int(s) for s in seed]
            if len(seeds) != self._n:
                raise ValueError(f"invalid seed: a list of {self._n} seeds is needed, got {len(seeds)}")
        self._spaces = []
        for s in seeds:
            space = copy.deepcopy(self._single)
            sequence = np.random.SeedSequence(s, spawn_key=self._SPAWN_KEY)
            space.seed(int(sequence.generate_state(1, dtype=np.uint64)[0]))
            self._spaces.append(space)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        if not self._vector:
            return self._spaces[0].sample(), state
        return np.stack([np.asarray(space.sample()) for space in self._spaces]), state


class LawnmowerPolicy(Policy):
    """A boustrophedon ("lawnmower") sweep of the workspace at full speed, deterministic (planned in Rust,
    ``commaware.Lawnmower``; ``planning::lawnmower`` documents the sweep).

    At the start of each episode (the observation's ``time`` entry is 0) it plans a serpentine of ``n``
    parallel lanes along the longer side of the workspace, ``s = extent / n`` apart, lane j on the line
    ``lo + s (j + 1/2)`` across and from ``lo + m`` to ``hi - m`` along (``m = min(s, length / 2) / 2``),
    entered at the lane corner nearest the robot. ``n`` is chosen so that the path length (robot to that
    corner, then every lane and turn) is closest to the distance the episode allows,
    ``max_episode_steps * u_max``: the sweep spends the episode's whole path budget once (ties: fewer lanes).
    The robot then moves ``u_max`` along the path every step; past its end it walks the path back (so it
    never idles). Continuous actions are ``u / u_max``; discrete ones the nearest heading x speed.

    The position is read from the observation (``robot``), so the policy also runs on the native vector env
    (one plan per sub-env, re-planned at each sub-env's autoreset). It knows nothing of the channel, and it
    is not obstacle-aware: a blocked step leaves the robot in place and the next step heads for the next
    point of the path.
    """

    def __init__(self, env: Any):
        native, vector = _bind(env)
        self._vector = vector
        self._mower = commaware.Lawnmower(native.scenario, native.num_envs if vector else 1)

    def reset(self, seed: int | Sequence[int] | None = None) -> None:
        self._mower.reset()

    def plan(self, start: np.ndarray) -> np.ndarray:
        """The sweep's waypoints from ``start`` [m] (the first row is ``start``), shape (k, 2)."""
        return self._mower.plan(np.asarray(start, dtype=np.float64))

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        actions = self._mower.actions(observation["robot"], observation["time"])
        if self._vector:
            return actions, state
        return (int(actions[0]) if actions.ndim == 1 else actions[0]), state


class SB3Policy(Policy):
    """A stable-baselines3 checkpoint; observations normalised with ``vecnormalize.pkl`` beside it if present.

    A residual agent (``agent.json`` beside the checkpoint, see :mod:`baselines.residual`) gets the planner's
    action as the observation entry ``planner`` and its output is added to it; it needs ``env``.

    Args:
        path: the checkpoint (``.zip``); ``None`` with ``model`` given.
        env: the env it acts in (its observation keys and action space are checked against the model's).
        algo: the algorithm's lower-case name (``ppo``, ``sac``, ``recurrentppo``, ...; sb3_contrib's when
            installed); None: the ``algo`` of ``agent.json`` beside the checkpoint, else ``ppo``. A recurrent
            model's state goes through ``predict`` (``state``, ``episode_start``), as SB3's does.
        device: torch device of the loaded model.
        model: a live model (e.g. during training) instead of ``path``.
        vecnormalize: the live model's VecNormalize, instead of the file beside ``path``.
        residual: the live model's residual planner, instead of ``agent.json`` beside ``path``.
    """

    def __init__(
        self,
        path: str | Path | None = None,
        env: Any = None,
        algo: str | None = None,
        device: str = "cpu",
        *,
        model: Any = None,
        vecnormalize: Any = None,
        residual: Residual | None = None,
    ):
        self.vecnormalize = None
        if model is not None:
            self.model = model
            self.path = Path(path) if path is not None else Path("<live model>")
            self.residual = residual
            if vecnormalize is not None:
                self.vecnormalize = _eval_copy(vecnormalize)
        else:
            path = _checkpoint_path(str(path))
            require_sb3(path)
            recorded = read_agent_algo(path)
            if algo is not None and recorded is not None and algo != recorded:
                raise ValueError(f"sb3 checkpoint {path}: its agent.json names algo {recorded!r}, the spec {algo!r}")
            cls = _sb3_class(algo or recorded or "ppo")
            self.model = cls.load(str(path), device=device)
            self.path = path
            self.residual = read_agent_file(path)
            stats = path.with_name("vecnormalize.pkl")
            if stats.is_file():
                with stats.open("rb") as f:
                    self.vecnormalize = _eval_copy(pickle.load(f))
        space = self.model.observation_space
        self._keys = tuple(space.spaces) if hasattr(space, "spaces") and isinstance(space.spaces, Mapping) else None
        self._env: Any = None
        self._vector = False
        if self.residual is not None:
            if env is None:
                raise ValueError(f"sb3 checkpoint {self.path}: a residual agent needs its env")
            if self._keys is None or PLANNER_KEY not in self._keys:
                raise ValueError(f"sb3 checkpoint {self.path}: a residual agent's observation needs {PLANNER_KEY!r}")
            self._env, self._vector = _bind(env)
        if env is not None:
            self._check(env)

    def _check(self, env: Any) -> None:
        native, vector = _bind(env)
        obs_space = native.single_observation_space if vector else native.observation_space
        act_space = native.single_action_space if vector else native.action_space
        if self._keys is not None:
            keys = [k for k in self._keys if not (self.residual is not None and k == PLANNER_KEY)]
            missing = sorted(set(keys) - set(obs_space.spaces))
            if missing:
                raise ValueError(f"sb3 checkpoint {self.path}: the env's observation lacks the keys {missing}")
            for key in keys:
                want, got = self.model.observation_space[key].shape, obs_space[key].shape
                if want != got:
                    raise ValueError(f"sb3 checkpoint {self.path}: observation {key!r} has shape {got}, model {want}")
        if act_space != self.model.action_space:
            raise ValueError(
                f"sb3 checkpoint {self.path}: the env's action space {act_space} is not the model's "
                f"{self.model.action_space}"
            )

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Any, Any]:
        planner = None
        if self.residual is not None:
            planner = self.residual.planner(self._env, self._vector)
            observation = {**observation, PLANNER_KEY: planner}
        if self._keys is not None and isinstance(observation, Mapping):
            observation = {key: observation[key] for key in self._keys}
        if self.vecnormalize is not None:
            observation = self.vecnormalize.normalize_obs(observation)
        action, state = self.model.predict(
            observation, state=state, episode_start=episode_start, deterministic=deterministic
        )
        if planner is not None and self.residual is not None:
            action = self.residual.combine(planner, action)
        return action, state


def _eval_copy(vecnormalize: Any) -> Any:
    """A frozen copy of VecNormalize statistics for evaluation (no updates, raw rewards)."""
    out = object.__new__(type(vecnormalize))  # copy.copy would pickle it: a loaded VecNormalize cannot be
    out.__dict__.update(vecnormalize.__dict__)
    out.training = False
    out.norm_reward = False
    return out


def _sb3_class(algo: str) -> type:
    if algo in _SB3_ALGOS:
        import stable_baselines3

        return getattr(stable_baselines3, _SB3_CLASSES[algo])
    if algo in _SB3_CONTRIB_ALGOS:
        try:
            import sb3_contrib
        except ImportError as e:
            raise ValueError(f"sb3 algorithm {algo!r} needs sb3_contrib: pip install sb3-contrib") from e
        return getattr(sb3_contrib, _SB3_CLASSES[algo])
    raise ValueError(f"unknown sb3 algorithm {algo!r}; valid: {', '.join(_sb3_algos())}")


def make_policy(spec: str | Mapping[str, Any] | PolicySpec, env: Any) -> Policy:
    """The policy of ``spec`` bound to ``env`` (a single env, a native vector env, or an SB3 VecEnv over one).

    Raises:
        ValueError: unknown policy (the message lists the valid names) or option; an sb3 model that does not fit.
        FileNotFoundError: a missing ``sb3:`` checkpoint (the message names the path).
    """
    parsed = parse_policy(spec)
    options = dict(parsed.options)
    policy: Policy
    if parsed.name in _GREEDY:
        policy = PlannerPolicy(env, _GREEDY[parsed.name], options.get("gamma"))
    elif parsed.name in ("nonmyopic", "clairvoyant"):
        native, _ = _bind(env)
        task = native.scenario.to_dict()["task"]
        objective = options.get("objective") or _TASK_OBJECTIVE[task]
        search = {
            "horizon": options.get("horizon", NONMYOPIC_DEFAULTS["horizon"]),
            "beam_width": options.get("beam_width", NONMYOPIC_DEFAULTS["beam_width"]),
        }
        if parsed.name == "clairvoyant":
            truth = {"channel": options.get("channel", True), "target": options.get("target", True)}
            policy = ClairvoyantPolicy(env, objective, options.get("gamma"), **search, **truth)
        else:
            value = options.get("value")
            extra = {} if value is None else {"value": load_value(value)}
            policy = PlannerPolicy(env, objective, options.get("gamma"), **search, **extra)
    elif parsed.name == "random":
        policy = RandomPolicy(env)
    elif parsed.name == "agent":
        raise ValueError(
            "policy 'agent' names the committed agent of a preset: resolve it first with "
            "committed_agent(env_id, preset) (baselines.evaluate does so per scenario)"
        )
    elif parsed.name == "lawnmower":
        policy = LawnmowerPolicy(env)
    else:
        policy = SB3Policy(options["path"], env, algo=options.get("algo"))
    policy.label = parsed.label
    return policy
