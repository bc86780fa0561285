"""``train.exit``: the return after a leaf, the config's errors, and a resumed run equal to an uninterrupted one."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from baselines.leaf_value import load_value
from train.config import ConfigError, load_config
from train.exit import load_exit_config, main, returns_after_leaf

ROOT = Path(__file__).resolve().parents[1]

TINY = """
exit:
  scenario: paper_tracking
  iterations: {iterations}
  episodes_per_iteration: 2
  validation_episodes: 2
  n_envs: 2
  hidden: [4]
  epochs: 20
  lambdas: [0.3, 1.0]
  overrides: {{max_episode_steps: 15}}
"""


def test_the_return_after_a_leaf_is_the_tail_sum():
    rng = np.random.default_rng(0)
    tr = rng.uniform(0.1, 2.0, size=20)
    for h in (1, 5, 12, 25):
        want = [tr[t + h :].sum() / len(tr) for t in range(len(tr))]
        np.testing.assert_allclose(returns_after_leaf(tr, h), want, rtol=1e-12, atol=0)


def test_config_errors_name_the_key(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("exit: {scenario: paper_tracking, beam: 3}")
    with pytest.raises(ValueError, match="beam"):
        load_exit_config(f)
    f.write_text("exit: {scenario: paper_tracking, horizon: 1}")
    with pytest.raises(ValueError, match="horizon"):
        load_exit_config(f)
    f.write_text("exit: {scenario: paper_tracking, lambdas: [0.0]}")
    with pytest.raises(ValueError, match="lambdas"):
        load_exit_config(f)


def test_committed_exit_configs_load_and_train_ppo_sends_them_to_train_exit():
    configs = [
        p for p in sorted((ROOT / "train" / "configs").glob("*.yaml")) if "exit" in yaml.safe_load(p.read_text())
    ]
    assert configs, "train/configs/exit_tracking.yaml is committed"
    for path in configs:
        load_exit_config(path)
        with pytest.raises(ConfigError, match=r"train\.exit config: python -m train\.exit --config"):
            load_config(path)


def test_a_resumed_run_is_the_uninterrupted_one(tmp_path):
    one, two = tmp_path / "one.yaml", tmp_path / "two.yaml"
    one.write_text(TINY.format(iterations=1))
    two.write_text(TINY.format(iterations=2))
    assert main(["--config", str(two), "--out", str(tmp_path / "a"), "--quiet"]) == 0
    assert main(["--config", str(one), "--out", str(tmp_path / "b"), "--quiet"]) == 0
    with pytest.raises(FileExistsError):
        main(["--config", str(one), "--out", str(tmp_path / "b"), "--quiet"])
    assert main(["--config", str(two), "--out", str(tmp_path / "b"), "--resume", "--quiet"]) == 0
    a, b = (json.loads((tmp_path / r / "state.json").read_text()) for r in "ab")
    assert len(a["history"]) == len(b["history"]) == 2
    for ra, rb in zip(a["history"], b["history"], strict=True):
        assert {k: v for k, v in ra.items() if k != "seconds"} == {k: v for k, v in rb.items() if k != "seconds"}
    for lam in ("0.3", "1"):
        fa, fb = (tmp_path / r / "iter_1" / f"lambda_{lam}" / "value.json" for r in "ab")
        assert json.loads(fa.read_text())["layers"] == json.loads(fb.read_text())["layers"]
    assert (tmp_path / "a" / "tb").is_dir()
    dest = tmp_path / "exported"
    assert main(["--config", str(two), "--out", str(tmp_path / "a"), "--export", str(dest)]) == 0
    made_by = json.loads((dest / "value.json").read_text())["made_by"]
    assert made_by["iteration"] == a["best"]["iteration"] and made_by["lambda"] == a["best"]["lambda"]
    x = np.random.default_rng(1).normal(size=(3, 14))
    np.testing.assert_array_equal(load_value(dest)(x), load_value(tmp_path / "a" / "best")(x))
