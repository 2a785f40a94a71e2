"""Training runs for PPO and SAC, resumable, with evaluation and a learning curve.

A run lives in one directory `out/`:

    out/run.json              algo, scenarios, env kwargs, seed, config, elapsed time, best
    out/last_model.zip        the latest model (written at every checkpoint and at the end)
    out/last_replay_buffer.pkl  SAC only: its replay buffer, beside the model
    out/checkpoints/model_<steps>.zip   periodic checkpoints
    out/best/best_model.zip   EvalCallback's best model on held-out seeds
    out/checkpoints/model_<steps>.json  beside each checkpoint (and last_model.json,
                              best/best_model.json): algorithm, config, steps, wall and
                              CPU time, seeds, scenarios, backend, git commit
    out/curve.csv             one row per evaluation; appended across resumes
    out/tb/                   TensorBoard logs (optional)

Backends (`RunSpec.backend`): "pybullet" trains on `n_envs` PyBullet envs (SubprocVecEnv)
with `EvalCallback` on the PyBullet env; "batched" trains on one `DroneNavVectorEnv` of
`n_envs` worlds drawing each episode's scenario from a `ScenarioMix` of `scenarios`
(`scenario_weights`, optionally a `curriculum` of weight stages), in this process, and
evaluates on the batched backend on the same held-out seeds (`planners.rl.batched`).

`train(...)` with an `out` that already holds `last_model.zip` resumes: SB3 `load`, the
replay buffer for SAC, and `learn(remaining, reset_num_timesteps=False)`, so `timesteps`
is the total target of the run, and calling the same command again with a larger
`timesteps` continues it.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import CallbackList, EvalCallback
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv

from planners.rl.callbacks import Checkpointer, CurveWriter, TqdmProgress, TrainStats
from planners.rl.config import (
    AlgoConfig,
    ObsConfig,
    PPOConfig,
    SACConfig,
    config_from_dict,
    config_to_dict,
)
from planners.rl.policy import policy_class, policy_kwargs
from planners.rl.wrappers import (
    EVAL_SEED_BASE,
    TRAIN_SEED_HIGH,
    TRAIN_SEED_LOW,
    MixedScenarioEnv,
    ShapedReward,
    eval_pairs,
    make_learning_env,
)

ALGOS = {"ppo": PPO, "sac": SAC}
BACKENDS = ("pybullet", "batched")
CURVE_FIELDS = (
    "timesteps", "wall_time_s", "eval_success_rate", "eval_collision_rate",
    "eval_mean_env_return", "eval_mean_shaped_return", "eval_mean_length",
    "train_success_rate", "train_mean_env_return", "train_episodes",
)  # fmt: skip


@dataclass(frozen=True)
class RunSpec:
    """What a training run trains on. timesteps: total env steps (all envs together).

    backend: "pybullet" or "batched" (see the module docstring); n_envs: envs (pybullet)
    or worlds (batched). scenario_weights: one weight per scenario (batched only; None:
    equal). curriculum: ((start_step, weights), ...) stages in increasing start_step;
    from each start_step on, new episodes draw with its weights (batched only).
    num_threads: numba threads of the batched env (1 leaves the other core free).
    init_from: a checkpoint (.zip) whose weights start a new run; a resumed run ignores it.
    contact_margin: m (batched only): training worlds count a distance <= it from an
    obstacle as a collision (`sh_gym.batched.DroneNavVectorEnv`); 0 is the exact contact.
    Training-time evaluations stay exact.
    failure_replay: probability in [0, 1) (batched only) that a new training episode
    re-flies one of the last 256 that collided (`planners.rl.replay.FailureReplayMix`).
    """

    algo: str
    scenarios: tuple[str, ...]
    timesteps: int
    out: Path
    n_envs: int = 1
    seed: int = 0
    env_kwargs: dict[str, dict[str, Any]] = field(default_factory=dict)
    eval_freq: int = 10_000  # env steps between evaluations
    n_eval_seeds: int = 8  # per scenario, seeds EVAL_SEED_BASE + i
    checkpoint_freq: int = 25_000  # env steps between checkpoints
    tensorboard: bool = False
    progress: bool = True
    backend: str = "pybullet"
    scenario_weights: tuple[float, ...] | None = None
    curriculum: tuple[tuple[int, tuple[float, ...]], ...] = ()
    num_threads: int = 1
    init_from: Path | None = None
    contact_margin: float = 0.0
    failure_replay: float = 0.0

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {sorted(ALGOS)}, got {self.algo!r}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {list(BACKENDS)}, got {self.backend!r}")
        if self.backend != "batched" and (self.scenario_weights or self.curriculum):
            raise ValueError("scenario_weights and curriculum need backend='batched'")
        object.__setattr__(self, "contact_margin", float(self.contact_margin))
        if not (self.contact_margin >= 0.0 and math.isfinite(self.contact_margin)):
            raise ValueError(f"contact_margin must be >= 0 m, got {self.contact_margin!r}")
        if self.contact_margin and self.backend != "batched":
            raise ValueError("contact_margin needs backend='batched'")
        object.__setattr__(self, "failure_replay", float(self.failure_replay))
        if not 0.0 <= self.failure_replay < 1.0:
            raise ValueError(f"failure_replay must be in [0, 1), got {self.failure_replay!r}")
        if self.failure_replay and self.backend != "batched":
            raise ValueError("failure_replay needs backend='batched'")
        if self.scenario_weights is not None:
            w = tuple(float(x) for x in self.scenario_weights)
            if len(w) != len(self.scenarios):
                raise ValueError(
                    f"scenario_weights needs one weight per scenario {list(self.scenarios)}, "
                    f"got {list(w)}"
                )
            object.__setattr__(self, "scenario_weights", w)
        stages = tuple((int(t), tuple(float(x) for x in w)) for t, w in self.curriculum)
        starts = [t for t, _ in stages]
        if starts != sorted(set(starts)) or any(len(w) != len(self.scenarios) for _, w in stages):
            raise ValueError(
                "curriculum must be (start_step, weights) stages with increasing start_step "
                f"and one weight per scenario {list(self.scenarios)}, got {self.curriculum!r}"
            )
        object.__setattr__(self, "curriculum", stages)
        if not self.scenarios:
            raise ValueError("scenarios must name at least one scenario")
        names = ("timesteps", "n_envs", "eval_freq", "n_eval_seeds", "checkpoint_freq")
        for name in names + ("num_threads",):
            if int(getattr(self, name)) <= 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        object.__setattr__(self, "out", Path(self.out))
        if self.init_from is not None:
            object.__setattr__(self, "init_from", Path(self.init_from))
            if not self.init_from.is_file():
                raise ValueError(f"init_from: no checkpoint at {self.init_from}")
        object.__setattr__(self, "scenarios", tuple(self.scenarios))


def _env_factory(spec: RunSpec, cfg: AlgoConfig, pairs=None):
    def make():
        env = make_learning_env(spec.scenarios, cfg.obs, cfg.reward, spec.env_kwargs, pairs)
        return Monitor(env, info_keywords=("is_success",))

    return make


def make_vec_env(spec: RunSpec, cfg: AlgoConfig) -> VecEnv:
    """n_envs training envs: SubprocVecEnv for n_envs > 1, DummyVecEnv otherwise; with
    backend "batched" one `BatchedLearningVecEnv` of n_envs worlds."""
    if spec.backend == "batched":
        from planners.rl.batched import make_batched_vec_env

        weights = spec.curriculum[0][1] if spec.curriculum else spec.scenario_weights
        return make_batched_vec_env(spec.scenarios, spec.n_envs, cfg.obs, cfg.reward,
                                    spec.env_kwargs, weights, spec.num_threads,
                                    spec.contact_margin, spec.failure_replay)  # fmt: skip
    fns = [_env_factory(spec, cfg) for _ in range(spec.n_envs)]
    return SubprocVecEnv(fns) if spec.n_envs > 1 else DummyVecEnv(fns)


class TrainingRun:
    """A resumable run directory; see the module docstring for its layout."""

    def __init__(self, spec: RunSpec, cfg: AlgoConfig | None = None) -> None:
        self.spec = spec
        self.out = spec.out
        state_path = self.out / "run.json"
        if state_path.exists():
            self.state = json.loads(state_path.read_text())
            if self.state["algo"] != spec.algo:
                raise ValueError(f"{self.out} holds a {self.state['algo']} run, not {spec.algo}")
            saved_cfg = config_from_dict(spec.algo, self.state["config"])
            if cfg is not None and cfg != saved_cfg:
                raise ValueError(f"{self.out} was trained with a different config; use a new --out")
            self.cfg = saved_cfg
        else:
            init = _init_meta(spec.init_from, spec.algo) if spec.init_from else None
            if cfg is None and init is not None and init.get("config"):
                cfg = config_from_dict(spec.algo, init["config"])
            self.cfg = cfg or (PPOConfig() if spec.algo == "ppo" else SACConfig())
            self.state = {
                "algo": spec.algo,
                "scenarios": list(spec.scenarios),
                "env_kwargs": spec.env_kwargs,
                "seed": spec.seed,
                "n_envs": spec.n_envs,
                "backend": spec.backend,
                "scenario_weights": spec.scenario_weights,
                "curriculum": [[t, list(w)] for t, w in spec.curriculum],
                "contact_margin": spec.contact_margin,
                "failure_replay": spec.failure_replay,
                "config": config_to_dict(self.cfg),
                "training_time_s": 0.0,
                "cpu_time_s": 0.0,
                "timesteps": 0,
                "best_mean_reward": None,
                "sessions": 0,
            }
            if init is not None:
                self.state["init_from"] = {k: v for k, v in init.items() if k != "config"}
        if self.state.get("backend", "pybullet") != spec.backend:
            raise ValueError(
                f"{self.out} holds a {self.state.get('backend', 'pybullet')!r} run, "
                f"not {spec.backend!r}; use a new --out"
            )
        for name, unit in (("contact_margin", " m"), ("failure_replay", "")):
            saved, asked = float(self.state.get(name, 0.0)), getattr(spec, name)
            if saved != asked:
                raise ValueError(
                    f"{self.out} was trained with {name} {saved}{unit}, not {asked}{unit}; "
                    "use a new --out"
                )
        self._t0, self._c0 = time.monotonic(), time.process_time()
        self._time_before = float(self.state["training_time_s"])
        self._cpu_before = float(self.state.get("cpu_time_s", 0.0))

    @property
    def last_model(self) -> Path:
        return self.out / "last_model.zip"

    @property
    def replay_buffer(self) -> Path:
        return self.out / "last_replay_buffer.pkl"

    def elapsed(self) -> float:
        """Wall time of the run (s), all sessions together."""
        return self._time_before + time.monotonic() - self._t0

    def cpu_elapsed(self) -> float:
        """CPU time of the training process (s, all threads), all sessions together."""
        return self._cpu_before + time.process_time() - self._c0

    def write_state(self, model=None) -> None:
        if model is not None:
            self.state["timesteps"] = int(model.num_timesteps)
        self.state["training_time_s"] = round(self.elapsed(), 1)
        self.state["cpu_time_s"] = round(self.cpu_elapsed(), 1)
        self.out.mkdir(parents=True, exist_ok=True)
        tmp = self.out / "run.json.tmp"
        tmp.write_text(json.dumps(self.state, indent=2))
        os.replace(tmp, self.out / "run.json")

    def save_checkpoint(self, model) -> None:
        self.save_model(model, self.out / "checkpoints" / f"model_{model.num_timesteps}.zip")
        self.save_model(model, self.last_model)
        if isinstance(model, SAC):
            model.save_replay_buffer(self.replay_buffer)
        self.write_state(model)

    def save_model(self, model, path: Path, last_eval: dict[str, Any] | None = None) -> None:
        """`model` to `path` (.zip) and its JSON beside it (`checkpoint_meta`)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        model.save(path)
        meta = self.checkpoint_meta(model)
        if last_eval is not None:
            meta["eval"] = {k: _plain(v) for k, v in last_eval.items()}
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(meta, indent=2) + "\n")
        os.replace(tmp, path.with_suffix(".json"))

    def checkpoint_meta(self, model) -> dict[str, Any]:
        """What a checkpoint's JSON holds: algorithm, config, steps, wall and CPU time (s),
        seeds (training seed, held-out evaluation seeds), scenarios, backend, code version."""
        from planners.rl.export import git_commit

        spec = self.spec
        return {
            "algorithm": spec.algo,
            "config": self.state["config"],
            "steps": int(model.num_timesteps),
            "training_time_s": round(self.elapsed(), 1),
            "cpu_time_s": round(self.cpu_elapsed(), 1),
            "seed": spec.seed,
            "train_seeds": f"per episode, drawn in [{TRAIN_SEED_LOW}, {TRAIN_SEED_HIGH})",
            "eval_seeds": f"{EVAL_SEED_BASE}-{EVAL_SEED_BASE + spec.n_eval_seeds - 1}",
            "scenarios": list(spec.scenarios),
            "scenario_weights": spec.scenario_weights,
            "curriculum": [[t, list(w)] for t, w in spec.curriculum],
            "contact_margin": spec.contact_margin,
            "failure_replay": spec.failure_replay,
            "env_kwargs": spec.env_kwargs,
            "backend": spec.backend,
            "n_envs": spec.n_envs,
            "sessions": self.state.get("sessions", 0),
            "init_from": self.state.get("init_from"),
            "git_commit": git_commit(),
        }

    def append_curve(self, row: dict[str, Any]) -> None:
        """A row of curve.csv: CURVE_FIELDS (pybullet) or the batched evaluation's keys."""
        path = self.out / "curve.csv"
        new = not path.exists()
        if new:
            fields = list(row)
        else:
            with path.open() as f:
                fields = next(csv.reader(f))
        with path.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            if new:
                w.writeheader()
            w.writerow({k: (f"{v:.4f}" if isinstance(v, float) else v) for k, v in row.items()})

    def build_model(self, env: VecEnv):
        algo_cls = ALGOS[self.spec.algo]
        tb = str(self.out / "tb") if self.spec.tensorboard else None
        if self.last_model.exists():
            model = algo_cls.load(self.last_model, env=env, device="cpu", tensorboard_log=tb)
            if isinstance(model, SAC) and self.replay_buffer.exists():
                model.load_replay_buffer(self.replay_buffer)
            # a fresh, reproducible seed per resume; SB3's load does not reseed the envs
            env.seed(self.spec.seed + int(model.num_timesteps))
            return model
        kwargs = policy_kwargs(self.cfg.policy, self.cfg.obs, self.spec.algo)
        if isinstance(self.cfg, PPOConfig):
            kwargs["log_std_init"] = self.cfg.log_std_init
        policy = policy_class(self.cfg.policy, self.spec.algo)
        model = algo_cls(policy, env, policy_kwargs=kwargs, seed=self.spec.seed, device="cpu",
                         tensorboard_log=tb, verbose=0, **self.cfg.sb3_kwargs())  # fmt: skip
        if self.spec.init_from is not None:
            _load_weights(model, self.spec.init_from, self.cfg)
            if isinstance(self.cfg, PPOConfig) and self.cfg.reset_log_std:
                with torch.no_grad():
                    model.policy.log_std.fill_(self.cfg.log_std_init)
            if isinstance(self.cfg, PPOConfig) and self.cfg.reset_optimizer:
                pol = model.policy
                pol.optimizer = pol.optimizer_class(
                    pol.parameters(), lr=model.lr_schedule(1.0), **pol.optimizer_kwargs
                )
        return model

    def train(self):
        """Train (or resume) up to `spec.timesteps` total env steps; returns the model."""
        spec = self.spec
        torch.set_num_threads(1)  # small nets; the cores are better spent on the envs
        self.out.mkdir(parents=True, exist_ok=True)
        self.state["sessions"] = int(self.state.get("sessions", 0)) + 1
        env = make_vec_env(spec, self.cfg)
        pairs = eval_pairs(
            spec.scenarios, range(EVAL_SEED_BASE, EVAL_SEED_BASE + spec.n_eval_seeds)
        )
        if spec.backend == "batched":
            from planners.rl.batched_train import train_batched

            return train_batched(self, env, pairs)
        eval_raw = _env_factory(spec, self.cfg, pairs)()
        eval_env = DummyVecEnv([lambda: eval_raw])
        model = self.build_model(env)
        stats = TrainStats()
        stats.count = int(self.state.get("train_episodes", 0))
        writer = CurveWriter(
            self,
            _find(eval_raw, ShapedReward),
            _find(eval_raw, MixedScenarioEnv).restart_cycle,
            stats,
        )
        # evaluation stays in-process (a fixed cycle of held-out seeds), whatever the training
        # vec env is; SB3 warns about the type mismatch, which is intended here
        warnings.filterwarnings("ignore", "Training and eval env are not of the same type")
        eval_cb = EvalCallback(
            eval_env,
            n_eval_episodes=len(pairs),
            eval_freq=max(spec.eval_freq // spec.n_envs, 1),
            best_model_save_path=str(self.out / "best"),
            callback_after_eval=writer,
            deterministic=True,
            verbose=0,
        )
        if self.state.get("best_mean_reward") is not None:
            eval_cb.best_mean_reward = float(self.state["best_mean_reward"])
        callbacks = [stats, eval_cb, Checkpointer(self, spec.checkpoint_freq)]
        if spec.progress:
            callbacks.append(TqdmProgress(spec.timesteps))
        remaining = spec.timesteps - int(model.num_timesteps)
        try:
            if remaining > 0:
                model.learn(
                    total_timesteps=remaining,
                    callback=CallbackList(callbacks),
                    reset_num_timesteps=False,
                    tb_log_name=spec.algo,
                )
            self.save_checkpoint(model)
        finally:
            env.close()
            eval_env.close()
        return model


def _init_meta(path: Path, algo: str) -> dict[str, Any]:
    """What run.json records of a fine-tuning run's initial checkpoint (and its config)."""
    meta = _init_meta_json(path)
    if meta.get("algorithm", algo) != algo:
        raise ValueError(f"init_from {path} holds a {meta['algorithm']} model, not {algo}")
    from stable_baselines3.common.save_util import load_from_zip_file

    data, _, _ = load_from_zip_file(path, device="cpu", load_data=True)
    return {"checkpoint": str(path), "steps": int(data.get("num_timesteps", 0)),
            "git_commit": meta.get("git_commit"), "config": meta.get("config")}  # fmt: skip


def _init_meta_json(path: Path) -> dict[str, Any]:
    """The JSON beside a checkpoint zip ({} if there is none)."""
    meta_path = path.with_suffix(".json")
    return json.loads(meta_path.read_text()) if meta_path.exists() else {}


def _load_weights(model, path: Path, cfg: AlgoConfig | None = None) -> None:
    """`path`'s parameters into `model`: every state dict SB3 saves (policy, optimisers),
    exactly matched, and its tensors (SAC's log_ent_coef), which `set_parameters` skips.

    If `cfg` (the new run's config) asks for a richer observation than the checkpoint's
    JSON records (a finer lidar image, added blocks), the first-layer weights are carried
    over by `planners.rl.transfer` and the optimisers start afresh (their moments have
    the old shapes)."""
    from stable_baselines3.common.save_util import load_from_zip_file, recursive_setattr

    _, params, variables = load_from_zip_file(path, device="cpu")
    saved = (_init_meta_json(path).get("config") or {}).get("obs")
    refine = cfg is not None and saved is not None and ObsConfig(**saved) != cfg.obs
    if refine:
        from planners.rl.transfer import refine_lidar_weights

        if cfg.policy.extractor != "mlp":
            raise ValueError(
                "init_from with a richer observation needs the mlp extractor, "
                f"not {cfg.policy.extractor!r}"
            )
        expected = model.policy.state_dict()
        params = {
            "policy": refine_lidar_weights(params["policy"], ObsConfig(**saved), cfg.obs, expected)
        }
    model.set_parameters(params, exact_match=not refine, device="cpu")
    for name, value in (variables or {}).items():
        if value is not None:
            recursive_setattr(model, f"{name}.data", value.data)


def _plain(v: Any) -> Any:
    """A JSON-able scalar (numpy scalars as Python numbers, NaN as None)."""
    v = v.item() if isinstance(v, np.generic) else v
    return None if isinstance(v, float) and not np.isfinite(v) else v


def _find(env, cls):
    """The first wrapper of type `cls` in a gymnasium wrapper chain."""
    while not isinstance(env, cls):
        if not hasattr(env, "env"):
            raise ValueError(f"no {cls.__name__} in the wrapper chain")
        env = env.env
    return env


def train(
    algo: str,
    scenarios: Sequence[str],
    timesteps: int,
    out: str | Path,
    cfg: AlgoConfig | None = None,
    **spec_kwargs: Any,
):
    """Train or resume a run; see `RunSpec` for the keyword arguments. Returns the model."""
    spec = RunSpec(
        algo=algo, scenarios=tuple(scenarios), timesteps=timesteps, out=Path(out), **spec_kwargs
    )
    return TrainingRun(spec, cfg).train()
