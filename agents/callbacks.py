"""Training callbacks: reward terms to tensorboard; evaluations (with the evaluation's pitch
metrics, from :mod:`aerobat_gym.metrics`), checkpoints and stops."""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import sync_envs_normalization, unwrap_vec_normalize

from aerobat_gym.metrics import (
    SETTLED_FROM_S,
    judged_error,
    samples_per_beat,
    settled_rmse,
    wingbeat_rmse,
)
from agents.runs import EvalState


class RewardTermsCallback(BaseCallback):
    """Logs the mean of every ``reward_<term>`` info entry (the env's reward decomposition),
    the share of clipped actions and the termination reasons, once per rollout."""

    def __init__(self) -> None:
        super().__init__()
        self._sums: dict[str, float] = defaultdict(float)
        self._count = 0
        self._reasons: dict[str, int] = defaultdict(int)

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            for key, value in info.items():
                if key.startswith("reward_"):
                    self._sums[key] += float(value)
                elif key == "action_clipped":
                    self._sums["action_clipped"] += float(value)
            reason = info.get("termination_reason")
            if reason:
                self._reasons[str(reason)] += 1
            self._count += 1
        return True

    def _on_rollout_end(self) -> None:
        if self._count:
            for key, total in self._sums.items():
                self.logger.record(f"reward_terms/{key}", total / self._count)
            for reason, n in self._reasons.items():
                self.logger.record(f"terminations/{reason}", n)
        self._sums.clear()
        self._reasons.clear()
        self._count = 0


class PitchEpisodes:
    """The wingbeat-mean pitch RMSE and survival of the episodes SB3's ``evaluate_policy`` runs
    on an Aerobat VecEnv, computed as ``evaluate.py`` computes them (:mod:`aerobat_gym.metrics`:
    the error from the reset on, a terminated episode charged at the limit to full length).

    Pass it as ``evaluate_policy(..., callback=PitchEpisodes(venv))``; the results are in
    :attr:`rmse` (rad), :attr:`rmse_settled` (rad, the settled window after
    :data:`~aerobat_gym.metrics.SETTLED_FROM_S`) and :attr:`survived`, one entry per finished
    episode.

    Args:
        venv: the evaluation VecEnv (an :class:`~agents.vec_env.AerobatSB3VecEnv`, possibly
            under VecMonitor / VecNormalize / VecFrameStack).
    """

    def __init__(self, venv) -> None:
        self._base = venv.unwrapped  # its reset_infos hold each episode's first sample
        batch = self._base.venv.unwrapped
        self.samples_per_beat = samples_per_beat(
            1.0 / batch.sim.params.crank.freq_hz, batch.control_dt
        )
        self.episode_samples = batch.max_episode_steps + 1
        self.error_limit = batch.task.pitch_error_limit
        self.control_dt = batch.control_dt
        self._errors: dict[int, list[float]] = {}
        self.rmse: list[float] = []
        self.rmse_settled: list[float] = []
        self.survived: list[bool] = []

    def _reset_error(self, i: int) -> list[float]:
        return [float(self._base.reset_infos[i]["pitch_error"])]

    def __call__(self, local_vars: dict[str, Any], global_vars: dict[str, Any]) -> None:
        i, info = int(local_vars["i"]), local_vars["info"]
        # the first step of row i: its reset sample (a row done on its very first step has
        # already been reset; none of these tasks ends that fast)
        errors = self._errors.get(i) or self._reset_error(i)
        errors.append(float(info["pitch_error"]))
        if local_vars["done"]:
            survived = bool(info.get("TimeLimit.truncated", False))
            err = judged_error(
                np.asarray(errors),
                episode_samples=self.episode_samples,
                survived=survived,
                error_limit=self.error_limit,
            )
            self.rmse.append(wingbeat_rmse(err, self.samples_per_beat))
            self.rmse_settled.append(
                settled_rmse(err, self.samples_per_beat, self.control_dt, SETTLED_FROM_S)
            )
            self.survived.append(survived)
            errors = self._reset_error(i)  # same-step autoreset: the next episode's reset
        self._errors[i] = errors


def evaluation_line(
    step: int,
    rewards: Sequence[float] | np.ndarray,
    rmse: Sequence[float],
    survived: Sequence[bool],
    fps: float,
    best: bool = False,
    rmse_settled: Sequence[float] | None = None,
) -> str:
    """The console line of one evaluation during training.

    Args:
        step: the step counter at the evaluation.
        rewards: each episode's return.
        rmse: each episode's wingbeat-mean pitch RMSE (rad; shown in degrees).
        survived: whether each episode ran to its time limit.
        fps: environment steps per second of this session so far (evaluations included).
        best: the best mean return of the run so far.
        rmse_settled: each episode's settled-window RMSE (rad), shown after the whole
            episode's when given.
    """
    r = np.asarray(rewards, dtype=float)
    return (
        f"eval step {step}: return {r.mean():.2f} +/- {r.std():.2f} ({r.size} episode"
        f"{'' if r.size == 1 else 's'}), "
        f"pitch RMSE {np.degrees(np.mean(rmse)):.2f} deg (wingbeat mean"
        + (
            f"; {np.degrees(np.mean(rmse_settled)):.2f} settled"
            if rmse_settled is not None and len(rmse_settled)
            else ""
        )
        + f"), survival {int(np.sum(survived))}/{len(survived)}, {fps:.0f} steps/s"
        + ("  (new best)" if best else "")
    )


class RunCallback(BaseCallback):
    """Evaluations, checkpoints and clean stops of a training run (see :mod:`agents.runs`).

    At each rollout boundary (the start of a rollout, after PPO's update) it evaluates when the
    step counter has crossed a multiple of ``eval_freq`` since the last boundary, and
    checkpoints when it has crossed one of ``checkpoint_freq`` (so a resumed run keeps the
    schedule of an uninterrupted one), committing a checkpoint after every evaluation. A
    checkpoint thus always holds the policy it scored and every step it counts. Every
    evaluation runs the same episodes (the eval env is reseeded with ``eval_seed``), so scores
    compare across evaluations and resumes. Training ends at the first step past ``stop_at``
    or, after :meth:`request_stop`, at the next step; :attr:`boundary_step` and
    :attr:`boundary_stats` are then the last boundary's, which the session commits.

    Args:
        eval_env: the evaluation VecEnv, wrapped as the training one is (VecNormalize,
            VecFrameStack).
        eval_state: the history and best score, carried over from the resumed checkpoint.
        commit: saves a checkpoint of the model (with ``eval_state``) now.
        start_step: the step counter training starts from.
        stop_at: the budget (a rollout boundary).
        stats_now: the normalization statistics now (None without normalization).
        report: called with each evaluation's console line (:func:`evaluation_line`).
    """

    def __init__(
        self,
        eval_env,
        eval_state: EvalState,
        commit,
        *,
        eval_freq: int,
        eval_episodes: int,
        eval_seed: int,
        checkpoint_freq: int,
        start_step: int,
        stop_at: int,
        stats_now=lambda: None,
        report=None,
    ) -> None:
        super().__init__()
        self.eval_env = eval_env
        self.eval_state = eval_state
        self.commit = commit
        self.eval_freq = int(eval_freq)
        self.eval_episodes = int(eval_episodes)
        self.eval_seed = int(eval_seed)
        self.checkpoint_freq = int(checkpoint_freq)
        self.stop_at = int(stop_at)
        self.stats_now = stats_now
        self.report = report
        self._start_step = int(start_step)
        self._t0 = time.perf_counter()
        self._last = int(start_step)
        self.boundary_step = int(start_step)
        self.boundary_stats: Any = None
        self.stop_requested = False

    def request_stop(self) -> None:
        self.stop_requested = True

    @staticmethod
    def _crossed(last: int, now: int, every: int) -> bool:
        return every > 0 and now // every > last // every

    def _on_rollout_start(self) -> None:
        last, now = self._last, int(self.model.num_timesteps)
        self._last = now
        if self._crossed(last, now, self.eval_freq):
            self._evaluate(now)
            self.commit()
        elif self._crossed(last, now, self.checkpoint_freq):
            self.commit()
        self.boundary_step, self.boundary_stats = now, self.stats_now()

    def _on_step(self) -> bool:
        return not self.stop_requested and int(self.num_timesteps) <= self.stop_at

    def _evaluate(self, step: int) -> None:
        # VecNormalize may sit under VecFrameStack (agents.frame_stack)
        if unwrap_vec_normalize(self.eval_env) is not None:
            sync_envs_normalization(self.training_env, self.eval_env)
        self.eval_env.seed(self.eval_seed)
        pitch = PitchEpisodes(self.eval_env)
        rewards, lengths = evaluate_policy(
            self.model,
            self.eval_env,
            n_eval_episodes=self.eval_episodes,
            deterministic=True,
            return_episode_rewards=True,
            callback=pitch,
        )
        best = self.eval_state.add(step, rewards, lengths)
        if self.report is not None:
            fps = (step - self._start_step) / max(time.perf_counter() - self._t0, 1e-9)
            returns = np.atleast_1d(np.asarray(rewards, dtype=float))
            self.report(
                evaluation_line(
                    step, returns, pitch.rmse, pitch.survived, fps, best, pitch.rmse_settled
                )
            )
        self.logger.record("eval/mean_reward", float(np.mean(rewards)))
        self.logger.record("eval/mean_ep_length", float(np.mean(lengths)))
        self.logger.record("eval/pitch_rmse_wingbeat_deg", float(np.degrees(np.mean(pitch.rmse))))
        self.logger.record(
            "eval/pitch_rmse_settled_deg", float(np.degrees(np.mean(pitch.rmse_settled)))
        )
        self.logger.record("eval/survival", float(np.mean(pitch.survived)))
        self.logger.record("eval/best_mean_reward", self.eval_state.best_mean_reward)
        self.logger.dump(step)
