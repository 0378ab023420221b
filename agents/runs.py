"""Run folders: layout, names, checkpoints, and what survives a kill.

A run folder holds everything needed to rerun, resume or evaluate it (docs/contributing.md,
"Training runs are folders")::

    runs/<env>/<name>/
        config.yaml              env id, seed, step budget, resolved hyperparameters
        command.txt              every command line that trained in this folder
        train.log                the evaluation lines printed during training, every session
        meta.json                versions, git hash, steps and wall time, per session
        checkpoints/step_<N>/    model.zip, vecnormalize.npz, state.json: complete or absent
        model.zip                copy of the newest checkpoint's model
        vecnormalize.npz         its normalization statistics (numbers only, no pickle)
        best/best_model.zip      copy of the checkpoint with the best evaluation
        best/vecnormalize.npz    its statistics
        best/best.json           its step and mean evaluation return
        eval/evaluations.npz     evaluation history (SB3's format: timesteps, results, ep_lengths)
        tb/                      tensorboard events (reward terms included)

The checkpoints are the record; the other model files are copies for people and tools.

- A checkpoint is written as a temporary folder and renamed when complete, so a kill leaves
  the previous checkpoints untouched and at most a ``.tmp-*`` folder, which readers skip.
- Training commits a checkpoint right after every evaluation, every ``--checkpoint-freq``
  steps, at the start of a run and when it stops. Its ``state.json`` holds the step counter,
  the evaluation history up to that step and the step of the best model so far, so resuming
  from it restores all of them together: history and best score never restart, and the best
  model is always a retained checkpoint with its own statistics.
- The copies are refreshed, file by file and atomically, after each commit. A kill midway
  leaves a model and statistics of different steps; every model and statistics file stores
  its step counter, so readers see it, fall back to the checkpoints, and the next training
  session rewrites the copies.
"""

from __future__ import annotations

import math
import os
import re
import stat
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from aerobat_gym._files import load_json, load_npz, load_yaml
from agents import files
from agents.cli import check_env_id
from agents.errors import ConfigError
from agents.model_io import LoadError, model_num_timesteps
from agents.ppo import validate_hyperparams
from agents.stats import LEGACY_STATS_FILE, STATS_FILE, NormStats, StatsError

CHECKPOINTS = "checkpoints"
STATE_FORMAT = "aerobat_gym.checkpoint.v1"
_STEP_DIR = re.compile(r"^step_(\d{12})$")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+=-]{0,99}$")
#: newest checkpoints kept besides the best one
KEEP_CHECKPOINTS = 2


def check_run_name(name: str) -> str:
    """``name`` if it is one folder name that stays inside the runs folder.

    Raises:
        ConfigError: a path (``../x``, ``/abs``), an empty or hidden name, or other characters.
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError(
            f"--name {name!r} is invalid; valid: one folder name of up to 100 letters, digits "
            "and . _ + = - (no /, not starting with . or -)"
        )
    return name


def new_run_dir(
    runs_dir: str | Path, env_id: str, seed: int, name: str | None = None, group: str | None = None
) -> Path:
    """A new, empty run folder ``runs_dir/<env>/<name>`` (default name: time and seed), or
    ``runs_dir/<env>/<group>/<name>`` for a run of a group (the trials of a sweep).

    The folder is claimed by ``mkdir``, which fails if it exists: two runs started in the same
    second with the same name get ``<name>`` and ``<name>-1``, never one folder.
    """
    stem = (
        check_run_name(name) if name is not None else f"{time.strftime('%Y%m%d-%H%M%S')}-seed{seed}"
    )
    base = Path(runs_dir) / env_id.replace("/", "_")
    if group is not None:
        base = base / check_run_name(group)
    return files.claim_new_folder(base, stem)


#: settings a run's config.yaml must hold resolved (train.py writes them all)
RESOLVED_KEYS = ("n_envs", "eval_freq", "eval_episodes")
#: the largest seed a run may have (numpy's legacy seeding range)
MAX_SEED = 2**32 - 1


def refuse_symlinks(run_dir: Path) -> None:
    """Refuse a run folder holding a symbolic link anywhere inside it (checked with lstat,
    never followed): through one, a resume would write, and an evaluation read, outside the
    run.

    Raises:
        ConfigError: naming the first link found.
    """
    for root, dirs, names in os.walk(run_dir, followlinks=False):
        for name in sorted(dirs + names):
            path = Path(root) / name
            if stat.S_ISLNK(os.lstat(path).st_mode):
                raise ConfigError(
                    f"{path} is a symbolic link (to {os.readlink(path)}); a run folder must "
                    "hold only its own files and folders"
                )


def read_run_config(run_dir: str | Path, allow_foreign_env: bool = False) -> dict[str, Any]:
    """The resolved config of a run folder, validated (the folder must hold no symlinks).

    Args:
        allow_foreign_env: accept an ``env_id`` that is not one of this package's tasks.

    Raises:
        ConfigError: not a run folder (no config.yaml), a symlink inside it, or the file is
            corrupt or holds bad values (the message names them).
    """
    run_dir = Path(run_dir)
    cfg = run_dir / "config.yaml"
    if not cfg.is_file() or cfg.is_symlink():
        raise ConfigError(f"{run_dir} is not a run folder: {cfg.name} is missing")
    refuse_symlinks(run_dir)
    data = load_yaml(cfg, what="run config", error=ConfigError)
    if not isinstance(data, Mapping) or not isinstance(data.get("env_id"), str):
        raise ConfigError(f"{cfg} is corrupt: no env_id")
    check_env_id(data["env_id"], str(cfg), allow_foreign_env)
    for key, hi in (("seed", MAX_SEED), ("timesteps", 10**12)):
        v = data.get(key)
        if not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= hi:
            raise ConfigError(f"{cfg}: {key} = {v!r} is invalid; valid: an integer in [0, {hi}]")
    hp = data.get("hyperparams")
    if not isinstance(hp, Mapping):
        raise ConfigError(f"{cfg}: hyperparams = {hp!r} is invalid; valid: a mapping")
    missing = [k for k in RESOLVED_KEYS if k not in hp]
    if missing:
        raise ConfigError(
            f"{cfg}: hyperparams lack {missing}; a run's config holds every setting resolved"
        )
    validate_hyperparams(dict(hp), f"{cfg} [hyperparams]")
    return dict(data)


def write_run_config(run_dir: Path, config: Mapping[str, Any]) -> None:
    files.write_text(run_dir / "config.yaml", yaml.safe_dump(dict(config), sort_keys=False))


@dataclass
class EvalState:
    """Evaluation history and best model of a run: what a resume must carry on."""

    timesteps: list[int] = field(default_factory=list)
    results: list[list[float]] = field(default_factory=list)
    ep_lengths: list[list[int]] = field(default_factory=list)
    best_step: int | None = None
    best_mean_reward: float = -math.inf

    def add(self, step: int, rewards, lengths) -> bool:
        """Record an evaluation at ``step``; True if it is the best so far."""
        self.timesteps.append(int(step))
        self.results.append([float(r) for r in rewards])
        self.ep_lengths.append([int(n) for n in lengths])
        mean = float(np.mean(rewards))
        if mean > self.best_mean_reward:
            self.best_step, self.best_mean_reward = int(step), mean
            return True
        return False

    def to_json(self) -> dict[str, Any]:
        best = None if self.best_step is None else self.best_mean_reward
        return {
            "timesteps": self.timesteps,
            "results": self.results,
            "ep_lengths": self.ep_lengths,
            "best_step": self.best_step,
            "best_mean_reward": best,
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> EvalState:
        best = d.get("best_mean_reward")
        return cls(
            timesteps=[int(t) for t in d["timesteps"]],
            results=[[float(r) for r in row] for row in d["results"]],
            ep_lengths=[[int(n) for n in row] for row in d["ep_lengths"]],
            best_step=None if d.get("best_step") is None else int(d["best_step"]),
            best_mean_reward=-math.inf if best is None else float(best),
        )

    def npz_bytes(self) -> bytes:
        import io

        buf = io.BytesIO()
        n = len(self.timesteps)
        np.savez(
            buf,
            timesteps=np.array(self.timesteps, dtype=np.int64),
            results=np.array(self.results, dtype=np.float64).reshape(n, -1),
            ep_lengths=np.array(self.ep_lengths, dtype=np.int64).reshape(n, -1),
        )
        return buf.getvalue()

    @classmethod
    def from_npz(cls, path: Path) -> EvalState:
        """History from an ``evaluations.npz`` of a run made before checkpoints held it; the
        best score is its best mean (what SB3's EvalCallback kept), its model in ``best/``."""
        z = load_npz(path, str(path), kind="an evaluation log", error=StatsError)
        try:
            ts, res, lens = z["timesteps"], z["results"], z["ep_lengths"]
        except KeyError as exc:
            raise StatsError(f"{path} is not an evaluation log (no {exc})") from None
        state = cls(
            timesteps=[int(t) for t in ts],
            results=res.astype(float).tolist(),
            ep_lengths=lens.astype(int).tolist(),
        )
        if len(ts):
            state.best_mean_reward = float(res.mean(axis=1).max())
        return state


@dataclass(frozen=True)
class Checkpoint:
    """A model, its statistics (None if the run does not normalize) and the evaluation state
    at one step."""

    path: Path
    model: Path
    stats: Path | None
    num_timesteps: int
    eval: EvalState


def load_stats(path: Path, num_timesteps: int, trust_pickle: bool = False) -> NormStats:
    """Statistics from ``vecnormalize.npz``, or from an old ``vecnormalize.pkl`` with
    ``trust_pickle``.

    Raises:
        StatsError: unreadable, a pickle without ``trust_pickle``, or not of ``num_timesteps``
            (the model beside it was saved at another step).
    """
    if path.name == LEGACY_STATS_FILE:
        if not trust_pickle:
            raise StatsError(
                f"{path} is a pickle, and loading a pickle can run code; if you trust it, "
                f"convert it (python -m agents.stats {path.parent} --trust-pickle) or pass "
                "--trust-pickle"
            )
        return NormStats.from_pickle(path, num_timesteps)
    stats = NormStats.load(path)
    if stats.num_timesteps != num_timesteps:
        raise StatsError(
            f"{path} belongs to step {stats.num_timesteps}, its model to step {num_timesteps}: "
            "they were not saved together"
        )
    return stats


class RunFolder:
    """One run folder (see the module docstring)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.checkpoint_dir = self.path / CHECKPOINTS

    def config(self, allow_foreign_env: bool = False) -> dict[str, Any]:
        return read_run_config(self.path, allow_foreign_env)

    # reading
    def _read_checkpoint(self, folder: Path) -> Checkpoint | None:
        m = _STEP_DIR.match(folder.name)
        if not m or not folder.is_dir():
            return None
        try:  # a checkpoint whose state is unreadable is no checkpoint: readers skip it
            state = load_json(folder / "state.json", what="checkpoint state")
            steps = int(state["num_timesteps"])
            ev = EvalState.from_json(state["eval"])
            normalized = bool(state["normalized"])
        except (ValueError, KeyError, TypeError):
            return None
        model, stats = folder / "model.zip", folder / STATS_FILE
        if steps != int(m.group(1)) or not model.is_file() or (normalized and not stats.is_file()):
            return None
        return Checkpoint(folder, model, stats if normalized else None, steps, ev)

    def checkpoints(self) -> list[Checkpoint]:
        """Complete checkpoints, oldest first."""
        if not self.checkpoint_dir.is_dir():
            return []
        found = (self._read_checkpoint(p) for p in sorted(self.checkpoint_dir.iterdir()))
        return [c for c in found if c is not None]

    def checkpoint_at(self, step: int) -> Checkpoint | None:
        return self._read_checkpoint(self.checkpoint_dir / f"step_{step:012d}")

    def _view(self, folder: Path, model_name: str) -> Checkpoint | None:
        """A model file outside the checkpoints with the statistics beside it (shipped agents,
        runs from before checkpoints, or a run whose checkpoints were deleted)."""
        model = folder / model_name
        if not model.is_file():
            return None
        npz, pkl = folder / STATS_FILE, folder / LEGACY_STATS_FILE
        stats = npz if npz.is_file() else pkl if pkl.is_file() else None
        steps = model_num_timesteps(model)
        return Checkpoint(folder, model, stats, steps, EvalState())

    def resume_point(self) -> Checkpoint | None:
        """Where training continues: the newest complete checkpoint; for a run without
        checkpoints its ``model.zip`` (history from ``eval/evaluations.npz``); else None."""
        cks = self.checkpoints()
        if cks:
            return cks[-1]
        view = self._view(self.path, "model.zip")
        if view is None:
            return None
        log = self.path / "eval" / "evaluations.npz"
        ev = EvalState.from_npz(log) if log.is_file() else EvalState()
        return Checkpoint(view.path, view.model, view.stats, view.num_timesteps, ev)

    def model_for_evaluation(self, which: str = "best") -> Checkpoint:
        """The model (and its statistics) to evaluate: ``"best"`` (falls back to the final
        one when there is none) or ``"final"``.

        Raises:
            LoadError: the folder holds no model, or only a model and statistics that were not
                saved together.
        """
        normalized = bool(self.config()["hyperparams"].get("normalize"))
        cks = self.checkpoints()
        if cks:
            newest = cks[-1]
            if which == "best" and newest.eval.best_step is not None:
                best = self.checkpoint_at(newest.eval.best_step)
                if best is not None:
                    return best
            if which == "best" and newest.eval.best_step is None:
                legacy = self._consistent_view(self.path / "best", "best_model.zip", normalized)
                if legacy is not None:
                    return legacy
            return newest
        if which == "best":
            best = self._consistent_view(self.path / "best", "best_model.zip", normalized)
            if best is not None:
                return best
        final = self._view(self.path, "model.zip")
        if final is None:
            raise LoadError(f"{self.path} holds no model (model.zip or best/best_model.zip)")
        if normalized and final.stats is None:
            raise LoadError(f"{self.path} holds no normalization statistics for model.zip")
        if final.stats is not None and final.stats.name == STATS_FILE:
            steps = NormStats.load(final.stats).num_timesteps  # names a truncated file
            if steps != final.num_timesteps:
                raise LoadError(
                    f"{final.model} (step {final.num_timesteps}) and {final.stats} (step "
                    f"{steps}) were not saved together; train.py --resume {self.path} "
                    "repairs them from the checkpoints"
                )
        return final

    @staticmethod
    def _stats_step(view: Checkpoint) -> int | None:
        if view.stats is None or view.stats.name != STATS_FILE:
            return None  # no statistics, or a pickle (checked when loaded with trust)
        try:
            return NormStats.load(view.stats).num_timesteps
        except StatsError:
            return -1

    def _consistent_view(
        self, folder: Path, model_name: str, normalized: bool
    ) -> Checkpoint | None:
        try:
            view = self._view(folder, model_name)
        except LoadError:
            return None
        if view is None or (normalized and view.stats is None):
            return None
        if self._stats_step(view) not in (None, view.num_timesteps):
            return None
        return view

    def _best_copy_step(self, normalized: bool) -> int | None:
        """The step of best/ if its model, statistics and best.json agree, else None."""
        folder = self.path / "best"
        view = self._consistent_view(folder, "best_model.zip", normalized)
        try:
            recorded = load_json(folder / "best.json", what="best model record")["num_timesteps"]
        except (ValueError, KeyError, TypeError):
            return None
        return view.num_timesteps if view is not None and view.num_timesteps == recorded else None

    # writing (only while holding the run lock, see agents.files.run_lock)
    def save(self, model, eval_state: EvalState, stats: NormStats | None) -> Checkpoint:
        """Commit a checkpoint of ``model`` now, refresh the copies, drop old checkpoints."""
        steps = int(model.num_timesteps)
        self.checkpoint_dir.mkdir(exist_ok=True)
        final = self.checkpoint_dir / f"step_{steps:012d}"
        if not final.exists():  # else: committed at this very step already (nothing trained)
            tmp = files.new_tmp_dir(self.checkpoint_dir, final.name)
            # the buffers of the last rollout are not needed to resume (learn() resets)
            model.save(
                tmp / "model.zip",
                exclude=[
                    "_last_obs",
                    "_last_episode_starts",
                    "_last_original_obs",
                    "ep_info_buffer",
                    "ep_success_buffer",
                ],
            )
            if stats is not None:
                stats.save(tmp / STATS_FILE)
            state = {
                "format": STATE_FORMAT,
                "num_timesteps": steps,
                "normalized": stats is not None,
                "eval": eval_state.to_json(),
            }
            files.write_json(tmp / "state.json", state)
            files.pause_for_tests("checkpoint", steps)
            files.commit_dir(tmp, final)
        ck = self._read_checkpoint(final)
        assert ck is not None, final
        self.sync_copies(ck)
        self.prune()
        return ck

    def sync_copies(self, ck: Checkpoint) -> None:
        """Make model.zip, vecnormalize.npz, best/ and eval/ copies of checkpoint ``ck``."""
        files.copy_file(ck.model, self.path / "model.zip")
        files.pause_for_tests("copies", ck.num_timesteps)  # model and statistics now differ
        if ck.stats is not None:
            files.copy_file(ck.stats, self.path / STATS_FILE)
        if ck.eval.timesteps:
            (self.path / "eval").mkdir(exist_ok=True)
            files.write_bytes(self.path / "eval" / "evaluations.npz", ck.eval.npz_bytes())
        if ck.eval.best_step is None:
            return
        best = self.checkpoint_at(ck.eval.best_step)
        if best is None or self._best_copy_step(best.stats is not None) == best.num_timesteps:
            return
        folder = self.path / "best"
        folder.mkdir(exist_ok=True)
        files.copy_file(best.model, folder / "best_model.zip")
        if best.stats is not None:
            files.copy_file(best.stats, folder / STATS_FILE)
        files.write_json(
            folder / "best.json",
            {"num_timesteps": best.num_timesteps, "mean_reward": ck.eval.best_mean_reward},
        )

    def prune(self, keep: int = KEEP_CHECKPOINTS) -> None:
        """Delete checkpoints other than the newest ``keep`` and the best of each of those."""
        cks = self.checkpoints()
        kept = cks[-keep:]
        need = {c.num_timesteps for c in kept} | {
            c.eval.best_step for c in kept if c.eval.best_step is not None
        }
        for c in cks:
            if c.num_timesteps not in need:
                files.remove_dir(c.path)

    def remove_leftovers(self) -> None:
        """Remove what interrupted writes left (temporary files and folders)."""
        for folder in (self.path, self.checkpoint_dir, self.path / "best", self.path / "eval"):
            files.remove_tmp(folder)
