"""Combine the issue-17 sweep's runs into one table (docs/bench/tracks/).

    .venv/bin/python benchmarks/tracks_summary.py RUN_DIR [RUN_DIR ...] --out docs/bench/tracks

Each RUN_DIR is an `sh-gym bench` output directory; their `episodes.csv` rows are
concatenated into OUT/episodes.csv (an episode, planner x scenario x seed, held by two runs
is kept once, from the first) and summarised per planner and scenario in
OUT/summary.md: episodes, successes, collisions, stuck, timeouts, other (left the flight
volume), median time to goal (s), median of the per-episode minimum clearance (m) and the
median of the per-episode median planning time (ms, wall clock). With --reference CSV (an
earlier sweep's episodes.csv) the same seeds of each scenario are compared row by row;
each --note TEXT is a paragraph under the title (provenance: commit, machine, load).
Each --rename OLD=NEW relabels a planner in the runs' rows (label and planner columns; all
renames at once, so `--rename a=b --rename b=c` swaps nothing twice): a run made under a
name the planner has since lost.
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict
from pathlib import Path
from statistics import median


def read(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def outcome(row: dict) -> str:
    for key in ("success", "collision", "stuck", "timeout"):
        if row[key] == "1":
            return key
    return "error" if row.get("error") else "other"


def table(rows: list[dict]) -> list[str]:
    groups = defaultdict(list)
    for r in rows:
        groups[(r["planner"], r["scenario"])].append(r)
    out = [
        "| planner | scenario | seeds | success | collision | stuck | timeout | other |"
        " time to goal (s) | min clearance (m) | plan ms p50 |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for (planner, scenario), rs in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        counts = defaultdict(int)
        for r in rs:
            counts[outcome(r)] += 1
        seeds = sorted(int(r["seed"]) for r in rs)
        ttg = [float(r["time_to_goal_s"]) for r in rs if r["time_to_goal_s"]]
        clr = [float(r["min_clearance_m"]) for r in rs if r["min_clearance_m"]]
        ms = [float(r["plan_ms_p50"]) for r in rs if r["plan_ms_p50"]]
        n = len(rs)
        nan = float("nan")
        out.append(
            f"| {planner} | {scenario} | {seeds[0]}-{seeds[-1]} ({n}) | {counts['success']}/{n} |"
            f" {counts['collision']} | {counts['stuck']} | {counts['timeout']} |"
            f" {counts['other'] + counts['error']} | {median(ttg) if ttg else nan:.1f} |"
            f" {median(clr) if clr else nan:.3f} | {median(ms) if ms else nan:.1f} |"
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--reference", type=Path, action="append", default=[])
    ap.add_argument("--note", action="append", default=[], help="a paragraph under the title")
    ap.add_argument("--rename", action="append", default=[], help="OLD=NEW planner label")
    args = ap.parse_args()
    renames = dict(pair.split("=", 1) for pair in args.rename)
    rows, seen = [], set()
    for run in args.runs:
        if not (run / "episodes.csv").exists():
            continue
        for r in read(run / "episodes.csv"):
            key = (r["planner"], r["scenario"], r["seed"])
            if key not in seen:  # an episode two runs both hold counts once (the first)
                seen.add(key)
                for col in ("label", "planner"):
                    r[col] = renames.get(r[col], r[col])
                rows.append(r)
    args.out.mkdir(parents=True, exist_ok=True)
    with (args.out / "episodes.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    lines = ["# Issue 17 sweep: lidar tracks", ""]
    for note in args.note:
        lines += [note, ""]
    lines += table(rows)
    for ref_path in args.reference:
        ref = read(ref_path)
        mine = {(r["scenario"], r["seed"]) for r in rows}
        same = [r for r in ref if (r["scenario"], r["seed"]) in mine]
        if same:
            lines += ["", f"Same scenarios and seeds in `{ref_path}` (earlier code):", ""]
            lines += table(same)
    (args.out / "summary.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
