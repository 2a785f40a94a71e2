"""Training on the batched backend (`RunSpec.backend = "batched"`): the learn loop with its
callbacks, held-out evaluation on the batched backend for the learning curve, the best
model, and the curriculum of scenario weights."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList

from planners.rl.batched import evaluate_batched
from planners.rl.callbacks import Checkpointer, TqdmProgress, TrainStats

if TYPE_CHECKING:
    from planners.rl.train import TrainingRun


def train_batched(run: TrainingRun, env, pairs):
    """Train (or resume) `run` on the batched vec env `env`; evaluate on `pairs`."""
    spec = run.spec
    model = run.build_model(env)
    stats = TrainStats(window=max(100, 4 * spec.n_envs))
    stats.count = int(run.state.get("train_episodes", 0))
    callbacks = [stats, BatchedEval(run, pairs, stats, spec.eval_freq),
                 Checkpointer(run, spec.checkpoint_freq)]  # fmt: skip
    if spec.curriculum:
        callbacks.append(Curriculum(env, spec.scenarios, spec.curriculum))
    if spec.progress:
        callbacks.append(TqdmProgress(spec.timesteps))
    remaining = spec.timesteps - int(model.num_timesteps)
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=CallbackList(callbacks),
                        reset_num_timesteps=False, tb_log_name=spec.algo)  # fmt: skip
        run.save_checkpoint(model)
    finally:
        env.close()
    return model


class BatchedEval(BaseCallback):
    """Every `freq` env steps: `evaluate_batched` on the held-out `pairs`, a row of the
    run's curve.csv (overall and per-scenario success and collision rates, train-episode
    rates, wall and CPU time) and, when success minus collision rate is at least the best
    so far, best/best_model.zip with its JSON."""

    def __init__(self, run, pairs, stats, freq: int) -> None:
        super().__init__()
        self.run, self.pairs, self.stats, self.freq = run, list(pairs), stats, int(freq)
        self._next = 0

    def _on_training_start(self) -> None:
        self._next = (self.model.num_timesteps // self.freq + 1) * self.freq

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self._next:
            self._next += self.freq
            self.evaluate()
        return True

    def evaluate(self) -> dict[str, Any]:
        run, spec = self.run, self.run.spec
        rows = evaluate_batched(self.model, self.pairs, run.cfg.obs, spec.env_kwargs,
                                spec.num_threads)  # fmt: skip
        train = list(self.stats.episodes)
        row: dict[str, Any] = {
            "timesteps": int(self.model.num_timesteps),
            "wall_time_s": round(run.elapsed(), 1),
            "cpu_time_s": round(run.cpu_elapsed(), 1),
            **_rates("eval", rows),
            "eval_mean_env_return": _mean([r["env_return"] for r in rows]),
            "eval_mean_length": _mean([r["length"] for r in rows]),
            **_rates("train", train),
            "train_mean_env_return": _mean([e["env_return"] for e in train]),
            "train_episodes": self.stats.count,
        }
        for name in spec.scenarios:
            row.update(_rates(f"eval_{name}", [r for r in rows if r["scenario"] == name]))
            row.update(_rates(f"train_{name}", [e for e in train if e["scenario"] == name]))
        run.state["train_episodes"] = self.stats.count
        score = row["eval_success_rate"] - row["eval_collision_rate"]
        best = run.state.get("best_score")
        if best is None or score >= best:
            run.state["best_score"] = float(score)
            run.save_model(self.model, run.out / "best" / "best_model.zip", last_eval=row)
        run.append_curve(row)
        return row


class Curriculum(BaseCallback):
    """Switches the batched env's `ScenarioMix` weights at the curriculum's start steps."""

    def __init__(self, vec_env, names, stages) -> None:
        super().__init__()
        self.vec_env, self.names, self.stages = vec_env, tuple(names), tuple(stages)
        self._current: tuple[float, ...] | None = None

    def _apply(self) -> None:

        t = self.model.num_timesteps
        weights = [w for start, w in self.stages if start <= t]
        if weights and weights[-1] != self._current:
            self._current = weights[-1]
            mix = self.vec_env.vec.scenario_mix.with_weights(self._current)
            self.vec_env.vec.set_scenario_mix(mix)

    def _on_training_start(self) -> None:
        self._apply()

    def _on_step(self) -> bool:
        self._apply()
        return True


def _mean(values) -> float:
    return float(np.mean(values)) if len(values) else float("nan")


def _rates(prefix: str, episodes) -> dict[str, float]:
    return {
        f"{prefix}_success_rate": _mean([bool(e["is_success"]) for e in episodes]),
        f"{prefix}_collision_rate": _mean([bool(e["collision"]) for e in episodes]),
    }
