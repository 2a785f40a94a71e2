"""Where a tracking planner's step goes: thread CPU time by stage and by tracker phase.

    .venv/bin/python benchmarks/tracks_latency.py --seeds 0-4 --out docs/bench/tracks/latency.json

Flies `sh-mpc-static` and `sh-mpc` (which tracks) alternately (same scenario and seed, one after the
other, in one process) and records, per decision step, the thread CPU time (ms) of the
whole `predict` call, of each planner stage (`record.cpu_ms`: preprocess, the
perception stage with its parts; fit; solve with the fallback; total), and of each
tracker phase (`planners.perception.tracks.PHASES`: crop, cluster, associate, update).
Prints medians and 95th percentiles. CPU time, not wall clock, so the numbers hold on a
loaded machine (the machine's CPU model is in the output). Not part of CI (minutes).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from evaluation.machine import cpu_model  # noqa: E402

PLANNERS = ("sh-mpc-static", "sh-mpc")


def seeds_of(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def fly(env, planner, seed: int, samples: dict) -> None:
    """One episode; appends per-step CPU ms to samples[name] lists."""
    obs, _ = env.reset(seed=seed)
    planner.reset()
    done = False
    while not done:
        t0 = time.thread_time()
        action, _ = planner.predict(obs)
        samples.setdefault("predict", []).append(1e3 * (time.thread_time() - t0))
        part = getattr(planner, "track_part", None)
        for k, v in getattr(part, "last_cpu_ms", {}).items():
            samples.setdefault(f"tracks.{k}", []).append(v)
        for k, v in (getattr(planner.last_record, "cpu_ms", None) or {}).items():
            samples.setdefault(f"stage.{k}", []).append(float(v))
        obs, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated


def main() -> None:
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from evaluation.rollout import resolve_scenario

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="Dynamic,Forest")
    ap.add_argument("--seeds", default="0-4", help="inclusive range, e.g. 0-4")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    table: dict = {}
    for scenario in args.scenarios.split(","):
        ref = resolve_scenario(scenario)
        env = gym.make(ref.env_id, **ref.kwargs)
        try:
            made = {name: planners.make(name, env) for name in PLANNERS}
            samples: dict = {name: {} for name in PLANNERS}
            fly(env, made[PLANNERS[0]], seeds_of(args.seeds)[0], {})  # warm-up, not kept
            for seed in seeds_of(args.seeds):
                for name in PLANNERS:  # alternated: load changes hit both alike
                    fly(env, made[name], seed, samples[name])
        finally:
            env.close()
        table[scenario] = {
            name: {
                k: {
                    "p50": float(np.median(v)),
                    "p95": float(np.percentile(v, 95)),
                    "mean": float(np.mean(v)),
                    "n": len(v),
                }
                for k, v in sorted(s.items())
            }
            for name, s in samples.items()
        }
        for name, rows in table[scenario].items():
            for k, st in rows.items():
                print(
                    f"{scenario:10s} {name:16s} {k:22s} p50 {st['p50']:7.2f} "
                    f"p95 {st['p95']:7.2f} mean {st['mean']:7.2f} ms",
                    flush=True,
                )
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        meta = {"seeds": args.seeds, "cpu": cpu_model(), "clock": "thread CPU time"}
        args.out.write_text(json.dumps({"meta": meta, "scenarios": table}, indent=1))


if __name__ == "__main__":
    main()
