"""The stable-baselines3 adapter: SB3's check_env, terminal observations, SubprocVecEnv with spawn, PPO learning."""

from __future__ import annotations

import commaware
import gymnasium as gym
import numpy as np
import pytest

from baselines.seeds import DEV
from tests.test_envs import SMALL, make_small_tracking

sb3 = pytest.importorskip("stable_baselines3")

from commaware.sb3 import SB3VecEnv, make_sb3_vec_env  # noqa: E402
from stable_baselines3.common.env_checker import check_env as sb3_check_env  # noqa: E402
from stable_baselines3.common.vec_env import SubprocVecEnv  # noqa: E402

IDS = list(commaware.ENV_IDS)


# SB3's three advisories on a 3-D Box that "seems to be an image" (uint8 in [0, 255], >= 36 x 36 for its
# CNN): the maps are float predictions by design (SB3's MultiInputPolicy flattens them; a custom
# extractor can read them as channels). Only these messages are ignored; every other warning is an error.
@pytest.mark.filterwarnings("ignore:It seems that your observation maps is an image:UserWarning")
@pytest.mark.filterwarnings("ignore:It seems that your observation space maps is an image:UserWarning")
@pytest.mark.filterwarnings("ignore:The minimal resolution for an image is 36x36:UserWarning")
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("action_type", ["continuous", "discrete"])
def test_sb3_check_env(env_id, action_type):
    sb3_check_env(gym.make(env_id, action_type=action_type).unwrapped, warn=True)


def test_adapter_reports_terminal_observations():
    venv = make_sb3_vec_env("commaware/TargetTracking-v0", 2, seed=4, max_episode_steps=3, **SMALL)
    native = gym.make_vec(
        "commaware/TargetTracking-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=3, **SMALL
    )
    obs = venv.reset()
    nobs, _ = native.reset(seed=4)
    np.testing.assert_array_equal(obs["maps"], nobs["maps"])
    for t in range(6):
        actions = np.full((2, 2), 0.3, dtype=np.float32)
        obs, rewards, dones, infos = venv.step(actions)
        nobs, nrew, _, ntrunc, ninfos = native.step(actions)
        np.testing.assert_array_equal(obs["robot"], nobs["robot"])
        np.testing.assert_array_equal(rewards, nrew.astype(np.float32))
        assert list(dones) == list(ntrunc) == [t % 3 == 2] * 2
        for i, info in enumerate(infos):
            assert set(commaware_info_keys()) <= set(info)
            if dones[i]:
                assert info["TimeLimit.truncated"] is True
                np.testing.assert_array_equal(info["terminal_observation"]["maps"], ninfos["final_obs"][i]["maps"])
            else:
                assert "terminal_observation" not in info
    assert venv.get_attr("render_mode") == [None, None]
    assert venv.env_is_wrapped(gym.Wrapper) == [False, False]
    assert len(venv.env_method("planner_action", "tgt")) == 2
    with pytest.raises(ValueError, match="native"):
        SB3VecEnv(gym.make_vec("commaware/TargetTracking-v0", num_envs=1, vectorization_mode="sync", **SMALL))


def commaware_info_keys():
    from tests.test_envs import INFO_KEYS

    return INFO_KEYS


def test_subproc_vec_env_with_spawn():
    venv = SubprocVecEnv([make_small_tracking] * 2, start_method="spawn")
    try:
        venv.seed(0)
        obs = venv.reset()
        assert obs["maps"].shape == (2, 5, 8, 8)
        obs, rewards, _, _ = venv.step(np.zeros((2, 2), dtype=np.float32))
        assert rewards.shape == (2,)
    finally:
        venv.close()


#: An easy task for the learning check: the robot starts at (15, 15), 14 m from the target near (5, 5); the
#: default reward (Eq. 19, in [0, 1]) pays sensing the target while connected, so moving towards it pays.
EASY = {**SMALL, "robot_start": (15.0, 15.0), "max_episode_steps": 32}


def _mean_return(model, action_type: str, seeds: range = DEV.seeds(8)) -> float:
    """The deterministic policy's mean return over the episodes of ``seeds`` (sub-env i is seeded seeds[i])."""
    venv = make_sb3_vec_env("commaware/TargetTracking-v0", len(seeds), seed=seeds[0], action_type=action_type, **EASY)
    obs = venv.reset()
    total = np.zeros(len(seeds))
    for _ in range(EASY["max_episode_steps"]):
        action, _ = model.predict(obs, deterministic=True)
        obs, rewards, _, _ = venv.step(action)
        total += rewards
    venv.close()
    return float(total.mean())


@pytest.mark.slow
def test_ppo_learns_through_the_adapter():
    # 8192 PPO steps (about 10 s) on the native batch through the adapter: the untrained policy (mean action
    # about 0) stays at its start and earns about 0.08 per episode on the fixed seeds; the trained one approaches
    # the target (1.3-2.5 with PPO seeds 0-3 here). Fails if the adapter's observations, rewards, resets or
    # terminal observations do not let PPO learn.
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    torch.set_num_threads(1)
    venv = VecMonitor(make_sb3_vec_env("commaware/TargetTracking-v0", 4, seed=0, **EASY))
    kwargs = {"n_steps": 64, "batch_size": 64, "n_epochs": 4, "learning_rate": 1e-3, "gamma": 0.95}
    model = PPO("MultiInputPolicy", venv, **kwargs, policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu")
    untrained = _mean_return(model, "continuous")
    model.learn(total_timesteps=8192)
    trained = _mean_return(model, "continuous")
    assert untrained < 0.2
    assert trained > 5 * untrained + 0.5, (untrained, trained)


@pytest.mark.slow
def test_ppo_steps_the_discrete_adapter():
    # A smoke run with discrete actions (learning is checked above, on the continuous actions).
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    venv = VecMonitor(make_sb3_vec_env("commaware/TargetTracking-v0", 2, seed=0, action_type="discrete", **EASY))
    model = PPO("MultiInputPolicy", venv, n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps == 256
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert venv.action_space.contains(action[0])
