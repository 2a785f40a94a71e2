"""Lidar scan time: the exact numpy caster vs PyBullet's rayTestBatch, same scenes, same run.

For NarrowGap, Forest and Clutter (default parameters, seed 0) and 1024 / 2048 Fibonacci
rays, a full `Lidar.scan` (rotation, cast, range conversion) is timed from sensor poses
drawn along the start-goal line (random yaw, jitter), after a warm-up. Single thread
(rayTestBatch numThreads=1). Prints markdown tables of median and p95 in microseconds
and the speed-up, by wall clock and by thread CPU time (the robust figure on a shared
machine); `--json PATH` also writes the numbers.

    .venv/bin/python benchmarks/lidar_speed.py [--repeats 200] [--json results/lidar_speed.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

from sh_gym.scenarios import make_scenario
from sh_gym.scenarios.geometry import min_signed_distance
from sh_gym.sim.bodies import create_floor, create_obstacle_bodies
from sh_gym.sim.lidar import Backend, Lidar, LidarConfig

SCENES = ("NarrowGap", "Forest", "Clutter")
RAYS = (1024, 2048)


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def sensor_poses(spec, n: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    """Free poses along the start-goal line (>= 0.3 m from obstacles), random yaw."""
    s, g = np.array(spec.start_position), np.array(spec.goal_position)
    poses = []
    while len(poses) < n:
        o = s + rng.uniform(0, 1) * (g - s) + rng.uniform(-0.5, 0.5, 3) * [0.0, 1.0, 0.5]
        if not spec.obstacles or min_signed_distance(spec.obstacles, o)[0] > 0.3:
            poses.append((o, yaw_matrix(rng.uniform(-np.pi, np.pi))))
    return poses


def time_scans(lidar, poses, obstacles, client, drone) -> tuple[np.ndarray, np.ndarray]:
    """Wall-clock and thread-CPU seconds per scan (CPU time ignores time descheduled)."""
    rng = np.random.default_rng(0)
    for o, r in poses[:10]:  # warm-up
        lidar.scan(o, r, obstacles, rng, client=client, exclude_body=drone)
    wall = np.empty(len(poses))
    cpu = np.empty(len(poses))
    for i, (o, r) in enumerate(poses):
        c0, t0 = time.thread_time(), time.perf_counter()
        lidar.scan(o, r, obstacles, rng, client=client, exclude_body=drone)
        wall[i] = time.perf_counter() - t0
        cpu[i] = time.thread_time() - c0
    return wall, cpu


def run(repeats: int) -> list[dict]:
    rows = []
    for name in SCENES:
        spec = make_scenario(name, np.random.default_rng(0))
        client = BulletClient(p.DIRECT)
        create_floor(client)
        create_obstacle_bodies(client, spec.obstacles)
        drone = client.createMultiBody(
            0.5, client.createCollisionShape(p.GEOM_SPHERE, radius=0.15), basePosition=[0, 0, -5]
        )
        poses = sensor_poses(spec, repeats, np.random.default_rng(1))
        for n in RAYS:
            row = {"scene": name, "obstacles": len(spec.obstacles), "rays": n}
            for backend in Backend:
                lidar = Lidar(LidarConfig(n_rays=n, backend=backend))
                wall, cpu = time_scans(lidar, poses, spec.obstacles, client, drone)
                row[backend.value] = {
                    "median_us": float(np.median(wall) * 1e6),
                    "p95_us": float(np.percentile(wall, 95) * 1e6),
                    "cpu_median_us": float(np.median(cpu) * 1e6),
                    "cpu_p95_us": float(np.percentile(cpu, 95) * 1e6),
                }
            rows.append(row)
        client.disconnect()
    return rows


def markdown(rows: list[dict], prefix: str = "") -> str:
    """Table of one clock: prefix "" = wall clock, "cpu_" = thread CPU time."""
    lines = [
        "| scene | obstacles | rays | numpy median (us) | numpy p95 (us) "
        "| rayTestBatch median (us) | rayTestBatch p95 (us) | speed-up (median) "
        "| numpy Mrays/s | rayTestBatch Mrays/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        a, b = r["primitives"], r["pybullet"]
        am, bm = a[prefix + "median_us"], b[prefix + "median_us"]
        lines.append(
            f"| {r['scene']} | {r['obstacles']} | {r['rays']} | {am:.0f} | "
            f"{a[prefix + 'p95_us']:.0f} | {bm:.0f} | {b[prefix + 'p95_us']:.0f} | "
            f"{bm / am:.1f}x | {r['rays'] / am:.2f} | {r['rays'] / bm:.2f} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    rows = run(args.repeats)
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores"
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"Lidar scan time, one thread, {args.repeats} poses per cell ({machine}, "
        f"load average {load:.1f})\n"
    )
    print("Wall clock:\n")
    print(markdown(rows))
    print("\nThread CPU time (excludes time the scheduler gave to other processes):\n")
    print(markdown(rows, "cpu_"))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps({"machine": machine, "load_average": load, "rows": rows}, indent=2)
        )


if __name__ == "__main__":
    main()
