"""Team target tracking (``team_tracking`` by default): ``parallel_env`` and ``env`` (:mod:`commaware.team`)."""

from __future__ import annotations

from typing import Any

from commaware.team import TeamEnv
from commaware.team import env as _env

__all__ = ["env", "parallel_env"]


def parallel_env(**kwargs: Any) -> TeamEnv:
    """``TeamEnv(task="target_tracking", **kwargs)``."""
    return TeamEnv(task="target_tracking", **kwargs)


def env(**kwargs: Any):
    """The AEC env of :func:`parallel_env`."""
    return _env(task="target_tracking", **kwargs)
