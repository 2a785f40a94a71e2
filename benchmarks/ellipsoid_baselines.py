"""The ellipsoid baselines' acceptance runs and per-step latency, beside SH-MPC.

Cases (issue 5): NarrowGap defaults (must fail safely), NarrowGap with the gap 20%
wider than 2 r + w (sqrt(3) - 1) (must pass), Forest at low density (>= 90%); then the
same three with the lidar ellipsoid source on a few seeds (baselines only).
Reuses `plan_latency.run_episode` / `summarise`, so the per-step stage timings are
the same numbers that benchmark reports (pinned to one core).

    .venv/bin/python benchmarks/ellipsoid_baselines.py --out results/ellipsoid/eval.json
    .venv/bin/python benchmarks/ellipsoid_baselines.py --cases wide-gap --seeds 2 \
        --planners ellipsoid-tangent
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from plan_latency import CPU_STAGES, STAGES, run_episode, summarise  # noqa: E402

BASELINES = ("ellipsoid-disjunctive", "ellipsoid-mpc", "ellipsoid-tangent")
R_NOMINAL, W_DEFAULT = 0.2, 1.0
WIDE_GAP = 1.2 * (2 * R_NOMINAL + W_DEFAULT * (math.sqrt(3.0) - 1.0))
CASES = {  # name: (scenario, env kwargs, seeds, baseline planner kwargs)
    "default-gap": ("NarrowGap", {}, 10, {}),
    "wide-gap": ("NarrowGap", {"gap_width": WIDE_GAP}, 10, {}),
    "forest-low": ("Forest", {"density": 0.1}, 20, {}),
    # the lidar source (clustered point cloud) on a few seeds; SH-MPC is lidar-only anyway
    "default-gap-lidar": ("NarrowGap", {}, 3, {"perception.kind": "lidar"}),
    "wide-gap-lidar": ("NarrowGap", {"gap_width": WIDE_GAP}, 5, {"perception.kind": "lidar"}),
    "forest-low-lidar": ("Forest", {"density": 0.1}, 5, {"perception.kind": "lidar"}),
}


def outcome_label(o: dict) -> str:
    """success / collision / out-of-bounds / stuck (timeout)."""
    if o["collision"]:
        return "collision"
    if o["success"]:
        return "success"
    if o["out_of_bounds"]:
        return "out-of-bounds"
    return "stuck" if o["timeout"] else "other"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--planners", nargs="+", default=[*BASELINES, "sh-mpc"])
    ap.add_argument("--seeds", type=int, default=None, help="override the per-case seed count")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-pin", action="store_true")
    args = ap.parse_args(argv)
    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401

    results, lines = (
        [],
        [
            "| case | planner | success | collision | stuck | oob | total ms median | p95 "
            "| CPU ms median | p95 |"
        ],
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|")
    for case in args.cases:
        scen, kwargs, n, planner_kwargs = CASES[case]
        n = args.seeds or n
        env = gym.make(f"ShGym/{scen}-v1", **kwargs)
        env.reset(seed=0)
        for name in args.planners:
            if planner_kwargs and name not in BASELINES:
                continue  # lidar-source cases: the baselines only
            planner = planners.make(name, env, **(planner_kwargs if name in BASELINES else {}))
            outs, recs = [], []
            for seed in range(n):
                o, r = run_episode(env, planner, seed)
                o["label"] = outcome_label(o)
                outs.append(o)
                recs += r
                print(
                    f"{case} {name} seed {seed}: {o['label']} steps={o['steps']} "
                    f"min_clear={o['min_clearance']:.3f} fallbacks={o['fallbacks']}",
                    flush=True,
                )
            stages = {s: summarise(np.array([getattr(r, s) for r in recs])) for s in STAGES}
            cpu = {  # this thread's CPU time per stage (robust to the other processes' load)
                s: summarise(np.array([r.cpu_ms.get(s, np.nan) for r in recs])) for s in CPU_STAGES
            }
            counts = {
                k: sum(o["label"] == k for o in outs)
                for k in ("success", "collision", "stuck", "out-of-bounds")
            }
            results.append(
                {
                    "case": case,
                    "scenario": scen,
                    "env_kwargs": kwargs,
                    "planner": name,
                    "planner_kwargs": planner_kwargs if name in BASELINES else {},
                    "episodes": outs,
                    "counts": counts,
                    "stages_ms": stages,
                    "cpu_ms": cpu,
                }
            )
            t, c = stages["total_ms"], cpu["total"]
            lines.append(
                f"| {case} | {name} | {counts['success']}/{n} | {counts['collision']} | "
                f"{counts['stuck']} | {counts['out-of-bounds']} | {t['median']:.2f} | "
                f"{t['p95']:.2f} | {c['median']:.2f} | {c['p95']:.2f} |"
            )
            print(lines[-1], flush=True)
        env.close()
    print("\n".join(lines))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"results": results, "table": lines}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
