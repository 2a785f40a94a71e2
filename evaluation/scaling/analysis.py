"""From a scaling run's sweep directories to per-level statistics and power-law fits.

`level_rows(out)`: one row per cell of `<out>/cells.json`: outcomes (success, collision,
stuck, errors), the scenario's mean obstacle count, and p50 / p95 / max (ms) of each
per-step time series pooled over the cell's episodes:

| metric | trajectory key | what |
|---|---|---|
| plan | plan_ms | wall clock of `predict` (the harness's planning time) |
| plan_cpu | extra_cpu_total_ms | the planner thread's CPU time for the step |
| solve, solve_cpu | stage_solve_ms, extra_cpu_solve_ms | the MPC solve, wall and CPU |
| fit_cpu | extra_cpu_fit_ms | the constraint parameters stage, CPU |
| preprocess_cpu | extra_cpu_preprocess_ms | perception (scan, erosion, SH fit, ellipsoids), CPU |
| erosion, erosion_cpu | extra_sh_erosion_ms, extra_sh_erosion_cpu_ms | SH: erosion |
| sh_fit, sh_fit_cpu | extra_sh_fit_ms, extra_sh_fit_cpu_ms | SH: constrained LSQ fit |

CPU time (`time.thread_time` of the planner's thread) is what the fits are read from on a
shared machine: wall clock there also counts the time other processes held the core.

plus, on the GAP axis, the smallest gap passed reliably (`evaluation.gap_experiment`).
`fit_rows(levels)`: a power law per curve (see `CURVES`).
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.gap_experiment import gap_points, threshold
from evaluation.metrics import wilson_interval
from evaluation.results_io import load_trajectory, read_episodes, trajectory_path
from evaluation.scaling.fit import power_law
from evaluation.scaling.run import MANIFEST

# metric -> trajectory key (`evaluation.rollout`: "stage_<name>" from the record's
# `timings_ms()`, "extra_<name>" from its `extra_timings_ms()`), then the key the same
# series had before the planner contract (`planners.protocol`), so older runs still read
SERIES = {
    "plan": ("plan_ms",),
    "plan_cpu": ("extra_cpu_total_ms", "cpu_stage_total_ms"),
    "solve": ("stage_solve_ms",),
    "solve_cpu": ("extra_cpu_solve_ms", "cpu_stage_solve_ms"),
    "fit_cpu": ("extra_cpu_fit_ms", "cpu_stage_fit_ms"),
    "preprocess_cpu": ("extra_cpu_preprocess_ms",),
    "erosion": ("extra_sh_erosion_ms", "info_sh_erosion_ms"),
    "erosion_cpu": ("extra_sh_erosion_cpu_ms", "info_sh_erosion_cpu_ms"),
    "sh_fit": ("extra_sh_fit_ms", "info_sh_fit_ms"),
    "sh_fit_cpu": ("extra_sh_fit_cpu_ms", "info_sh_fit_cpu_ms"),
}
STATS = ("p50", "p95", "max")
# axis -> (x column, metrics to fit); one curve per (axis, variant, scenario, metric, stat)
CURVES = {
    "obstacles": ("n_obstacles", ("plan_cpu", "plan", "preprocess_cpu", "solve_cpu")),
    "rays": ("x", ("erosion_cpu", "sh_fit_cpu", "plan_cpu", "erosion", "sh_fit", "plan")),
    "sh_order": ("x", ("erosion_cpu", "sh_fit_cpu", "solve_cpu", "plan_cpu", "plan")),
    "horizon": ("x", ("solve_cpu", "plan_cpu", "solve", "plan")),
}


def load_manifest(out: str | Path) -> list[dict[str, Any]]:
    path = Path(out) / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: run the scaling benchmark into {out} first")
    return json.loads(path.read_text())


def _pooled(out_dir: Path, rows: list[dict[str, Any]]) -> tuple[dict[str, list], list[int]]:
    series: dict[str, list] = defaultdict(list)
    counts = []
    for r in rows:
        path = trajectory_path(out_dir, r["planner"], r["scenario"], r["seed"])
        if r["error"] or not path.is_file():
            continue
        t = load_trajectory(path)
        counts.append(len(json.loads(str(t["obstacles_json"]))))
        for name, keys in SERIES.items():
            key = next((k for k in keys if k in t), None)
            if key is not None:
                series[name].append(np.asarray(t[key], dtype=float))
    return series, counts


def _stats(chunks: list[np.ndarray]) -> dict[str, float]:
    v = np.concatenate(chunks) if chunks else np.zeros(0)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return dict.fromkeys(STATS, math.nan)
    p50, p95 = np.percentile(v, [50, 95])
    return {"p50": float(p50), "p95": float(p95), "max": float(v.max())}


def cell_row(out: Path, rec: dict[str, Any]) -> dict[str, Any]:
    """Statistics of one cell (see the module docstring)."""
    d = out / rec["directory"]
    rows = read_episodes(d / "episodes.csv")
    ok = [r for r in rows if not r["error"]]
    n = len(ok)
    k = sum(r["success"] for r in ok)
    lo, hi = wilson_interval(k, n)
    series, counts = _pooled(d, rows)
    row: dict[str, Any] = {
        "axis": rec["axis"],
        "variant": rec["variant"],
        "scenario": rec["scenario"],
        "x": float(rec["x"]),
        "episodes": n,
        "errors": len(rows) - n,
        "success": k,
        "success_rate": k / n if n else math.nan,
        "success_ci_low": lo,
        "success_ci_high": hi,
        "collision": sum(r["collision"] for r in ok),
        "stuck": sum(r["stuck"] for r in ok),
        "steps": int(sum(r["steps"] for r in ok)),
        "n_obstacles": float(np.mean(counts)) if counts else math.nan,
    }
    for name in SERIES:
        for s, v in _stats(series.get(name, [])).items():
            row[f"{name}_{s}"] = v
    if rec["axis"] == "gap":
        pts = gap_points(ok)
        row["gap_threshold_m"] = threshold(pts) if pts else math.nan
        row["gap_widest_m"] = max((p.gap_width for p in pts), default=math.nan)
    return row


def level_rows(out: str | Path) -> list[dict[str, Any]]:
    """One statistics row per cell of the run in `out` (cells with no episodes skipped)."""
    out = Path(out)
    rows = [cell_row(out, rec) for rec in load_manifest(out)]
    return [r for r in rows if r["episodes"] or r["errors"]]


def curves(levels: list[dict[str, Any]]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    """Rows grouped by (axis, variant, scenario), each group sorted by x."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in levels:
        groups[(r["axis"], r["variant"], r["scenario"])].append(r)
    return {k: sorted(v, key=lambda r: r["x"]) for k, v in groups.items()}


def fit_rows(levels: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A power law per (axis, variant, scenario, metric, statistic) of `CURVES`."""
    out = []
    for (axis, variant, scen), rows in curves(levels).items():
        if axis not in CURVES:
            continue
        xcol, metrics = CURVES[axis]
        x = np.array([r[xcol] for r in rows], dtype=float)
        for m in metrics:
            for s in STATS:
                y = np.array([r.get(f"{m}_{s}", math.nan) for r in rows], dtype=float)
                if not np.isfinite(y).any():
                    continue
                f = power_law(x, y)
                out.append(
                    {
                        "axis": axis,
                        "variant": variant,
                        "scenario": scen,
                        "x": xcol,
                        "metric": f"{m}_{s}",
                        "exponent": f.exponent,
                        "stderr": f.stderr,
                        "ci95_low": f.ci95[0],
                        "ci95_high": f.ci95[1],
                        "prefactor_ms": f.prefactor,
                        "points": f.n,
                        "x_min": f.x_range[0],
                        "x_max": f.x_range[1],
                        "y_at_x_min": float(y[np.argmin(x)]),
                        "y_at_x_max": float(y[np.argmax(x)]),
                        "source": rows[0].get("source", ""),
                    }
                )
    return out


def ratio_rows(levels: list[dict[str, Any]], reference: str = "sh-mpc") -> list[dict[str, Any]]:
    """Obstacle axis: each planner's planning-step CPU p50 / p95 over `reference`'s at the
    same scenario and level, only where both rows come from the same run (`source`), so
    the ratio does not carry a change of code or of machine load between runs."""
    ref = {
        (r["scenario"], r["x"], r.get("source", "")): r
        for r in levels
        if r["axis"] == "obstacles" and r["variant"] == reference
    }
    out = []
    for r in levels:
        base = ref.get((r["scenario"], r["x"], r.get("source", "")))
        if r["axis"] != "obstacles" or r["variant"] == reference or base is None:
            continue
        row = {"variant": r["variant"], "reference": reference, "scenario": r["scenario"]}
        row.update({"x": r["x"], "n_obstacles": r["n_obstacles"]})
        for s in ("p50", "p95"):
            num, den = r[f"plan_cpu_{s}"], base[f"plan_cpu_{s}"]
            row[f"plan_cpu_{s}_ratio"] = num / den if den > 0 else math.nan
        out.append(row)
    return sorted(out, key=lambda r: (r["scenario"], r["variant"], r["x"]))


def env_fit_rows(env: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Power laws of env step time per world (process CPU p50 / p95, and wall p50) against
    obstacle count (per scenario, 1024 rays) and against rays (the ray-count levels), one
    set per (backend, worlds per call)."""
    out = []
    groups: dict[tuple[str, int, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in env:
        xcol = "n_obstacles" if r["density"] is not None else "n_rays"
        groups[(r.get("backend", "pybullet"), int(r.get("worlds", 1)), r["scenario"], xcol)].append(
            r
        )
    for (backend, worlds, scen, xcol), rows in sorted(groups.items()):
        if xcol == "n_obstacles":
            rows = [r for r in rows if r["n_rays"] == 1024]
        x = [r[xcol] for r in rows]
        for clock, s in (("cpu", "p50"), ("cpu", "p95"), ("wall", "p50")):
            key = (
                f"world_step_{clock}_ms"
                if f"world_step_{clock}_ms" in rows[0]
                else f"step_{clock}_ms"
            )
            f = power_law(x, [r[key][s] for r in rows])
            out.append(
                {
                    "backend": backend,
                    "worlds": worlds,
                    "scenario": scen,
                    "x": xcol,
                    "metric": f"world_step_{clock}_{s}",
                    "exponent": f.exponent,
                    "stderr": f.stderr,
                    "ci95_low": f.ci95[0],
                    "ci95_high": f.ci95[1],
                    "points": f.n,
                    "y_at_x_min": float(rows[int(np.argmin(x))][key][s]),
                    "y_at_x_max": float(rows[int(np.argmax(x))][key][s]),
                }
            )
    return out
