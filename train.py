#!/usr/bin/env python3
"""Train PPO (Stable-Baselines3) on a registered Aerobat task.

Every run goes to a new folder (see :mod:`agents.ppo` for its contents); Ctrl-C saves the
current model; ``--resume RUN`` continues a run in its folder.

Examples::

    python train.py --env Aerobat/PitchHold-v0
    python train.py --env Aerobat/GustRejection-v0 --timesteps 300000 --seed 2
    python train.py --resume runs/Aerobat_PitchHold-v0/20261213-170000-seed0 --timesteps 200000
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path
from typing import Any

import yaml


def parse_args(argv=None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description="Train PPO on an Aerobat task.")
    ap.add_argument("--env", default=None, help="registered env id, e.g. Aerobat/PitchHold-v0")
    ap.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help="environment steps to train (default: n_timesteps of the YAML)",
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--n-envs", type=int, default=None, help="robots per batch (default: YAML)")
    ap.add_argument(
        "--hyperparams",
        type=Path,
        default=None,
        help="zoo-style YAML keyed by env id (default agents/hyperparams/ppo.yml)",
    )
    ap.add_argument("--runs-dir", type=Path, default=Path("runs"), help="parent of run folders")
    ap.add_argument("--name", default=None, help="run folder name (default: time and seed)")
    ap.add_argument("--resume", type=Path, default=None, help="continue this run folder")
    ap.add_argument("--eval-freq", type=int, default=None, help="env steps between evaluations")
    ap.add_argument("--checkpoint-freq", type=int, default=100_000, help="env steps, 0 = none")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--device", default="cpu", help="torch device (default cpu)")
    args = ap.parse_args(argv)
    if args.resume is None and args.env is None:
        ap.error("give --env ENV_ID (or --resume RUN)")
    for name in ("timesteps", "n_envs", "eval_freq"):
        v = getattr(args, name)
        if v is not None and v < 1:
            ap.error(f"--{name.replace('_', '-')} must be >= 1, got {v}")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    import gymnasium as gym

    import aerobat_gym  # noqa: F401  (registers the tasks)
    from agents.ppo import ConfigError, load_hyperparams, read_run_config

    try:
        if args.resume is not None:
            cfg = read_run_config(args.resume)
            if args.env is not None and args.env != cfg["env_id"]:
                raise ConfigError(f"--env {args.env} differs from the run's {cfg['env_id']}")
            env_id = cfg["env_id"]
            hp = cfg["hyperparams"]
        else:
            env_id = args.env
            if env_id not in gym.registry:
                known = sorted(k for k in gym.registry if k.startswith("Aerobat/"))
                raise ConfigError(f"unknown env id {env_id!r}; registered Aerobat tasks: {known}")
            hp = load_hyperparams(env_id, args.hyperparams)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return train(args, env_id, hp)


def train(args: argparse.Namespace, env_id: str, hp: dict[str, Any]) -> int:
    import numpy as np
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.callbacks import BestStatsSaver, RewardTermsCallback
    from agents.ppo import environment_info, new_run_dir, ppo_kwargs, write_json
    from agents.vec_env import AerobatSB3VecEnv

    if args.n_envs is not None:
        hp["n_envs"] = args.n_envs
    if args.eval_freq is not None:
        hp["eval_freq"] = args.eval_freq
    total = args.timesteps or hp["n_timesteps"]
    n_envs = hp["n_envs"]
    norm = dict(hp.get("normalize") or {})
    env_kwargs = dict(hp.get("env_kwargs") or {})

    resume = args.resume is not None
    run = Path(args.resume) if resume else new_run_dir(args.runs_dir, env_id, args.seed, args.name)
    print(f"run folder: {run}")

    venv = VecMonitor(AerobatSB3VecEnv(env_id, num_envs=n_envs, **env_kwargs))
    venv.seed(args.seed)
    eval_env = VecMonitor(AerobatSB3VecEnv(env_id, num_envs=1, **env_kwargs))
    eval_env.seed(args.seed + 10_000)  # evaluation episodes never reuse training seeds
    if resume:
        stats = run / "vecnormalize.pkl"
        if not stats.is_file():
            print(f"error: {stats} is missing; cannot resume {run}", file=sys.stderr)
            return 2
        venv = VecNormalize.load(str(stats), venv)
        venv.training = True
        model = PPO.load(str(run / "model.zip"), env=venv, device=args.device)
        steps_before = model.num_timesteps
        backup = run / f"model_at_{steps_before}.zip"
        (run / "model.zip").replace(backup)  # keep what was there
        (run / "vecnormalize.pkl").replace(run / f"vecnormalize_at_{steps_before}.pkl")
        print(f"resuming at {steps_before} steps (previous model kept as {backup.name})")
    else:
        steps_before = 0
        if norm:
            venv = VecNormalize(venv, gamma=hp.get("gamma", 0.99), **norm)
        model = PPO(
            env=venv,
            seed=args.seed,
            device=args.device,
            verbose=0,
            tensorboard_log=str(run / "tb"),
            **ppo_kwargs(hp),
        )
        config = {"env_id": env_id, "seed": args.seed, "timesteps": total, "hyperparams": hp}
        (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    if isinstance(venv, VecNormalize):
        eval_env = VecNormalize(
            eval_env, training=False, norm_reward=False, clip_obs=norm.get("clip_obs", 10.0)
        )
    with open(run / "command.txt", "a") as fh:
        fh.write(" ".join(shlex.quote(a) for a in ["python", *sys.argv]) + "\n")

    callbacks = [
        RewardTermsCallback(),
        EvalCallback(
            eval_env,
            n_eval_episodes=hp["eval_episodes"],
            eval_freq=max(1, hp["eval_freq"] // n_envs),
            deterministic=True,
            best_model_save_path=str(run / "best"),
            log_path=str(run / "eval"),
            callback_on_new_best=None,
            verbose=0,
        ),
    ]
    if args.checkpoint_freq:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(1, args.checkpoint_freq // n_envs),
                save_path=str(run / "checkpoints"),
                save_vecnormalize=True,
            )
        )
    callbacks.append(BestStatsSaver(run))

    start = time.perf_counter()
    interrupted = False
    try:
        model.learn(
            total_timesteps=total,
            callback=CallbackList(callbacks),
            progress_bar=not args.no_progress,
            reset_num_timesteps=not resume,
            tb_log_name="ppo",
        )
    except KeyboardInterrupt:
        interrupted = True
        print("\ninterrupted: saving the current model", file=sys.stderr)
    wall = time.perf_counter() - start
    model.save(str(run / "model.zip"))
    if isinstance(venv, VecNormalize):
        venv.save(str(run / "vecnormalize.pkl"))
    steps = int(model.num_timesteps)
    meta = {
        **environment_info(),
        "env_id": env_id,
        "seed": args.seed,
        "num_timesteps": steps,
        "steps_this_session": steps - steps_before,
        "wall_seconds_this_session": round(wall, 1),
        "fps_this_session": round((steps - steps_before) / max(wall, 1e-9), 1),
        "interrupted": interrupted,
        "n_envs": n_envs,
    }
    prev = run / "meta.json"
    history = []
    if prev.is_file():
        import json

        old = json.loads(prev.read_text())
        history = [*old.pop("history", []), old]
    write_json(prev, {**meta, "history": history})
    venv.close()
    eval_env.close()
    evals = run / "eval" / "evaluations.npz"
    best = np.load(evals) if evals.is_file() else None
    summary = f"{steps} steps in {wall:.0f} s ({meta['fps_this_session']} steps/s)"
    if best is not None and len(best["results"]):
        summary += f"; best mean eval return {best['results'].mean(axis=1).max():.3f}"
    print(f"{'interrupted' if interrupted else 'done'}: {summary}; saved to {run}")
    return 130 if interrupted else 0


if __name__ == "__main__":
    raise SystemExit(main())
