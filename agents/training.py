"""A training session in a run folder: new or resumed, and stopped cleanly by a signal.

:class:`Session` does everything that can fail on bad input (config, envs, model, loading)
before it writes anything, so a bad command leaves no folder behind. Then it commits a
checkpoint at the start, after every evaluation, every ``checkpoint_freq`` steps and when it
stops (see :mod:`agents.runs` for why that survives any kill).

Checkpoints are taken only at rollout boundaries, after PPO's update: a checkpoint then holds
every step it counts, so a resume loses no collected step. The budget is a whole number of
rollouts (rounded up when set), and a session stopped mid-rollout saves the state of the
rollout's start (the steps collected since are not counted: the resume collects them again).
An interrupted run therefore makes as many PPO updates as an uninterrupted one.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from aerobat_gym._files import load_json
from agents import files
from agents.errors import ConfigError
from agents.frame_stack import frame_stack, stack_frames
from agents.model_io import load_ppo
from agents.ppo import environment_info, ppo_kwargs, set_torch_threads
from agents.runs import (
    Checkpoint,
    EvalState,
    RunFolder,
    load_stats,
    new_run_dir,
    write_run_config,
)
from agents.stats import NormStats

#: evaluation episodes use their own seeds, never those of training
EVAL_SEED_OFFSET = 10_000
#: the run folder's log of the evaluation lines printed during training
TRAIN_LOG = "train.log"
#: SB3's n_steps when a hyperparameter block does not set it
SB3_N_STEPS = 2048


def session_seed(seed: int, start: int) -> int:
    """The seed of a session that starts at step ``start`` of a run of ``seed``: the run's
    seed for its first session, else one drawn from both by numpy's SeedSequence, so that it
    lies in [0, 2**32) (numpy's legacy seeding range, which SB3 uses) for any run seed."""
    if start == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), int(start)]).generate_state(1)[0])


def rollout_steps(hp: Mapping[str, Any]) -> int:
    """Environment steps of one PPO rollout: n_envs * n_steps."""
    return int(hp["n_envs"]) * int(hp.get("n_steps", SB3_N_STEPS))


def whole_rollouts(start: int, total: int, hp: Mapping[str, Any]) -> int:
    """``total`` rounded up so that ``total - start`` is a whole number of rollouts."""
    r = rollout_steps(hp)
    return start + -(-(total - start) // r) * r


def progress_bar_available() -> bool:
    """SB3's progress bar needs tqdm and rich (the ``train`` extra)."""
    try:
        import rich  # noqa: F401
        import tqdm.rich  # noqa: F401
    except ImportError:
        return False
    return True


def make_envs(env_id: str, hp: Mapping[str, Any], seed: int):
    """The training VecEnv (``n_envs`` robots) and the evaluation VecEnv (one), unnormalized
    and unstacked.

    The training robots take ``env_kwargs`` with ``train_env_kwargs`` on top (sensor noise and
    domain randomization to train on); the evaluation robot, like ``evaluate.py``, takes
    ``env_kwargs`` alone: the task the agent is judged on.

    Raises:
        ConfigError: the task refuses ``env_kwargs`` or ``train_env_kwargs`` (named).
    """
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.vec_env import AerobatSB3VecEnv

    def make(num_envs: int, kwargs: dict[str, Any], given: str):
        try:
            return VecMonitor(AerobatSB3VecEnv(env_id, num_envs=num_envs, **kwargs))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{given} are not accepted by {env_id}: {exc}") from None

    env_kwargs = dict(hp.get("env_kwargs") or {})
    extra = dict(hp.get("train_env_kwargs") or {})
    given = f"env_kwargs {env_kwargs}" + (f" with train_env_kwargs {extra}" if extra else "")
    venv = make(hp["n_envs"], {**env_kwargs, **extra}, given)
    eval_env = make(1, env_kwargs, f"env_kwargs {env_kwargs}")
    venv.seed(seed)
    return venv, eval_env


def _eval_normalizer(eval_env, norm: Mapping[str, Any]):
    from stable_baselines3.common.vec_env import VecNormalize

    return VecNormalize(
        eval_env, training=False, norm_reward=False, clip_obs=norm.get("clip_obs", 10.0)
    )


class Session:
    """One training session. Build it with :meth:`new` or :meth:`resume`, then call
    :meth:`run_training`.

    Args:
        env_id, hp, seed: the run's task, hyperparameters and seed.
        device, checkpoint_freq, progress: settings of this session.
        command: the command line (appended to command.txt).
    """

    def __init__(
        self,
        env_id: str,
        hp: dict[str, Any],
        seed: int,
        *,
        device: str,
        checkpoint_freq: int,
        progress: bool,
        command: str,
        quiet: bool = False,
    ) -> None:
        self.env_id, self.hp, self.seed = env_id, hp, int(seed)
        self.device, self.checkpoint_freq = device, int(checkpoint_freq)
        self.progress, self.command = progress and not quiet, command
        self.quiet = bool(quiet)
        self.stop_signal: int | None = None
        self.run: RunFolder | None = None
        self.config: dict[str, Any] = {}
        self.history: list[dict[str, Any]] = []
        self.total = int(hp["n_timesteps"])
        self.eval_state, self.steps_before, self.fresh = EvalState(), 0, True
        self._runs_dir: Path | None = None
        self._name: str | None = None
        self._group: str | None = None
        self._lock: Any = None
        self._callback: Any = None
        self.note: str | None = None

    def _build_fresh(self) -> None:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import VecNormalize

        set_torch_threads(self.hp)
        self.venv, self.eval_env = make_envs(self.env_id, self.hp, self.seed)
        norm = dict(self.hp.get("normalize") or {})
        if norm:
            self.venv = VecNormalize(self.venv, **{"gamma": self.hp.get("gamma", 0.99), **norm})
            self.eval_env = _eval_normalizer(self.eval_env, norm)
        self._stack_frames()
        self.model = PPO(
            env=self.venv, seed=self.seed, device=self.device, verbose=0, **ppo_kwargs(self.hp)
        )

    def _stack_frames(self) -> None:
        """Both VecEnvs in ``VecFrameStack`` (``frame_stack`` > 1), outside their
        normalization: rl-zoo3's order (:mod:`agents.frame_stack`)."""
        n = frame_stack(self.hp)
        self.venv, self.eval_env = stack_frames(self.venv, n), stack_frames(self.eval_env, n)

    # building (nothing written yet)
    @classmethod
    def new(
        cls,
        env_id: str,
        hp: dict[str, Any],
        *,
        seed: int,
        timesteps: int | None,
        runs_dir: Path,
        name: str | None,
        group: str | None = None,
        **settings: Any,
    ) -> Session:
        """A new run in a new folder under ``runs_dir`` (created by :meth:`run_training`);
        ``group`` puts it in ``runs_dir/<env>/<group>/`` (a sweep's folder)."""
        from agents.runs import check_run_name

        if name is not None:
            check_run_name(name)
        s = cls(env_id, hp, seed, **settings)
        s._set_total(timesteps or int(hp["n_timesteps"]), "the budget")
        s._runs_dir, s._name, s._group = Path(runs_dir), name, group
        s._build_fresh()
        return s

    def _set_total(self, total: int, what: str) -> None:
        """The session's budget, rounded up to whole rollouts from :attr:`steps_before` (a
        budget already reached stays as it is: nothing is left to train)."""
        if total <= self.steps_before:
            self.total = int(total)
            return
        self.total = whole_rollouts(self.steps_before, int(total), self.hp)
        if self.total != total:
            self.note = (
                f"note: {what} of {total} steps is rounded up to {self.total}, whole rollouts "
                f"of n_envs * n_steps = {rollout_steps(self.hp)} steps"
            )

    @classmethod
    def resume(
        cls,
        run_dir: Path,
        *,
        timesteps: int | None,
        trust_pickle: bool,
        allow_foreign_env: bool = False,
        **settings: Any,
    ) -> Session:
        """Continue ``run_dir`` from its newest complete checkpoint (from the start when it
        has none), for ``timesteps`` more steps or else up to the run's budget.

        Raises:
            ConfigError, LoadError, StatsError: the folder (a symlink inside it), its config or
                its files are bad.
            RunLocked: another process trains in it.
        """
        rf = RunFolder(run_dir)
        cfg = rf.config(allow_foreign_env)  # also refuses symlinks, before anything is opened
        s = cls(cfg["env_id"], dict(cfg["hyperparams"]), cfg["seed"], **settings)
        history = _previous_sessions(rf.path)
        s._lock = files.lock_run(rf.path)  # before touching anything in the folder
        try:
            s.run, s.config = rf, cfg
            s.history = history
            rf.remove_leftovers()
            start = rf.resume_point()
            if start is None:  # stopped before its first checkpoint: nothing to lose, restart
                s._build_fresh()
            else:
                s._load(start, trust_pickle)
            if timesteps is not None:
                s._set_total(s.steps_before + timesteps, f"--timesteps {timesteps}: the budget")
            else:
                s._set_total(cfg["timesteps"], "the run's budget")
        except BaseException:
            s.release()
            raise
        return s

    def _load(self, start: Checkpoint, trust_pickle: bool) -> None:
        steps = start.num_timesteps
        set_torch_threads(self.hp)
        # a resumed session draws new episodes, from a seed of its own
        seed = session_seed(self.seed, steps)
        self.venv, self.eval_env = make_envs(self.env_id, self.hp, seed)
        norm = dict(self.hp.get("normalize") or {})
        if norm:
            if start.stats is None:
                raise ConfigError(f"{start.path} holds no normalization statistics")
            stats = load_stats(start.stats, steps, trust_pickle)
            self.venv = stats.wrap(self.venv, training=True)
            self.eval_env = _eval_normalizer(self.eval_env, norm)
        self._stack_frames()
        assert self.run is not None
        self.model = load_ppo(
            start.model,
            self.hp,
            self.venv.observation_space,
            self.venv.action_space,
            env=self.venv,
            device=self.device,
            tensorboard_log=str(self.run.path / "tb"),
            trust_pickle=trust_pickle,
        )
        self.model.set_random_seed(seed)
        self.eval_state, self.steps_before, self.fresh = start.eval, steps, False

    def request_stop(self, signum: int) -> None:
        """Stop at the next step and save (first SIGINT/SIGTERM)."""
        self.stop_signal = signum
        if self._callback is not None:
            self._callback.request_stop()

    # running (writes)
    def _open(self) -> RunFolder:
        if self.run is None:  # a new run: claim its folder now that everything is built
            assert self._runs_dir is not None
            path = new_run_dir(self._runs_dir, self.env_id, self.seed, self._name, self._group)
            self.run = RunFolder(path)
            self._lock = files.lock_run(path)
            self.config = {
                "env_id": self.env_id,
                "seed": self.seed,
                "timesteps": self.total,
                "hyperparams": self.hp,
            }
        if self.config.get("timesteps") != self.total:
            self.config["timesteps"] = self.total
            write_run_config(self.run.path, self.config)
        elif not (self.run.path / "config.yaml").is_file():
            write_run_config(self.run.path, self.config)
        files.append_line(self.run.path / "command.txt", self.command)
        self.model.tensorboard_log = str(self.run.path / "tb")
        self._write_meta(self.steps_before)  # a session killed before its first save counts
        return self.run

    def commit(self) -> Checkpoint:
        """A checkpoint of the model now (a rollout boundary), and meta.json of this session
        so far."""
        assert self.run is not None
        steps = int(self.model.num_timesteps)
        ck = self.run.save(self.model, self.eval_state, self.stats_now())
        self._write_meta(steps)
        return ck

    def stats_now(self) -> NormStats | None:
        """The normalization statistics now (None if the run does not normalize)."""
        vn = self.model.get_vec_normalize_env()
        return NormStats.of(vn, int(self.model.num_timesteps)) if vn is not None else None

    def _commit_boundary(self) -> Checkpoint:
        """The checkpoint of the last rollout boundary: training stops mid-rollout (a signal,
        or the one step past the budget that lets every callback see the last evaluation),
        and the steps collected since the boundary are dropped with their statistics, which
        the rollout's start snapshotted, so that the checkpoint counts only trained steps."""
        assert self.run is not None
        cb = self._callback
        if cb is None or int(self.model.num_timesteps) == cb.boundary_step:
            return self.commit()
        self.model.num_timesteps = cb.boundary_step  # no update since: the policy is the same
        ck = self.run.save(self.model, self.eval_state, cb.boundary_stats)
        self._write_meta(cb.boundary_step)
        return ck

    def _report(self, line: str) -> None:
        """Print an evaluation's line (above the progress bar, or alone with none; not with
        ``quiet``) and keep it in the run folder's train.log."""
        if not self.quiet:
            print(line, flush=True)
        assert self.run is not None
        files.append_line(self.run.path / TRAIN_LOG, line)

    def _write_meta(self, steps: int) -> None:
        assert self.run is not None
        wall = time.perf_counter() - self._t0
        done = steps - self.steps_before
        meta = {
            **self._env_info,
            "env_id": self.env_id,
            "seed": self.seed,
            "num_timesteps": steps,
            "steps_this_session": done,
            "wall_seconds_this_session": round(wall, 1),
            "fps_this_session": round(done / max(wall, 1e-9), 1),
            "stopped_by_signal": self.stop_signal,
            "n_envs": self.hp["n_envs"],
            "history": self.history,
        }
        files.write_json(self.run.path / "meta.json", meta)

    def run_training(self, callbacks: Sequence[Any] = ()) -> int:
        """Train to the budget (or until a signal); returns the exit status: 0, or 128 + the
        signal number when a signal stopped it.

        Args:
            callbacks: more SB3 callbacks, called after the evaluation callback at every step
                (so they see an evaluation in the step that made it; a sweep's pruning reads
                :attr:`eval_state` there). One returning False ends training like a budget
                reached: the model is saved and the status is 0.
        """
        try:
            return self._run_training(callbacks)
        finally:
            self.release()

    def release(self) -> None:
        """Let go of the run folder's lock (the session has finished with the folder)."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def _run_training(self, callbacks: Sequence[Any]) -> int:
        import sys

        from stable_baselines3.common.callbacks import CallbackList

        from agents.callbacks import RewardTermsCallback, RunCallback

        self._env_info = environment_info()
        self._t0 = time.perf_counter()
        folder = self._open()
        run = folder.path
        print(f"run folder: {run}")
        if self.note:
            print(self.note)
        if self.fresh:
            self.commit()  # step 0: from here on the run can always be resumed
        remaining = self.total - self.steps_before
        if remaining <= 0:
            newest = folder.resume_point()
            if newest is not None and newest.path.parent == folder.checkpoint_dir:
                folder.sync_copies(newest)  # repairs copies a kill left mixed
            print(f"done: {self.steps_before} of {self.total} steps were trained already")
            return 0
        if self.steps_before:
            print(f"resuming at step {self.steps_before}: {remaining} steps to {self.total}")
        progress = self.progress and progress_bar_available()
        if self.progress and not progress:
            print(
                "note: no progress bar (it needs tqdm and rich: pip install -e '.[train]')",
                file=sys.stderr,
            )
        self._callback = RunCallback(
            self.eval_env,
            self.eval_state,
            self.commit,
            eval_freq=self.hp["eval_freq"],
            eval_episodes=self.hp["eval_episodes"],
            eval_seed=self.seed + EVAL_SEED_OFFSET,
            checkpoint_freq=self.checkpoint_freq,
            start_step=self.steps_before,
            stop_at=self.total,
            stats_now=self.stats_now,
            report=self._report,
        )
        if self.stop_signal is not None:
            self._callback.request_stop()
        try:
            # one step past the budget: the next rollout's start evaluates and commits the
            # last boundary, and its first step (seen by every callback) ends training
            self.model.learn(
                total_timesteps=remaining + 1,
                callback=CallbackList([RewardTermsCallback(), self._callback, *callbacks]),
                progress_bar=progress,
                reset_num_timesteps=self.fresh,
                tb_log_name="ppo",
            )
            self._commit_boundary()
        except KeyboardInterrupt:  # a second signal: stop at once, the model may be mid-update
            print(f"\nstopped without saving; {_what_is_left(folder)}", file=sys.stderr)
            return 128 + (self.stop_signal or 2)
        except Exception:
            print(f"error: training failed; {_what_is_left(folder)}", file=sys.stderr)
            raise
        self.venv.close()
        self.eval_env.close()
        steps = int(self.model.num_timesteps)
        wall = time.perf_counter() - self._t0
        summary = f"{steps} steps ({steps - self.steps_before} in {wall:.0f} s)"
        if self.eval_state.best_step is not None:
            summary += (
                f"; best mean eval return {self.eval_state.best_mean_reward:.3f} "
                f"at step {self.eval_state.best_step}"
            )
        status = "stopped" if self.stop_signal is not None else "done"
        print(f"{status}: {summary}; saved to {run}")
        return 0 if self.stop_signal is None else 128 + self.stop_signal


def _what_is_left(folder: RunFolder) -> str:
    """What a resume of ``folder`` would continue from, as it is on disk now."""
    run = folder.path
    if not run.is_dir():
        return f"the run folder {run} is gone: nothing is left to resume"
    try:
        newest = folder.resume_point()
    except (ConfigError, ValueError, OSError):
        newest = None
    if newest is None:
        return f"{run} holds no complete checkpoint: nothing is left to resume"
    return (
        f"the checkpoint of step {newest.num_timesteps} is intact: train.py --resume {run} "
        "continues from it"
    )


def _previous_sessions(run_dir: Path) -> list[dict[str, Any]]:
    """meta.json of the earlier sessions, oldest first (none if the file is missing).

    Raises:
        ConfigError: meta.json is unreadable, or its ``history`` is not a list of sessions.
    """
    path = run_dir / "meta.json"
    if not path.exists():
        return []
    old = load_json(path, what="run metadata", error=ConfigError)
    history = old.get("history", []) if isinstance(old, dict) else None
    if not isinstance(history, list) or not all(isinstance(h, dict) for h in history):
        raise ConfigError(
            f"{path}: history = {history!r} is invalid; valid: a list of earlier sessions "
            "(mappings)"
        )
    assert isinstance(old, dict)
    old.pop("history", None)
    return [*history, old]


@contextlib.contextmanager
def stop_on_signals(target: Any, doing: str = "") -> Iterator[None]:
    """Ctrl-C and SIGTERM ask ``target`` to stop (``target.request_stop(signum)``, which a
    training session and a sweep worker both have) and print that it (``doing``, if named)
    stops after the current step; a second signal raises KeyboardInterrupt at once. The
    previous handlers are back on exit."""

    def on_signal(signum, frame):
        if target.stop_signal is not None:
            raise KeyboardInterrupt  # second signal: stop at once
        target.request_stop(signum)
        print(
            f"\n{signal.Signals(signum).name}: stopping {doing + ' ' if doing else ''}after this "
            "step and saving "
            "(again to stop at once without saving)",
            file=sys.stderr,
        )

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
