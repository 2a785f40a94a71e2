"""SH fit timing: erosion and constrained least squares, fast working set vs full QP, PIQP vs DAQP.

L = 4, 1000 Fibonacci sphere points, spinning-lidar patterns with 500 / 1000 / 2000 rays
(16 rings in a 90 deg vertical field of view), random clutter seen from a drone drifting
5 cm per frame (so the working set warm-starts from the previous frame, as in the loop).
"fit" includes building C = Y(u_i) (the pattern is re-rotated into world axes each frame),
except "hot DAQP" (the default, `FitMethod.HOT`), which runs as in the planner: on the
pattern's prepared basis, one DAQP workspace hot-started from the previous frame.
"cold" clears the warm start. "preprocess" is the planner's erosion path with the numba
kernel (default) and with numpy (`erosion_backend="numpy"`). Thread CPU time
(`time.thread_time`), one process, one thread; prints a markdown table to stdout.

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
        "| rays | hits | erosion (KD-tree, rays) | preprocess, numpy | preprocess, numba"
        " | **hot DAQP** | working set DAQP | working set DAQP cold"
        " | working set PIQP | full DAQP | full PIQP | rounds |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for n_rays in PATTERNS:
        frames = _frames(n_rays, n_frames, seed=n_rays)
        est = {
            (s, m): SHFreeSpace(solver=s, method=m)
            for s in ("daqp", "piqp")
            for m in ("working_set", "full")
        }
        est[("daqp", "hot")] = SHFreeSpace(method="hot")
        ref = est[("daqp", "working_set")]
        old = SHFreeSpace(erosion_backend="numpy")
        for e in (ref, old, est[("daqp", "hot")]):
            e.prepare(frames[0][0])  # as the planner does: pair tables built once per pattern
        pattern = ref._pattern(frames[0][0])
        index, buckets = pattern.index, pattern.buckets
        hot_basis = est[("daqp", "hot")].tables.main.basis
        t_er, t_pre, t_old = [], [], []
        keys = ("hot", "fd", "fdc", "fp", "Fd", "Fp")
        timings: dict[str, list[float]] = {k: [] for k in keys}
        rounds, hits, worst, worst_hot = [], [], 0.0, 0.0
        for u, t in frames:
            tt = np.minimum(t, ref.radius)
            t0 = time.thread_time()
            erode_geometric(index, u, tt, ref.agent_radius, ref.cap)
            t_er.append(time.thread_time() - t0)
            t0 = time.thread_time()
            old.free_distances(u, t)
            t_old.append(time.thread_time() - t0)
            t0 = time.thread_time()
            pre = ref.free_distances(u, t)
            t_pre.append(time.thread_time() - t0)
            hits.append(int((t < ref.radius).sum()))
            d = np.maximum(pre.free, 0.0)
            objs = {}
            for key, (s, m), cold in (
                ("hot", ("daqp", "hot"), False),
                ("fd", ("daqp", "working_set"), False),
                ("fdc", ("daqp", "working_set"), True),
                ("fp", ("piqp", "working_set"), False),
                ("Fd", ("daqp", "full"), False),
                ("Fp", ("piqp", "full"), False),
            ):
                lsq = est[(s, m)].lsq
                if cold:
                    lsq.x_prev = None
                t0 = time.thread_time()
                C = hot_basis if key == "hot" else real_sh(4, pre.directions)
                x, r = lsq.solve(C, d, pre.sphere_upper, buckets)
                timings[key].append(time.thread_time() - t0)
                objs[key] = lsq.objective(x)
                if key == "fd":
                    rounds.append(r)
            worst = max(worst, max(abs(v - objs["Fp"]) / objs["Fp"] for v in objs.values()))
            worst_hot = max(worst_hot, abs(objs["hot"] - objs["Fd"]) / objs["Fd"])
        lines.append(
            f"| {n_rays} | {int(np.mean(hits))} | {_stats(t_er)} | {_stats(t_old)} | "
            f"{_stats(t_pre)} | **{_stats(timings['hot'])}** | {_stats(timings['fd'])} | "
            f"{_stats(timings['fdc'])} | {_stats(timings['fp'])} | "
            f"{_stats(timings['Fd'])} | {_stats(timings['Fp'])} | {np.mean(rounds):.1f} |"
        )
        sys.stderr.write(
            f"{n_rays} rays: max relative objective gap vs full PIQP {worst:.1e}; "
            f"hot DAQP vs full DAQP {worst_hot:.1e}\n"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    print(main(int(sys.argv[1]) if len(sys.argv) > 1 else 60))
