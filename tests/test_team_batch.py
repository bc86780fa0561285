"""Many teams stepped natively: ``commaware._core.BatchTeam`` and ``commaware.team.vector.TeamVectorEnv``."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="the team extra: pip install commaware[team]")
from commaware import _core
from commaware.team import TeamEnv
from commaware.team.vector import TeamVectorEnv

# 20 m x 20 m, T = -40 dB: the link is lost ~8 m from q_b, so packets drop and backlogs build and drain.
SMALL = {
    "map_shape": 8,
    "x": (0.0, 20.0),
    "y": (0.0, 20.0),
    "base_station": (14.1, 14.1),
    "prior_fraction": 0.02,
    "threshold_db": -40.0,
    "robot_starts": None,
}


def _equal(a, b) -> bool:
    """Deep equality of nested dicts/lists of arrays and scalars (NaN == NaN, dtype and shape included)."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        same_len = isinstance(b, (list, tuple)) and len(a) == len(b)
        return same_len and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    return type(a) is type(b) and a == b


@pytest.mark.parametrize("discrete", [False, True])
def test_batch_team_is_separate_teams_bit_for_bit_on_any_threads(discrete):
    m, n, steps, horizon = 3, 3, 11, 5
    kw = {**SMALL, "n_robots": n, "max_episode_steps": horizon}
    if discrete:
        kw["action_type"] = "discrete"
    rng = np.random.default_rng(0)
    acts = [rng.integers(0, 9, size=m * n) if discrete else rng.uniform(-1.5, 1.5, (m * n, 2)) for _ in range(steps)]
    nexts = [np.arange(m, dtype=np.uint64) + 100 * (t + 1) for t in range(steps)]
    seeds = np.array([5, 6, 7], dtype=np.uint64)
    # M separate Teams, reset by hand where the batch autoresets.
    teams = [_core.Team("team_tracking", **kw) for _ in range(m)]
    first = [t.reset(int(s)) for t, s in zip(teams, seeds, strict=True)]
    separate = []
    for a, nx in zip(acts, nexts, strict=True):
        row = []
        for k, t in enumerate(teams):
            st = t.step(a[k * n : (k + 1) * n])
            row.append((st, t.reset(int(nx[k])) if t.t >= horizon else None))
        separate.append(row)
    assert any(st[4]["n_received"] < n for row in separate for st, _ in row), "some packets drop"
    for threads in (1, 2):
        b = _core.BatchTeam(m, "team_tracking", threads, **kw)
        assert (b.num_teams, b.n_robots, b.num_threads) == (m, n, threads)
        obs, infos, team = b.reset(seeds)
        for k, (o, i, tt) in enumerate(first):
            for r in range(n):
                assert _equal({key: v[k * n + r] for key, v in obs.items()}, o[r])
                assert _equal({key: v[k * n + r].item() for key, v in infos.items()}, i[r])
            assert _equal({key: v[k].item() for key, v in team.items()}, tt)
        for t, (a, nx) in enumerate(zip(acts, nexts, strict=True)):
            obs, rewards, terms, trunc, infos, team, finals = b.step(a, nx)
            ended = {f[0]: f for f in finals}
            for k, (st, reset) in enumerate(separate[t]):
                s_obs, s_rew, s_terms, s_infos, s_team = st
                assert rewards[k] == s_rew and list(terms[k * n : (k + 1) * n]) == s_terms
                assert trunc[k] == (reset is not None) == (k in ended)
                now_obs, now_infos, now_team = (s_obs, s_infos, s_team) if reset is None else reset
                for r in range(n):
                    assert _equal({key: v[k * n + r] for key, v in obs.items()}, now_obs[r]), (threads, t, k, r)
                    assert _equal({key: v[k * n + r].item() for key, v in infos.items()}, now_infos[r])
                assert _equal({key: v[k].item() for key, v in team.items()}, now_team)
                if reset is not None:
                    _, l_obs, l_infos, l_team = ended[k]
                    for r in range(n):
                        assert _equal({key: v[r] for key, v in l_obs.items()}, s_obs[r])
                        assert _equal({key: v[r].item() for key, v in l_infos.items()}, s_infos[r])
                    assert _equal(l_team, s_team)
        assert list(b.t()) == [teams[k].t for k in range(m)]


def test_vector_env_is_supersuits_vector_env_of_the_team_step_for_step():
    ss = pytest.importorskip("supersuit")
    m, cycles = 3, 4
    kw = {"scenario": "team_tracking", "max_cycles": cycles, **SMALL}
    native = TeamVectorEnv(m, num_threads=2, **kw)
    reference = ss.concat_vec_envs_v1(
        ss.pettingzoo_env_to_vec_env_v1(TeamEnv(**kw)), m, num_cpus=0, base_class="gymnasium"
    )
    assert native.num_envs == reference.num_envs == 2 * m
    assert native.single_observation_space == reference.observation_space
    assert native.single_action_space == reference.action_space
    rng = np.random.default_rng(1)
    for seed in (11, None):  # seeded, then the next episodes of each team's generator
        assert _equal(native.reset(seed=seed), reference.reset(seed=seed))
        for t in range(2 * cycles + 1):  # two autoresets
            a = rng.uniform(-1, 1, size=(2 * m, 2)).astype(np.float32)
            got, want = native.step(a), reference.step(a)
            assert _equal(got, want), (seed, t)
        assert sum("terminal_observation" in i for i in got[4]) == 0
    native.step_async(np.zeros((2 * m, 2)))
    assert native.step_wait()[0]["robot"].shape == (2 * m, 2)
    again = pickle.loads(pickle.dumps(native))
    assert again.num_envs == native.num_envs and again.num_threads == 2


def test_bad_input_raises_value_errors_naming_it():
    b = _core.BatchTeam(2, "team_tracking", 1, **SMALL)
    with pytest.raises(ValueError, match="reset"):
        b.step(np.zeros((4, 2)), np.zeros(2, dtype=np.uint64))
    b.reset(np.array([0, 1]))
    seeds = np.zeros(2, dtype=np.uint64)
    for bad, name in [
        (np.zeros((2, 2, 2)), r"actions: must have shape \[4, 2\]"),
        (np.zeros((3, 2)), "actions"),
        (np.array([[0.0, 0.0]] * 3 + [[np.nan, 0.0]]), r"actions\[3\]: must be finite"),
        (np.array([[0.0, np.inf]] * 4), r"actions\[0\]"),
        (np.array(["a"] * 8).reshape(4, 2), "actions"),
    ]:
        with pytest.raises(ValueError, match=name):
            b.step(bad, seeds)
    with pytest.raises(ValueError, match="next_seeds"):
        b.step(np.zeros((4, 2)), np.zeros(3, dtype=np.uint64))
    with pytest.raises(ValueError, match="seeds"):
        b.reset(np.array([0.5, 1.0]))
    assert list(b.t()) == [0, 0], "a rejected step changes nothing"
    d = _core.BatchTeam(2, "team_tracking", 1, action_type="discrete", **SMALL)
    d.reset(np.array([0, 1]))
    with pytest.raises(ValueError, match=r"actions\[2\]: must be in 0\.\.17, got 17"):
        d.step(np.array([0, 1, 17, 2]), seeds)
    with pytest.raises(ValueError, match=r"actions\[1\]: must be in 0\.\.17, got -1"):
        d.step(np.array([0, -1, 0, 2]), seeds)
    with pytest.raises(ValueError, match="actions: must be an integer"):
        d.step(np.zeros(4), seeds)
    with pytest.raises(ValueError, match="num_teams"):
        _core.BatchTeam(0)
    with pytest.raises(ValueError, match="num_threads"):
        _core.BatchTeam(2, num_threads=0)
    with pytest.raises(ValueError, match="n_robots"):
        _core.BatchTeam(2, n_robots=9)
    with pytest.raises(ValueError, match="num_teams"):
        TeamVectorEnv(0)
    with pytest.raises(ValueError, match="task"):
        TeamVectorEnv(2, task="dance")


def test_the_default_threads_follow_rayon_num_threads_with_the_same_results():
    """``num_threads=None`` takes ``RAYON_NUM_THREADS`` (rayon's default): 1 and 2 threads, each in a fresh process,
    give the same bytes."""
    import os
    import subprocess
    import sys

    code = (
        "import hashlib, numpy as np; from commaware import _core\n"
        f"b = _core.BatchTeam(3, 'team_tracking', None, max_episode_steps=4, **{SMALL!r})\n"
        "h = hashlib.sha256(); obs, _, _ = b.reset(np.arange(3)); rng = np.random.default_rng(0)\n"
        "for _ in range(9):\n"
        "    out = b.step(rng.uniform(-1, 1, (6, 2)), np.arange(3) + 7)\n"
        "    h.update(out[0]['maps'].tobytes()); h.update(out[1].tobytes()); h.update(out[2].tobytes())\n"
        "print(b.num_threads, h.hexdigest())\n"
    )
    runs = []
    for threads in ("1", "2"):
        env = {**os.environ, "RAYON_NUM_THREADS": threads}
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        runs.append(out.stdout.split())
    assert [r[0] for r in runs] == ["1", "2"]
    assert runs[0][1] == runs[1][1]
