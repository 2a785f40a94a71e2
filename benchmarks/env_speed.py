"""Env throughput on one core: steps/s and real-time factor, lidar scan time, reset time.

    python benchmarks/env_speed.py [--env ShGym/NarrowGap-v1 ...] [--steps 500] [--repeats 7]
                                   [--json results/env_speed.json]

For each env id: `repeats` runs of `steps` env steps with random velocity actions
(default lidar: 1024 rays; default controller; 240 Hz physics, 10 Hz decisions),
reported as the median run and the p95-slowest run of steps per wall-clock second
and of the real-time factor (simulated seconds per wall-clock second). Also reported: the
same throughput per CPU second of this process (robust to other load on a shared
machine), the lidar scan alone, one decision's physics + controller, and reset().
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import numpy as np

import sh_gym  # noqa: F401  (registers the ids)


def _stats(values) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95))}


def _rate_stats(seconds_per_unit) -> dict[str, float]:
    """Rates from per-run times: the median run, and the p95-slowest run (the slow tail)."""
    s = _stats(seconds_per_unit)
    return {"median": 1.0 / s["median"], "p95": 1.0 / s["p95"]}


def _timed(fn, n: int) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def bench_env(env_id: str, steps: int, repeats: int, seed: int = 0) -> dict:
    env = gym.make(env_id)
    u = env.unwrapped
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    for _ in range(20):  # warm-up
        env.step(rng.uniform(-0.5, 0.5, 4).astype(np.float32))
    sps, rtf, sps_cpu = [], [], []
    for r in range(repeats):
        env.reset(seed=seed + r)
        actions = rng.uniform(-0.5, 0.5, (steps, 4)).astype(np.float32)
        w0, c0 = time.perf_counter(), time.process_time()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        sps.append(wall / steps)
        sps_cpu.append(cpu / steps)
        rtf.append(wall / (steps * u.dt))

    # components, in the scene as it is now
    env.reset(seed=seed)
    world = u._world
    pos, quat, _, _ = world.drone_state()
    rot = np.asarray(world.matrix_from_quaternion(quat)).reshape(3, 3)
    obstacles = u._obstacles_now
    lidar = _timed(
        lambda: u.lidar.scan(pos, rot, obstacles, u.np_random, world.client, world.drone), 300
    )
    hover = np.zeros(4)
    physics = _timed(lambda: u._simulate(hover), 100)
    resets = _timed(lambda: env.reset(), 50)
    c0 = time.process_time()
    for _ in range(50):
        env.reset()
    reset_cpu = (time.process_time() - c0) / 50
    env.close()
    ms = 1e3
    return {
        "env_id": env_id,
        "n_rays": int(u.lidar.n_rays),
        "steps_per_s": _rate_stats(sps),
        "steps_per_cpu_s": _rate_stats(sps_cpu),
        "real_time_factor": _rate_stats(rtf),
        "lidar_scan_ms": {k: v * ms for k, v in _stats(lidar).items()},
        "physics_and_control_per_step_ms": {k: v * ms for k, v in _stats(physics).items()},
        "reset_ms": {k: v * ms for k, v in _stats(resets).items()},
        "reset_cpu_ms_mean": reset_cpu * ms,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--env", nargs="+", default=["ShGym/NarrowGap-v1", "ShGym/Forest-v1", "ShGym/Dynamic-v1"]
    )
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", default=None, help="write the results to this JSON file")
    args = parser.parse_args(argv)
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} logical CPUs"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"machine: {machine}; 1-min load average at start {load:.1f}")
    results = []
    for env_id in args.env:
        r = bench_env(env_id, args.steps, args.repeats)
        results.append(r)
        print(
            f"{env_id}: {r['steps_per_s']['median']:.0f} steps/s (p95-slow run "
            f"{r['steps_per_s']['p95']:.0f}), real-time factor "
            f"{r['real_time_factor']['median']:.1f}x (p95 {r['real_time_factor']['p95']:.1f}x); "
            "per CPU second "
            f"{r['steps_per_cpu_s']['median']:.0f} steps/s\n"
            f"    lidar scan ({r['n_rays']} rays) {r['lidar_scan_ms']['median']:.3f} ms "
            f"(p95 {r['lidar_scan_ms']['p95']:.3f}); physics+control per env step "
            f"{r['physics_and_control_per_step_ms']['median']:.3f} ms; reset "
            f"{r['reset_ms']['median']:.2f} ms (p95 {r['reset_ms']['p95']:.2f}; CPU "
            f"{r['reset_cpu_ms_mean']:.2f} ms)"
        )
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        with open(args.json, "w") as f:
            json.dump({"machine": machine, "load_avg_1min": load, "results": results}, f, indent=2)


if __name__ == "__main__":
    main()
