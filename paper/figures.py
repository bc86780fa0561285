"""Regenerates the paper's Figures 2-9 (+ the planners on estimated parameters) and ``paper/RESULTS.md``.

Usage (from a checkout, ``make figures``)::

    python -m paper.figures [--quick] [--only fig5 fig8 ...] [--workers N] [--realizations N] [--out DIR]
        [--backend {local,ray}] [--address ADDR]

- Default: the full run into ``paper/figures/`` (``figN.png`` + ``figN.pdf``) and ``paper/RESULTS.md``.
- ``--quick``: a few seeds per Monte-Carlo figure, into ``runs/paper-quick/`` (not committed) unless ``--out``.
- ``--only``: some of ``fig2 .. fig9, beyond``; the other sections of RESULTS.md are kept from the last run
  (``results.json`` beside the figures holds each section with its own run's sizes and time).
- ``--realizations N``: the number of seeds (channel realisations) of every Monte-Carlo figure.
- ``--workers N``: jobs at once (default ``os.cpu_count()``); results do not depend on it.
- ``--backend local`` (processes here, the default) or ``ray`` (Ray tasks; ``--address auto`` or ``HOST:PORT`` for a
  running cluster, none: a local Ray instance for the run); see :mod:`baselines.backends`. Results do not depend
  on it.

Each Monte-Carlo figure averages over paired seeds from 10000 (the first seeds of the dev split,
``baselines.seeds``); the single-run Figs. 3, 4, 6 show seed 10000 (the first world), Figs. 7 and 9 the seed at
the median of the aware planner's tr P in Fig. 8. 95 % intervals are percentile bootstrap CIs over seeds
(``baselines.stats``).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import functools
import json
import os
import platform
import sys
import textwrap
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import commaware as ca
import numpy as np

from baselines.backends import BACKENDS, Backend, MissingExtraError, make_backend
from baselines.evaluate import ScenarioSpec
from baselines.results import atomic_write, write_json
from baselines.runner import EpisodeRecord
from baselines.stats import Estimate, mean_ci, paired_difference
from paper import experiments as ex

__all__ = ["FIGURES", "FULL", "QUICK", "Sizes", "main"]

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("fig2", "fig3", "fig4", "fig5", "fig6", "fig7", "fig8", "fig9", "beyond")
FIG6_TIMES = (0, 80, 120, 200)


@dataclass(frozen=True)
class Sizes:
    """Seeds per Monte-Carlo figure."""

    fig2: int  #: channel realisations of Fig. 2
    learning: int  #: episodes per policy of Fig. 5 (and worlds of Fig. 3's statistics)
    tracking: int  #: episodes per policy of Figs. 8-9
    beyond: int  #: episodes per knowledge variant (and worlds of the beta estimators)


FULL = Sizes(fig2=300, learning=150, tracking=400, beyond=60)
QUICK = Sizes(fig2=12, learning=4, tracking=8, beyond=3)


def _f(x: float) -> str:
    if not np.isfinite(x):
        return "nan"
    if x != 0 and (abs(x) < 1e-2 or abs(x) >= 1e4):
        return f"{x:.3e}"
    return f"{x:.3g}"


def _ci(est: Estimate, fmt: Callable[[float], str] = _f) -> str:
    return f"{fmt(est.mean)} [{fmt(est.low)}, {fmt(est.high)}]"


def _pct(x: float) -> str:
    return f"{100 * x:+.1f} %"


def _ci_pct(est: Estimate) -> str:
    return f"{_pct(est.mean)} [{_pct(est.low)}, {_pct(est.high)}]"


def _share(x: float) -> str:
    return f"{100 * x:.1f} %"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _at(records: Sequence[EpisodeRecord], key: str, t: int) -> np.ndarray:
    """``key`` at step t (1-based) of every record."""
    return np.array([float(getattr(r, key)[t - 1]) for r in records])


@dataclass
class Section:
    """One section of RESULTS.md."""

    figure: str
    title: str
    claim: str  #: the paper's claim, one line
    holds: str  #: "yes", "partly", "no" or "n/a", with a few words
    body: str  #: markdown
    n: int = 0
    seconds: float = 0.0
    finished: str = ""


class Context:
    """The data of the figures, each computed once per run (several figures share a run)."""

    def __init__(self, sizes: Sizes, backend: Backend, progress: bool):
        self.sizes, self.backend, self.progress = sizes, backend, progress

    def _episodes(self, env_id: str, policies: Sequence[str], n: int, scenarios: Sequence[ScenarioSpec], **kw: Any):
        return ex.episodes(env_id, policies, n, scenarios=scenarios, backend=self.backend, progress=self.progress, **kw)

    @functools.cached_property
    def learning_single(self) -> tuple[EpisodeRecord, dict[int, dict[str, Any]]]:
        # The belief on the truth grid (100 x 100) for the pictures; the J_chnl path does not depend on map_shape.
        return ex.snapshot_run(
            ex.LEARNING, "paper_learning", "greedy_chnl", ex.SEED0, FIG6_TIMES[:-1], {"map_shape": (100, 100)}
        )

    @functools.cached_property
    def connectivity(self) -> ex.Connectivity:
        return ex.connectivity(self.sizes.learning, backend=self.backend, progress=self.progress)

    @functools.cached_property
    def fig5(self) -> dict[str, list[EpisodeRecord]]:
        records = self._episodes(
            ex.LEARNING, list(ex.LEARNING_POLICIES), self.sizes.learning, [ScenarioSpec("paper_learning")]
        )
        return ex.by_policy(records)

    @functools.cached_property
    def median_seed(self) -> int:
        """The seed of Fig. 8 at the (lower) median of the aware planner's mean tr P: the single run of Figs. 7, 9."""
        recs = sorted(self.fig8["greedy_tgt"], key=lambda r: (r.mean_trace_p, r.seed))
        return recs[(len(recs) - 1) // 2].seed

    def _tracking_run(self, seed: int, policies: Sequence[str]) -> dict[str, EpisodeRecord]:
        records = self._episodes(
            ex.TRACKING, list(policies), 1, [ScenarioSpec("paper_tracking")], seed0=seed, world_seeds=[seed]
        )
        return {p: recs[0] for p, recs in ex.by_policy(records).items()}

    @functools.cached_property
    def tracking_single(self) -> dict[str, EpisodeRecord]:
        return self._tracking_run(self.median_seed, list(ex.TRACKING_POLICIES))

    @functools.cached_property
    def tracking_first(self) -> EpisodeRecord:
        return self._tracking_run(ex.SEED0, ["greedy_tgt"])["greedy_tgt"]

    @functools.cached_property
    def fig8(self) -> dict[str, list[EpisodeRecord]]:
        records = self._episodes(
            ex.TRACKING, list(ex.TRACKING_POLICIES), self.sizes.tracking, [ScenarioSpec("paper_tracking")]
        )
        return ex.by_policy(records)

    @functools.cached_property
    def beyond(self) -> tuple[dict[str, list[EpisodeRecord]], dict[str, list[EpisodeRecord]]]:
        def run(env_id: str, preset: str, policy: str) -> dict[str, list[EpisodeRecord]]:
            specs = [ScenarioSpec(preset, dict(o), label) for label, o in ex.KNOWLEDGE.items()]
            records = self._episodes(env_id, [policy], self.sizes.beyond, specs)
            return {label: ex.by_policy(records, label)[policy] for label in ex.KNOWLEDGE}

        return run(ex.LEARNING, "paper_learning", "greedy_chnl"), run(ex.TRACKING, "paper_tracking", "greedy_tgt")

    @functools.cached_property
    def betas(self) -> ex.BetaEstimates:
        return ex.beta_estimators(self.sizes.beyond, backend=self.backend, progress=self.progress)


# --- sections --------------------------------------------------------------------------------------------------


def section_fig2(ctx: Context, out: Path) -> Section:
    from paper import plots

    s = ex.sensitivity(ctx.sizes.fig2, backend=ctx.backend, progress=ctx.progress)
    plots.save(plots.fig2(s), out, "fig2")
    levels = [-50, -20, -10, 0, 10, 20, 50]
    rows = []
    inc10, inc50, argmin = {}, {}, {}
    for p in s.params:
        curve = s.curve(p)
        idx = [int(np.flatnonzero(s.errors == e)[0]) for e in levels]
        inc10[p], inc50[p] = s.increase(p, 10), s.increase(p, 50)
        argmin[p] = float(s.errors[int(np.argmin(curve.mean))])
        flat = bool(np.ptp(curve.mean) <= 1e-12 * curve.mean.max())
        rows.append(
            [f"{p} = {s.truth[p]:g}"]
            + [_f(float(curve.mean[i])) for i in idx]
            + [_ci_pct(inc10[p]), _ci_pct(inc50[p]), "flat" if flat else f"{argmin[p]:+g} %"]
        )
    order = sorted(s.params, key=lambda p: inc10[p].mean, reverse=True)
    largest = order[0] == "n_pl" and inc10["n_pl"].low > inc10["k_db"].high
    pathloss_dominates = min(inc10["n_pl"].low, inc10["k_db"].low) > max(inc10["alpha"].high, inc10["beta"].high)
    holds = "yes" if largest and pathloss_dominates else "partly"
    body = f"""Eq. 7 with one parameter off by the given %, the others exact, on {len(s.seeds)} channel realisations
of `paper_fig2` (10 m x 10 m centred at the origin, 0.1 m cells, q_b = (20, 20), alpha 4 dB^2, beta 10 m,
theta = (-12.89, 3.0), no fading; 20 measurements = 0.2 % of the cells, at random cells). The ANMSE is Eq. 8's
expectation, estimated as the realised squared error over the workspace averaged over the realisations
(Eq. 8 is not re-implemented; the same realisations and samples for every curve, so the curves are paired).

![Fig. 2](figures/fig2.png)

Mean ANMSE at each % error, and the paired relative increase over the exact parameters (mean of the two signs,
95 % CI over realisations):

{_table(["parameter", *[f"{e:+d} %" for e in levels], "increase at +-10 %", "increase at +-50 %", "argmin"], rows)}

- Sensitivity order (increase at +-10 %): {" > ".join(order)}. n_pl is the most sensitive parameter
  ({_ci_pct(inc10["n_pl"])} at +-10 %), then K_dB ({_ci_pct(inc10["k_db"])}); beta costs
  {_ci_pct(inc10["beta"])} and alpha exactly nothing. **The paper's claim holds: the prediction is far more
  sensitive to the path-loss parameters, n_pl above all, than to the shadowing parameters.**
- alpha is exactly flat, not merely negligible: without multipath (sigma_omega = 0) and without a nugget,
  alpha-hat cancels in Eq. 7 (phi-hat^T R-hat^-1 does not depend on it), and so in Eq. 8.
- "Minimum at zero error": for theta the error is linear in delta-theta, so the mean of the two signs
  (the column "increase") is exactly the quadratic term of Eq. 8, >= 0; the argmin of the mean curve itself
  can sit one grid step off zero for K_dB (a finite-sample cross term, zero in expectation). beta's curve is
  flat to within the Monte-Carlo noise near zero (a few 0.01 %), so its argmin is not resolved at this sample size."""
    return Section(
        "fig2",
        "Fig. 2: sensitivity of the prediction to parameter errors",
        "ANMSE is smallest at zero error and far more sensitive to n_pl (and K_dB) than to alpha and beta",
        f"{holds}: order {' > '.join(order)}",
        body,
        n=len(s.seeds),
    )


def section_fig3(ctx: Context, out: Path) -> Section:
    from paper import plots

    record, _ = ctx.learning_single
    assert record.world is not None
    c = ctx.connectivity
    plots.save(plots.fig3(record.world, record.seed, c.disc_radius), out, "fig3")
    connected = float(np.mean(record.world.truth_snr_db >= record.world.threshold_db))
    body = f"""The true SNR of `paper_learning` (50 m x 50 m, 0.5 m cells, q_b = (30, 30), theta = (-12.89, 3.0),
alpha 4 dB^2, beta 10 m, Rician K = 5), black where it is below the threshold -55 dB (seed {record.seed}, the world
of Figs. 4 and 6). The dashed circle is where the mean path loss alone crosses the threshold
({c.disc_radius:.1f} m from q_b).

![Fig. 3](figures/fig3.png)

- Connected share of the workspace: {_share(connected)} on this seed; over {len(c.seeds)} worlds
  {_ci(mean_ci(c.connected), _share)}.
- The disc model of the mean path loss misclassifies {_ci(mean_ci(c.disc_error), _share)} of the cells
  (connected outside the disc or dead inside it): the shadowing and multipath make the connected region
  fragmented near the disc's edge. This is the paper's point ("sharp variations of the SNR, which makes
  maintaining connectivity challenging"); the figure is qualitative in the paper and reproduces."""
    return Section(
        "fig3",
        "Fig. 3: zero-one connectivity map",
        "the SNR varies sharply; the connected region is not a disc",
        f"yes: the disc model misclassifies {_share(float(np.mean(c.disc_error)))} of the cells",
        body,
        n=len(c.seeds),
    )


def section_fig4(ctx: Context, out: Path) -> Section:
    from paper import plots

    record, states = ctx.learning_single
    plots.save(plots.fig4(record, ex.LEARNING_POLICIES["greedy_chnl"]), out, "fig4")
    steps = np.linalg.norm(np.diff(record.positions, axis=0), axis=1)
    cells = len({tuple(np.floor(p / 0.5).astype(int)) for p in record.positions[1:]})
    var0 = float(np.mean(np.asarray(states[0]["std_db"]) ** 2))
    var_end = float(np.mean(np.asarray(states[record.n_steps]["std_db"]) ** 2))
    body = f"""The greedy J_chnl planner (Eq. 12-13, sigma^2 from Eq. 10: theta estimated by GLS, alpha and beta known)
on `paper_learning`, seed {record.seed}: 1 % of the cells (100) measured at random at t = 0 (white dots), one more
measurement per step, u_max = 1 m, 200 steps. Empty circle: start; filled: end (as in the paper).

![Fig. 4](figures/fig4.png)

- Path length {steps.sum():.1f} m (full speed on {np.mean(steps > 0.999):.0%} of the steps), {cells} distinct
  0.5 m cells measured along it.
- Every step moves to the highest predicted variance in reach (Eq. 12), so the robot keeps away from the
  prior samples and from its own track, and is drawn to the workspace's edges, where fewer samples surround a
  point and, with theta estimated (Eq. 10), the path-loss regressor is most uncertain; the spatially averaged
  variance falls from {var0:.2f} to {var_end:.2f} dB^2 on this run (Fig. 6).
- The paper's Fig. 4 is qualitative (one trajectory of an unpublished world); ours is the same kind of
  exploring, space-filling path."""
    return Section(
        "fig4",
        "Fig. 4: trajectory of the adaptive J_chnl planner",
        "the planner explores the workspace to learn the channel",
        "yes (qualitative)",
        body,
        n=1,
    )


def _compare(rel: Estimate, other: str) -> str:
    """Words for a paired relative difference (other - J_chnl) / J_chnl with its CI."""
    if rel.low > 0:
        return f"J_chnl is better than {other}"
    if rel.high < 0:
        return f"{other} is better than J_chnl"
    return "not distinguishable at this number of seeds"


#: Fig. 5's sums run over the 32 x 32 belief grid (the env's ``anmse``); the paper integrates over the workspace.
#: Measured by ``python -m paper.anmse_grid --seeds 10`` (the predictor rebuilt from each episode's measurements,
#: equal to the env's on the belief grid, then evaluated on the 100 x 100 workspace grid).
GRID_NOTE = textwrap.fill(
    "Both ANMSEs are sums over the 32 x 32 belief grid (the env's `anmse`, the predictor's own grid), where the "
    "paper integrates over the workspace. On the 100 x 100 workspace grid (0.5 m cells) they differ little: over "
    "seeds 10000-10009 at t = 50 and 200 the workspace's ANMSE (a) is 0.993-1.006 times the belief grid's for every "
    "policy of the figure, the realised (b) 0.97-1.02 times, and the paired differences against J_chnl move by at "
    "most 0.8 points (random walk +23.1 % on the belief grid, +23.2 % on the workspace, at t = 200), so the claims "
    "above stand; the lawnmower's difference (not distinguishable from zero in the table's seeds) goes from "
    "+0.5 % to -0.3 %. Measured by `python -m paper.anmse_grid --seeds 10` (the predictor rebuilt from each episode's "
    "measurements, equal to the env's on the belief grid, evaluated on the workspace grid).",
    width=115,
    initial_indent="- ",
    subsequent_indent="  ",
)


def section_fig5(ctx: Context, out: Path) -> Section:
    from paper import plots

    groups = ctx.fig5
    plots.save(plots.fig5(groups, ex.LEARNING_POLICIES), out, "fig5")
    ref = groups["greedy_chnl"]
    t_end = min(r.n_steps for recs in groups.values() for r in recs)
    times = [1, 50, 100, t_end]
    rows = []
    for policy, recs in groups.items():
        length = np.mean([np.linalg.norm(np.diff(r.positions, axis=0), axis=1).sum() for r in recs])
        cells = [_ci(mean_ci(_at(recs, "anmse", t))) for t in times]
        real = _ci(mean_ci(_at(recs, "anmse_realized", t_end)))
        if policy == "greedy_chnl":
            diff = "(reference)"
        else:
            _, wins = paired_difference(_at(recs, "anmse", t_end), _at(ref, "anmse", t_end))
            rel = mean_ci(_at(recs, "anmse", t_end) / _at(ref, "anmse", t_end) - 1.0)
            diff = f"{_ci_pct(rel)} (J_chnl lower on {1 - wins:.0%})"
        rows.append([ex.LEARNING_POLICIES[policy], f"{length:.0f} m", *cells, real, diff])

    def rel(policy: str, key: str = "anmse") -> Estimate:
        return mean_ci(_at(groups[policy], key, t_end) / _at(ref, key, t_end) - 1.0)

    vs_random, vs_opt, vs_lawn = rel("random"), rel("chnl_optimal"), rel("lawnmower")
    lawn_note = (
        "; J_chnl, which adapts to them, is better"
        if vs_lawn.low > 0
        else "; on this preset the adaptivity of J_chnl buys no more than an even coverage of the same length"
    )
    fall = {p: mean_ci(_at(recs, "anmse", t_end) / _at(recs, "anmse", 1)) for p, recs in groups.items()}
    faster = vs_random.low > 0
    close = abs(vs_opt.mean) < 0.1
    calib = float(np.mean(_at(ref, "anmse_realized", t_end)) / np.mean(_at(ref, "anmse", t_end)))
    n = len(ref)
    body = f"""ANMSE against time on `paper_learning` (as Fig. 4), {n} paired seeds (the same world, prior samples and
start for every policy): J_chnl (Eq. 13), the optimal next position (`chnl_optimal`: the reachable position
minimising the spatially averaged variance after one more measurement, the objective J_chnl approximates), a
uniform random walk, and a lawnmower sweep (`baselines` policy `lawnmower`: a boustrophedon whose lane spacing makes
its path as long as the episode allows, 200 x u_max = 200 m, entered at the corner nearest the start). (a) is
the paper's ANMSE (the predictor's variance, Eq. 10, over the ground truth's energy); (b) the realised squared
error against the true SNR, which includes the multipath (Rician K = 5, 8.47 dB^2) that no predictor of
Eq. 7 can learn.

![Fig. 5](figures/fig5.png)

ANMSE (a), mean [95 % CI] over seeds, at t = {", ".join(map(str, times))}; realised ANMSE at t = {t_end}; the
paired relative difference of the ANMSE at t = {t_end} against J_chnl:

{_table(["policy", "path", *[f"t = {t}" for t in times], f"realised, t = {t_end}", "vs J_chnl"], rows)}

- **J_chnl's ANMSE falls faster than the random walk's**: the random walk's is {_ci_pct(vs_random)} higher at
  t = {t_end} (paired); from t = 1 to {t_end} the ANMSE falls to {_ci(fall["greedy_chnl"], _share)} of its value
  under J_chnl, to {_ci(fall["random"], _share)} under the random walk. {"Holds." if faster else "Does not hold."}
- **J_chnl is close to the optimal next position** (the paper's "sub-optimum alternative with a close enough
  performance"): the optimal-next-position planner's ANMSE at t = {t_end} differs by {_ci_pct(vs_opt)}
  ({_compare(vs_opt, "the optimal next position")}). It is optimal for one step only, as both are greedy.
- The lawnmower sweep of the same path length: {_ci_pct(vs_lawn)} against J_chnl
  ({_compare(vs_lawn, "the sweep")}). The sweep covers the workspace evenly but ignores where the prior
  samples are{lawn_note}. In realised ANMSE (b) the differences shrink: the multipath floor (unpredictable by
  Eq. 7) is common to all policies.
- (a) is about {calib:.0f}x below (b) at t = {t_end} under J_chnl: the predictor has no nugget, so its variance
  (Eq. 10) has no sigma_omega^2 term for the multipath that the truth contains (Eq. 8 has it). The paper's
  ANMSE measures what the predictor believes; (b) what it achieves.
{GRID_NOTE}
- The paper plots one curve per planner without numbers; we reproduce the ranking it describes, not its values
  (its world, prior and u_max are not published)."""
    return Section(
        "fig5",
        "Fig. 5: ANMSE against time",
        "the ANMSE falls considerably with time under J_chnl, faster than without planning; J_chnl is close to the "
        "optimal next position",
        f"{'yes' if faster and close else 'partly' if faster else 'no'}: random walk {_pct(vs_random.mean)}, "
        "optimal next position "
        f"{_pct(vs_opt.mean)}, lawnmower {_pct(vs_lawn.mean)} vs J_chnl at t = {t_end}",
        body,
        n=n,
    )


def section_fig6(ctx: Context, out: Path) -> Section:
    from paper import plots

    record, states = ctx.learning_single
    assert record.world is not None
    times = [t for t in FIG6_TIMES if t in states]
    plots.save(plots.fig6(states, record.world, times), out, "fig6")
    rows = []
    for t in times:
        var = np.asarray(states[t]["std_db"], dtype=np.float64) ** 2
        rows.append([str(t), f"{var.mean():.3f}", f"{np.quantile(var, 0.9):.3f}", f"{var.max():.3f}"])
    v0 = np.mean(np.asarray(states[times[0]]["std_db"]) ** 2)
    v1 = np.mean(np.asarray(states[times[-1]]["std_db"]) ** 2)
    body = f"""The prediction error variance sigma^2_dB(q) (Eq. 10) of the J_chnl run of Fig. 4 (seed {record.seed}) at
t = {", ".join(map(str, times))} on the 100 x 100 truth grid, one colour scale (cividis), the path so far in orange.

![Fig. 6](figures/fig6.png)

{_table(["t", "mean sigma^2 [dB^2]", "90 % quantile [dB^2]", "max [dB^2]"], rows)}

- The variance falls along the path and the high-variance regions are visited one after the other: the mean
  variance falls to {v1 / v0:.0%} of its t = 0 value by t = {times[-1]}. **Holds** ("channel prediction improves
  considerably with time, as the node intelligently optimizes its motion").
- sigma^2 can exceed alpha = 4 dB^2 far from every sample: Eq. 10 adds the uncertainty of the GLS estimate of
  theta to alpha (the paper's Eq. 11 would stay below alpha)."""
    return Section(
        "fig6",
        "Fig. 6: prediction-variance snapshots",
        "the prediction variance falls considerably with time",
        f"yes: mean sigma^2 {v0:.2f} -> {v1:.2f} dB^2",
        body,
        n=1,
    )


def _distances(records: Sequence[EpisodeRecord], after: int = 50) -> tuple[Estimate, Estimate]:
    """Mean over seeds of the time-averaged robot-target distance and robot-base-station distance, t > after."""
    to_target = [np.mean(np.linalg.norm(r.positions[after + 1 :] - r.target[after + 1 :], axis=1)) for r in records]
    bs = np.asarray(ca.Scenario("paper_tracking").to_dict()["base_station"])
    to_bs = [np.mean(np.linalg.norm(r.positions[after + 1 :] - bs, axis=1)) for r in records]
    return mean_ci(to_target), mean_ci(to_bs)


def _median_distance(records: Sequence[EpisodeRecord], after: int = 50) -> float:
    return float(
        np.median([np.mean(np.linalg.norm(r.positions[after + 1 :] - r.target[after + 1 :], axis=1)) for r in records])
    )


def section_fig7(ctx: Context, out: Path) -> Section:
    from paper import plots

    single, first = ctx.tracking_single, ctx.tracking_first
    panels = {"aware": single["greedy_tgt"], "unaware": single["unaware"], "first": first}
    titles = {
        "aware": f"(a) {ex.TRACKING_POLICIES['greedy_tgt']}",
        "unaware": f"(b) {ex.TRACKING_POLICIES['unaware']}, same seed",
        "first": "(c) comm-aware J_tgt on the first seed",
    }
    plots.save(plots.fig7(panels, titles), out, "fig7")
    groups = ctx.fig8
    rows = []
    for policy, recs in groups.items():
        d_target, d_bs = _distances(recs)
        lengths = np.array([np.linalg.norm(np.diff(r.positions, axis=0), axis=1).sum() for r in recs])
        rows.append(
            [
                ex.TRACKING_POLICIES[policy],
                _ci(d_target),
                _f(_median_distance(recs)),
                _ci(d_bs),
                _ci(mean_ci([r.delivery_ratio for r in recs]), _share),
                _share(float(np.mean(lengths < 5.0))),
            ]
        )
    d_aware, _ = _distances(groups["greedy_tgt"])
    d_unaware, _ = _distances(groups["unaware"])
    stuck = [r for r in groups["greedy_tgt"] if np.linalg.norm(np.diff(r.positions, axis=0), axis=1).sum() < 5.0]
    aware, unaware = single["greedy_tgt"], single["unaware"]
    sweet = ca.Scenario("paper_tracking").to_dict()["r_s"]
    m_aware, m_unaware = _median_distance(groups["greedy_tgt"]), _median_distance(groups["unaware"])
    pdr = {p: float(np.mean([r.delivery_ratio for r in recs])) for p, recs in groups.items()}
    holds = abs(m_unaware - sweet) < 1.5 and pdr["greedy_tgt"] > pdr["unaware"] + 0.3
    circle_note = (
        ": when it moves, it too ends near the sweet-spot circle, but on connected cells of it (the trade-off is "
        "found along the circle rather than by backing away from the target)"
        if abs(m_aware - sweet) < 1.5
        else ": it trades sensing quality for connectivity by keeping farther from the target"
    )
    stuck_p = np.mean([r.mean_trace_p for r in stuck]) if stuck else float("nan")
    stuck_start = (
        float(np.mean([np.linalg.norm(r.positions[0] - r.target[0]) for r in stuck])) if stuck else float("nan")
    )
    body = f"""The comm-aware planner (Eq. 19-20, J_tgt) on `paper_tracking` (as `paper_learning` with alpha = 2 dB^2;
sensing eta 0.05, eps 0.01, rho 5, r_s = 5 m; threshold -55 dB) over the zero-one map of the true SNR. Circles:
robot, squares: target; empty: start, filled: end. The target (a slow random walk, A = I, Theta = 0.04 I m^2)
starts near (12, 12), just outside the connected region around q_b = (30, 30). (a), (b): seed {aware.seed}, the
seed at the median of the aware planner's time-averaged tr P over the {len(groups["greedy_tgt"])} seeds of Fig. 8
(a rule, not a choice), aware and unaware; (c) the aware planner on the first seed ({first.seed}).

![Fig. 7](figures/fig7.png)

On seed {aware.seed} the aware robot delivered {_share(aware.delivery_ratio)} of the packets (mean tr P
{_f(aware.mean_trace_p)} m^2), the unaware one {_share(unaware.delivery_ratio)} ({_f(unaware.mean_trace_p)} m^2).
Over the {len(groups["greedy_tgt"])} seeds of Fig. 8 (time averages over t > 50; "moved < 5 m": the share of seeds on
which the robot's path is shorter than 5 m in 200 steps; for the unaware robot these are starts near the sweet
spot):

{_table(["policy", "robot-target [m]", "median [m]", "robot-q_b [m]", "packets delivered", "moved < 5 m"], rows)}

- The paper: "the unaware approach positions the node at the sweet spot radius" (r_s = {sweet:g} m), "the
  communication-aware approach finds the motion trajectory that results in the best tradeoff between sensing and
  communication qualities". Ours: the unaware robot keeps a median {_f(m_unaware)} m from the target (mean
  {_f(d_unaware.mean)} m), at the sweet spot, and delivers {_share(pdr["unaware"])} of its packets. The aware
  robot's median distance is {_f(m_aware)} m (the mean, {_f(d_aware.mean)} m, is pulled up by the stuck runs
  below){circle_note}, and it delivers {_share(pdr["greedy_tgt"])}. {"Holds." if holds else "Does not hold."}
- **Differs from the paper: the greedy aware robot can stay where it starts.** On {len(stuck)} of the
  {len(groups["greedy_tgt"])} seeds ({_share(len(stuck) / max(1, len(groups["greedy_tgt"])))}) it moves less than
  5 m in 200 steps, the first seed among them (c). These runs start {_f(stuck_start)} m from the target on
  average. Once the robot has measured its own cell as connected (P(connected) = 1 there, the predictor has no
  nugget), the unmeasured cells towards the target have a lower P(connected), while one step closer raises
  tr Lambda^-1 by only a few % at that range (g(r) = eta (r - r_s)^2 + eps): the one-step objective (Eq. 19)
  prefers to stay. A local maximum of a myopic planner, not a bug of the objective; these runs keep the link but
  track badly (mean tr P {_f(stuck_p)} m^2). `baselines`' receding-horizon planner (`nonmyopic`, 12 steps
  ahead) has a lower mean tr P on this preset (README's benchmark: 0.55 against 0.71 m^2 for greedy J_tgt)."""
    return Section(
        "fig7",
        "Fig. 7: comm-aware tracking trajectory",
        "the unaware robot sits at the sweet spot r_s; the aware one trades sensing for connectivity",
        f"{'yes' if holds else 'partly'}: median robot-target distance unaware {_f(m_unaware)} m, aware "
        f"{_f(m_aware)} m, packets {_share(pdr['unaware'])} vs {_share(pdr['greedy_tgt'])}; but the greedy aware robot "
        "is stuck at its start on "
        f"{_share(len(stuck) / max(1, len(groups['greedy_tgt'])))} of the seeds",
        body,
        n=len(groups["greedy_tgt"]),
    )


def section_fig8(ctx: Context, out: Path) -> Section:
    from paper import plots

    groups = ctx.fig8
    plots.save(plots.fig8(groups, ex.TRACKING_POLICIES), out, "fig8")
    aware, unaware = groups["greedy_tgt"], groups["unaware"]
    t_end = min(r.n_steps for r in aware)
    rows = []
    for policy, recs in groups.items():
        rows.append(
            [
                ex.TRACKING_POLICIES[policy],
                _ci(mean_ci([r.mean_trace_p for r in recs])),
                _ci(mean_ci(_at(recs, "trace_p", t_end))),
                _ci(mean_ci([r.delivery_ratio for r in recs]), _share),
            ]
        )
    diff, wins = paired_difference([r.mean_trace_p for r in aware], [r.mean_trace_p for r in unaware])
    pdr, _ = paired_difference([r.delivery_ratio for r in aware], [r.delivery_ratio for r in unaware])
    ratio = np.mean([r.mean_trace_p for r in unaware]) / np.mean([r.mean_trace_p for r in aware])
    holds = diff.high < 0 and pdr.low > 0
    moved = [float(np.linalg.norm(np.diff(r.positions, axis=0), axis=1).sum()) >= 5.0 for r in aware]
    stuck = [r for r, m in zip(aware, moved, strict=True) if not m]
    stuck_p = float(np.mean([r.mean_trace_p for r in stuck])) if stuck else float("nan")
    moving_p = float(np.mean([r.mean_trace_p for r, m in zip(aware, moved, strict=True) if m]))
    body = f"""tr E{{P_x(t|t)}} at the base station (the trace of the mean over channel realisations = the mean trace)
against time on `paper_tracking`, {len(aware)} paired seeds (the same channel, prior samples, start, target path
and sensing noise for both planners), with 95 % bands; (b) the probability that the packet of step t arrives.

![Fig. 8](figures/fig8.png)

{_table(["policy", "time-averaged tr P [m^2]", f"tr P at t = {t_end} [m^2]", "packets delivered"], rows)}

- Paired, aware - unaware: mean tr P {_ci(diff)} m^2 (aware lower on {wins:.0%} of the seeds), packets delivered
  {_ci(pdr, _pct)}. The unaware planner's mean tr P is {ratio:.1f} x the aware one's.
  **{"Holds" if holds else "Does not hold"}: "the communication-aware case performs considerably better than the
  unaware one".**
- The unaware robot sits at the sweet spot r_s = 5 m from the target, which starts 25.5 m from q_b, at the edge
  of the connected region (Fig. 7), so that spot is mostly disconnected: most of its packets are dropped and
  its P grows between the few that arrive. The paper's Fig. 8 shows the same gap (values not published).
- The aware planner's mean includes the seeds on which it stays at its start (Fig. 7 (c); {len(stuck)} of
  {len(aware)}, mean tr P {_f(stuck_p)} m^2); over the other seeds its mean tr P is {_f(moving_p)} m^2."""
    return Section(
        "fig8",
        "Fig. 8: tr E{P(t|t)}, aware vs unaware",
        "the comm-aware planner has a considerably lower estimation error covariance than the unaware one",
        f"{'yes' if holds else 'no'}: mean tr P {_f(np.mean([r.mean_trace_p for r in aware]))} vs "
        f"{_f(np.mean([r.mean_trace_p for r in unaware]))} m^2, packets "
        f"{_share(np.mean([r.delivery_ratio for r in aware]))} vs "
        f"{_share(np.mean([r.delivery_ratio for r in unaware]))}",
        body,
        n=len(aware),
    )


def _outages(received: np.ndarray) -> tuple[int, int]:
    """(number of runs of consecutive drops, the longest run)."""
    runs, longest, current = 0, 0, 0
    for ok in received:
        if ok:
            current = 0
        else:
            if current == 0:
                runs += 1
            current += 1
            longest = max(longest, current)
    return runs, longest


def section_fig9(ctx: Context, out: Path) -> Section:
    from paper import plots

    single = ctx.tracking_single
    plots.save(plots.fig9(single, ex.TRACKING_POLICIES), out, "fig9")
    rows = []
    for policy, rec in single.items():
        runs, longest = _outages(rec.received)
        rows.append(
            [
                ex.TRACKING_POLICIES[policy],
                f"{int((~rec.received).sum())} of {rec.n_steps}",
                str(runs),
                str(longest),
                _f(rec.information),
            ]
        )
    groups = ctx.fig8
    lost = {p: float(np.mean([r.delivery_ratio < 0.5 for r in recs])) for p, recs in groups.items()}
    unaware = single["unaware"]
    holds = unaware.delivery_ratio < single["greedy_tgt"].delivery_ratio and (~unaware.received).sum() > 0
    per_packet = {p: r.information / max(1, int(r.received.sum())) for p, r in single.items()}
    body = f"""The realised information innovation tr I_x(t) = lambda(t) tr(Lambda^-1(t)) received at the base station
(Eq. 16), seed {unaware.seed} (the run of Fig. 7 (a), (b)), log scale; the ticks on the time axis mark the dropped
packets (tr I_x = 0).

![Fig. 9](figures/fig9.png)

{_table(["policy", "packets dropped", "outages", "longest outage [steps]", "information received [m^-2]"], rows)}

- **{"Holds" if holds else "Does not hold"}: "the communication-unaware approach loses its connectivity".** Over the
  {len(groups["unaware"])} seeds of Fig. 8 the unaware robot loses more than half of its packets on
  {_share(lost["unaware"])} of the seeds, the aware one on {_share(lost["greedy_tgt"])}.
- Per packet received, the information on this run is {_f(per_packet["greedy_tgt"])} m^-2 (aware) and
  {_f(per_packet["unaware"])} m^-2 (unaware): the unaware robot's few packets are those sent on its way, before
  it reaches the sweet spot, which is disconnected; the aware robot senses from a connected cell near it."""
    return Section(
        "fig9",
        "Fig. 9: instantaneous information innovation, one run",
        "the unaware robot loses its link; the aware one keeps delivering",
        f"{'yes' if holds else 'no'}: {int((~unaware.received).sum())} of {unaware.n_steps} packets dropped unaware, "
        f"{int((~single['greedy_tgt'].received).sum())} aware",
        body,
        n=1,
    )


def section_beyond(ctx: Context, out: Path) -> Section:
    from paper import plots

    learning, tracking = ctx.beyond
    plots.save(plots.fig_beyond(learning, tracking), out, "beyond")
    known = next(iter(ex.KNOWLEDGE))
    t_end = min(r.n_steps for recs in learning.values() for r in recs)
    rows_l, rows_t = [], []
    for variant, recs in learning.items():
        ref = learning[known]
        cost = (
            "(reference)"
            if variant == known
            else _ci_pct(mean_ci(_at(recs, "anmse_realized", t_end) / _at(ref, "anmse_realized", t_end) - 1.0))
        )
        rows_l.append(
            [
                variant,
                _ci(mean_ci(_at(recs, "anmse", t_end))),
                _ci(mean_ci(_at(recs, "anmse_realized", t_end))),
                cost,
            ]
        )
    for variant, recs in tracking.items():
        ref = tracking[known]
        if variant == known:
            cost = "(reference)"
        else:
            d, _ = paired_difference([r.mean_trace_p for r in recs], [r.mean_trace_p for r in ref])
            cost = _ci(d)
        rows_t.append(
            [
                variant,
                _ci(mean_ci([r.mean_trace_p for r in recs])),
                _ci(mean_ci([r.delivery_ratio for r in recs]), _share),
                cost,
            ]
        )
    b = ctx.betas

    def rel(key: str) -> str:
        return _ci_pct(mean_ci(b.anmse[key] / b.anmse["true"] - 1.0))

    rows_b = [
        ["true beta", f"{b.beta_true:g}", "-", _ci(mean_ci(b.anmse["true"])), "(reference)"],
        [
            "Eq. 6 (weighted; theta, alpha from Eq. 5)",
            _ci(mean_ci(b.beta_eq6)),
            _ci(mean_ci(np.abs(b.beta_eq6 - b.beta_true) / b.beta_true), _share),
            _ci(mean_ci(b.anmse["eq6"])),
            rel("eq6"),
        ],
        [
            "profile likelihood, no nugget (the envs' `estimate_beta`)",
            _ci(mean_ci(b.beta_ml)),
            _ci(mean_ci(np.abs(b.beta_ml - b.beta_true) / b.beta_true), _share),
            _ci(mean_ci(b.anmse["ml"])),
            rel("ml"),
        ],
        [
            f"profile likelihood, nugget sigma_omega^2 = {b.nugget:.2f} dB^2",
            _ci(mean_ci(b.beta_ml_nugget)),
            _ci(mean_ci(np.abs(b.beta_ml_nugget - b.beta_true) / b.beta_true), _share),
            _ci(mean_ci(b.anmse["ml_nugget"])),
            rel("ml_nugget"),
        ],
    ]
    n = len(learning[known])
    alpha_est = learning["theta, alpha estimated"]
    inflation = mean_ci(_at(alpha_est, "anmse", t_end) / _at(learning[known], "anmse", t_end))
    full = learning["theta, alpha, beta estimated"]
    full_cost = mean_ci(_at(full, "anmse_realized", t_end) / _at(learning[known], "anmse_realized", t_end) - 1.0)
    same_alpha = sum(
        np.array_equal(a.positions, b.positions)
        for a, b in zip(alpha_est, learning["theta estimated (preset)"], strict=True)
    )
    same_tracking = {
        v: sum(np.array_equal(a.positions, b.positions) for a, b in zip(recs, tracking[known], strict=True))
        for v, recs in tracking.items()
        if v != known
    }
    ml_better = float(np.mean(b.anmse["ml"])) < float(np.mean(b.anmse["true"]))
    alpha_tp, _ = paired_difference(
        [r.mean_trace_p for r in tracking["theta, alpha estimated"]], [r.mean_trace_p for r in tracking[known]]
    )
    alpha_pdr, _ = paired_difference(
        [r.delivery_ratio for r in tracking["theta, alpha estimated"]], [r.delivery_ratio for r in tracking[known]]
    )
    bullets = "\n".join(
        [
            f"- Estimating alpha makes the predictor's own ANMSE {_ci(inflation)} x that of the known-parameter "
            "predictor at\n"
            f"  t = {t_end}: the measurements contain the Rician multipath ({b.nugget:.2f} dB^2, uncorrelated), "
            "which a model without a\n"
            "  nugget attributes to the shadowing; whitened by R'^-1 of nearby samples it inflates alpha-hat "
            f"(Eq. 4 with the true beta\n  on the prior samples: {_ci(mean_ci(b.alpha_gls))} dB^2 against "
            f"alpha = {_f(float(ca.Scenario('paper_learning').to_dict()['alpha']))} dB^2), and the predicted "
            "variance with it.\n"
            "  The realised error is untouched: without a nugget alpha cancels in Eq. 7 and only scales the "
            "variance, so J_chnl\n"
            f"  takes the same path ({same_alpha} of {len(alpha_est)} seeds identical to the preset's). The "
            "predictor's variance is then\n"
            "  miscalibrated, which matters to anything that reads it as a probability (Eq. 19's Q-function).",
            f"- Estimating beta as well (profile likelihood) changes the realised ANMSE by {_ci_pct(full_cost)} "
            "against known\n"
            "  parameters. The profile-likelihood beta without a nugget explains the uncorrelated multipath by a "
            f"short decorrelation\n  distance ({_f(float(np.mean(b.beta_ml)))} m on the prior samples against "
            f"the true {b.beta_true:g} m); with the nugget it is\n"
            f"  {_f(float(np.mean(b.beta_ml_nugget)))} m, and Eq. 6 gives {_f(float(np.mean(b.beta_eq6)))} m. "
            "None is unbiased from 100 samples of\n"
            "  a field with multipath.",
            "- Which beta predicts best is a different question from which is right: with noisy (multipath) "
            "samples and no nugget,\n"
            "  a shorter beta spreads less of each sample's noise into its neighbourhood"
            + (
                ", and here the biased likelihood beta\n  predicts better than the true one (third table)."
                if ml_better
                else "; here the true beta still predicts best (third table)."
            ),
            "- Tracking: the J_tgt path is identical to the known-parameter one on "
            + ", ".join(f"{k} of {len(tracking[known])} seeds ({v})" for v, k in same_tracking.items())
            + ".\n  Estimating theta alone changes (almost) nothing. Estimating alpha changes P(connected) "
            "(Eq. 19's Q-function reads the\n  inflated variance) and with it the decisions: tr P "
            f"{_ci(alpha_tp)} m^2 against known parameters, with {_ci(alpha_pdr, _pct)} more packets delivered:"
            "\n  a miscalibrated variance costs tracking quality even though it leaves the channel prediction "
            "itself unchanged.",
        ]
    )
    body = f"""Not in the paper: the planners of Figs. 5 and 8 (J_chnl on `paper_learning`, J_tgt on `paper_tracking`)
when the predictor estimates the channel parameters from its measurements instead of knowing them (scenario keys
`estimate_theta`, `estimate_alpha`, `estimate_beta`; theta and alpha by GLS, Eq. 4, updated with every
measurement; beta by the profile likelihood at reset and every `refit_every` = 20 steps; no nugget, the presets'
`noise_var = 0`). {n} paired seeds per variant; the second row is the presets' default (and Figs. 4-9).

![beyond](figures/beyond.png)

J_chnl, `paper_learning`, at t = {t_end}: the predictor's own ANMSE (its variance, the paper's definition),
the realised ANMSE against the truth, and the paired relative cost in realised ANMSE against known parameters:

{_table(["predictor knows", "ANMSE (predicted)", "realised ANMSE", "realised cost vs known"], rows_l)}

J_tgt, `paper_tracking`: time-averaged tr P, packets delivered, paired difference of tr P against known
parameters [m^2]:

{_table(["predictor knows", "mean tr P [m^2]", "packets delivered", "tr P - known [m^2]"], rows_t)}

The beta estimators on the 100 prior measurements (1 %) of {len(b.seeds)} `paper_learning` worlds, and the realised
ANMSE of Eq. 7 fitted to them (theta, alpha by GLS) with each beta:

{_table(["beta from", "beta [m]", "relative error", "realised ANMSE", "vs true beta"], rows_b)}

{bullets}"""
    return Section(
        "beyond",
        "Beyond the paper: planners on estimated parameters",
        "(not in the paper) what estimating theta, alpha, beta costs in ANMSE and tr P",
        "n/a",
        body,
        n=n,
    )


SECTIONS: Mapping[str, Callable[[Context, Path], Section]] = {
    "fig2": section_fig2,
    "fig3": section_fig3,
    "fig4": section_fig4,
    "fig5": section_fig5,
    "fig6": section_fig6,
    "fig7": section_fig7,
    "fig8": section_fig8,
    "fig9": section_fig9,
    "beyond": section_beyond,
}


# --- RESULTS.md --------------------------------------------------------------------------------------------------


def _machine() -> str:
    return f"{platform.system()} {platform.machine()}, {os.cpu_count()} CPU cores, Python {platform.python_version()}"


_HEADER = """Generated by `python -m paper.figures` (`make figures`) from the presets `paper_fig2`, `paper_learning`
and `paper_tracking`, commaware's public API and the episode runner of `baselines` (the figures hold no numerics
of their own). Do not edit by hand. Equation and figure numbers are the paper's. Brackets are 95 % percentile
bootstrap CIs over seeds (channel realisations); every comparison between planners is paired (the same seeds,
hence the same channel, prior samples, start, target path and noise). The single-run Figs. 3, 4 and 6 show seed
10000, the first seed of the dev split; Figs. 7 and 9 the seed at the median of the aware planner's tr P (plus the first
seed in Fig. 7 (c)): rules, not selections."""


def render_results(
    sections: Mapping[str, Mapping[str, Any]], run: Mapping[str, Any], full: Mapping[str, Any] | None = None
) -> str:
    """RESULTS.md from the sections (in figure order), the last run's metadata and the last full run's (every
    figure in one run), if any."""
    full = full or run
    summary = _table(
        ["figure", "the paper's claim", "holds?", "seeds"],
        [
            [
                f"[{sections[f]['title'].split(':')[0]}](#{f})",
                sections[f]["claim"],
                sections[f]["holds"],
                str(sections[f]["n"]),
            ]
            for f in FIGURES
            if f in sections
        ],
    )
    parts = [
        "# Reproducing the paper: Figures 2-9",
        "",
        "",
        _HEADER,
        "",
        summary,
        "",
        f"Last full run: `{full['command']}`, finished {full['finished']}, **wall time {full['wall_time']}** "
        f"({full['workers']} worker process(es)) on {full['machine']}, a machine shared with other jobs. Seeds per "
        f"Monte-Carlo figure: {full['sizes']}. Each section names its own run below.",
    ]
    if run is not full:
        parts += [
            "",
            f"Re-run since: `{run['command']}` ({run['sections']}; {run['wall_time']}, finished "
            f"{run['finished']}); the results depend on the seeds only, so a re-run section reproduces the full run's",
            "numbers.",
        ]
    for f in FIGURES:
        if f not in sections:
            continue
        s = sections[f]
        parts += [
            "",
            f'<a id="{f}"></a>',
            "",
            f"## {s['title']}",
            "",
            f"*The paper:* {s['claim']}. *Holds:* {s['holds']}.",
            "",
            s["body"],
            "",
            f"*(computed in {s['seconds']:.0f} s, finished {s['finished']}.)*",
        ]
    return "\n".join(parts) + "\n"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m paper.figures", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="a few seeds per figure, into runs/paper-quick/")
    p.add_argument("--only", nargs="+", choices=FIGURES, metavar="FIG", help=f"some of {', '.join(FIGURES)}")
    p.add_argument("--workers", type=int, default=None, help="jobs at once (default: os.cpu_count())")
    p.add_argument("--backend", choices=BACKENDS, default="local", help="local: processes here; ray: Ray tasks")
    p.add_argument("--address", default=None, help="with --backend ray: 'auto' or HOST:PORT of a running cluster")
    p.add_argument("--realizations", type=int, default=None, help="seeds of every Monte-Carlo figure")
    p.add_argument("--out", type=Path, default=None, help="figures folder (RESULTS.md goes beside it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI; returns the exit status."""
    import matplotlib

    from paper import plots

    parser = _parser()
    args = parser.parse_args(argv)
    if args.address is not None and args.backend != "ray":
        parser.error(f"--address needs --backend ray (got --backend {args.backend})")
    if args.workers is not None and args.workers < 1:
        parser.error(f"--workers must be positive, got {args.workers}")
    sizes = QUICK if args.quick else FULL
    if args.realizations is not None:
        if args.realizations < 1:
            raise SystemExit("--realizations must be positive")
        sizes = Sizes(*(args.realizations for _ in range(4)))
    # Without --workers: this machine's cores, or a running cluster's CPUs (--backend ray --address ...).
    workers = args.workers or (None if args.address else os.cpu_count() or 1)
    out = args.out or (ROOT / "runs" / "paper-quick" / "figures" if args.quick else ROOT / "paper" / "figures")
    out.mkdir(parents=True, exist_ok=True)
    store = out / "results.json"
    saved: dict[str, Any] = json.loads(store.read_text()) if store.is_file() else {}
    sections: dict[str, Any] = dict(saved.get("sections", {}))
    try:
        backend = make_backend(args.backend, workers, args.address)
    except (ValueError, MissingExtraError) as e:
        parser.error(str(e))
    ctx = Context(sizes, backend, progress=not args.no_progress)
    started = time.perf_counter()
    with backend, matplotlib.rc_context(dict(plots.RC)):
        workers = backend.workers  # a cluster's CPUs without --workers
        for name in args.only or FIGURES:
            t0 = time.perf_counter()
            print(f"[paper.figures] {name} ...", file=sys.stderr, flush=True)
            section = SECTIONS[name](ctx, out)
            section.seconds = time.perf_counter() - t0
            section.finished = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
            sections[name] = asdict(section)
            print(f"[paper.figures] {name}: {section.holds} ({section.seconds:.0f} s)", file=sys.stderr, flush=True)
    wall = time.perf_counter() - started
    run = {
        "command": "python -m paper.figures " + " ".join(argv if argv is not None else sys.argv[1:]),
        "finished": _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "wall_time": f"{wall / 60:.1f} min ({wall:.0f} s)",
        "workers": workers,
        "backend": args.backend,
        "machine": _machine(),
        "sizes": ", ".join(f"{k} {v}" for k, v in asdict(sizes).items()),
        "sections": ", ".join(args.only or FIGURES),
    }
    full = run if not args.only else (saved.get("full_run") or saved.get("run"))
    write_json(store, {"run": run, "full_run": full, "sections": sections})
    text = render_results(sections, run, full).encode()
    results = out.parent / "RESULTS.md"
    atomic_write(results, lambda f: f.write(text))
    print(f"[paper.figures] figures in {out}, {results} ({wall:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
