"""Per-step latency by stage from a sweep's trajectories (median / p95 ms, wall clock).

Reads DIR/trajectories/<planner>/<scenario>/seed_*.npz (written by `sh-gym bench` and
`sh-gym gap-sweep`) and prints a Markdown table: planner, scenario, steps, and median / p95 of
each recorded stage (preprocess, fit, solve, total) over every step of every episode.

    .venv/bin/python benchmarks/stage_latency.py results/bench_sfc [--group-gaps]

--group-gaps pools the gap experiment's NarrowGap:gap_width=...:box_width=... scenarios into one.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

STAGES = ("preprocess", "fit", "solve", "total")


def collect(out: Path, group_gaps: bool = False) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    """{(planner, scenario): {stage: all steps' ms}} from the trajectories under `out`."""
    acc: dict[tuple[str, str], dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for path in sorted((out / "trajectories").glob("*/*/seed_*.npz")):
        planner, scenario = path.parent.parent.name, path.parent.name
        if group_gaps and scenario.startswith("NarrowGap_gap_width"):
            scenario = "gap experiment (all widths)"
        with np.load(path, allow_pickle=False) as tr:
            for stage in STAGES:
                key = f"stage_{stage}_ms"
                if key in tr.files:
                    acc[(planner, scenario)][stage].append(tr[key])
    return {k: {s: np.concatenate(v) for s, v in d.items()} for k, d in acc.items()}


def table(stats: dict[tuple[str, str], dict[str, np.ndarray]]) -> str:
    head = "| planner | scenario | steps | " + " | ".join(STAGES) + " |"
    lines = [head, "|" + "---|" * (3 + len(STAGES))]
    for (planner, scenario), d in sorted(stats.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        n = len(d.get("total", []))
        cells = []
        for s in STAGES:
            v = d.get(s)
            ok = v[np.isfinite(v)] if v is not None else np.zeros(0)
            cells.append(f"{np.median(ok):.2f} / {np.percentile(ok, 95):.2f}" if ok.size else "-")
        lines.append(f"| {planner} | {scenario} | {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("dir", type=Path)
    ap.add_argument("--group-gaps", action="store_true")
    args = ap.parse_args(argv)
    print(table(collect(args.dir, args.group_gaps)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
