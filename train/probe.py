"""``python -m train.probe``: does the observation carry what a policy needs? A supervised probe (issue 19).

Records (observation, label) pairs on ``train``-split worlds and fits the network of a ``train.ppo`` config (its
features extractor and actor MLP, a new linear head) by MSE; reports the error on ``validation``-split worlds
against two trivial predictors: the training labels' mean, and the same network untrained. Labels:

- ``action``: the greedy J_tgt planner's action (Eq. 19-20, ``planner_actions("tgt")``; float32 (2,), u / u_max).
  It reads the belief at truth-cell centres, so it is nearly, not exactly, a function of the observation.
- ``p_robot``: the connection probability map (``maps[2]``) at the robot's belief cell: exactly a function of
  the observation (a look-up of the map at the cell named by ``robot``).
- ``p_target``: ``maps[2]`` at the cell of the predicted target x^(t+1|t) (``target[0:2]``, clipped to the map):
  where a tracker must decide whether the sweet spot is connected.

The behaviour policy (which states are visited) is the greedy planner with probability ``1 - explore`` per
sub-env and step, a uniform random action otherwise; every ``every``-th step is kept. If the network cannot fit
``p_robot`` / ``p_target`` (error near the mean predictor's), it cannot read the maps at a position given by a
vector entry, and neither can PPO's policy of the same architecture.

    python -m train.probe --config train/configs/tracking_bc.yaml --episodes 96 --val-episodes 48 --epochs 15
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["LABELS", "build_net", "collect", "fit", "map_lookup", "run"]

LABELS = ("action", "p_robot", "p_target")


def map_lookup(maps: np.ndarray, pos: np.ndarray, channel: int = 2) -> np.ndarray:
    """``maps[:, channel]`` (N, C, H, W) at the cells of the normalised positions ``pos`` (N, 2) in [-1, 1]
    (x then y; row 0 is the lowest y, column 0 the lowest x), clipped to the map: shape (N,)."""
    n, _, h, w = maps.shape
    col = np.clip(np.floor((pos[:, 0] + 1.0) / 2.0 * w).astype(np.int64), 0, w - 1)
    row = np.clip(np.floor((pos[:, 1] + 1.0) / 2.0 * h).astype(np.int64), 0, h - 1)
    return maps[np.arange(n), channel, row, col]


def collect(
    env_id: str,
    seeds: list[int],
    *,
    explore: float = 0.5,
    every: int = 4,
    rng_seed: int = 0,
    **env_kwargs: Any,
) -> dict[str, Any]:
    """One episode per seed (one native batch, sub-env i on ``seeds[i]``); returns ``obs`` (a dict of arrays)
    and one array per label of :data:`LABELS`, every ``every``-th step of every episode."""
    import commaware  # noqa: F401 (registers the ids)
    import gymnasium as gym

    if not 0.0 <= explore <= 1.0:
        raise ValueError(f"invalid explore: a probability in [0, 1], got {explore!r}")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise ValueError(f"invalid every: a positive integer, got {every!r}")
    if not seeds:
        raise ValueError("invalid seeds: at least one")
    venv = gym.make_vec(env_id, num_envs=len(seeds), vectorization_mode="vector_entry_point", **env_kwargs)
    rng = np.random.default_rng(rng_seed)
    obs, _ = venv.reset(seed=[int(s) for s in seeds])
    keep: dict[str, list[Any]] = {"obs": [], **{k: [] for k in LABELS}}
    t = 0
    n = len(seeds)
    while True:
        label = np.asarray(venv.unwrapped.planner_actions("tgt"), dtype=np.float32)
        if t % every == 0:
            keep["obs"].append({k: np.array(v) for k, v in obs.items()})
            keep["action"].append(label)
            keep["p_robot"].append(map_lookup(obs["maps"], obs["robot"])[:, None])
            keep["p_target"].append(map_lookup(obs["maps"], obs["target"][:, 0:2])[:, None])
        random = rng.uniform(-1.0, 1.0, size=(n, 2)).astype(np.float32)
        act = np.where(rng.random(n)[:, None] < explore, random, label)
        obs, _, terminated, truncated, _ = venv.step(act)
        t += 1
        if np.any(terminated | truncated):  # every sub-env ends at the same step (fixed-length episodes)
            break
    venv.close()
    out: dict[str, Any] = {"obs": {k: np.concatenate([o[k] for o in keep["obs"]]) for k in keep["obs"][0]}}
    for k in LABELS:
        out[k] = np.concatenate(keep[k]).astype(np.float32)
    return out


def build_net(cfg: Any, observation_space: Any, action_space: Any, out_dim: int, seed: int):
    """The config's policy network (features extractor + actor MLP) with a linear head of ``out_dim`` outputs."""
    import torch
    from torch import nn

    from train.ppo import ppo_kwargs

    torch.manual_seed(seed)
    kwargs = ppo_kwargs(cfg)
    policy_cls = kwargs["policy"]
    if isinstance(policy_cls, str):
        from stable_baselines3 import PPO

        policy_cls = PPO.policy_aliases[policy_cls]
    policy = policy_cls(observation_space, action_space, lambda _: 1e-3, **kwargs.get("policy_kwargs", {}))
    head = nn.Linear(policy.mlp_extractor.latent_dim_pi, out_dim)

    class Net(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.policy = policy
            self.head = head

        def forward(self, obs: dict[str, Any]) -> Any:
            features = self.policy.extract_features(obs, self.policy.pi_features_extractor)
            return self.head(self.policy.mlp_extractor.forward_actor(features))

    return Net()


def _mse(net: Any, obs: dict[str, np.ndarray], y: np.ndarray, idx: np.ndarray) -> float:
    import torch

    net.eval()
    total = 0.0
    with torch.no_grad():
        for start in range(0, len(idx), 1024):
            part = idx[start : start + 1024]
            pred = net({k: torch.as_tensor(v[part]) for k, v in obs.items()})
            total += float(((pred - torch.as_tensor(y[part])) ** 2).sum(dim=1).sum())
    return total / len(idx)


def fit(
    net: Any,
    train: dict[str, Any],
    val: dict[str, Any],
    label: str,
    epochs: int,
    lr: float = 1e-3,
    batch_size: int = 256,
    seed: int = 0,
) -> list[dict[str, float]]:
    """Adam on the summed squared error of ``label``; one row per epoch (0: untrained) with the train and held-out
    MSE (squared error summed over the label's entries, averaged over samples)."""
    import torch

    y_train, y_val = train[label], val[label]
    all_train = np.arange(len(y_train))
    all_val = np.arange(len(y_val))
    rng = np.random.default_rng(seed)
    optimizer = torch.optim.Adam(net.parameters(), lr=lr)
    history = [{"epoch": 0, "train_mse": _mse(net, train["obs"], y_train, all_train)}]
    history[0]["heldout_mse"] = _mse(net, val["obs"], y_val, all_val)
    yt = torch.as_tensor(y_train)
    for epoch in range(1, epochs + 1):
        net.train()
        for start in range(0, len(all_train), batch_size):
            part = all_train[start : start + batch_size]
            pred = net({k: torch.as_tensor(v[part]) for k, v in train["obs"].items()})
            loss = ((pred - yt[part]) ** 2).sum(dim=1).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        all_train = rng.permutation(all_train)
        history.append(
            {
                "epoch": epoch,
                "train_mse": _mse(net, train["obs"], y_train, np.arange(len(y_train))),
                "heldout_mse": _mse(net, val["obs"], y_val, all_val),
            }
        )
    return history


def run(
    config: str,
    episodes: int,
    val_episodes: int,
    epochs: int,
    explore: float = 0.5,
    every: int = 4,
    labels: tuple[str, ...] = LABELS,
    seed: int = 0,
    log: Any = print,
) -> dict[str, Any]:
    """Collects, fits every label, returns the result (also the rows of the README table)."""
    import torch

    from baselines.seeds import TRAIN, VALIDATION
    from train.config import load_config

    torch.set_num_threads(1)
    cfg = load_config(config)
    kwargs = dict(cfg.env_kwargs)
    t0 = time.perf_counter()
    train = collect(cfg.env_id, list(TRAIN.seeds(episodes)), explore=explore, every=every, rng_seed=seed, **kwargs)
    val = collect(
        cfg.env_id, list(VALIDATION.seeds(val_episodes)), explore=explore, every=every, rng_seed=seed + 1, **kwargs
    )
    t_collect = time.perf_counter() - t0
    log(f"collected {len(train['action'])} train / {len(val['action'])} held-out samples in {t_collect:.0f} s")
    import commaware  # noqa: F401 (registers the ids)
    import gymnasium as gym

    env = gym.make(cfg.env_id, **kwargs)
    result: dict[str, Any] = {
        "config": config,
        "env_id": cfg.env_id,
        "env_kwargs": {k: repr(v) for k, v in kwargs.items()},
        "episodes": episodes,
        "val_episodes": val_episodes,
        "n_train": len(train["action"]),
        "n_heldout": len(val["action"]),
        "explore": explore,
        "every": every,
        "epochs": epochs,
        "collect_s": t_collect,
        "labels": {},
    }
    for label in labels:
        t1 = time.perf_counter()
        mean = train[label].mean(axis=0)
        mean_mse = float(((val[label] - mean) ** 2).sum(axis=1).mean())
        net = build_net(cfg, env.observation_space, env.action_space, train[label].shape[1], seed)
        history = fit(net, train, val, label, epochs, seed=seed)
        best = min(history[1:], key=lambda r: r["heldout_mse"]) if epochs else history[0]
        row = {
            "heldout_var": float(val[label].var(axis=0).sum()),
            "mean_predictor_mse": mean_mse,
            "untrained_mse": history[0]["heldout_mse"],
            "trained_mse": history[-1]["heldout_mse"],
            "best_epoch": int(best["epoch"]),
            "best_mse": best["heldout_mse"],
            "trained_train_mse": history[-1]["train_mse"],
            "r2_best": 1.0 - best["heldout_mse"] / mean_mse if mean_mse > 0 else float("nan"),
            "history": history,
            "fit_s": time.perf_counter() - t1,
        }
        result["labels"][label] = row
        log(
            f"{label}: held-out MSE mean-predictor {mean_mse:.4f}, untrained {row['untrained_mse']:.4f}, "
            f"trained {row['trained_mse']:.4f} (best {row['best_mse']:.4f} at epoch {row['best_epoch']}, "
            f"train {row['trained_train_mse']:.4f}); R^2 {row['r2_best']:.3f}; {row['fit_s']:.0f} s"
        )
    env.close()
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.probe", description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, help="a train.ppo config: its env, env_kwargs and network")
    parser.add_argument("--episodes", type=int, default=96, help="training-split worlds (seeds 0..)")
    parser.add_argument("--val-episodes", type=int, default=48, help="held-out validation-split worlds (9000..)")
    parser.add_argument("--epochs", type=int, default=15)
    parser.add_argument("--explore", type=float, default=0.5, help="probability of a random action per step")
    parser.add_argument("--every", type=int, default=4, help="keep every N-th step")
    parser.add_argument("--labels", default=",".join(LABELS), help=f"comma-separated subset of {','.join(LABELS)}")
    parser.add_argument("--out", default=None, help="write the result as JSON here")
    args = parser.parse_args(argv)
    labels = tuple(s for s in args.labels.split(",") if s)
    bad = [s for s in labels if s not in LABELS]
    if bad:
        print(f"error: unknown --labels {bad}; valid: {', '.join(LABELS)}", file=sys.stderr)
        return 2
    result = run(args.config, args.episodes, args.val_episodes, args.epochs, args.explore, args.every, labels)
    result["command"] = "python -m train.probe " + " ".join(sys.argv[1:] if argv is None else argv)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
