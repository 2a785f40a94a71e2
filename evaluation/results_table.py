"""The README's headline table, regenerated from one sweep (`make results`).

    python -m evaluation.results_table docs/results README.md

Reads DIR/summary.csv and DIR/sweep_meta.json (commit, CPU, command; written by
`make results`), and replaces the text between the markers

    <!-- results:start -->
    <!-- results:end -->

in the target Markdown file with one table: per scenario and planner, success with its
95% Wilson interval, collisions, the other failures, the field's optimality factor and
average goal velocity, and the median planning time, followed by the commit, machine and
command that produced every row. Nothing else in the file changes.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
from pathlib import Path

START, END = "<!-- results:start -->", "<!-- results:end -->"


def _f(row: dict, key: str) -> float:
    try:
        return float(row[key])
    except (KeyError, TypeError, ValueError):
        return math.nan


def _pct(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:.0f}%"


def _num(x: float, digits: int = 2) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{digits}f}"


def table(summary_rows: list[dict], meta: dict) -> str:
    """The Markdown block (table and provenance) for `summary_rows` (summary.csv dicts)."""
    lines = [
        "| scenario | planner | success [95% CI] | collision | stuck / other | "
        "optimality factor | goal velocity (m/s) | plan ms p50 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in summary_rows:
        n = r.get("episodes", "?")
        ci = f"[{_pct(_f(r, 'success_ci95_low'))}, {_pct(_f(r, 'success_ci95_high'))}]"
        rest = _f(r, "stuck_rate") + _f(r, "other_rate") + _f(r, "timeout_rate")
        lines.append(
            f"| {r['scenario']} | {r.get('label') or r['planner']} | "
            f"{_pct(_f(r, 'success_rate'))} {ci} of {n} | {_pct(_f(r, 'collision_rate'))} | "
            f"{_pct(rest)} | {_num(_f(r, 'optimality_factor_median'))} | "
            f"{_num(_f(r, 'avg_goal_velocity_mps_median'))} | "
            f"{_num(_f(r, 'plan_ms_p50_median'), 1)} |"
        )
    prov = (
        f"\nAll rows: commit `{meta.get('commit', '?')}`, {meta.get('cpu', '?')}, "
        f"{meta.get('date', '?')}; `{meta.get('command', 'make results')}`. Optimality factor "
        "and goal velocity are medians over successful episodes ([metrics](docs/metrics.md)); "
        "planning time is the wall clock of `predict()`, for comparison within this table only. "
        "Full summary: [`docs/results/summary.md`](docs/results/summary.md).\n"
    )
    return "\n".join(lines) + "\n" + prov


def replace_block(text: str, block: str) -> str:
    """`text` with the part between the markers replaced by `block`; ValueError if the
    markers are missing or out of order."""
    i, j = text.find(START), text.find(END)
    if i < 0 or j < i:
        raise ValueError(f"the file needs the markers {START} ... {END} in that order")
    return text[: i + len(START)] + "\n" + block + text[j:]


def provenance(command: str, outputs: tuple[str, ...] = ()) -> dict:
    """Commit (with "-dirty" when the tree has changes other than `outputs`, the sweep's
    own results and the table's target), CPU model, UTC date, command."""
    import datetime

    from evaluation.machine import cpu_model, git_commit

    commit = git_commit(dirty=True, exclude=outputs) or "unknown"
    cpu = cpu_model()
    date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
    return {
        "commit": commit,
        "cpu": f"{cpu}, {os.cpu_count()} cores",
        "date": date,
        "command": command,
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="Write the headline results table into a file")
    ap.add_argument("results", type=Path, help="a sweep directory with summary.csv")
    ap.add_argument("target", type=Path, help="the Markdown file with the markers")
    ap.add_argument(
        "--record",
        metavar="COMMAND",
        help="first write DIR/sweep_meta.json (commit, CPU, date and this command); "
        "run it right after the sweep",
    )
    args = ap.parse_args(argv)
    if args.record:
        meta = provenance(args.record, (str(args.results), str(args.target)))
        (args.results / "sweep_meta.json").write_text(json.dumps(meta, indent=2) + "\n")
    with open(args.results / "summary.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    meta_path = args.results / "sweep_meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    text = args.target.read_text(encoding="utf-8")
    args.target.write_text(replace_block(text, table(rows, meta)), encoding="utf-8")
    print(f"{args.target}: {len(rows)} rows from {args.results}")


if __name__ == "__main__":
    main()
