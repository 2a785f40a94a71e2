"""The tables of docs/bench/sfc_sweep/README.md from the issue-16 sweep's episodes.csv files.

    .venv/bin/python benchmarks/sfc_tables.py results/sfc_sweep/gap results/sfc_sweep/scenarios

Prints Markdown: (1) the gap experiment, successes per box width, planner and gap width,
with the smallest gap passed reliably (>= 80 % there and at every wider gap tested) and the
median time to goal where it passed; (2) the scenarios, per scenario and planner: episodes,
successes, collisions, stuck or timed out, median time to goal and minimum clearance (m),
and the medians over episodes of each episode's p50 / p95 plan time (ms, wall clock);
(3) per-step latency by stage (median / p95 ms of thread CPU time over every step, from the
trajectories' ``extra_cpu_*_ms``), pooled per planner over each sweep.
"""

from __future__ import annotations

import argparse
import csv
import re
from collections import defaultdict
from pathlib import Path

import numpy as np

PLANNERS = ("sh-mpc", "sfc-mpc", "ellipsoid-mpc")
GAP = re.compile(r"NarrowGap:gap_width=([0-9.]+):box_width=([0-9.]+)")


def _rows(out: Path) -> list[dict]:
    with open(out / "episodes.csv", newline="") as f:
        return [r for r in csv.DictReader(f) if not r.get("error")]


def _med(values) -> float:
    v = [float(x) for x in values if x not in ("", None)]
    return float(np.median(v)) if v else float("nan")


def _fmt(x: float, digits: int) -> str:
    return "–" if not np.isfinite(x) else f"{x:.{digits}f}"


def gap_table(out: Path, reliable: float = 0.8) -> str:
    cells: dict = defaultdict(list)
    for r in _rows(out):
        m = GAP.fullmatch(r["scenario"])
        if m:
            cells[(float(m.group(2)), r["label"], float(m.group(1)))].append(r)
    boxes = sorted({k[0] for k in cells})
    gaps = sorted({k[2] for k in cells})
    head = "| box w | planner | " + " | ".join(f"{g:g}" for g in gaps) + " | threshold (m) |"
    lines = [head, "|" + "---|" * (len(gaps) + 3)]
    for w in boxes:
        for p in PLANNERS:
            row, rates = [], {}
            for g in gaps:
                eps = cells.get((w, p, g), [])
                if not eps:
                    row.append("")
                    continue
                n = sum(int(e["success"]) for e in eps)
                rates[g] = n / len(eps)
                row.append(f"{n}/{len(eps)}")
            thr = next(
                (g for g in sorted(rates) if all(rates[h] >= reliable for h in rates if h >= g)),
                None,
            )
            t = "–" if thr is None else f"{thr:g}"
            lines.append(f"| {w:g} m | {p} | " + " | ".join(row) + f" | {t} |")
    lines += ["", "Median time to goal (s) of the successful episodes, per gap width:", ""]
    lines += [head.replace(" threshold (m) |", ""), "|" + "---|" * (len(gaps) + 2)]
    for w in boxes:
        for p in PLANNERS:
            row = []
            for g in gaps:
                eps = [e for e in cells.get((w, p, g), []) if int(e["success"])]
                row.append(f"{_med(e['time_to_goal_s'] for e in eps):.1f}" if eps else "–")
            lines.append(f"| {w:g} m | {p} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def scenario_table(out: Path) -> str:
    groups: dict = defaultdict(list)
    order: list = []
    for r in _rows(out):
        key = (r["scenario"], r["label"])
        if key not in groups:
            order.append(key)
        groups[key].append(r)
    lines = [
        "| scenario | planner | episodes | success | collision | stuck / timeout "
        "| time to goal (s) | min clearance (m) | plan ms p50 / p95 |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    scen = list(dict.fromkeys(k[0] for k in order))
    for s in scen:
        for p in PLANNERS:
            eps = groups.get((s, p))
            if not eps:
                continue
            ok = [e for e in eps if int(e["success"])]
            lines.append(
                f"| {s} | {p} | {len(eps)} | {len(ok)} | {sum(int(e['collision']) for e in eps)} "
                f"| {sum(int(e['stuck']) + int(e['timeout']) for e in eps)} "
                f"| {_fmt(_med(e['time_to_goal_s'] for e in ok), 1)} "
                f"| {_med(e['min_clearance_m'] for e in eps):.3f} "
                f"| {_med(e['plan_ms_p50'] for e in eps):.1f} / "
                f"{_med(e['plan_ms_p95'] for e in eps):.1f} |"
            )
    return "\n".join(lines)


def cpu_table(out: Path, pool: str | None = None) -> str:
    """Per (scenario, planner), or per planner over the whole sweep labelled `pool`."""
    lines = [
        "| scenario | planner | steps | preprocess | fit | solve | total |",
        "|---|---|---|---|---|---|---|",
    ]
    acc: dict = defaultdict(lambda: defaultdict(list))
    for path in sorted((out / "trajectories").glob("*/*/seed_*.npz")):
        key = (pool or path.parent.name, path.parent.parent.name)
        with np.load(path, allow_pickle=False) as tr:
            for stage in ("preprocess", "fit", "solve", "total"):
                name = f"extra_cpu_{stage}_ms"
                if name in tr.files:
                    acc[key][stage].append(np.asarray(tr[name], float))
    scen = list(dict.fromkeys(k[0] for k in acc))
    for s in scen:
        for p in PLANNERS:
            if (s, p) not in acc:
                continue
            cols = []
            for stage in ("preprocess", "fit", "solve", "total"):
                parts = acc[(s, p)][stage]
                v = np.concatenate(parts) if parts else np.array([np.nan])
                v = v[np.isfinite(v)]
                cols.append(f"{np.median(v):.2f} / {np.percentile(v, 95):.2f}" if v.size else "–")
            n = int(sum(a.size for a in acc[(s, p)]["total"]))
            lines.append(f"| {s} | {p} | {n} | " + " | ".join(cols) + " |")
    return "\n".join(lines)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("gap_dir", type=Path)
    ap.add_argument("scenario_dir", type=Path)
    args = ap.parse_args(argv)
    print("## Gap experiment (successes)\n")
    print(gap_table(args.gap_dir))
    if (args.scenario_dir / "episodes.csv").is_file():
        print("\n## Scenarios\n")
        print(scenario_table(args.scenario_dir))
    print("\n## Latency by stage (thread CPU ms, median / p95 over all steps)\n")
    print(cpu_table(args.gap_dir, pool="gap experiment (all widths)"))
    if (args.scenario_dir / "trajectories").is_dir():
        print()
        print(cpu_table(args.scenario_dir))


if __name__ == "__main__":
    main()
