"""Env step time against obstacle count and lidar rays, PyBullet env and batched env.

Each level builds the env, resets it with a seed, steps it a few times to warm up (this
also excludes numba's JIT compile or cache load), then times `repeats` runs of `steps`
steps with small random velocity actions (seeded), keeping each call's wall-clock and
process CPU time (ms; one decision = 24 physics steps at 240 Hz plus one lidar scan per
world). A level is written to `<out>/<label>.json` when done and skipped when that file
exists, so an interrupted run resumes.

Backends (`BACKENDS`):
- "pybullet": `gym.make("ShGym/<scenario>-v1")`, one world (`worlds` must be 1).
- "batched": `gym.make_vec("ShGym/<scenario>-v1", num_envs=worlds,
  vectorization_mode="vector_entry_point")` (`sh_gym.batched`), on one numba thread so
  that process CPU time is the work done; worlds autoreset (next step) when they end.

`step_*_ms` is per call (one step of all worlds), `world_step_*_ms` the same divided by
`worlds` (the cost of one world's decision; equal to `step_*_ms` for one world).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.results_io import atomic_write_text, safe_name


def _make_pybullet(scenario: str, kwargs: dict[str, Any], worlds: int):
    import gymnasium as gym

    import sh_gym  # noqa: F401  (registers the ids)

    if worlds != 1:
        raise ValueError(f"EnvLevel.worlds must be 1 for the pybullet backend, got {worlds}")
    return gym.make(f"ShGym/{scenario}-v1", **kwargs)


def _make_batched(scenario: str, kwargs: dict[str, Any], worlds: int):
    import gymnasium as gym

    import sh_gym  # noqa: F401  (registers the ids)

    return gym.make_vec(
        f"ShGym/{scenario}-v1",
        num_envs=worlds,
        vectorization_mode="vector_entry_point",
        num_threads=1,
        **kwargs,
    )


BACKENDS = {"pybullet": _make_pybullet, "batched": _make_batched}


@dataclass(frozen=True)
class EnvLevel:
    """One env-step measurement: scenario family, density (its unit: /m^2 Forest, /m^3
    Clutter; None: the scenario's default), lidar rays, backend (`BACKENDS`), and the
    number of worlds stepped per call (batched backend; 1 for pybullet)."""

    scenario: str
    density: float | None
    n_rays: int
    backend: str = "pybullet"
    worlds: int = 1

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(
                f"EnvLevel.backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}"
            )
        if isinstance(self.worlds, bool) or int(self.worlds) != self.worlds or self.worlds < 1:
            raise ValueError(f"EnvLevel.worlds must be an integer >= 1, got {self.worlds!r}")
        if self.backend == "pybullet" and self.worlds != 1:
            raise ValueError(
                f"EnvLevel.worlds must be 1 for the pybullet backend, got {self.worlds}"
            )

    @property
    def label(self) -> str:
        d = "default" if self.density is None else f"{self.density:g}"
        w = "" if self.worlds == 1 else f"_w{self.worlds}"
        return safe_name(f"{self.backend}_{self.scenario}_d{d}_r{self.n_rays}{w}")


def measure(level: EnvLevel, steps: int, repeats: int, seed: int = 0) -> dict[str, Any]:
    """Per-call and per-world wall and CPU times (ms) of `repeats` x `steps` env steps,
    reset times (ms), and the mean obstacle count of the worlds; see the module doc."""
    from sh_gym.sim.lidar import LidarConfig

    kwargs: dict[str, Any] = {"lidar": LidarConfig(n_rays=level.n_rays)}
    if level.density is not None:
        kwargs["density"] = level.density
    env = BACKENDS[level.backend](level.scenario, kwargs, level.worlds)
    vector = level.backend != "pybullet"
    shape = (level.worlds, 4) if vector else (4,)
    rng = np.random.default_rng(seed)
    wall, cpu, reset_ms = [], [], []
    n_obstacles = 0.0
    try:
        env.reset(seed=seed)
        for _ in range(5):  # warm-up (first-call allocations, numba compile / cache load)
            env.step(_action(rng, shape))
        for r in range(repeats):
            t0 = time.perf_counter()
            env.reset(seed=seed + r)
            reset_ms.append(1e3 * (time.perf_counter() - t0))
            n_obstacles = _obstacle_count(env, vector)
            for _ in range(steps):
                a = _action(rng, shape)
                w0, c0 = time.perf_counter(), time.process_time()
                _, _, terminated, truncated, _ = env.step(a)
                wall.append(1e3 * (time.perf_counter() - w0))
                cpu.append(1e3 * (time.process_time() - c0))
                if not vector and (terminated or truncated):  # the vector env autoresets
                    env.reset(seed=seed + r)
    finally:
        env.close()
    per_world = 1.0 / level.worlds
    return {
        "scenario": level.scenario,
        "density": level.density,
        "n_rays": level.n_rays,
        "backend": level.backend,
        "worlds": level.worlds,
        "n_obstacles": n_obstacles,
        "steps": len(wall),
        "step_wall_ms": _stats(wall),
        "step_cpu_ms": _stats(cpu),
        "world_step_wall_ms": _stats([v * per_world for v in wall]),
        "world_step_cpu_ms": _stats([v * per_world for v in cpu]),
        "reset_ms": _stats(reset_ms),
    }


def _obstacle_count(env, vector: bool) -> float:
    """Obstacles in the scene just reset (the mean over the worlds of a vector env)."""
    if vector:
        return float(np.mean([len(s.obstacles) for s in env.unwrapped.specs]))
    return float(len(env.unwrapped.planner_interface().obstacles))


def _action(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    # slow random velocities: the drone stays near its start, away from most obstacles
    return rng.uniform(-0.2, 0.2, shape).astype(np.float32)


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
    """Every env-step result saved under `out_dir` (results written before the batched
    backend existed read as one pybullet world per call)."""
    return [_upgrade(json.loads(p.read_text())) for p in sorted(Path(out_dir).glob("*.json"))]


def _upgrade(r: dict[str, Any]) -> dict[str, Any]:
    r.setdefault("backend", "pybullet")
    r.setdefault("worlds", 1)
    for clock in ("wall", "cpu"):
        r.setdefault(f"world_step_{clock}_ms", dict(r[f"step_{clock}_ms"]))
    return r
