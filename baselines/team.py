"""Paired evaluation of team policies on a team preset (the PettingZoo envs of :mod:`commaware.team`).

The team's episodes become :class:`baselines.runner.EpisodeRecord` s (the station's traces; ``robots`` every
robot's path), so the statistics, tables, figures and result files are those of :mod:`baselines.evaluate`: the
mean with its bootstrap CI, rliable's IQM and P(better), the paired differences against a reference policy, the
per-step bands and one picture with every robot's path (``trajectories_<env>_<preset>.png``), and ``--record``'s
result file. Seeds are the splits of :mod:`baselines.seeds` (``--split dev`` for every decision, ``test`` once
per policy for a final row); every policy meets the same world on the same seed (``env.reset(seed=s)``).

Policies:

- ``<team>:<objective>``: the Rust team planner (``TeamEnv.planner_actions``): ``team`` ``independent`` (each
  robot blind to the others) or ``sequential`` (robots choose in turn), ``objective`` a ``planner_action``
  objective or ``trace_p`` (the team's A-optimal objective); options follow: ``<team>:<objective>:horizon=H,
  beam_width=B`` (the receding-horizon planners: ``independent`` with any objective, ``sequential:trace_p``
  the receding-horizon team planner; default H = 1, the greedy planners), ``gamma=G`` (``tot``);
- ``random``: uniform actions (seeded from the episode seed);
- ``team_sb3:PATH``: a shared-parameter SB3 agent (an agent folder of ``train.team``, or its ``model.zip``): one
  policy, every robot from its own observation;
- ``agent``: the committed team agent of the preset, ``train/agents/team/<preset>``.

Per episode (station's belief): mean tr P over steps 1..T [m^2] (``mean_trace_p``), final ANMSE, the fraction of
the robots' packets received (``delivery_ratio``), the information delivered summed over the robots [m^-2] and
the shared return.

    python -m baselines.team --preset team_tracking --policies independent:tgt,sequential:trace_p \\
        --reference independent:tgt --episodes 100 --split dev --out runs/team/team_tracking

``--n-robots`` overrides the preset's team size (e.g. 1 for the single-robot reference of ``team_learning``);
``--reach DIR`` (a results folder of the same seeds, e.g. ``--n-robots 1``) reports the steps each policy's
station needs to reach the final ANMSE of that folder's first policy.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.evaluate import Evaluation, _versions, summarize, write_record, write_results
from baselines.policies import parse_options, split_policy_list
from baselines.runner import EpisodeRecord, _world
from baselines.seeds import get_split
from baselines.stats import BOOTSTRAP_SEED, N_RESAMPLES

__all__ = [
    "TEAM_AGENTS_DIR",
    "TeamSB3Policy",
    "env_id_of",
    "evaluate",
    "main",
    "make_team_policy",
    "run_episode",
    "steps_to_reach",
]

#: The committed team agents: ``train/agents/team/<preset>`` (``agent`` loads the preset's).
TEAM_AGENTS_DIR = Path(__file__).resolve().parents[1] / "train" / "agents" / "team"
TEAMS = ("independent", "sequential")


def env_id_of(task: str) -> str:
    """The record's env id of a team task: ``commaware.team.learning`` or ``commaware.team.tracking``."""
    return "commaware.team.learning" if task == "channel_learning" else "commaware.team.tracking"


#: The options of a ``<team>:<objective>`` planner (``planner_actions``' keywords).
PLANNER_OPTIONS = ("horizon", "beam_width", "gamma")


class _Planner:
    def __init__(self, team: str, objective: str, options: Mapping[str, Any]):
        self.team, self.objective, self.options = team, objective, dict(options)

    def reset(self, seed: int) -> None:
        pass

    def actions(self, env: Any, obs: Mapping[str, Any]) -> dict[str, Any]:
        return env.planner_actions(self.team, self.objective, **self.options)


def _planner_options(spec: str, text: str) -> dict[str, Any]:
    """The ``key=value`` options of a planner spec (``horizon=8,beam_width=16``); ``ValueError`` naming a bad one."""
    options = parse_options(spec, text)
    for key, v in options.items():
        if key not in PLANNER_OPTIONS:
            raise ValueError(f"invalid option {key!r} of policy {spec!r}: key=value with key in {PLANNER_OPTIONS}")
        if key == "gamma":
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValueError(f"invalid gamma of policy {spec!r}: a number, got {v!r}")
            options[key] = float(v)
        elif isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"invalid {key} of policy {spec!r}: a positive integer, got {v!r}")
    return options


class _Random:
    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def actions(self, env: Any, obs: Mapping[str, Any]) -> dict[str, Any]:
        space = env.action_space(env.possible_agents[0])
        n = len(env.possible_agents)
        if hasattr(space, "n"):
            a: Any = self.rng.integers(0, space.n, size=n)
            return {x: int(a[i]) for i, x in enumerate(env.possible_agents)}
        a = self.rng.uniform(-1, 1, size=(n, 2)).astype(np.float32)
        return {x: a[i] for i, x in enumerate(env.possible_agents)}


class TeamSB3Policy:
    """A shared-parameter SB3 agent (``model.zip``, with ``vecnormalize.pkl`` beside it if present): every robot's
    action from its own observation, in one deterministic forward pass over the robots. An agent trained with
    ``robot_index=True`` (its observation space has ``index``) gets each robot's one-hot index added to the
    observation of an env without it, so it runs paired with the planners in the same env."""

    def __init__(self, path: str | Path):
        import pickle

        from commaware.team import INDEX_KEY, index_entries
        from stable_baselines3 import PPO

        path = Path(path)
        model = _model_file(path)
        if not model.is_file():
            raise ValueError(f"invalid team_sb3 path: {str(path)!r} holds no model.zip")
        self.path = model
        self.model = PPO.load(str(model), device="cpu")
        self._index_key, self._index_entries = INDEX_KEY, index_entries
        self.indexed = INDEX_KEY in getattr(self.model.observation_space, "spaces", {})  # trained with robot_index
        self.vecnormalize = None
        stats = model.with_name("vecnormalize.pkl")
        if stats.is_file():
            with open(stats, "rb") as f:
                self.vecnormalize = pickle.load(f)
            self.vecnormalize.training = False

    def reset(self, seed: int) -> None:
        pass

    def actions(self, env: Any, obs: Mapping[str, Any]) -> dict[str, Any]:
        agents = env.possible_agents
        batch = {k: np.stack([obs[a][k] for a in agents]) for k in obs[agents[0]]}
        if self.indexed and self._index_key not in batch:
            batch[self._index_key] = self._index_entries(len(agents))
        if self.vecnormalize is not None and self.vecnormalize.norm_obs:
            batch = self.vecnormalize.normalize_obs(batch)
        a, _ = self.model.predict(batch, deterministic=True)
        return {x: (int(a[i]) if np.ndim(a) == 1 else a[i]) for i, x in enumerate(agents)}


def _model_file(path: Path) -> Path:
    """The ``model.zip`` of an agent folder, or ``path`` itself."""
    return path / "model.zip" if path.is_dir() else path


def _agent_model(spec: str, preset: str) -> Path | None:
    """The model file a team agent spec (``agent``, ``team_sb3:PATH``) loads for ``preset``; None for other specs."""
    if spec == "agent":
        return _model_file(TEAM_AGENTS_DIR / preset)
    if spec.startswith("team_sb3:"):
        return _model_file(Path(spec.split(":", 1)[1]))
    return None


def make_team_policy(spec: str, preset: str) -> Any:
    """The policy of ``spec`` (module docs) for ``preset``; ``ValueError`` naming a bad spec."""
    if spec == "random":
        return _Random()
    model = _agent_model(spec, preset)
    if model is not None:
        return TeamSB3Policy(model)
    team, _, rest = spec.partition(":")
    objective, _, options = rest.partition(":")
    if team not in TEAMS or not objective:
        raise ValueError(
            f"invalid policy {spec!r}: <team>:<objective>[:options] with team in {TEAMS}, random, team_sb3:PATH or "
            "agent"
        )
    return _Planner(team, objective, _planner_options(spec, options))


def run_episode(
    env: Any, policy: Any, seed: int, label: str, scenario: str, *, keep_world: bool = False
) -> EpisodeRecord:
    """One episode of ``policy`` in the team env ``env`` from ``env.reset(seed=seed)``: an :class:`EpisodeRecord`
    of the station (``received``: the fraction of the robots' packets received at each step; ``positions``
    robot 0's path, ``robots`` every robot's)."""
    obs, _ = env.reset(seed=int(seed))
    policy.reset(int(seed))
    team = env.team
    n = team.n_robots
    has_target = env.task != "channel_learning"
    world = _world(env.render_state()) if keep_world else None
    targets = [team.target()] if has_target else []
    steps: dict[str, list[float]] = {k: [] for k in EpisodeRecord.TRACES}
    while env.agents:
        obs, rewards, _, _, infos = env.step(policy.actions(env, obs))
        station = infos[env.possible_agents[0]]["team"]
        steps["trace_p"].append(station["trace_p"])
        steps["anmse"].append(station["anmse"])
        steps["anmse_realized"].append(station["anmse_realized"])
        steps["received"].append(station["n_received"] / n)
        steps["expected_innovation"].append(sum(infos[a]["expected_innovation"] for a in env.possible_agents))
        steps["realized_innovation"].append(sum(infos[a]["realized_innovation"] for a in env.possible_agents))
        steps["reward"].append(float(rewards[env.possible_agents[0]]))
        if has_target:
            targets.append(team.target())
    traces = {k: np.asarray(v, dtype=np.float64) for k, v in steps.items()}
    robots = np.stack([team.trajectory(i) for i in range(n)])
    return EpisodeRecord.from_traces(
        traces,
        positions=robots[0],
        targets=targets,
        env_id=env_id_of(env.task),
        scenario=scenario,
        policy=label,
        seed=int(seed),
        world=world,
        robots=robots,
    )


def evaluate(
    preset: str,
    policies: Sequence[str],
    seeds: Sequence[int],
    overrides: Mapping[str, Any] | None = None,
    *,
    reference: str | None = None,
    split: str | None = None,
    n_resamples: int = N_RESAMPLES,
    bootstrap_seed: int = BOOTSTRAP_SEED,
    out: str | Path | None = None,
    plots: bool = True,
) -> Evaluation:
    """Every policy on every seed of ``preset`` (the same team scenario), summarised by
    :func:`baselines.evaluate.summarize` (paired against ``reference``); ``out``: the results folder of
    :func:`baselines.evaluate.write_results` (the trajectories figure on the first seed: every robot's path)."""
    from commaware import _core
    from commaware.team import TeamEnv

    overrides = dict(overrides or {})
    if reference is not None and reference not in policies:
        raise ValueError(f"invalid reference: {reference!r} is not one of the policies {list(policies)}")
    task = str(_core.Team(preset, **overrides).to_dict()["task"])
    env = TeamEnv(task=task, scenario=preset, **overrides)
    seeds = [int(s) for s in seeds]
    started = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    records: list[EpisodeRecord] = []
    wall: dict[str, float] = {}
    made = {spec: make_team_policy(spec, preset) for spec in policies}  # every spec checked before the first run
    for spec, policy in made.items():
        t0 = time.perf_counter()
        records += [run_episode(env, policy, s, spec, preset, keep_world=s == seeds[0]) for s in seeds]
        wall[spec] = time.perf_counter() - t0
    summary = summarize(records, reference, n_resamples, bootstrap_seed)
    config = {
        "envs": [env_id_of(task)],
        "preset": preset,
        "overrides": overrides,
        "n_robots": env.team.n_robots,
        "policies": list(policies),
        "episodes": len(seeds),
        "split": split,
        "seed0": seeds[0] if seeds else None,
        "reference": reference,
        "n_resamples": n_resamples,
        "bootstrap_seed": bootstrap_seed,
        "workers": 1,
        "wall_s": wall,
        "started": started,
        "finished": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
        "versions": _versions(),
    }
    result = Evaluation(records, summary, config)
    if out is not None:
        result.out = Path(out)
        write_results(out, records, summary, config, plots=plots, trajectory_seed=seeds[0] if seeds else None)
    return result


def steps_to_reach(episodes: Sequence[EpisodeRecord], targets: Mapping[int, float]) -> np.ndarray:
    """Per episode, the first step t (1-based) at which the station's ANMSE is at most ``targets[seed]`` (e.g. the
    final ANMSE of one robot on the same seed); ``inf`` where it never gets there."""
    out = []
    for e in episodes:
        if e.seed not in targets:
            raise ValueError(f"invalid targets: no value for seed {e.seed}: not paired")
        below = np.flatnonzero(np.asarray(e.anmse) <= targets[e.seed])
        out.append(below[0] + 1.0 if below.size else np.inf)
    return np.asarray(out)


def _final_anmse(folder: Path) -> tuple[str, dict[int, float]]:
    """The first policy of a results folder and its final ANMSE by seed (``episodes.csv``)."""
    with open(folder / "episodes.csv") as f:
        rows = list(csv.DictReader(f))
    first = rows[0]["policy"]
    return first, {int(r["seed"]): float(r["final_anmse"]) for r in rows if r["policy"] == first}


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m baselines.team", description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", required=True)
    ap.add_argument("--policies", required=True, help="comma-separated policy specs (module docs)")
    ap.add_argument("--reference", default=None)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--split", default="dev", choices=["dev", "test", "validation"])
    ap.add_argument("--n-robots", type=int, default=None)
    ap.add_argument("--reach", default=None, type=Path, help="a results folder of the same seeds (module docs)")
    ap.add_argument("--out", default=None, type=Path, help="results folder (default runs/team-<timestamp>)")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--resamples", type=int, default=N_RESAMPLES)
    ap.add_argument("--record", default=None, type=Path, help="the result file of a final row (--split test)")
    ap.add_argument("--overwrite", action="store_true", help="let --record replace an existing file")
    args = ap.parse_args(argv)
    if args.record is not None and args.record.exists() and not args.overwrite:
        print(f"{ap.prog}: error: --record: {args.record} exists (the test split is read once)", file=sys.stderr)
        return 2
    overrides = {} if args.n_robots is None else {"n_robots": args.n_robots, "robot_starts": None}
    out = args.out or Path("runs") / f"team-{_dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    t0 = time.monotonic()
    try:
        result = evaluate(
            args.preset,
            split_policy_list(args.policies),
            get_split(args.split).seeds(args.episodes),
            overrides,
            reference=args.reference,
            split=args.split,
            n_resamples=args.resamples,
            out=out,
            plots=not args.no_plots,
        )
    except ValueError as e:
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2
    print(result.table())
    if args.reach:
        ref_policy, targets = _final_anmse(args.reach)
        steps = result.records[0].n_steps
        for p in result.config["policies"]:
            t = steps_to_reach([r for r in result.records if r.policy == p], targets)
            frac = t / steps
            print(
                f"{p:28s} steps to reach {ref_policy} ({args.reach})'s final ANMSE: median {np.median(t):.0f} of "
                f"{steps} ({np.median(frac):.2f}), within half the steps on {100 * np.mean(frac <= 0.5):.0f} % of seeds"
            )
    print(f"results in {out}")
    if args.record is not None:
        argv = list(sys.argv[1:] if argv is None else argv)
        models = {p: _agent_model(p, args.preset) for p in result.config["policies"]}
        agents = {p: str(m) for p, m in models.items() if m is not None}
        write_record(args.record, result, argv, time.monotonic() - t0, module="baselines.team", agents=agents)
        print(f"result file {args.record}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
