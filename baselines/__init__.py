"""Baselines and paired evaluation for the commaware environments (run from a checkout).

- :mod:`baselines.policies`: the greedy, non-myopic, random and stable-baselines3 policies behind one
  SB3-style ``predict``, and the registry :func:`~baselines.policies.make_policy`.
- :mod:`baselines.runner`: the one episode runner, :func:`~baselines.runner.run_chunk` (policy, env,
  scenario, seeds -> per-episode records); every backend executes it.
- :mod:`baselines.backends`: where jobs run: ``local`` (processes on this machine) or ``ray`` (Ray tasks, one
  machine or a cluster), with the progress bar; results do not depend on it.
- :mod:`baselines.stats`: seedable percentile bootstrap CIs and paired differences over seeds.
- :mod:`baselines.evaluate`: :func:`~baselines.evaluate.evaluate` and the CLI ``python -m baselines.evaluate``.
- :mod:`baselines.plots`, :mod:`baselines.results`, :mod:`baselines.style`: figures, atomic writes (the one helper
  of every package) and the figure style (palette and canvas) that ``paper`` and ``benchmarks`` share.

Held-out evaluation seeds start at 10000; training uses seeds below 10000.
"""

from baselines.policies import POLICY_NAMES, Policy, make_policy
from baselines.runner import EVAL_SEED0, Chunk, EpisodeRecord, run_chunk, run_episode

__all__ = ["EVAL_SEED0", "POLICY_NAMES", "Chunk", "EpisodeRecord", "Policy", "make_policy", "run_chunk", "run_episode"]
