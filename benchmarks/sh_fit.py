"""SH fit timing: erosion and constrained least squares, fast working set vs full QP, PIQP vs DAQP.

L = 4, 1000 Fibonacci sphere points, spinning-lidar patterns with 500 / 1000 / 2000 rays
(16 rings in a 90 deg vertical field of view), random clutter seen from a drone drifting
5 cm per frame (so the working set warm-starts from the previous frame, as in the loop).
"fit" includes building C = Y(u_i) (the pattern is re-rotated into world axes each frame).
"cold" clears the warm start. One process, one thread; prints a markdown table to stdout.

    .venv/bin/python benchmarks/sh_fit.py [n_frames]
"""

from __future__ import annotations

import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from planners.sh import SHFreeSpace, real_sh  # noqa: E402
from planners.sh.preprocess import erode_geometric  # noqa: E402
from planners.sh.synthetic import lidar_pattern, random_clutter, raycast  # noqa: E402

PATTERNS = {500: (32, 16), 1000: (64, 16), 2000: (128, 16)}


def _frames(n_rays: int, n_frames: int, seed: int):
    rng = np.random.default_rng(seed)
    u = lidar_pattern(*PATTERNS[n_rays]) if n_rays in PATTERNS else None
    clutter = random_clutter(rng, n_spheres=20, n_boxes=10, extent=4.0, min_clearance=0.8)
    out = []
    for k in range(n_frames):
        shift = np.array([0.05 * k - 0.05 * n_frames / 2, 0.0, 0.0])
        moved = type(clutter)(
            clutter.sphere_centres - shift,
            clutter.sphere_radii,
            clutter.box_lo - shift,
            clutter.box_hi - shift,
        )
        out.append((u, raycast(moved, u, 8.0)))
    return out


def _stats(ts: list[float]) -> str:
    a = np.asarray(ts) * 1e3
    return f"{np.median(a):.2f} / {np.percentile(a, 95):.2f}"


def main(n_frames: int = 60) -> str:
    lines = [
        f"SH fit timing, L = 4, 1000 sphere points, {n_frames} frames; median / p95 ms, one core",
        "",
        "| rays | hits | erosion (rays) | erosion (+sphere pts) | fast DAQP | fast DAQP cold"
        " | fast PIQP | full DAQP | full PIQP | rounds |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n_rays in PATTERNS:
        frames = _frames(n_rays, n_frames, seed=n_rays)
        est = {
            (s, m): SHFreeSpace(solver=s, method=m)
            for s in ("daqp", "piqp")
            for m in ("working_set", "full")
        }
        ref = est[("daqp", "working_set")]
        ref.prepare(frames[0][0])  # as the planner does: pair tables built once per pattern
        pattern = ref._pattern(frames[0][0])
        index, buckets = pattern.index, pattern.buckets
        t_er, t_pre = [], []
        timings: dict[str, list[float]] = {k: [] for k in ("fd", "fdc", "fp", "Fd", "Fp")}
        rounds, hits, worst = [], [], 0.0
        for u, t in frames:
            tt = np.minimum(t, ref.radius)
            t0 = time.perf_counter()
            erode_geometric(index, u, tt, ref.agent_radius, ref.cap)
            t_er.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            pre = ref.free_distances(u, t)
            t_pre.append(time.perf_counter() - t0)
            hits.append(int((t < ref.radius).sum()))
            d = np.maximum(pre.free, 0.0)
            objs = {}
            for key, (s, m), cold in (
                ("fd", ("daqp", "working_set"), False),
                ("fdc", ("daqp", "working_set"), True),
                ("fp", ("piqp", "working_set"), False),
                ("Fd", ("daqp", "full"), False),
                ("Fp", ("piqp", "full"), False),
            ):
                lsq = est[(s, m)].lsq
                if cold:
                    lsq.x_prev = None
                t0 = time.perf_counter()
                C = real_sh(4, pre.directions)
                x, r = lsq.solve(C, d, pre.sphere_upper, buckets)
                timings[key].append(time.perf_counter() - t0)
                objs[key] = lsq.objective(x)
                if key == "fd":
                    rounds.append(r)
            worst = max(worst, max(abs(v - objs["Fp"]) / objs["Fp"] for v in objs.values()))
        lines.append(
            f"| {n_rays} | {int(np.mean(hits))} | {_stats(t_er)} | {_stats(t_pre)} | "
            f"{_stats(timings['fd'])} | {_stats(timings['fdc'])} | {_stats(timings['fp'])} | "
            f"{_stats(timings['Fd'])} | {_stats(timings['Fp'])} | {np.mean(rounds):.1f} |"
        )
        sys.stderr.write(f"{n_rays} rays: max relative objective gap vs full PIQP {worst:.1e}\n")
    return "\n".join(lines)


if __name__ == "__main__":
    print(main(int(sys.argv[1]) if len(sys.argv) > 1 else 60))
