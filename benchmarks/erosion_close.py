"""Erosion and SH fit when hits come close to (or inside) the agent's eroded radius.

A hit within about 1.4 eroded radii has a wide cone that meets a large share of all query
directions; those are eroded by a dense product over every query direction, the rest
through the KD-tree (`planners.sh.preprocess`). This compares that against the KD-tree
path for every hit (the code before the dense path; `_DENSE_CONE` set past pi), on the
environment's lidar pattern (1024 Fibonacci rays), L = 4, erosion radius 0.25 m, for scans
with every ray at one range and a mixed scan. Median and p95 over the repetitions, one
process, one thread; prints a markdown table.

    .venv/bin/python benchmarks/erosion_close.py [repetitions]
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import planners.sh.preprocess as pre  # noqa: E402
from planners.sh import SHFreeSpace, fibonacci_sphere  # noqa: E402

R_ERODE = 0.25  # m: agent radius + safety margin of SH-MPC's defaults
RADIUS = 4.2  # m: SH-MPC's default radius of concern


def _scans(n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(0)
    mixed = rng.uniform(0.3, 6.0, n)
    mixed[rng.choice(n, n // 10, replace=False)] = rng.uniform(0.05, 0.4, n // 10)
    return {
        "all rays at 0.10 m (inside)": np.full(n, 0.10),
        "all rays at 0.30 m": np.full(n, 0.30),
        "all rays at 0.50 m": np.full(n, 0.50),
        "10% of rays within 0.4 m": mixed,
    }


def _time(fn, reps: int) -> tuple[float, float]:
    fn()  # warm caches
    ms = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        ms.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(ms)), float(np.percentile(ms, 95))


def main(reps: int = 30) -> None:
    dirs = fibonacci_sphere(1024)
    est = SHFreeSpace(order=4, radius=RADIUS, agent_radius=R_ERODE)
    est.prepare(dirs)
    dense_cone = pre._DENSE_CONE
    print("| scan | fit, dense path (ms, median / p95) | fit, KD-tree only | ratio |")
    print("|---|---|---|---|")
    for name, ranges in _scans(len(dirs)).items():
        res = {}
        for label, cone in (("dense", dense_cone), ("tree", 10.0)):
            pre._DENSE_CONE = cone
            res[label] = _time(lambda r=ranges: est.fit_directions(dirs, r), reps)
        pre._DENSE_CONE = dense_cone
        (dm, dp), (tm, tp) = res["dense"], res["tree"]
        print(f"| {name} | {dm:.1f} / {dp:.1f} | {tm:.1f} / {tp:.1f} | {tm / dm:.1f}x |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30)
