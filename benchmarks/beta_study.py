"""Bias and spread of the beta estimators on the paper's learning scenario.

The issue: "Eq. 6 is strongly biased on a single field: on the paper's learning scenario with
beta = 10 m it tends to return a few metres." This study measures it. Per field, 1 % (100) and
5 % (500) distinct random cells of the 100 x 100 grid are sampled and beta is estimated by

* Eq. 6, plain and pair-count weighted, with theta and alpha from Eq. 5 (OLS), the paper's
  recipe when beta is unknown;
* Eq. 6, weighted, with the true theta and the true shadowing alpha (an oracle: separates the
  binning/plug-in error from the bias of alpha^);
* the profile likelihood without nugget (``estimate_beta_ml(noise_var=0)``);
* the profile likelihood with the multipath variance sigma_omega^2 as a known nugget
  (``estimate_beta_ml(noise_var=sigma_omega^2)``; sigma_omega^2 depends on K only).

Scenario (fixed for the project): workspace [0, 50]^2 m at 0.5 m, q_b = (30, 30),
theta = (-12.89, 3.0), alpha = 4 dB^2, beta = 10 m, Rician K = 5 multipath.

Fields come from ``commaware.simulate_channel`` (the whole 100 x 100 map) unless
``--exact-sampler`` is given: then the field is drawn exactly at the sampled cells only (numpy
Cholesky of the exponential covariance of those cells, which has the same joint law as the
map restricted to them) plus i.i.d. Rician multipath in dB with its mean removed,
omega = 10 log10 |h|^2 - E[10 log10 |h|^2], h ~ CN(sqrt(K/(K+1)), 1/(K+1)).

Usage::

    python -m benchmarks.beta_study --fields 200                  # -> beta_study.md
    python -m benchmarks.beta_study --fields 200 --exact-sampler  # -> beta_study_exact.md
    python -m benchmarks.beta_study --fields 200 --no-multipath   # -> beta_study_no_multipath.md
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import commaware as ca
import numpy as np
from tqdm import tqdm

from baselines.results import write_text

HERE = Path(__file__).resolve().parent
EXTENT_M, RES_M = 50.0, 0.5
N_SIDE = int(EXTENT_M / RES_M)
BS = np.array([30.0, 30.0])
THETA = np.array([-12.89, 3.0])
ALPHA, BETA, RICIAN_K = 4.0, 10.0, 5.0
FRACTIONS = (0.01, 0.05)
ESTIMATORS = (
    "Eq. 6 plain (OLS theta, alpha)",
    "Eq. 6 weighted (OLS theta, alpha)",
    "Eq. 6 weighted (true theta, alpha)",
    "profile likelihood, noise_var = 0",
    "profile likelihood, noise_var = sigma_omega^2",
)


def multipath_moments(k: float, n: int = 4_000_000, seed: int = 12345) -> tuple[float, float]:
    """Mean and variance of 10 log10 |h|^2, h ~ CN(sqrt(K/(K+1)), 1/(K+1)), by Monte Carlo."""
    rng = np.random.default_rng(seed)
    h = np.sqrt(k / (k + 1)) + np.sqrt(0.5 / (k + 1)) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    w = 10.0 * np.log10(np.abs(h) ** 2)
    return float(w.mean()), float(w.var())


def cell_centres(cells: np.ndarray) -> np.ndarray:
    """Centres [m] of flat cell indices (x fastest)."""
    return np.column_stack([(cells % N_SIDE + 0.5) * RES_M, (cells // N_SIDE + 0.5) * RES_M])


def exact_field(rng: np.random.Generator, X: np.ndarray, mp_mean: float | None) -> np.ndarray:
    """SNR [dB] at X: path loss + exact shadowing + Rician multipath (mean removed; none if
    ``mp_mean`` is None)."""
    d = np.linalg.norm(X[:, None, :] - X[None, :, :], axis=2)
    xi = np.linalg.cholesky(ALPHA * np.exp(-d / BETA)) @ rng.standard_normal(len(X))
    k = RICIAN_K
    h = np.sqrt(k / (k + 1)) + np.sqrt(0.5 / (k + 1)) * (rng.standard_normal(len(X)) + 1j * rng.standard_normal(len(X)))
    omega = 0.0 if mp_mean is None else 10.0 * np.log10(np.abs(h) ** 2) - mp_mean
    pl = THETA[0] - 10.0 * THETA[1] * np.log10(np.linalg.norm(X - BS, axis=1))
    return pl + xi + omega


def estimates(X: np.ndarray, y: np.ndarray, mp_var: float) -> list[float]:
    """beta^ [m] of every estimator (NaN where Eq. 6 finds no admissible bin)."""
    theta, alpha = ca.estimate_path_loss(X, y, BS)
    out = []
    for a, t, w in ((alpha, theta, False), (alpha, theta, True), (ALPHA, THETA, True)):
        try:
            out.append(ca.estimate_beta(X, y, BS, a, t, weighted=w))
        except ca.InvalidStateError:
            out.append(float("nan"))
    out.append(ca.estimate_beta_ml(X, y, BS))
    out.append(ca.estimate_beta_ml(X, y, BS, noise_var=mp_var) if mp_var > 0 else out[-1])
    return out


def one_field(f: int, seed: int, exact: bool, mp_mean: float | None, mp_var: float) -> dict[float, list[float]]:
    rng = np.random.default_rng([seed, f])
    n = N_SIDE * N_SIDE
    sets = {p: rng.choice(n, size=round(p * n), replace=False) for p in FRACTIONS}
    if exact:
        union = np.unique(np.concatenate(list(sets.values())))
        values = dict(zip(union.tolist(), exact_field(rng, cell_centres(union), mp_mean).tolist(), strict=True))
        snr = lambda cells: np.array([values[c] for c in cells.tolist()])  # noqa: E731
    else:
        ws = ca.Workspace(x=(0.0, EXTENT_M), y=(0.0, EXTENT_M), resolution=RES_M)
        fading = {"fading": "none"} if mp_mean is None else {"fading": "rician", "rician_k": RICIAN_K}
        params = ca.ChannelParams(k_db=THETA[0], n_pl=THETA[1], alpha=ALPHA, beta=BETA, **fading)
        flat = np.asarray(ca.simulate_channel(ws, base_station=tuple(BS), params=params, seed=seed + f).snr_db).ravel()
        snr = lambda cells: flat[cells]  # noqa: E731
    return {p: estimates(cell_centres(c), snr(c), mp_var) for p, c in sets.items()}


def table(results: dict[float, np.ndarray]) -> str:
    lines = [
        "| sample | estimator | mean [m] | std [m] | median [m] | RMSE [m] | failed |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for p, arr in results.items():
        for j, name in enumerate(ESTIMATORS):
            v = arr[:, j]
            ok = v[np.isfinite(v)]
            if ok.size == 0:
                lines.append(f"| {p:.0%} (k = {round(p * N_SIDE**2)}) | {name} | - | - | - | - | {v.size} |")
                continue
            lines.append(
                f"| {p:.0%} (k = {round(p * N_SIDE**2)}) | {name} | {ok.mean():.2f} | {ok.std(ddof=1):.2f} | "
                f"{np.median(ok):.2f} | {np.sqrt(np.mean((ok - BETA) ** 2)):.2f} | {v.size - ok.size} |"
            )
    return "\n".join(lines)


def figure(results: dict[float, np.ndarray], path: Path) -> None:
    from baselines.results import write_figure
    from baselines.style import OKABE_ITO, figure

    fig = figure(6.5 * len(results), 4.8)
    axes = fig.subplots(1, len(results), sharey=True)
    labels = ["Eq. 6\nplain", "Eq. 6\nweighted", "Eq. 6 w.\n(true th, a)", "ML\nno nugget", "ML\nnugget"]
    for ax, (p, arr) in zip(np.atleast_1d(axes), results.items(), strict=True):
        cols = [arr[np.isfinite(arr[:, j]), j] for j in range(arr.shape[1])]
        ax.boxplot(cols, tick_labels=labels, showmeans=True)
        ax.axhline(BETA, color=OKABE_ITO["vermillion"], ls="--", lw=1, label="true beta = 10 m")
        ax.set_yscale("log")
        ax.set_title(f"{p:.0%} of the grid (k = {round(p * N_SIDE**2)}), {arr.shape[0]} fields")
        ax.grid(axis="y", alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("beta estimate [m]")
    np.atleast_1d(axes)[0].legend(loc="upper left")
    write_figure(path, fig, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--fields", type=int, default=200, help="number of independent fields")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--exact-sampler", action="store_true", help="draw the field only at the sampled cells")
    parser.add_argument("--jobs", type=int, default=1, help="fields in parallel (threads; the GIL is released)")
    parser.add_argument(
        "--no-multipath", action="store_true", help="control run without multipath (the Gaussian model is exact)"
    )
    parser.add_argument("--out", default=None, help="default benchmarks/beta_study[_exact][_no_multipath].md")
    parser.add_argument("--figure", default=None, help="figure (default benchmarks/figures/beta_study[...].png)")
    args = parser.parse_args()
    tag = ("_exact" if args.exact_sampler else "") + ("_no_multipath" if args.no_multipath else "")
    args.out = args.out or str(HERE / f"beta_study{tag}.md")
    args.figure = args.figure or str(HERE / "figures" / f"beta_study{tag}.png")
    if not args.exact_sampler and not hasattr(ca, "simulate_channel"):
        parser.error("commaware.simulate_channel is not available in this build: pass --exact-sampler")
    mp_mean, mp_var = multipath_moments(RICIAN_K)
    if args.no_multipath:
        mp_mean, mp_var = None, 0.0
    t0 = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        jobs = pool.map(lambda f: one_field(f, args.seed, args.exact_sampler, mp_mean, mp_var), range(args.fields))
        rows = list(tqdm(jobs, total=args.fields, desc="fields"))
    results = {p: np.array([r[p] for r in rows]) for p in FRACTIONS}
    sampler = (
        "exact sampler at the sampled cells (`--exact-sampler`)"
        if args.exact_sampler
        else "`commaware.simulate_channel` (full 100 x 100 map)"
    )
    md = "\n".join(
        [
            "## beta estimators on the paper's learning scenario\n",
            f"`python -m benchmarks.beta_study --fields {args.fields} --seed {args.seed}"
            f"{' --exact-sampler' if args.exact_sampler else ''}{' --no-multipath' if args.no_multipath else ''}`; "
            f"fields from {sampler}; {time.perf_counter() - t0:.0f} s.\n",
            "Workspace [0, 50]^2 m at 0.5 m, q_b = (30, 30), theta = (-12.89, 3.0), alpha = 4 dB^2, "
            + (
                "**beta = 10 m**, no multipath (control run: the nugget row equals the no-nugget row). "
                if mp_mean is None
                else f"**beta = 10 m**, Rician K = 5 multipath: E[10 log10 |h|^2] = {mp_mean:.4f} dB (removed), "
                f"sigma_omega^2 = {mp_var:.3f} dB^2 (Monte Carlo, 4e6 draws). "
            )
            + "Eq. 6 uses the default binning "
            "(pairs up to half the largest distance, 20 bins); 'failed' counts fields where no bin has "
            "0 < rho~ < alpha.\n",
            table(results),
            "",
            f"![beta study]({os.path.relpath(args.figure, Path(args.out).parent)})",
            "",
        ]
    )
    write_text(args.out, md)
    figure(results, Path(args.figure))
    print(md)
    print(f"wrote {args.out} and {args.figure}")


if __name__ == "__main__":
    main()
