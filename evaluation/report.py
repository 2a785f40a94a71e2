"""Summary tables of a sweep directory: summary.csv and summary.md, then the plots.

Per planner label and scenario: episodes, distinct trials, errors, success rate with
its 95 % Wilson interval, collision / timeout / stuck rates, and medians of the other
metrics (time to goal, optimality factor and goal velocity over successful episodes
only; the rest over episodes without an error), with a second table of the field's
metrics (AvoidBench; `evaluation.field_metrics`).

Honest seeds: episodes of one label and scenario that are identical (every outcome
and metric apart from timing equal, as when a scenario has no randomness) count as
one trial; rates and intervals are over trials, and a single trial gets no interval.

Everything is recomputed from `episodes.csv` (and the trajectory files for the
plots), so `sh-gym report DIR` redraws a finished or half-finished sweep.
"""

from __future__ import annotations

import csv
import io
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.metrics import FIELD_COLUMNS, METRIC_COLUMNS, wilson_interval
from evaluation.results_io import atomic_write_text, read_episodes

# Everything after the outcome flags and the step count is summarised by its median.
MEDIAN_COLUMNS = METRIC_COLUMNS[METRIC_COLUMNS.index("time_to_goal_s") :] + FIELD_COLUMNS
SUCCESS_ONLY = frozenset({"time_to_goal_s", "optimality_factor", "avg_goal_velocity_mps"})
# What makes two episodes the same trial: everything but the seed and the timing columns.
TRIAL_COLUMNS = tuple(
    c
    for c in METRIC_COLUMNS + FIELD_COLUMNS
    if not c.startswith("plan_ms") and c not in ("relative_gap", "traversability")
)
SUMMARY_COLUMNS = (
    "label",
    "planner",
    "scenario",
    "episodes",
    "trials",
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


def trial_fingerprint(row: dict[str, Any]) -> tuple:
    """Rows with equal fingerprints are the same trial (see the module docstring)."""
    if row["error"]:
        return ("error", row["error"])
    return tuple(_fmt(row[c], 6) if isinstance(row[c], float) else row[c] for c in TRIAL_COLUMNS)


def _distinct(group: list[dict[str, Any]]) -> list[dict[str, Any]]:
    seen: dict[tuple, dict[str, Any]] = {}
    for r in group:
        seen.setdefault(trial_fingerprint(r), r)
    return list(seen.values())


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary dict per (label, scenario), in first-seen order of labels and scenarios.

    Episodes with an `error` count in the denominator of every rate (as failures):
    a planner that crashes has not succeeded. Rates are over distinct trials.
    """
    labels = list(dict.fromkeys(r["label"] for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    out = []
    for sc in scenarios:
        for p in labels:
            group = [r for r in rows if r["label"] == p and r["scenario"] == sc]
            if not group:
                continue
            trials = _distinct(group)
            n = len(trials)
            ok = [r for r in group if not r["error"]]
            k = sum(r["success"] for r in trials)
            lo, hi = wilson_interval(k, n) if n > 1 else (math.nan, math.nan)
            s: dict[str, Any] = {
                "label": p,
                "planner": group[0]["planner"],
                "scenario": sc,
                "episodes": len(group),
                "trials": n,
                "errors": len(group) - len(ok),
                "success_rate": k / n,
                "success_ci95_low": lo,
                "success_ci95_high": hi,
                "collision_rate": sum(r["collision"] for r in trials) / n,
                "timeout_rate": sum(r["timeout"] for r in trials) / n,
                "stuck_rate": sum(r["stuck"] for r in trials) / n,
                "other_rate": sum(_other(r) for r in trials) / n,
            }
            for c in MEDIAN_COLUMNS:
                src = [r for r in ok if r["success"]] if c in SUCCESS_ONLY else ok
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


_OUR_COLUMNS = MEDIAN_COLUMNS[: MEDIAN_COLUMNS.index("fallbacks") + 1]
_FIELD_HEAD = (
    "| scenario | planner | relative gap | traversability | shortest path m "
    "| optimality factor | mission progress | goal velocity m/s | processing ms |"
)
_FIELD_ORDER = (
    "relative_gap",
    "traversability",
    "shortest_path_m",
    "optimality_factor",
    "mission_progress",
    "avg_goal_velocity_mps",
    "plan_ms_mean",
)


def _pct(x: float) -> str:
    # Whole percentages as integers, others to one decimal: 1 collision in 300 episodes
    # must not print as 0 %.
    v = 100 * x
    return f"{v:.0f}" if abs(v - round(v)) < 1e-9 else f"{v:.1f}"


def _n_and_rate(s: dict[str, Any]) -> tuple[str, str]:
    n = f"{s['trials']}" if s["trials"] == s["episodes"] else f"{s['trials']} ({s['episodes']})"
    rate = _pct(s["success_rate"])
    if math.isnan(s["success_ci95_low"]):
        return n, f"{rate} [one trial]"
    return n, f"{rate} [{_pct(s['success_ci95_low'])}, {_pct(s['success_ci95_high'])}]"


def summary_markdown(summary: list[dict[str, Any]], title: str = "Benchmark summary") -> str:
    """Two markdown tables: ours (rates in %, the Wilson interval in brackets), the field's."""
    head = (
        "| scenario | planner | n | success % [95% CI] | collision % | timeout % | stuck % "
        "| other % | errors | time to goal s | path m | min clearance m | speed m/s "
        "| plan ms p50 | plan ms p95 | plan ms max | solver fails | fallbacks |"
    )
    lines = [f"# {title}", "", head, "|" + "---|" * (head.count("|") - 1)]
    for s in summary:
        n, rate = _n_and_rate(s)
        lines.append(
            f"| {s['scenario']} | {s['label']} | {n} | {rate} | {_pct(s['collision_rate'])} "
            f"| {_pct(s['timeout_rate'])} | {_pct(s['stuck_rate'])} | {_pct(s['other_rate'])} "
            f"| {s['errors']} | " + " | ".join(_fmt(s[f"{c}_median"]) for c in _OUR_COLUMNS) + " |"
        )
    lines += [
        "",
        "n: distinct trials (episodes in brackets when some seeds gave identical episodes, "
        "which count once; one trial gets no interval). Rates over trials (errors count as "
        "failures); other %: episodes the env ended without success or collision (left the "
        "flight volume). The remaining columns are medians over episodes without an error "
        "(time to goal: successful episodes only).",
        "",
        "## The field's metrics (AvoidBench)",
        "",
        _FIELD_HEAD,
        "|" + "---|" * (_FIELD_HEAD.count("|") - 1),
    ]
    for s in summary:
        lines.append(
            f"| {s['scenario']} | {s['label']} | "
            + " | ".join(_fmt(s[f"{c}_median"]) for c in _FIELD_ORDER)
            + " |"
        )
    lines += [
        "",
        "Medians. Relative gap: narrowest passage a route must pass / agent diameter; "
        "traversability: AvoidBench's, / agent diameter (both per scenario and seed); "
        "optimality factor: path length / shortest collision-free path, and goal velocity: "
        "shortest path / time to goal (successful episodes); mission progress: share of the "
        "geodesic distance to the goal covered; processing: mean planning ms per step. "
        "Definitions: docs/metrics.md.",
        "",
    ]
    return "\n".join(lines)


def distinct_errors(rows: list[dict[str, Any]]) -> list[tuple[str, list[tuple[str, str, int]]]]:
    """Each distinct error message once, whole, with the (label, scenario, seed) it hit,
    most frequent first."""
    errs: dict[str, list[tuple[str, str, int]]] = {}
    for r in rows:
        if r["error"]:
            errs.setdefault(r["error"], []).append((r["label"], r["scenario"], r["seed"]))
    return sorted(errs.items(), key=lambda kv: -len(kv[1]))


def _where(keys: list[tuple[str, str, int]], limit: int = 4) -> str:
    shown = ", ".join(f"{p} on {sc} seed {s}" for p, sc, s in keys[:limit])
    return shown + (f" and {len(keys) - limit} more" if len(keys) > limit else "")


def error_digest(rows: list[dict[str, Any]]) -> str:
    """Every distinct error message, whole, for the bottom of summary.md."""
    errs = distinct_errors(rows)
    if not errs:
        return ""
    lines = ["## Errors", ""]
    for msg, keys in errs:
        lines += [f"- {len(keys)} episode(s): {_where(keys)}", "", "  ```", f"  {msg}", "  ```", ""]
    return "\n".join(lines)


def format_errors(rows: list[dict[str, Any]]) -> str:
    """The distinct errors as plain text for the terminal (each message whole, once)."""
    errs = distinct_errors(rows)
    out = [f"{sum(len(k) for _, k in errs)} episode(s) failed with {len(errs)} distinct error(s):"]
    for i, (msg, keys) in enumerate(errs, 1):
        out.append(f"[{i}] {len(keys)} episode(s): {_where(keys)}\n    {msg}")
    return "\n".join(out)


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
