"""The short version of benchmarks/long_run.py (the 10^6-step run is a script, see BENCHMARKS.md),
and unit tests of near-singular Cholesky appends and of incremental vs batch fits."""

from __future__ import annotations

import commaware  # noqa: F401  (registers the env ids)
import numpy as np
import pytest

from benchmarks import long_run


def test_short_long_run_has_no_nan_and_flat_memory():
    r = long_run.vector_run(
        steps=20_000, num_envs=1, num_threads=1, reset_every=5_000, sample_every=500, env_id="commaware/CommAware-v0"
    )
    assert r["episodes"] == 20_000 // 200  # 200-step episodes (the resets fall on episode ends)
    # A leak of one belief row per step (32 x 32 x 8 B) would be ~8 MiB here; allow allocator noise.
    assert r["rss_end"] - r["rss_after_warmup"] < 8 * 1024 * 1024, r


def test_incremental_adds_equal_a_batch_fit():
    assert long_run.incremental_vs_batch(300) <= 1e-8


@pytest.mark.parametrize("noise_var", [0.0, 1e-6, 1.0])
@pytest.mark.parametrize("gap", [0.0, 1e-12, 1e-9, 1e-6, 1e-3])
def test_near_singular_cholesky_appends_are_a_clear_error_or_correct(noise_var, gap):
    pred, ref, x_new, e = long_run.near_singular_append(noise_var, gap)
    if e is not None:
        assert noise_var == 0.0, f"a nugget must make any append well-posed: {e}"
        assert "invalid x: duplicate position" in str(e) and "noise_var > 0" in str(e)
        assert pred.n_measurements == 3  # unchanged on error
        mean, _ = pred.predict(long_run.NEAR_X)
        np.testing.assert_array_equal(mean, long_run.NEAR_Y)  # still interpolates its samples
        return
    Q = np.array([[1.0, 1.0], [3.0, 3.0], [1.0 + gap / 2, 1.0]])
    (m1, v1), (m2, v2) = pred.predict(Q), ref.predict(Q)
    assert np.all(np.isfinite(m1)) and np.all(np.isfinite(v1)) and np.all(v1 >= 0.0)
    np.testing.assert_allclose(m1, m2, rtol=0, atol=1e-8)
    np.testing.assert_allclose(v1, v2, rtol=0, atol=1e-8)
    if noise_var == 0.0:
        # Without a nugget the accepted point is interpolated (to the conditioning of the pair).
        assert abs(m1[0] - (-50.0)) < 1.0 and abs(pred.predict(x_new[None])[0][0] - (-50.5)) < 1e-3
