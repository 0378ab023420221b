"""Training callbacks: reward terms to tensorboard, normalization statistics with the best model."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecNormalize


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


class BestStatsSaver(BaseCallback):
    """Saves the normalization statistics next to ``best/best_model.zip`` whenever the
    evaluation callback writes a new best model (a normalized model is useless without them)."""

    def __init__(self, run_dir: Path) -> None:
        super().__init__()
        self.best = Path(run_dir) / "best" / "best_model.zip"
        self._mtime: int | None = None

    def _on_step(self) -> bool:
        if self.best.is_file():
            mtime = self.best.stat().st_mtime_ns
            if mtime != self._mtime:
                self._mtime = mtime
                env = self.model.get_env()
                if isinstance(env, VecNormalize):
                    env.save(str(self.best.parent / "vecnormalize.pkl"))
        return True
