"""Callbacks of the training runs (`planners.rl.train`): progress bar, rolling training
statistics, periodic checkpoints, and the learning-curve row after each evaluation."""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from planners.rl.wrappers import ShapedReward

if TYPE_CHECKING:
    from planners.rl.train import TrainingRun


class TqdmProgress(BaseCallback):
    """A plain-tqdm progress bar (SB3's own needs `rich`, which the rl extra lacks)."""

    def __init__(self, total: int) -> None:
        super().__init__()
        self.total = total
        self.bar: tqdm | None = None

    def _on_training_start(self) -> None:
        self.bar = tqdm(total=self.total, initial=self.model.num_timesteps, mininterval=10.0)

    def _on_step(self) -> bool:
        assert self.bar is not None
        self.bar.n = min(self.model.num_timesteps, self.total)
        self.bar.refresh() if self.bar.n >= self.total else self.bar.update(0)
        return True

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


class TrainStats(BaseCallback):
    """Rolling success rate and env return of the last `window` training episodes."""

    def __init__(self, window: int = 100) -> None:
        super().__init__()
        self.episodes: deque[dict[str, Any]] = deque(maxlen=window)
        self.count = 0

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
            if done and "episode_stats" in info:
                self.episodes.append(info["episode_stats"])
                self.count += 1
        return True


class Checkpointer(BaseCallback):
    """Every `freq` env steps: model_<steps>.zip, last_model.zip (+ SAC's replay buffer)."""

    def __init__(self, run: TrainingRun, freq: int) -> None:
        super().__init__()
        self.run, self.freq, self._next = run, freq, 0

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self._next:
            self._next += self.freq
            self.run.save_checkpoint(self.model)
        return True


class CurveWriter(BaseCallback):
    """After each evaluation (EvalCallback's callback_after_eval): a row of curve.csv."""

    def __init__(self, run: TrainingRun, eval_log: ShapedReward, restart, stats: TrainStats):
        super().__init__()
        self.run, self.eval_log, self.restart, self.stats = run, eval_log, restart, stats

    def _on_step(self) -> bool:
        eps = self.eval_log.episode_log
        # evaluate_policy's final auto-reset starts an extra episode; the cycle restarts here
        self.eval_log.clear_log()
        self.restart()
        train = list(self.stats.episodes)
        row = {
            "timesteps": self.model.num_timesteps,
            "wall_time_s": round(self.run.elapsed(), 1),
            "eval_success_rate": np.mean([e["is_success"] for e in eps]) if eps else np.nan,
            "eval_collision_rate": np.mean([e["collision"] for e in eps]) if eps else np.nan,
            "eval_mean_env_return": np.mean([e["env_return"] for e in eps]) if eps else np.nan,
            "eval_mean_shaped_return": np.mean([e["shaped_return"] for e in eps])
            if eps
            else np.nan,
            "eval_mean_length": np.mean([e["length"] for e in eps]) if eps else np.nan,
            "train_success_rate": np.mean([e["is_success"] for e in train]) if train else np.nan,
            "train_mean_env_return": np.mean([e["env_return"] for e in train]) if train else np.nan,
            "train_episodes": self.stats.count,
        }
        self.run.state["train_episodes"] = self.stats.count
        self.run.append_curve(row)
        parent = self.parent
        if parent is not None:
            self.run.state["best_mean_reward"] = float(parent.best_mean_reward)
        return True
