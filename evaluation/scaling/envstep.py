"""Env step time against obstacle count and lidar rays (the PyBullet env).

Each level builds the env, resets it with a seed, steps it a few times to warm up, then
times `repeats` runs of `steps` steps with small random velocity actions (seeded),
keeping each step's wall-clock and process CPU time (ms; one decision = 24 physics
steps at 240 Hz plus one lidar scan). A level is written to `<out>/<label>.json` when
done and skipped when that file exists, so an interrupted run resumes.

`backend` names the env family; only "pybullet" (`gym.make("ShGym/...")`) exists. A
batched env plugs in as another entry of `BACKENDS` (a function (scenario, kwargs) ->
env with the Gymnasium single-env API, or a wrapper timing one batch step per call).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.results_io import atomic_write_text, safe_name


def _make_pybullet(scenario: str, kwargs: dict[str, Any]):
    import gymnasium as gym

    import sh_gym  # noqa: F401  (registers the ids)

    return gym.make(f"ShGym/{scenario}-v1", **kwargs)


BACKENDS = {"pybullet": _make_pybullet}


@dataclass(frozen=True)
class EnvLevel:
    """One env-step measurement: scenario family, density (its unit), lidar rays, backend."""

    scenario: str
    density: float | None
    n_rays: int
    backend: str = "pybullet"

    @property
    def label(self) -> str:
        d = "default" if self.density is None else f"{self.density:g}"
        return safe_name(f"{self.backend}_{self.scenario}_d{d}_r{self.n_rays}")


def measure(level: EnvLevel, steps: int, repeats: int, seed: int = 0) -> dict[str, Any]:
    """Per-step wall and CPU times (ms) of `repeats` x `steps` env steps, and reset times."""
    from sh_gym.sim.lidar import LidarConfig

    if level.backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {level.backend!r}")
    kwargs: dict[str, Any] = {"lidar": LidarConfig(n_rays=level.n_rays)}
    if level.density is not None:
        kwargs["density"] = level.density
    env = BACKENDS[level.backend](level.scenario, kwargs)
    rng = np.random.default_rng(seed)
    wall, cpu, reset_ms = [], [], []
    n_obstacles = 0
    try:
        env.reset(seed=seed)
        for _ in range(5):  # warm-up (first-call allocations)
            env.step(_action(rng))
        for r in range(repeats):
            t0 = time.perf_counter()
            env.reset(seed=seed + r)
            reset_ms.append(1e3 * (time.perf_counter() - t0))
            n_obstacles = len(env.unwrapped.planner_interface().obstacles)
            for _ in range(steps):
                a = _action(rng)
                w0, c0 = time.perf_counter(), time.process_time()
                _, _, terminated, truncated, _ = env.step(a)
                wall.append(1e3 * (time.perf_counter() - w0))
                cpu.append(1e3 * (time.process_time() - c0))
                if terminated or truncated:
                    env.reset(seed=seed + r)
    finally:
        env.close()
    return {
        "scenario": level.scenario,
        "density": level.density,
        "n_rays": level.n_rays,
        "backend": level.backend,
        "n_obstacles": n_obstacles,
        "steps": len(wall),
        "step_wall_ms": _stats(wall),
        "step_cpu_ms": _stats(cpu),
        "reset_ms": _stats(reset_ms),
    }


def _action(rng: np.random.Generator) -> np.ndarray:
    # slow random velocities: the drone stays near its start, away from most obstacles
    return rng.uniform(-0.2, 0.2, 4).astype(np.float32)


def _stats(v: list[float]) -> dict[str, float]:
    a = np.asarray(v, dtype=float)
    return {
        "p50": float(np.percentile(a, 50)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
        "mean": float(a.mean()),
    }


def run_levels(
    levels: list[EnvLevel], out_dir: str | Path, steps: int, repeats: int, log=print
) -> list[dict[str, Any]]:
    """Measure every level not yet in `out_dir` (one JSON each); return all results."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for lv in levels:
        path = out / f"{lv.label}.json"
        if path.is_file():
            results.append(json.loads(path.read_text()))
            continue
        res = measure(lv, steps, repeats)
        atomic_write_text(path, json.dumps(res, indent=1) + "\n")
        log(f"env step {lv.label}: {res['step_wall_ms']['p50']:.2f} ms p50")
        results.append(res)
    return results


def load_levels(out_dir: str | Path) -> list[dict[str, Any]]:
    """Every env-step result saved under `out_dir`."""
    return [json.loads(p.read_text()) for p in sorted(Path(out_dir).glob("*.json"))]
