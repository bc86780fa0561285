"""Reproduction of the paper's Figures 2-9 and claims (run from a checkout: ``python -m paper.figures``).

- :mod:`paper.experiments`: the computations (Monte-Carlo runs over seeds through ``baselines``' episode runner
  and commaware's public API; no numerics of the paper live here).
- :mod:`paper.plots`: the figures (matplotlib's object API, colour-blind-safe maps and palette).
- :mod:`paper.figures`: the CLI; writes ``paper/figures/*.png`` (+ ``.pdf``) and ``paper/RESULTS.md``.
- :mod:`paper.anmse_grid`: Fig. 5's ANMSE on the belief grid (the env's) and on the workspace grid (the paper's
  integral), measured on a few seeds (the note in RESULTS.md's Fig. 5).
"""
