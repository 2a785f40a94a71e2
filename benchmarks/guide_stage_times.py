"""Planning time by stage from a sweep's trajectories (issue 18): p50 / p95 (ms, wall clock).

Reads `DIR/trajectories/<planner>/<scenario>/seed_*.npz` (written by `sh-gym bench`) and
prints a markdown table, one row per planner and scenario, of every `stage_*_ms` column
(preprocess, guide = map update + guide search, fit, solve, total) over all steps. Wall
clock, so on a shared machine they include other processes' load (`benchmarks/plan_latency.py`
gives the planner thread's CPU time).

    .venv/bin/python benchmarks/guide_stage_times.py results/guide_main [more dirs] > times.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

STAGES = ("preprocess", "guide", "fit", "solve", "total")


def table(dirs: list[Path]) -> str:
    rows = [
        "| planner | scenario | steps | " + " | ".join(f"{s} p50 / p95" for s in STAGES) + " |",
        "|---|---|---|" + "---|" * len(STAGES),
    ]
    for d in dirs:
        for pdir in sorted((d / "trajectories").iterdir()):
            for sdir in sorted(pdir.iterdir()):
                data = {s: [] for s in STAGES}
                for f in sorted(sdir.glob("seed_*.npz")):
                    z = np.load(f)
                    for s in STAGES:
                        key = f"stage_{s}_ms"
                        data[s].append(z[key] if key in z else np.zeros(len(z["plan_ms"])))
                if not data["total"]:
                    continue
                cat = {s: np.concatenate(v) for s, v in data.items()}
                cells = [
                    f"{np.percentile(cat[s], 50):.2f} / {np.percentile(cat[s], 95):.1f}"
                    for s in STAGES
                ]
                rows.append(
                    f"| {pdir.name} | {sdir.name} | {cat['total'].size} | "
                    + " | ".join(cells)
                    + " |"
                )
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("dirs", type=Path, nargs="+")
    args = ap.parse_args(argv)
    print(table(args.dirs))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
