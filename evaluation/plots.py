"""Figures of a sweep, drawn from episodes.csv rows and the saved trajectory .npz files.

- `portrait_<scenario>.png`: top-down (x-y, world frame, metres) paths of every
  planner over the obstacles, one panel per seed (the paper's first figure as a
  family portrait).
- `timing_<planner>.png`: per-step planning time split by the planner's stages
  (stacked, one episode) and the distribution of every stage over all steps.
- `rates.png`: success and collision rates per planner and scenario with 95 %
  Wilson intervals.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from evaluation.metrics import wilson_interval  # noqa: E402
from evaluation.results_io import load_trajectory, safe_name, trajectory_path  # noqa: E402

OUTCOME_MARKERS = {"success": "*", "collision": "X", "timeout": "s", "stuck": "s", "other": "o"}


def planner_colors(planners: list[str]) -> dict[str, Any]:
    cmap = plt.get_cmap("tab10")
    return {p: cmap(i % 10) for i, p in enumerate(planners)}


def outcome(row: dict[str, Any]) -> str:
    for k in ("success", "collision", "timeout", "stuck"):
        if row.get(k):
            return k
    return "other"


def draw_obstacles(ax, obstacles: list[dict[str, Any]], color="0.55") -> None:
    """Top-down footprints: boxes as rotated rectangles, cylinders and spheres as circles."""
    for ob in obstacles:
        c = np.asarray(ob["center"], dtype=float)
        kind = ob.get("type")
        if kind == "box":
            hx, hy = ob["half_extents"][:2]
            yaw = float(ob.get("yaw", 0.0))
            rot = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
            corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) @ rot.T + c[:2]
            patch = Polygon(corners, closed=True)
        elif kind in ("cylinder", "sphere"):
            patch = Circle(c[:2], float(ob["radius"]))
        else:
            continue
        patch.set_facecolor(color)
        patch.set_edgecolor("0.3")
        patch.set_alpha(0.6 if ob.get("motion") is None else 0.3)
        ax.add_patch(patch)


def _load(out: Path, row: dict[str, Any]) -> dict[str, np.ndarray] | None:
    path = trajectory_path(out, row["planner"], row["scenario"], row["seed"])
    return load_trajectory(path) if path.is_file() else None


def portrait(out: Path, scenario: str, rows: list[dict[str, Any]], colors, max_seeds: int = 3):
    """Top-down paths of every planner for up to `max_seeds` seeds of one scenario."""
    rows = [r for r in rows if r["scenario"] == scenario and not r["error"]]
    seeds = sorted({r["seed"] for r in rows})[:max_seeds]
    if not seeds:
        return None
    fig, axes = plt.subplots(1, len(seeds), figsize=(5.2 * len(seeds), 4.4), squeeze=False)
    for ax, seed in zip(axes[0], seeds, strict=True):
        obstacles_drawn = False
        pts = []
        for r in (r for r in rows if r["seed"] == seed):
            tr = _load(out, r)
            if tr is None:
                continue
            if not obstacles_drawn:
                draw_obstacles(ax, json.loads(str(tr["obstacles_json"])))
                ax.plot(*tr["pos"][0, :2], "k^", ms=8, zorder=5)
                ax.plot(*tr["goal"][:2], marker="*", color="gold", mec="k", ms=16, zorder=5)
                pts += [tr["pos"][0, :2], tr["goal"][:2]]
                obstacles_drawn = True
            pos = tr["pos"]
            col = colors[r["planner"]]
            ax.plot(pos[:, 0], pos[:, 1], color=col, lw=1.8, label=r["planner"], zorder=4)
            ax.plot(
                *pos[-1, :2],
                marker=OUTCOME_MARKERS[outcome(r)],
                color=col,
                mec="k",
                ms=10,
                zorder=6,
                ls="none",
            )
            pts.append(pos[:, :2])
        if pts:
            allp = np.vstack([np.atleast_2d(p) for p in pts])
            lo, hi = allp.min(0) - 2.0, allp.max(0) + 2.0
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"{scenario}, seed {seed}")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(alpha=0.3)
    handles, labels = axes[0][0].get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    marker_note = "end: * success, X collision, s timeout/stuck"
    fig.legend(
        uniq.values(),
        uniq.keys(),
        loc="upper center",
        ncol=min(6, len(uniq)),
        title=marker_note,
        fontsize=9,
        title_fontsize=8,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.86))
    path = out / "plots" / f"portrait_{safe_name(scenario)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def timing(out: Path, planner: str, rows: list[dict[str, Any]]):
    """Per-step planning time by stage: one episode stacked, and all steps as box plots."""
    rows = [r for r in rows if r["planner"] == planner and not r["error"]]
    trajs = [(r, t) for r in rows if (t := _load(out, r)) is not None and len(t["plan_ms"])]
    if not trajs:
        return None
    stage_keys = sorted({k for _, t in trajs for k in t if k.startswith("stage_")})
    parts = [k for k in stage_keys if k != "stage_total_ms"]
    # the representative episode: the longest one (most steps to look at)
    rep_row, rep = max(trajs, key=lambda rt: len(rt[1]["plan_ms"]))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [3, 2]})
    steps = np.arange(len(rep["plan_ms"]))
    if parts:
        stack = [np.nan_to_num(rep[k]) if k in rep else np.zeros(len(steps)) for k in parts]
        a1.stackplot(steps, stack, labels=[k[6:] for k in parts], alpha=0.8)
    a1.plot(steps, rep["plan_ms"], "k-", lw=1.0, label="predict() wall time")
    a1.set_xlabel("step")
    a1.set_ylabel("ms")
    a1.set_title(f"{planner}: {rep_row['scenario']} seed {rep_row['seed']}")
    a1.legend(fontsize=8, loc="upper right")
    a1.grid(alpha=0.3)
    names = [k[6:] for k in parts] + ["predict() wall time"]
    data = [np.concatenate([t[k] for _, t in trajs if k in t]) for k in parts]
    data.append(np.concatenate([t["plan_ms"] for _, t in trajs]))
    data = [d[np.isfinite(d)] for d in data]
    a2.boxplot(data, vert=False, showfliers=True, flierprops={"markersize": 2})
    a2.set_yticks(range(1, len(names) + 1), names, fontsize=8)
    a2.set_xscale("log")
    a2.set_xlabel("ms per step (log)")
    a2.set_title(f"all {sum(len(d) for d in data[-1:])} steps, {len(trajs)} episodes")
    a2.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    path = out / "plots" / f"timing_{safe_name(planner)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def rates(out: Path, summary: list[dict[str, Any]], colors):
    """Grouped bars: success and collision rate per scenario and planner, Wilson 95 % bars."""
    scenarios = list(dict.fromkeys(s["scenario"] for s in summary))
    planners = list(dict.fromkeys(s["planner"] for s in summary))
    fig, axes = plt.subplots(1, 2, figsize=(max(8, 2.2 * len(scenarios) * 2), 4.0))
    width = 0.8 / max(1, len(planners))
    for ax, (key, label) in zip(
        axes, [("success", "success rate"), ("collision", "collision rate")], strict=True
    ):
        for j, p in enumerate(planners):
            xs, ys, err = [], [], []
            for i, sc in enumerate(scenarios):
                s = next((s for s in summary if s["planner"] == p and s["scenario"] == sc), None)
                if s is None:
                    continue
                n = s["episodes"]
                k = round(s[f"{key}_rate"] * n)
                lo, hi = wilson_interval(k, n)
                rate = k / n
                xs.append(i + (j - (len(planners) - 1) / 2) * width)
                ys.append(rate)
                err.append((rate - lo, hi - rate))
            ax.bar(
                xs,
                ys,
                width * 0.95,
                color=colors[p],
                label=p,
                yerr=np.array(err).T if err else None,
                capsize=3,
            )
        ax.set_xticks(range(len(scenarios)), scenarios, rotation=20, fontsize=8)
        ax.set_ylim(0, 1.05)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize=8)
    fig.suptitle("95% Wilson intervals")
    fig.tight_layout()
    path = out / "plots" / "rates.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def draw_all(out: Path, rows: list[dict[str, Any]], summary: list[dict[str, Any]]) -> list[Path]:
    """Every figure above for a sweep directory; returns the PNG paths written."""
    out = Path(out)
    (out / "plots").mkdir(parents=True, exist_ok=True)
    planners = list(dict.fromkeys(r["planner"] for r in rows))
    colors = planner_colors(planners)
    figs = [rates(out, summary, colors)]
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        figs.append(portrait(out, sc, rows, colors))
    for p in planners:
        figs.append(timing(out, p, rows))
    return [f for f in figs if f is not None]
