"""``python -m train.bench``: the learner's cost per sample (PPO update: forward + backward + Adam step, and
rollout inference) for the policies of the configs, on one or two torch threads. For docs/performance.md.

Synthetic observations of the TargetTracking-v0 space (the cost does not depend on the values; its maps are 32 x 32
like ChannelLearning-v0's, so the ``egocentric=63`` rows are ``channel_ppo.yaml``'s network with and without
``pool=2``); median of ``--repeats`` timings after a warm-up.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _ego(extractor: dict) -> dict:
    """channel_ppo.yaml's network (the crop of the whole map, optionally pooled)."""
    return {"net_arch": {"pi": [64, 64], "vf": [64, 64]}, "features_extractor_kwargs": extractor}


def _policies():
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy
    from torch import nn

    from train.policies import MapPolicy

    return {
        "MultiInputPolicy [64, 64] (maps flattened, SB3 default)": (MultiInputActorCriticPolicy, {}),
        "MapPolicy (16, 32, 32) -> 128, [64, 64]": (MapPolicy, {"net_arch": {"pi": [64, 64], "vf": [64, 64]}}),
        "MapPolicy (16, 32, 32) -> 128, [64, 64], egocentric=63": (MapPolicy, _ego({"egocentric": 63})),
        "MapPolicy (16, 32, 32) -> 128, [64, 64], egocentric=63, pool=2": (
            MapPolicy,
            _ego({"egocentric": 63, "pool": 2}),
        ),
        "MapPolicy (8, 16) -> 64, [64]": (
            MapPolicy,
            {
                "net_arch": {"pi": [64], "vf": [64]},
                "features_extractor_kwargs": {"channels": (8, 16), "features_dim": 64},
                "activation_fn": nn.ReLU,
            },
        ),
    }


def bench(threads: int, batch: int, n_envs: int, repeats: int) -> list[dict]:
    import gymnasium as gym
    import torch
    from stable_baselines3.common.utils import obs_as_tensor

    from baselines.residual import PLANNER_KEY
    from train.wrappers import residual_observation_space

    torch.set_num_threads(threads)
    space = residual_observation_space(gym.make("commaware/TargetTracking-v0").observation_space)
    action_space = gym.spaces.Box(-1, 1, (2,), np.float32)
    rows = []
    for name, (cls, kwargs) in _policies().items():
        policy = cls(space, action_space, lambda _: 1e-4, **kwargs)
        obs = {k: np.stack([space[k].sample() for _ in range(batch)]) for k in space.spaces}
        obs[PLANNER_KEY] = np.zeros((batch, 2), np.float32)
        t_obs = obs_as_tensor(obs, "cpu")
        actions = torch.zeros(batch, 2)
        small = {k: v[:n_envs] for k, v in t_obs.items()}

        def update(policy=policy, t_obs=t_obs, actions=actions) -> None:
            values, log_prob, entropy = policy.evaluate_actions(t_obs, actions)
            loss = values.mean() + log_prob.mean() + entropy.mean()
            policy.optimizer.zero_grad()
            loss.backward()
            policy.optimizer.step()

        def infer(policy=policy, small=small) -> None:
            with torch.no_grad():
                policy(small)

        out = {"policy": name, "threads": threads, "params": sum(p.numel() for p in policy.parameters())}
        for key, fn, n in (("update_us_per_sample", update, batch), ("inference_us_per_step", infer, 1)):
            fn()
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                fn()
                times.append(time.perf_counter() - t0)
            out[key] = float(np.median(times)) / n * 1e6
        rows.append(out)
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train.bench", description=__doc__.split("\n\n")[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args(argv)
    print(
        f"| policy | torch threads | parameters | PPO update [us/sample] (batch {args.batch}) | "
        f"rollout inference [us/vector step] ({args.n_envs} envs) |"
    )
    print("|---|---:|---:|---:|---:|")
    for threads in args.threads:
        for r in bench(threads, args.batch, args.n_envs, args.repeats):
            print(
                f"| {r['policy']} | {r['threads']} | {r['params']:,} | {r['update_us_per_sample']:.0f} | "
                f"{r['inference_us_per_step']:.0f} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
