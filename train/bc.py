"""``python -m train.bc --config train/configs/<name>.yaml [--out DIR] [--episodes N] [--dagger K] [--epochs E]``.

Behaviour cloning of a planner into the config's (non-residual, feed-forward) actor-critic, as a warm start of
``train.ppo`` (``train.init_from: DIR/model.zip``):

1. Demonstrations: the expert (``--expert``, a ``baselines`` policy spec; default the non-myopic planner,
   objective ``tgt``, H = 12, B = 16) acts in the config's native vector env (training seeds ``train.seed + i``,
   < 9000; later episodes from each sub-env's generator) for ``--episodes`` episodes; every step records the
   observation the policy sees (after ``VecNormalize``, whose statistics the demonstrations update) and the
   expert's action. With ``--dagger K``, K more rounds of ``--dagger-episodes`` episodes follow in which the
   learner acts (deterministically) and the expert labels (DAgger), each followed by more fitting on all data.
2. Fitting: the actor's mean (= its deterministic action before the action-space clip) by mean squared error to
   the expert's action, and the critic by MSE to the discounted return of the (normalised) rewards of each
   complete demonstration episode (weight ``vf_coef``), so a PPO fine-tune starts from a fitted critic. Every
   ``--val-every``-th episode is held out (its losses per epoch go to ``bc.json``); the last epoch's weights
   are saved.
3. ``DIR/model.zip`` (an SB3 ``PPO`` zip: ``baselines.evaluate --policies sb3:DIR/model.zip`` runs it),
   ``vecnormalize.pkl`` (if the config normalises), ``agent.json``, ``config.yaml`` and ``bc.json`` (settings,
   data sizes, per-epoch train/held-out losses, the time split). Default ``DIR``: ``runs/bc/<config stem>``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import commaware
import numpy as np

from train.config import ConfigError, TrainConfig, load_config

__all__ = ["Demonstrations", "collect", "fit", "main", "run"]

#: The expert of the issue: the non-myopic planner on the target objective.
DEFAULT_EXPERT = (
    f"nonmyopic:objective=tgt,horizon={commaware.NONMYOPIC_HORIZON},beam_width={commaware.NONMYOPIC_BEAM_WIDTH}"
)


class Demonstrations:
    """Recorded steps: ``obs`` (key -> (N, ...) array), ``actions`` (N, 2) expert labels, ``returns`` (N,)
    discounted returns, ``valid`` (N,) (the step's episode ended inside the recording: it has a return),
    ``episode`` (N,) global episode ids (-1 while incomplete)."""

    def __init__(self) -> None:
        self.obs: dict[str, np.ndarray] = {}
        self.actions = np.zeros((0, 2), np.float32)
        self.returns = np.zeros(0, np.float32)
        self.valid = np.zeros(0, bool)
        self.episode = np.zeros(0, np.int64)
        self.n_episodes = 0

    def __len__(self) -> int:
        return len(self.actions)

    def extend(self, other: Demonstrations) -> None:
        offset = self.n_episodes
        self.obs = {k: np.concatenate([self.obs[k], v]) if self.obs else v for k, v in other.obs.items()}
        self.actions = np.concatenate([self.actions, other.actions])
        self.returns = np.concatenate([self.returns, other.returns])
        self.valid = np.concatenate([self.valid, other.valid])
        self.episode = np.concatenate([self.episode, np.where(other.episode >= 0, other.episode + offset, -1)])
        self.n_episodes += other.n_episodes


def collect(
    venv: Any, expert: Any, episodes: int, gamma: float, learner: Any = None, bar: Any = None
) -> Demonstrations:
    """Runs ``venv`` until ``episodes`` episodes have ended; the expert labels every step, and acts unless
    ``learner`` (a model with ``predict``) is given (DAgger). ``venv`` is reset first."""
    if episodes < 1:
        raise ValueError(f"invalid episodes: a positive integer, got {episodes!r}")
    n = venv.num_envs
    obs = venv.reset()
    steps_obs: list[dict[str, np.ndarray]] = []
    steps_act: list[np.ndarray] = []
    steps_rew: list[np.ndarray] = []
    steps_done: list[np.ndarray] = []
    ended = 0
    while ended < episodes:
        label, _ = expert.predict(obs, deterministic=True)
        label = np.asarray(label, dtype=np.float32).reshape(n, -1)
        action = label if learner is None else learner.predict(obs, deterministic=True)[0]
        steps_obs.append({k: np.array(v) for k, v in obs.items()})
        steps_act.append(label)
        obs, rewards, dones, _ = venv.step(np.asarray(action, dtype=np.float32))
        steps_rew.append(np.asarray(rewards, dtype=np.float32))
        steps_done.append(np.asarray(dones, dtype=bool))
        ended += int(np.sum(dones))
        if bar is not None:
            bar.update(n)
    t_len = len(steps_act)
    rewards = np.stack(steps_rew)  # (T, n)
    dones = np.stack(steps_done)
    returns = np.zeros((t_len, n), np.float32)
    valid = np.zeros((t_len, n), bool)
    episode = np.full((t_len, n), -1, np.int64)
    acc = np.zeros(n, np.float32)
    complete = np.zeros(n, bool)  # a step has a return once an episode end follows it
    ids = np.full(n, -1, np.int64)
    next_id = int(dones.sum())
    for t in range(t_len - 1, -1, -1):
        for i in np.flatnonzero(dones[t]):
            acc[i] = 0.0
            complete[i] = True
            next_id -= 1
            ids[i] = next_id
        acc = rewards[t] + gamma * acc
        returns[t] = acc
        valid[t] = complete
        episode[t] = np.where(complete, ids, -1)
    out = Demonstrations()
    # Step-major (T, n) -> one row per (t, i).
    out.obs = {k: np.stack([o[k] for o in steps_obs]).reshape(t_len * n, *steps_obs[0][k].shape[1:]) for k in obs}
    out.actions = np.stack(steps_act).reshape(t_len * n, -1)
    out.returns = returns.reshape(-1)
    out.valid = valid.reshape(-1)
    out.episode = episode.reshape(-1)
    out.n_episodes = int(dones.sum())
    return out


def _held_out(data: Demonstrations, val_every: int) -> np.ndarray:
    """Mask of the held-out steps: those of every ``val_every``-th complete episode."""
    return (data.episode >= 0) & (data.episode % val_every == val_every - 1)


def _heads(policy: Any, obs: Any) -> tuple[Any, Any]:
    """The actor's mean action and the critic's value of ``obs`` (tensors), as ``ActorCriticPolicy.forward``."""
    features = policy.extract_features(obs)
    if policy.share_features_extractor:
        latent_pi, latent_vf = policy.mlp_extractor(features)
    else:
        latent_pi = policy.mlp_extractor.forward_actor(features[0])
        latent_vf = policy.mlp_extractor.forward_critic(features[1])
    return policy.action_net(latent_pi), policy.value_net(latent_vf).flatten()


def fit(
    policy: Any,
    data: Demonstrations,
    epochs: int,
    lr: float = 1e-3,
    batch_size: int = 256,
    vf_coef: float = 0.5,
    val_every: int = 10,
    seed: int = 0,
    bar: Any = None,
) -> list[dict[str, float]]:
    """Fits ``policy`` (an SB3 ``ActorCriticPolicy``) to ``data`` for ``epochs`` epochs (see the module docs).
    Returns one row per epoch (0: before fitting) with the train and held-out losses."""
    import torch

    for name, value in (("epochs", epochs), ("batch_size", batch_size), ("val_every", val_every)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"invalid {name}: a positive integer, got {value!r}")
    if not lr > 0:
        raise ValueError(f"invalid lr: a positive number, got {lr!r}")
    held = _held_out(data, val_every)
    train_idx, val_idx = np.flatnonzero(~held), np.flatnonzero(held)
    if len(train_idx) == 0:
        raise ValueError("no training samples: record more episodes")
    device = policy.device
    actions = torch.as_tensor(data.actions, device=device)
    returns = torch.as_tensor(data.returns, device=device)
    valid = torch.as_tensor(data.valid, dtype=torch.float32, device=device)

    def batch(idx: np.ndarray) -> tuple[Any, Any, Any, Any]:
        obs = {k: torch.as_tensor(v[idx], device=device) for k, v in data.obs.items()}
        return obs, actions[idx], returns[idx], valid[idx]

    def losses(idx: np.ndarray) -> tuple[Any, Any]:
        obs, act, ret, mask = batch(idx)
        mean, value = _heads(policy, obs)
        action_mse = ((mean - act) ** 2).sum(dim=1).mean()
        value_mse = (mask * (value - ret) ** 2).sum() / mask.sum().clamp(min=1.0)
        return action_mse, value_mse

    def evaluate(idx: np.ndarray) -> tuple[float, float]:
        if len(idx) == 0:
            return float("nan"), float("nan")
        policy.set_training_mode(False)
        sums = np.zeros(2)
        with torch.no_grad():
            for start in range(0, len(idx), 1024):
                part = idx[start : start + 1024]
                a, v = losses(part)
                sums += np.array([float(a), float(v)]) * len(part)
        return float(sums[0] / len(idx)), float(sums[1] / len(idx))

    rng = np.random.default_rng(seed)
    optimizer = torch.optim.Adam(policy.parameters(), lr=lr)
    history: list[dict[str, float]] = []
    val0 = evaluate(val_idx if len(val_idx) else train_idx)
    history.append({"epoch": 0, "heldout_action_mse": val0[0], "heldout_value_mse": val0[1]})
    for epoch in range(1, epochs + 1):
        policy.set_training_mode(True)
        perm = rng.permutation(train_idx)
        total = np.zeros(2)
        for start in range(0, len(perm), batch_size):
            a, v = losses(perm[start : start + batch_size])
            loss = a + vf_coef * v
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total += np.array([a.item(), v.item()]) * len(perm[start : start + batch_size])
            if bar is not None:
                bar.update(1)
        val = evaluate(val_idx if len(val_idx) else train_idx)
        row = {
            "epoch": epoch,
            "train_action_mse": float(total[0] / len(perm)),
            "train_value_mse": float(total[1] / len(perm)),
            "heldout_action_mse": val[0],
            "heldout_value_mse": val[1],
        }
        history.append(row)
        if bar is not None:
            bar.set_postfix(heldout_action_mse=f"{val[0]:.4f}")
    policy.set_training_mode(False)
    return history


def run(
    cfg: TrainConfig,
    out: Path,
    episodes: int = 400,
    epochs: int = 10,
    dagger: int = 0,
    dagger_episodes: int | None = None,
    expert_spec: str = DEFAULT_EXPERT,
    lr: float = 1e-3,
    batch_size: int = 256,
    val_every: int = 10,
    progress_bar: bool = True,
    log=print,
) -> dict[str, Any]:
    """Behaviour cloning of ``cfg`` into ``out`` (see the module docs); returns the summary (``bc.json``)."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize
    from tqdm import tqdm

    from baselines.policies import make_policy
    from baselines.results import write_text
    from train.callbacks import save_agent
    from train.ppo import build_env, make_model, residual_kwargs

    if residual_kwargs(cfg) is not None:
        raise ConfigError(
            f"{cfg.path}: train.bc fits a plain actor; drop the env_wrapper (a residual starts as its planner)"
        )
    if cfg.train["algo"] != "ppo":
        raise ConfigError(f"{cfg.path}: train.bc fits a feed-forward PPO policy; train.algo is {cfg.train['algo']!r}")
    if dagger < 0:
        raise ValueError(f"invalid dagger: a non-negative integer, got {dagger!r}")
    torch.set_num_threads(int(cfg.train["torch_threads"]))
    cfg = dataclasses.replace(cfg, train={**cfg.train, "init_from": None})  # BC starts from a fresh network
    out.mkdir(parents=True, exist_ok=True)
    if cfg.path.is_file():
        shutil.copyfile(cfg.path, out / "config.yaml")
    seed = int(cfg.train["seed"])
    gamma = float(cfg.hyperparams.get("gamma", 0.99))
    vf_coef = float(cfg.hyperparams.get("vf_coef", 0.5))
    venv, _, _, _ = build_env(cfg, seed)
    vecnormalize = venv if isinstance(venv, VecNormalize) else None
    model = make_model(cfg, venv)
    expert = make_policy(expert_spec, venv)
    dagger_episodes = int(dagger_episodes if dagger_episodes is not None else max(episodes // 2, 1))
    data = Demonstrations()
    history: list[dict[str, Any]] = []
    timing = {"collect_s": 0.0, "fit_s": 0.0}
    rounds = [(0, episodes, None)] + [(k, dagger_episodes, model) for k in range(1, dagger + 1)]
    for k, n_episodes, learner in rounds:
        who = "expert" if learner is None else "learner (DAgger)"
        log(f"round {k}: {n_episodes} episodes, {who} acting, labels by {expert_spec}")
        t0 = time.perf_counter()
        with tqdm(total=None, unit="step", desc=f"collect {k}", disable=not progress_bar) as bar:
            data.extend(collect(venv, expert, n_episodes, gamma, learner=learner, bar=bar))
        timing["collect_s"] += time.perf_counter() - t0
        t0 = time.perf_counter()
        n_batches = -(-int(len(data) * (1 - 1 / val_every)) // batch_size) * epochs
        with tqdm(total=n_batches, unit="batch", desc=f"fit {k}", disable=not progress_bar) as bar:
            rows = fit(model.policy, data, epochs, lr, batch_size, vf_coef, val_every, seed + k, bar)
        timing["fit_s"] += time.perf_counter() - t0
        history += [{"round": k, "samples": len(data), **row} for row in rows]
        first, last = rows[0]["heldout_action_mse"], rows[-1]["heldout_action_mse"]
        log(f"round {k}: {len(data)} samples, held-out action MSE {first:.4f} -> {last:.4f}")
    venv.close()
    summary = {
        "config": str(cfg.path),
        "expert": expert_spec,
        "episodes": episodes,
        "dagger": dagger,
        "dagger_episodes": dagger_episodes if dagger else 0,
        "epochs": epochs,
        "lr": lr,
        "batch_size": batch_size,
        "val_every": val_every,
        "samples": len(data),
        "episodes_recorded": data.n_episodes,
        "heldout_samples": int(_held_out(data, val_every).sum()),
        **timing,
        "command": " ".join(sys.argv),
        "history": history,
    }
    save_agent(out, model, vecnormalize, None, {"bc_samples": len(data)})
    write_text(out / "bc.json", json.dumps(summary, indent=1))
    split = f"collect {timing['collect_s']:.0f} s, fit {timing['fit_s']:.0f} s"
    log(f"done: {out / 'model.zip'} ({len(data)} samples, {split})")
    return summary


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.bc", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, help="RL-Zoo YAML config without env_wrapper (the network, env)")
    parser.add_argument("--out", default=None, help="output folder (default runs/bc/<config stem>)")
    parser.add_argument("--episodes", type=int, default=400, help="expert episodes (all sub-envs together)")
    parser.add_argument("--epochs", type=int, default=10, help="epochs of fitting per round")
    parser.add_argument("--dagger", type=int, default=0, help="DAgger rounds after the expert's (learner acts)")
    parser.add_argument("--dagger-episodes", type=int, default=None, help="episodes per DAgger round (episodes/2)")
    parser.add_argument("--expert", default=DEFAULT_EXPERT, help=f"baselines policy spec (default {DEFAULT_EXPERT})")
    parser.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--val-every", type=int, default=10, help="every k-th episode is held out")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    args = parser.parse_args(argv)
    try:
        cfg = load_config(args.config)
        out = Path(args.out or Path("runs") / "bc" / Path(args.config).stem)
        run(
            cfg,
            out,
            episodes=args.episodes,
            epochs=args.epochs,
            dagger=args.dagger,
            dagger_episodes=args.dagger_episodes,
            expert_spec=args.expert,
            lr=args.lr,
            batch_size=args.batch_size,
            val_every=args.val_every,
            progress_bar=not args.no_progress,
            log=lambda s: print(s, flush=True),
        )
    except (ConfigError, ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
