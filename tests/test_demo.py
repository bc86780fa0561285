"""The README's main job (`python -m commaware.demo`) runs end to end and learns the map."""

from __future__ import annotations

import numpy as np
from commaware import demo


def test_demo_learns_the_map_and_writes_the_png(tmp_path):
    out = tmp_path / "demo.png"
    m = demo.run(seed=3, out=str(out))
    assert out.stat().st_size > 10_000
    assert m["k"] == 100
    # Multipath (sigma_omega ~ 2.9 dB for Rician K = 5) is unpredictable: the error against the
    # true SNR cannot be far below it, and the prediction of path loss + shadowing must beat it.
    assert 2.0 < m["rmse_db"] < 4.5
    assert m["rmse_vs_pathloss_plus_shadowing_db"] < m["rmse_db"]
    # The predicted variance (+ multipath) is calibrated: the 95 % interval covers ~95 % of cells.
    assert 0.85 < m["coverage_95"] <= 1.0
    assert m["link_accuracy"] > 0.7
    assert np.isfinite(m["nmse"])
