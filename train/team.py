"""Shared-parameter PPO for a team (issue 20): ``python -m train.team --out DIR [--total-timesteps N] [--resume]``.

The vector env's sub-envs are the robots: :class:`commaware.team.vector.TeamVectorEnv` steps the ``n_teams`` teams
in Rust in one call (``commaware._core.BatchTeam``), and gives step for step what SuperSuit builds from the
PettingZoo env (``pettingzoo_env_to_vec_env_v1`` makes one team's N robots N sub-envs, ``concat_vec_envs_v1``
joins ``n_teams`` teams; a test), so ``--vec supersuit`` (the Python loop over teams and robots) trains the same
weights, only slower. One policy acts for every robot (shared parameters), each from its own observation (its
belief's maps, the station's target estimate relative to it, the others' positions); every robot of a team gets
the team's shared reward. The network and PPO settings are those of single-robot PPO from scratch
(``train/configs/tracking_ppo.yaml``: MapCNN on the maps cropped to 33 x 33 cells around the robot, reward
``neg_trace_p``, i.e. minus the station's tr P once per step, normalised by VecNormalize). ``--robot-index`` adds
each robot's one-hot index to its observation (the env keyword ``robot_index=True``, recorded in the agent's
``overrides``), so the shared policy can act differently for robots on nearly identical observations.

Seeds (:mod:`baselines.seeds`): team k of the batch is reset with ``train`` seed ``seed + k`` (its generator then
draws every later episode); a resumed run takes the next block. Checkpoints: ``DIR/checkpoints/<steps>/`` every
``--checkpoint-freq`` steps, each a complete agent folder (``train.callbacks.save_agent``: ``model.zip``,
``vecnormalize.pkl``, ``agent.json``, ``progress.json``, written atomically); ``--resume`` continues from the last
one. The choice among them is made on ``validation`` seeds (``python -m baselines.team --split validation
--policies team_sb3:DIR/checkpoints/<steps>,...``), the committed agent is exported with ``python -m train.team
--export DIR/checkpoints/<steps> --name <preset>_ppo`` (into ``train/agents/team/<name>``).
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from baselines.seeds import TRAIN
from baselines.team import TEAM_AGENTS_DIR

__all__ = ["HYPERPARAMS", "TEAM_AGENTS_DIR", "VEC_ENVS", "export", "main", "make_vec_env", "train"]

#: PPO's settings: train/configs/tracking_ppo.yaml's (n_steps per sub-env, i.e. per robot).
HYPERPARAMS: dict[str, Any] = {
    "n_steps": 256,
    "batch_size": 256,
    "n_epochs": 5,
    "learning_rate": 3.0e-4,
    "gamma": 0.98,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
}
POLICY_KWARGS: dict[str, Any] = {
    "net_arch": {"pi": [64, 64], "vf": [64, 64]},
    "log_std_init": -0.5,
    "features_extractor_kwargs": {"channels": (16, 32, 32), "features_dim": 128, "egocentric": 33},
}
NORMALIZE = {"norm_obs": False, "norm_reward": True}


def _sb3_wrapper():
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class TeamVecEnv(SB3VecEnvWrapper):
        """SuperSuit's SB3 wrapper with SB3's seeding: ``seed(s)`` seeds the next ``reset`` (team k gets ``s + k``;
        SuperSuit 3.11's wrapper forwards ``seed`` to its ConcatVecEnv, which has none)."""

        def __init__(self, venv: Any):
            super().__init__(venv)
            # SB3 wants one robot's spaces (TeamVectorEnv's single_*; SuperSuit's vector envs have only those).
            self.observation_space = getattr(venv, "single_observation_space", venv.observation_space)
            self.action_space = getattr(venv, "single_action_space", venv.action_space)
            self._seed: int | None = None

        def seed(self, seed: int | None = None) -> list[None]:
            self._seed = seed
            return [None] * self.num_envs

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            if attr_name == "render_mode":  # SB3 asks every sub-env; SuperSuit's vector env has one
                return [self.render_mode] * self.num_envs
            return super().get_attr(attr_name, indices)

        def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
            if seed is not None:
                self._seed = seed
            observations, self.reset_infos = self.venv.reset(seed=self._seed, options=options)
            self._seed = None
            return observations

    return TeamVecEnv


#: The vector envs of ``make_vec_env`` (the same steps; ``native`` steps every team in one Rust call).
VEC_ENVS = ("native", "supersuit")


def make_vec_env(n_teams: int, seed: int, preset: str = "team_tracking", vec: str = "native", **overrides: Any):
    """``n_teams`` teams of ``preset`` as one SB3 vector env of ``n_teams x N`` robots, seeded ``seed + k`` for team
    k at its first reset: ``vec="native"`` (:class:`commaware.team.vector.TeamVectorEnv`) or ``"supersuit"``
    (SuperSuit's vector env of the PettingZoo env; the same steps)."""
    if isinstance(n_teams, bool) or not isinstance(n_teams, int) or n_teams < 1:
        raise ValueError(f"invalid n_teams: a positive integer, got {n_teams!r}")
    if vec not in VEC_ENVS:
        raise ValueError(f"invalid vec: {vec!r}, expected one of {VEC_ENVS}")
    overrides.setdefault("task", "target_tracking")
    if vec == "native":
        from commaware.team.vector import TeamVectorEnv

        venv = TeamVectorEnv(n_teams, scenario=preset, **overrides)
    else:
        import supersuit as ss
        from commaware.team import TeamEnv

        env = TeamEnv(scenario=preset, **overrides)
        venv = ss.concat_vec_envs_v1(ss.pettingzoo_env_to_vec_env_v1(env), n_teams, num_cpus=0, base_class="gymnasium")
    out = _sb3_wrapper()(venv)
    out.seed(seed)
    return out


def _build(preset: str, n_teams: int, seed: int, overrides: dict[str, Any], stats: Path | None, vec: str):
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecMonitor(make_vec_env(n_teams, seed, preset, vec, **overrides))
    if stats is not None and stats.is_file():
        venv = VecNormalize.load(str(stats), venv)
        venv.training = True
        return venv
    return VecNormalize(venv, gamma=HYPERPARAMS["gamma"], **NORMALIZE)


def _last_checkpoint(out: Path) -> Path | None:
    done = [p for p in (out / "checkpoints").glob("*") if (p / "progress.json").is_file()]
    return max(done, key=lambda p: int(p.name)) if done else None


def train(
    out: Path,
    total_timesteps: int,
    preset: str = "team_tracking",
    n_teams: int = 4,
    seed: int = 0,
    checkpoint_freq: int = 40_960,
    resume: bool = False,
    overrides: dict[str, Any] | None = None,
    log=print,
    command: str | None = None,
    vec: str = "native",
) -> dict[str, Any]:
    """Trains (or resumes) shared-parameter PPO on ``preset`` into ``out`` (module docs); returns the summary."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from baselines.results import write_text
    from train.callbacks import save_agent
    from train.policies import MapPolicy

    overrides = {"reward_mode": "neg_trace_p", **(overrides or {})}
    torch.set_num_threads(1)
    n_robots = int(_team_size(preset, overrides))
    n_envs = n_teams * n_robots
    rollout = HYPERPARAMS["n_steps"] * n_envs
    total = -(-int(total_timesteps) // rollout) * rollout
    every = max(1, -(-int(checkpoint_freq) // rollout)) * rollout
    last = _last_checkpoint(out) if resume else None
    if resume and last is None:
        raise FileNotFoundError(f"--resume: no checkpoint in {out / 'checkpoints'}")
    progress = json.loads((last / "progress.json").read_text()) if last is not None else {}
    resumes = int(progress.get("resumes", -1)) + 1 if resume else 0
    seed_block = (seed + n_teams * resumes) % (TRAIN.stop - n_teams)
    out.mkdir(parents=True, exist_ok=True)
    stats = last / "vecnormalize.pkl" if last else None
    venv = _build(preset, n_teams, TRAIN.start + seed_block, overrides, stats, vec)
    if last is not None:
        model = PPO.load(str(last / "model.zip"), env=venv, device="cpu")
        log(f"resumed from {last} at {model.num_timesteps} steps (seed block {resumes})")
    else:
        model = PPO(MapPolicy, venv, seed=seed, device="cpu", policy_kwargs=POLICY_KWARGS, **HYPERPARAMS)
    venv.seed(TRAIN.start + seed_block)  # PPO's own seeding (seed=) would otherwise choose the worlds
    meta = {
        "preset": preset,
        "overrides": overrides,
        "n_teams": n_teams,
        "n_robots": n_robots,
        "total_timesteps": total,
        "resumes": resumes,
        "seed": seed_block,
        "train_command": command if command is not None else " ".join(sys.argv),
    }

    class Checkpoints(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % every == 0:
                save(self.num_timesteps)
            return True

    def save(steps: int) -> None:
        folder = out / "checkpoints" / str(steps)
        folder.mkdir(parents=True, exist_ok=True)
        save_agent(folder, model, venv, None, {**meta, "wall_s": time.perf_counter() - t0})
        log(f"checkpoint {folder} ({steps} steps, {time.perf_counter() - t0:.0f} s)")

    remaining = total - int(model.num_timesteps)
    log(f"training {preset} ({n_teams} teams x {n_robots} robots) to {total} steps ({remaining} to go) -> {out}")
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(remaining, callback=Checkpoints(), reset_num_timesteps=not resume, progress_bar=False)
    if not (out / "checkpoints" / str(model.num_timesteps) / "progress.json").is_file():
        save(int(model.num_timesteps))
    wall = time.perf_counter() - t0
    summary = {**meta, "num_timesteps": int(model.num_timesteps), "wall_s": wall}
    write_text(out / "summary.json", json.dumps(summary, indent=2))
    venv.close()
    log(f"done: {model.num_timesteps} steps in {wall:.0f} s")
    return summary


def _team_size(preset: str, overrides: dict[str, Any]) -> int:
    from commaware import _core

    kw = {k: v for k, v in overrides.items() if k not in ("task", "robot_index")}
    return _core.Team(preset, **kw).n_robots


def export(checkpoint: Path, name: str, out_dir: Path = TEAM_AGENTS_DIR, command: str | None = None) -> Path:
    """Copies the checkpoint folder (model, statistics, records) to ``out_dir/name`` with ``agent.json`` completed
    (preset, overrides, steps, commands); the agent is loaded and acts once first (a folder that cannot be loaded is
    never written). Files of an existing folder other than the agent's (e.g. ``test.json``) are kept when the model
    is the same, and dropped otherwise."""
    from baselines.results import replace_folder, write_json
    from baselines.team import TeamSB3Policy

    checkpoint = Path(checkpoint)
    progress = json.loads((checkpoint / "progress.json").read_text())
    TeamSB3Policy(checkpoint)  # loads (raises if it cannot)
    dest = out_dir / name
    same = (dest / "model.zip").is_file() and (dest / "model.zip").read_bytes() == (
        checkpoint / "model.zip"
    ).read_bytes()

    def fill(tmp: Path) -> None:
        if same:
            for f in dest.iterdir():
                shutil.copy2(f, tmp / f.name)
        for f in ("model.zip", "vecnormalize.pkl", "progress.json"):
            shutil.copy2(checkpoint / f, tmp / f)
        record = {
            "algo": "ppo",
            "policy_module": "train.policies",
            "preset": progress["preset"],
            "overrides": progress["overrides"],
            "n_robots": progress["n_robots"],
            "normalize": NORMALIZE,
            "num_timesteps": progress["num_timesteps"],
            "train_command": progress["train_command"],
            "export_command": command,
            "checkpoint": str(checkpoint),
        }
        write_json(tmp / "agent.json", record)

    replace_folder(dest, fill)
    return dest


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m train.team", description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default="runs/train/team_tracking_ppo")
    ap.add_argument("--preset", default="team_tracking")
    ap.add_argument("--total-timesteps", type=int, default=491_520, help="robot steps (every robot's step counts)")
    ap.add_argument("--n-teams", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--checkpoint-freq", type=int, default=40_960)
    ap.add_argument("--resume", action="store_true")
    ap.add_argument("--robot-index", action="store_true", help="add the robot's one-hot index to its observation")
    ap.add_argument("--vec", default="native", choices=VEC_ENVS, help="the vector env (the same steps, module docs)")
    ap.add_argument("--export", default=None, metavar="CHECKPOINT", help="export this checkpoint folder and exit")
    ap.add_argument("--name", default=None, help="the exported agent's folder name (with --export)")
    args = ap.parse_args(argv)
    command = "python -m train.team " + shlex.join(sys.argv[1:] if argv is None else argv)
    if args.export is not None:
        if not args.name:
            ap.error("--export needs --name")
        print(export(Path(args.export), args.name, command=command))
        return 0
    log = lambda s: print(s, flush=True)  # noqa: E731
    train(
        Path(args.out),
        args.total_timesteps,
        args.preset,
        args.n_teams,
        args.seed,
        args.checkpoint_freq,
        args.resume,
        {"robot_index": True} if args.robot_index else None,
        log=log,
        command=command,
        vec=args.vec,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
