"""train/configs/tracking_ppo.yaml (plain PPO from scratch, issue 19) learns: a short real run of the committed
config improves the validation tr P over its untrained policy on fixed validation seeds."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

from train.ppo import main as ppo_main

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "train" / "configs" / "tracking_ppo.yaml"
STEPS = 8192  # 4 rollouts of 8 x 256


@pytest.mark.slow  # a real training run: about STEPS / 300 s on a loaded core, plus 2 x 20 validation episodes
def test_tracking_ppo_improves_validation_trace_p_over_the_untrained_policy(tmp_path):
    data = yaml.safe_load(CONFIG.read_text())
    # The committed config as it is, only shorter and with a smaller validation (20 fixed seeds, 9000-9019).
    data["train"].update({"eval_freq": STEPS, "eval_episodes": 20, "checkpoint_freq": STEPS, "progress_bar": False})
    cfg = tmp_path / "tracking_ppo.yaml"
    cfg.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    assert ppo_main(["--config", str(cfg), "--out", str(out), "--total-timesteps", str(STEPS)]) == 0
    rows = json.loads((out / "validation.json").read_text())
    assert [r["num_timesteps"] for r in rows] == [0, STEPS]
    untrained, trained = rows[0]["mean_trace_p"], rows[-1]["mean_trace_p"]
    assert trained < untrained, (untrained, trained)
