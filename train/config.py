"""Training configs: RL-Zoo's YAML format plus a ``train`` section that RL Zoo ignores.

A config file has one top-level key that is a commaware env id, holding RL-Zoo hyperparameters (``n_envs``,
``n_timesteps``, ``policy``, ``policy_kwargs`` as a Python string, ``normalize``, ``env_wrapper``,
``env_kwargs`` and the PPO constructor's arguments), so ``python -m rl_zoo3.train --algo ppo --env <id>
--gym-packages commaware -conf <file>`` reads the same file. Our extra keys live in the sibling top-level key
``train`` (RL Zoo reads only the env id's key)::

    commaware/TargetTracking-v0:
      n_envs: 8
      n_timesteps: 400000
      policy: train.policies.MapPolicy
      policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-1.0)"
      normalize: "dict(norm_obs=False, norm_reward=True)"
      env_kwargs: {scenario: paper_tracking, reward_mode: neg_trace_p}
      env_wrapper:
        - train.wrappers.PlannerResidual: {scale: 0.5}
      learning_rate: 1.0e-4
    train:
      seed: 0
      torch_threads: 1

Unknown keys (in either section) raise ``ConfigError`` naming the key and the file.

A third top-level key, ``sweep``, marks the search space of ``python -m train.sweep`` (RL Zoo and
``train.ppo`` ignore it): hyperparameter (a PPO key of the env id's section, or ``train.<key>``) -> one search
spec, plus ``num_samples`` (random draws)::

    sweep:
      num_samples: 4
      learning_rate: {loguniform: [3.0e-5, 3.0e-4]}
      batch_size: {choice: [128, 256]}
      train.planner_twin: {choice: [false, true]}

Specs: ``choice: [v, ...]``, ``uniform: [low, high]``, ``loguniform: [low, high]`` (0 < low),
``randint: [low, high]`` (integers, ``high`` excluded, as ``ray.tune.randint``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import commaware
import yaml

from baselines.seeds import TRAIN, VALIDATION, check_seeds, seeds_from

__all__ = [
    "PPO_KEYS",
    "SWEEP_SPECS",
    "TRAIN_DEFAULTS",
    "ZOO_KEYS",
    "ConfigError",
    "TrainConfig",
    "load_config",
    "parse_config",
    "with_overrides",
]

#: RL-Zoo keys that are not PPO arguments (those RL Zoo knows but we do not run raise an error).
ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "policy_kwargs", "normalize", "env_wrapper", "env_kwargs")
#: RL-Zoo keys we cannot honour on the native vector env.
ZOO_UNSUPPORTED = ("frame_stack", "callback", "vec_env_wrapper", "monitor_kwargs", "normalize_kwargs")
#: ``stable_baselines3.PPO`` constructor arguments a config may set.
PPO_KEYS = (
    "learning_rate",
    "n_steps",
    "batch_size",
    "n_epochs",
    "gamma",
    "gae_lambda",
    "clip_range",
    "clip_range_vf",
    "normalize_advantage",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "use_sde",
    "sde_sample_freq",
    "target_kl",
    "stats_window_size",
)

#: The ``train`` section: key -> default.
TRAIN_DEFAULTS: dict[str, Any] = {
    "seed": 0,  # training seeds: sub-env i of the batch is seeded seed + i (inside the train split, 0..8999)
    "torch_threads": 1,  # torch.set_num_threads
    "env_threads": 1,  # rayon threads of the native batch
    "planner_threads": 2,  # threads computing the residual's planner actions (the GIL is released)
    "planner_twin": False,  # residual only: reward relative to a twin env on the same seed following the planner
    "checkpoint_freq": 50_000,  # steps between checkpoints (rounded to whole rollouts)
    "eval_freq": 100_000,  # steps between paired validations (0: none)
    "eval_seed0": VALIDATION.start,  # first validation seed (inside the validation split, 9000..9999)
    "eval_episodes": 100,  # validation episodes, paired against eval_baselines (the protocol's minimum: 100)
    "eval_baselines": ["greedy_tgt", "nonmyopic"],
    # validation metric (an EpisodeRecord scalar): mean_trace_p, final_anmse or episode_return; None: final_anmse
    # for ChannelLearning-v0, else mean_trace_p
    "eval_metric": None,
    "progress_bar": True,
    "out": None,  # default runs/train/<config stem>
    "device": "cpu",
    "algo": "ppo",  # ppo (stable_baselines3.PPO) or recurrentppo (sb3_contrib.RecurrentPPO, an LSTM policy)
    "init_from": None,  # a model.zip (e.g. of train.bc) whose policy weights the run starts from
}

#: ``train.algo`` values.
ALGOS = ("ppo", "recurrentppo")


class ConfigError(ValueError):
    """A bad training config (the message names the file and the key)."""


@dataclass
class TrainConfig:
    """A parsed config: the env id, RL-Zoo hyperparameters (raw) and our ``train`` section (with defaults)."""

    path: Path
    env_id: str
    hyperparams: dict[str, Any]
    train: dict[str, Any] = field(default_factory=dict)
    #: The ``sweep`` section (validated): hyperparameter -> {spec: argument}, and ``num_samples``; None if absent.
    sweep: dict[str, Any] | None = None

    @property
    def env_kwargs(self) -> dict[str, Any]:
        return dict(self.hyperparams.get("env_kwargs") or {})

    @property
    def scenario(self) -> str | None:
        return self.env_kwargs.get("scenario")

    @property
    def overrides(self) -> dict[str, Any]:
        return {k: v for k, v in self.env_kwargs.items() if k != "scenario"}


def load_config(path: str | Path) -> TrainConfig:
    """Reads and validates a config file; ``ConfigError`` names a missing file or a bad key."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file not found: {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ConfigError(f"{p}: invalid YAML: {e}") from e
    return parse_config(data, p)


def parse_config(data: Any, path: str | Path = "<config>") -> TrainConfig:
    """Validates a loaded config mapping (see the module docs)."""
    p = Path(path)
    if not isinstance(data, Mapping):
        raise ConfigError(f"{p}: a config is a mapping of env id -> hyperparameters, got {type(data).__name__}")
    if "exit" in data:
        raise ConfigError(f"{p}: an 'exit' section is a train.exit config: python -m train.exit --config {p}")
    ids = [k for k in data if k in commaware.ENV_IDS]
    others = sorted(str(k) for k in data if k not in commaware.ENV_IDS and k not in ("train", "sweep"))
    if others:
        raise ConfigError(
            f"{p}: unknown top-level key(s) {', '.join(others)}; valid: one env id of "
            f"{', '.join(commaware.ENV_IDS)}, 'train' and 'sweep'"
        )
    if len(ids) != 1:
        raise ConfigError(f"{p}: exactly one env id key is needed ({', '.join(commaware.ENV_IDS)}), got {ids}")
    env_id = ids[0]
    hyper = dict(data[env_id] or {})
    for key in hyper:
        if key in ZOO_UNSUPPORTED:
            raise ConfigError(f"{p}: {env_id}.{key} is not supported by train.ppo (native vector env)")
        if key not in ZOO_KEYS and key not in PPO_KEYS:
            raise ConfigError(f"{p}: unknown hyperparameter {env_id}.{key}; valid: {', '.join(ZOO_KEYS + PPO_KEYS)}")
    for key in ("n_envs", "n_timesteps"):
        if key not in hyper:
            raise ConfigError(f"{p}: {env_id}.{key} is required")
    if not isinstance(hyper["n_envs"], int) or hyper["n_envs"] < 1:
        raise ConfigError(f"{p}: {env_id}.n_envs must be a positive integer, got {hyper['n_envs']!r}")
    env_kwargs = hyper.get("env_kwargs") or {}
    if not isinstance(env_kwargs, Mapping):
        raise ConfigError(f"{p}: {env_id}.env_kwargs must be a mapping, got {type(env_kwargs).__name__}")
    scenario = env_kwargs.get("scenario")
    try:
        commaware.Scenario(
            scenario or commaware.ENV_IDS[env_id][1],
            **{k: _as_tuple(v) for k, v in env_kwargs.items() if k != "scenario"},
        )
    except (ValueError, TypeError) as e:
        raise ConfigError(f"{p}: {env_id}.env_kwargs: {e}") from e
    train = dict(data.get("train") or {})
    unknown = sorted(set(train) - set(TRAIN_DEFAULTS))
    if unknown:
        raise ConfigError(f"{p}: unknown key(s) train.{', train.'.join(unknown)}; valid: {', '.join(TRAIN_DEFAULTS)}")
    train = {**TRAIN_DEFAULTS, **train}
    for key in ("seed", "eval_seed0", "eval_episodes"):
        if isinstance(train[key], bool) or not isinstance(train[key], int) or train[key] < 0:
            raise ConfigError(f"{p}: train.{key} must be a non-negative integer, got {train[key]!r}")
    try:  # the seeds of training and of validation stay in their splits (baselines.seeds): never dev or test
        check_seeds("train.seed (+ n_envs)", seeds_from(train["seed"], hyper["n_envs"]), TRAIN)
        validation = seeds_from(train["eval_seed0"], train["eval_episodes"])
        check_seeds("train.eval_seed0 (+ eval_episodes)", validation, VALIDATION)
    except ValueError as e:
        raise ConfigError(f"{p}: {e}") from e
    if train["eval_metric"] not in (None, "mean_trace_p", "final_anmse", "episode_return"):
        raise ConfigError(
            f"{p}: train.eval_metric must be mean_trace_p, final_anmse or episode_return, got {train['eval_metric']!r}"
        )
    if train["algo"] not in ALGOS:
        raise ConfigError(f"{p}: train.algo must be one of {', '.join(ALGOS)}, got {train['algo']!r}")
    if train["init_from"] is not None and not isinstance(train["init_from"], str):
        raise ConfigError(f"{p}: train.init_from must be a path to a model.zip, got {train['init_from']!r}")
    hyper["env_kwargs"] = {k: _as_tuple(v) for k, v in env_kwargs.items()}
    sweep = _parse_sweep(data, p) if "sweep" in data else None
    return TrainConfig(p, env_id, hyper, train, sweep)


def _as_tuple(value: Any) -> Any:
    """YAML lists to tuples (scenario keys such as ``x: [0, 20]`` expect tuples)."""
    return tuple(value) if isinstance(value, list) else value


# --- Sweeps (train.sweep): the ``sweep`` section -------------------------------------------------------------

#: Search specs of a ``sweep`` entry (the names of ``ray.tune``'s sampling functions).
SWEEP_SPECS = ("choice", "uniform", "loguniform", "randint")
#: ``train`` keys a sweep cannot search: it owns the training seeds and the folders.
SWEEP_FIXED = ("seed", "out")


def with_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> dict[str, Any]:
    """A copy of the raw config mapping ``data`` with ``overrides`` applied: ``train.<key>`` sets a key of the
    ``train`` section, any other name a hyperparameter of the env id's section (the result is not validated)."""
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in data.items()}
    env_id = next((k for k in out if k in commaware.ENV_IDS), None)
    for key, value in overrides.items():
        section, dot, name = key.partition(".")
        if dot and section == "train":
            out["train"] = {**(out.get("train") or {}), name: value}
        elif env_id is None:
            raise ConfigError(f"cannot override {key}: the config has no env id section")
        else:
            out[env_id] = {**(out[env_id] or {}), key: value}
    return out


def _parse_sweep(data: Mapping[str, Any], p: Path) -> dict[str, Any]:
    """The validated ``sweep`` section of ``data`` (see the module docs)."""
    section = data["sweep"]
    if not isinstance(section, Mapping) or not section:
        raise ConfigError(f"{p}: sweep must be a mapping of hyperparameter -> search spec")
    searchable = [*PPO_KEYS, *(f"train.{k}" for k in TRAIN_DEFAULTS if k not in SWEEP_FIXED)]
    base = {k: v for k, v in data.items() if k != "sweep"}
    out: dict[str, Any] = {}
    for key, spec in section.items():
        where = f"{p}: sweep.{key}"
        if key == "num_samples":
            if isinstance(spec, bool) or not isinstance(spec, int) or spec < 1:
                raise ConfigError(f"{where} must be a positive integer, got {spec!r}")
            out[key] = spec
            continue
        if key not in searchable:
            raise ConfigError(f"{where}: unknown hyperparameter; valid: num_samples, {', '.join(searchable)}")
        if not isinstance(spec, Mapping) or len(spec) != 1 or next(iter(spec)) not in SWEEP_SPECS:
            raise ConfigError(f"{where}: a search spec is one of {{{': ..., '.join(SWEEP_SPECS)}: ...}}, got {spec!r}")
        kind, arg = next(iter(spec.items()))
        values = _check_spec(where, kind, arg)
        for value in values:  # each choice (or the range's ends) must make a valid config
            try:
                parse_config(with_overrides(base, {key: value}), p)
            except ConfigError as e:
                raise ConfigError(f"{where} = {value!r}: {str(e).removeprefix(f'{p}: ')}") from e
        out[key] = {kind: list(arg)}
    if len(out) == ("num_samples" in out):
        raise ConfigError(f"{p}: sweep names no hyperparameter to search")
    out.setdefault("num_samples", 1)
    return out


def _check_spec(where: str, kind: str, arg: Any) -> list[Any]:
    """The values of the spec to validate the config with (the choices, or the two ends of a range)."""
    if not isinstance(arg, list) or not arg:
        raise ConfigError(f"{where}: {kind} takes a non-empty list, got {arg!r}")
    if kind == "choice":
        return arg
    number = int if kind == "randint" else (int, float)
    if len(arg) != 2 or any(isinstance(v, bool) or not isinstance(v, number) for v in arg) or arg[0] >= arg[1]:
        kinds = "integers" if kind == "randint" else "numbers"
        raise ConfigError(f"{where}: {kind} takes [low, high], two {kinds} with low < high, got {arg!r}")
    if kind == "loguniform" and arg[0] <= 0:
        raise ConfigError(f"{where}: loguniform needs 0 < low, got {arg!r}")
    return [arg[0], arg[1] - 1] if kind == "randint" else list(arg)
