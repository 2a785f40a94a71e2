"""Figures of a sweep, drawn from episodes.csv rows and the saved trajectory .npz files.

- `portrait_<scenario>.png`: top-down (x-y, world frame, metres) paths of every
  planner over the obstacles, one panel per seed (the paper's first figure as a
  family portrait).
- `timing_<planner>.png`: per-step planning time split by the planner's stages
  (stacked, one episode) and the distribution of every stage over all steps.
- `rates.png`: success and collision rates per planner and scenario with 95 %
  Wilson intervals.
- `success_vs_gap.png`: success against relative gap size (`evaluation.plot_gap`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from evaluation.metrics import wilson_interval  # noqa: E402
from evaluation.results_io import load_trajectory, safe_name, trajectory_path  # noqa: E402
from sh_gym.scenarios.geometry import aabb  # noqa: E402
from sh_gym.scenarios.primitives import PRIMITIVES, obstacle_from_record  # noqa: E402

# boxplot's `vert` became `orientation` in matplotlib 3.10 (vert deprecated in 3.11)
_MPL = tuple(int(x) for x in matplotlib.__version__.split(".")[:2])
_HORIZONTAL = {"orientation": "horizontal"} if _MPL >= (3, 10) else {"vert": False}
OUTCOME_MARKERS = {"success": "*", "collision": "X", "timeout": "s", "stuck": "s", "other": "o"}


def planner_colors(planners: list[str]) -> dict[str, Any]:
    cmap = plt.get_cmap("tab10")
    return {p: cmap(i % 10) for i, p in enumerate(planners)}


def outcome(row: dict[str, Any]) -> str:
    for k in ("success", "collision", "timeout", "stuck"):
        if row.get(k):
            return k
    return "other"


def draw_obstacles(ax, obstacles: list[dict[str, Any]], z_band=None, color="0.55") -> None:
    """Top-down footprints (each primitive's `outline("xy")`) of saved obstacle records.

    Obstacles entirely outside `z_band` (m, the altitudes flown) are drawn faint and
    dashed, since a path may pass over or under them; moving ones are lighter. Records
    of a type this version does not know are skipped.
    """
    for rec in obstacles:
        if rec.get("type") not in PRIMITIVES:
            continue
        ob = obstacle_from_record(rec)
        patch = Polygon(ob.outline("xy"), closed=True)
        lo, hi = aabb(ob)
        zlo, zhi = float(lo[2]), float(hi[2])
        off_band = z_band is not None and (zhi < z_band[0] or zlo > z_band[1])
        patch.set_facecolor(color)
        patch.set_edgecolor("0.3")
        if off_band:
            patch.set_alpha(0.15)
            patch.set_linestyle("--")
        else:
            patch.set_alpha(0.6 if ob.motion is None else 0.3)
        ax.add_patch(patch)


def _load(out: Path, row: dict[str, Any]) -> dict[str, np.ndarray] | None:
    path = trajectory_path(out, row["label"], row["scenario"], row["seed"])
    return load_trajectory(path) if path.is_file() else None


def _limits(tr: dict[str, np.ndarray], paths: list[np.ndarray], margin: float = 3.0):
    """x-y view: the scenario's bounds, cropped to `margin` m around start, goal and paths."""
    pts = np.vstack([tr["pos"][:1, :2], tr["goal"][None, :2], *[p[:, :2] for p in paths]])
    lo = np.maximum(tr["bounds_min"][:2], pts.min(0) - margin)
    hi = np.minimum(tr["bounds_max"][:2], pts.max(0) + margin)
    return lo, hi


def portrait(out: Path, scenario: str, rows: list[dict[str, Any]], colors, max_seeds: int = 3):
    """Top-down paths of every planner for up to `max_seeds` seeds of one scenario."""
    rows = [r for r in rows if r["scenario"] == scenario and not r["error"]]
    panels = []  # (seed, [(row, trajectory), ...])
    for seed in sorted({r["seed"] for r in rows}):
        got = [(r, t) for r in rows if r["seed"] == seed and (t := _load(out, r)) is not None]
        if got:
            panels.append((seed, got))
        if len(panels) == max_seeds:
            break
    if not panels:
        return None
    views = [_limits(got[0][1], [t["pos"] for _, t in got]) for _, got in panels]
    w, h = max(hi[0] - lo[0] for lo, hi in views), max(hi[1] - lo[1] for lo, hi in views)
    wide = w / max(h, 1e-6) > 1.6  # wide scenes stack their panels vertically
    n = len(panels)
    if wide:
        fig, axes = plt.subplots(
            n,
            1,
            figsize=(11, min(3.2 * n, 0.9 + n * 11 * h / w + 0.6 * n)),
            squeeze=False,
            layout="constrained",
        )
        axes = axes[:, 0]
    else:
        fig, axes = plt.subplots(
            1, n, figsize=(4.6 * n, 4.6 * h / w + 1.2), squeeze=False, layout="constrained"
        )
        axes = axes[0]
    for ax, (seed, got), (lo, hi) in zip(axes, panels, views, strict=True):
        tr0 = got[0][1]
        z = np.concatenate([t["pos"][:, 2] for _, t in got])
        r = float(tr0["agent_radius"])
        draw_obstacles(ax, json.loads(str(tr0["obstacles_json"])), (z.min() - r, z.max() + r))
        ax.plot(*tr0["pos"][0, :2], "k^", ms=8, zorder=7, label="start")
        ax.plot(
            *tr0["goal"][:2],
            marker="*",
            color="gold",
            mec="k",
            ms=16,
            zorder=5,
            ls="none",
            label="goal",
        )
        for r, tr in got:
            pos, col = tr["pos"], colors[r["label"]]
            ax.plot(pos[:, 0], pos[:, 1], color=col, lw=1.8, label=r["label"], zorder=4)
            ax.plot(
                *pos[-1, :2],
                marker=OUTCOME_MARKERS[outcome(r)],
                color=col,
                mec="k",
                ms=10,
                zorder=6,
                ls="none",
            )
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"{scenario}, seed {seed}", fontsize=10)
        ax.set_ylabel("y (m)")
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("x (m)")
    handles, labels = axes[0].get_legend_handles_labels()
    uniq = dict(zip(labels, handles, strict=True))
    fig.legend(
        uniq.values(),
        uniq.keys(),
        loc="outside upper center",
        ncol=min(7, len(uniq)),
        title="path end: * success, X collision, s timeout/stuck, o other; "
        "faint obstacles: above or below every path",
        fontsize=9,
        title_fontsize=8,
    )
    path = out / "plots" / f"portrait_{safe_name(scenario)}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


_PIPELINE = ("preprocess", "fit", "build", "setup", "solve")


def _stage_order(key: str) -> tuple[int, str]:
    """Pipeline order (preprocess, fit, ..., solve), then the rest alphabetically."""
    name = key.removeprefix("stage_").removesuffix("_ms")
    return (_PIPELINE.index(name) if name in _PIPELINE else len(_PIPELINE), name)


def timing(out: Path, planner: str, rows: list[dict[str, Any]]):
    """Per-step planning time by stage: one episode stacked, and all steps as box plots."""
    rows = [r for r in rows if r["label"] == planner and not r["error"]]
    trajs = [(r, t) for r in rows if (t := _load(out, r)) is not None and len(t["plan_ms"])]
    if not trajs:
        return None
    stage_keys = sorted({k for _, t in trajs for k in t if k.startswith("stage_")})
    parts = sorted((k for k in stage_keys if k != "stage_total_ms"), key=_stage_order)
    # the representative episode: the longest one (most steps to look at)
    rep_row, rep = max(trajs, key=lambda rt: len(rt[1]["plan_ms"]))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [3, 2]})
    steps = np.arange(len(rep["plan_ms"]))
    if parts:
        stack = [np.nan_to_num(rep[k]) if k in rep else np.zeros(len(steps)) for k in parts]
        a1.stackplot(steps, stack, labels=[k[6:] for k in parts], alpha=0.8)
    a1.plot(steps, rep["plan_ms"], "k-", lw=1.0, label="predict() wall time")
    budget = 1e3 * float(rep["decision_dt"])
    a1.axhline(budget, color="r", ls="--", lw=1, label=f"decision period {budget:g} ms")
    a1.set_xlabel("step")
    a1.set_ylabel("ms")
    a1.set_title(f"{planner}: {rep_row['scenario']} seed {rep_row['seed']}")
    a1.legend(fontsize=8, loc="upper right")
    a1.grid(alpha=0.3)
    names = [k[6:] for k in parts] + ["predict() wall time"]
    data = [np.concatenate([t[k] for _, t in trajs if k in t]) for k in parts]
    data.append(np.concatenate([t["plan_ms"] for _, t in trajs]))
    data = [d[np.isfinite(d)] for d in data]
    a2.boxplot(data, showfliers=True, flierprops={"markersize": 2}, **_HORIZONTAL)
    a2.set_yticks(range(1, len(names) + 1), names, fontsize=8)
    a2.axvline(budget, color="r", ls="--", lw=1)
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
    planners = list(dict.fromkeys(s["label"] for s in summary))
    fig, axes = plt.subplots(1, 2, figsize=(max(8, 2.2 * len(scenarios) * 2), 4.0))
    width = 0.8 / max(1, len(planners))
    for ax, (key, label) in zip(
        axes, [("success", "success rate"), ("collision", "collision rate")], strict=True
    ):
        for j, p in enumerate(planners):
            xs, ys, err = [], [], []
            for i, sc in enumerate(scenarios):
                s = next((s for s in summary if s["label"] == p and s["scenario"] == sc), None)
                if s is None:
                    continue
                n = s["episodes"]
                k = round(s[f"{key}_rate"] * n)
                lo, hi = wilson_interval(k, n)
                rate = k / n
                xs.append(i + (j - (len(planners) - 1) / 2) * width)
                ys.append(rate)
                err.append((max(0.0, rate - lo), max(0.0, hi - rate)))
            ax.bar(
                xs,
                ys,
                width * 0.95,
                color=colors[p],
                label=p,
                yerr=np.array(err).T if err else None,
                capsize=3,
            )
            ax.plot(xs, ys, "o", color=colors[p], mec="k", ms=5)  # visible at rate 0 too
        ax.set_xticks(range(len(scenarios)), scenarios, rotation=20, fontsize=8)
        ax.set_ylim(-0.03, 1.05)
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
    planners = list(dict.fromkeys(r["label"] for r in rows))
    colors = planner_colors(planners)
    from evaluation.plot_gap import success_vs_gap

    figs = [rates(out, summary, colors), success_vs_gap(out, rows, colors)]
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        figs.append(portrait(out, sc, rows, colors))
    for p in planners:
        figs.append(timing(out, p, rows))
    return [f for f in figs if f is not None]
