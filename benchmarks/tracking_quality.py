"""Tracking quality of the lidar tracker per scenario (issue 17).

    .venv/bin/python benchmarks/tracking_quality.py --seeds 0-2 --out docs/bench/tracks/quality.json

Flies `sh-mpc` (the tracking default; or --planner) on each scenario and scores its tracks
against the env's true obstacles at every step (`evaluation.tracking`): horizontal velocity RMSE on
moving obstacles (m/s), static/moving classification accuracy over matched track-steps,
the false-moving rate on static obstacles and the missed-moving rate on moving ones, and
the perception stage's wall-clock latency by part (ms, median and 95th percentile).
Not part of CI (minutes).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
from pathlib import Path  # noqa: E402

from evaluation.tracking import TrackingSamples, score_episode, summarise  # noqa: E402

SCENARIOS = ["Dynamic", "Dynamic:speed=1.2", "Crowd", "NarrowGap", "Window", "Forest", "Clutter"]


def seeds_of(text: str) -> list[int]:
    lo, _, hi = text.partition("-")
    return list(range(int(lo), int(hi or lo) + 1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--planner", default="sh-mpc")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--seeds", default="0-2", help="inclusive range, e.g. 0-4")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    table = {}
    for scenario in args.scenarios.split(","):
        pooled = TrackingSamples()
        for seed in seeds_of(args.seeds):
            pooled.extend(score_episode(scenario, args.planner, seed))
        table[scenario] = summarise(pooled)
        print(scenario, json.dumps(table[scenario]), flush=True)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        meta = {"planner": args.planner, "seeds": args.seeds, "machine": platform.processor()}
        args.out.write_text(json.dumps({"meta": meta, "scenarios": table}, indent=1))


if __name__ == "__main__":
    main()
