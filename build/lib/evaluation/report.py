"""Summary tables of a sweep directory: summary.csv and summary.md, then the plots.

Per planner and scenario: episodes, errors, success rate with its 95 % Wilson
interval, collision / timeout / stuck rates, and medians of the other metrics
(time to goal over successful episodes only; the rest over episodes without an
error). Everything is recomputed from `episodes.csv` (and the trajectory files for
the plots), so `sh-gym report DIR` redraws a finished or half-finished sweep.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.metrics import METRIC_COLUMNS, wilson_interval
from evaluation.results_io import atomic_write_text, read_episodes

# Everything after the outcome flags and the step count is summarised by its median.
MEDIAN_COLUMNS = METRIC_COLUMNS[METRIC_COLUMNS.index("time_to_goal_s") :]
SUMMARY_COLUMNS = (
    "planner",
    "scenario",
    "episodes",
    "errors",
    "success_rate",
    "success_ci95_low",
    "success_ci95_high",
    "collision_rate",
    "timeout_rate",
    "stuck_rate",
    "other_rate",
    *(f"{c}_median" for c in MEDIAN_COLUMNS),
)


def _median(values: list[float]) -> float:
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], dtype=float)
    return float(np.median(v)) if v.size else math.nan


def _other(row: dict[str, Any]) -> bool:
    """Ended without success, collision, timeout, stuck or error: the env ended it
    otherwise (in sh_gym, by leaving the flight volume)."""
    return not (
        row["error"] or row["success"] or row["collision"] or row["timeout"] or row["stuck"]
    )


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary dict per (planner, scenario), in first-seen order of planners and scenarios.

    Episodes with an `error` count in the denominator of every rate (as failures):
    a planner that crashes has not succeeded.
    """
    planners = list(dict.fromkeys(r["planner"] for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    out = []
    for sc in scenarios:
        for p in planners:
            group = [r for r in rows if r["planner"] == p and r["scenario"] == sc]
            if not group:
                continue
            n = len(group)
            ok = [r for r in group if not r["error"]]
            k = sum(r["success"] for r in group)
            lo, hi = wilson_interval(k, n)
            s: dict[str, Any] = {
                "planner": p,
                "scenario": sc,
                "episodes": n,
                "errors": n - len(ok),
                "success_rate": k / n,
                "success_ci95_low": lo,
                "success_ci95_high": hi,
                "collision_rate": sum(r["collision"] for r in group) / n,
                "timeout_rate": sum(r["timeout"] for r in group) / n,
                "stuck_rate": sum(r["stuck"] for r in group) / n,
                "other_rate": sum(_other(r) for r in group) / n,
            }
            for c in MEDIAN_COLUMNS:
                src = [r for r in ok if r["success"]] if c == "time_to_goal_s" else ok
                s[f"{c}_median"] = _median([float(r[c]) for r in src])
            out.append(s)
    return out


def _fmt(v: Any, digits: int = 3) -> str:
    if isinstance(v, float):
        return "" if math.isnan(v) else f"{v:.{digits}g}"
    return str(v)


def summary_csv(summary: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for s in summary:
        w.writerow([_fmt(s[c], 6) for c in SUMMARY_COLUMNS])
    return buf.getvalue()


def summary_markdown(summary: list[dict[str, Any]], title: str = "Benchmark summary") -> str:
    """A compact markdown table (rates in %, the Wilson interval in brackets)."""
    head = (
        "| scenario | planner | n | success % [95% CI] | collision % | timeout % | stuck % "
        "| other % | errors | time to goal s | path m | min clearance m | speed m/s "
        "| plan ms p50 | plan ms p95 | plan ms max | solver fails | fallbacks |"
    )
    lines = [f"# {title}", "", head, "|" + "---|" * (head.count("|") - 1)]

    def pct(x: float) -> str:
        # Whole percentages as integers, others to one decimal: 1 collision in 300 episodes
        # must not print as 0 %.
        v = 100 * x
        return f"{v:.0f}" if abs(v - round(v)) < 1e-9 else f"{v:.1f}"

    for s in summary:
        lines.append(
            f"| {s['scenario']} | {s['planner']} | {s['episodes']} "
            f"| {pct(s['success_rate'])} [{pct(s['success_ci95_low'])}, "
            f"{pct(s['success_ci95_high'])}] | {pct(s['collision_rate'])} "
            f"| {pct(s['timeout_rate'])} | {pct(s['stuck_rate'])} | {pct(s['other_rate'])} "
            f"| {s['errors']} | "
            + " | ".join(_fmt(s[f"{c}_median"]) for c in MEDIAN_COLUMNS)
            + " |"
        )
    lines += [
        "",
        "Rates over all episodes (errors count as failures); other %: episodes the env ended "
        "without success or collision (left the flight volume). The remaining columns are "
        "medians over episodes without an error (time to goal: successful episodes only).",
        "",
    ]
    return "\n".join(lines)


def error_digest(rows: list[dict[str, Any]], limit: int = 10) -> str:
    """The most common error messages, for the bottom of summary.md."""
    errs: dict[tuple[str, str], int] = {}
    for r in rows:
        if r["error"]:
            key = (r["planner"], r["error"][:160])
            errs[key] = errs.get(key, 0) + 1
    if not errs:
        return ""
    lines = ["## Errors", "", "| planner | episodes | error |", "|---|---|---|"]
    for (p, e), n in sorted(errs.items(), key=lambda kv: -kv[1])[:limit]:
        lines.append(f"| {p} | {n} | {e.replace('|', '/')} |")
    return "\n".join(lines) + "\n"


def write_report(
    out_dir: str | os.PathLike, plots: bool = True, title: str = "Benchmark summary"
) -> list[dict[str, Any]]:
    """Write DIR/summary.csv, DIR/summary.md and (optionally) DIR/plots/*.png."""
    out = Path(out_dir)
    rows = read_episodes(out / "episodes.csv")
    summary = summarize(rows)
    atomic_write_text(out / "summary.csv", summary_csv(summary))
    md = summary_markdown(summary, title)
    if plots and rows:
        from evaluation import plots as P

        figs = P.draw_all(out, rows, summary)
        if figs:
            md += "\n## Figures\n\n" + "".join(
                f"![{f.stem}]({f.relative_to(out).as_posix()})\n\n" for f in figs
            )
    md += error_digest(rows)
    atomic_write_text(out / "summary.md", md)
    return summary
