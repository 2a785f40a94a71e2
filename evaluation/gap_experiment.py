"""The paper's gap experiment: success against gap width on NarrowGap, per planner and box width.

Geometry (3D, box width w, agent radius r, metres): a planner that wraps each box
in its bounding ellipsoid (semi-axes sqrt(3)/2 times the box size) needs a gap of
at least 2r + w(sqrt(3) - 1), which grows with the box; a planner that sees the
true free space (the SH planner's claim) needs about 2r, independent of the box.

`gap_episodes` builds the sweep (NarrowGap with `gap_width` and `box_width`
kwargs), `analyze` turns episodes.csv rows into success-vs-gap curves and the
smallest gap each planner passes reliably, and `write_gap_report` writes
gap_summary.csv / gap_summary.md and plots/gap_experiment.png.
"""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.metrics import wilson_interval
from evaluation.results_io import atomic_write_text, load_trajectory, read_episodes
from evaluation.rollout import RolloutConfig, ScenarioRef, resolve_scenario
from evaluation.sweep import EpisodeSpec, episode_list
from sh_gym.scenarios.primitives.box import ellipsoid_gap_width


def ellipsoid_bound(box_width: float, agent_radius: float) -> float:
    """Smallest gap (m) a bounding-ellipsoid planner can pass: 2r + w(sqrt(3) - 1)
    (the one formula, `sh_gym.scenarios.primitives.box.ellipsoid_gap_width`)."""
    return ellipsoid_gap_width(box_width, agent_radius)


def gap_label(gap_width: float, box_width: float) -> str:
    return f"NarrowGap:gap_width={gap_width:g}:box_width={box_width:g}"


def gap_episodes(
    planners: list[str],
    gap_widths: list[float],
    box_widths: list[float],
    seeds: list[int],
    config: RolloutConfig | dict[str, RolloutConfig] | None = None,
) -> list[EpisodeSpec]:
    """Every planner x box width x gap width x seed on NarrowGap."""
    scen = [resolve_scenario(gap_label(g, w)) for w in box_widths for g in sorted(set(gap_widths))]
    return episode_list(planners, scen, seeds, config)


def parse_widths(text: str) -> list[float]:
    """ "0.6,1.0" or a range "0.3:1.6:0.1" (start:stop:step, stop included)."""
    text = text.strip()
    try:
        if text.count(":") == 2:
            a, b, step = (float(x) for x in text.split(":"))
            if step <= 0 or b < a:
                raise ValueError
            n = int(math.floor((b - a) / step + 1e-9)) + 1
            return [round(a + i * step, 6) for i in range(n)]
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"bad width list {text!r}; use 0.6,1.0 or 0.3:1.6:0.1") from None
    if not values or min(values) <= 0:
        raise ValueError(f"widths must be positive, got {text!r}")
    return values


@dataclass(frozen=True)
class GapPoint:
    planner: str
    box_width: float
    gap_width: float
    episodes: int
    successes: int

    @property
    def rate(self) -> float:
        return self.successes / self.episodes if self.episodes else math.nan

    @property
    def ci95(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.episodes)


def _gap_kwargs(label: str) -> tuple[float, float] | None:
    try:
        ref: ScenarioRef = resolve_scenario(label)
    except ValueError:
        return None
    if not ref.env_id.startswith("ShGym/NarrowGap") or "gap_width" not in ref.kwargs:
        return None
    from sh_gym.scenarios import NarrowGapParams

    box = float(ref.kwargs.get("box_width", NarrowGapParams().box_width))
    return float(ref.kwargs["gap_width"]), box


def gap_points(rows: list[dict[str, Any]]) -> list[GapPoint]:
    """Success counts per (planner, box width, gap width) from NarrowGap rows."""
    acc: dict[tuple[str, float, float], list[int]] = {}
    for r in rows:
        gw = _gap_kwargs(r["scenario"])
        if gw is None:
            continue
        n_k = acc.setdefault((r["label"], gw[1], gw[0]), [0, 0])
        n_k[0] += 1
        n_k[1] += bool(r["success"])
    return [GapPoint(p, w, g, n, k) for (p, w, g), (n, k) in sorted(acc.items())]


def threshold(points: list[GapPoint], reliable: float = 0.8) -> float:
    """Smallest tested gap from which on the planner passes reliably (rate >= `reliable`
    at that gap and every wider one tested); NaN if it never does."""
    pts = sorted(points, key=lambda p: p.gap_width)
    best = math.nan
    for p in reversed(pts):
        if p.rate >= reliable:
            best = p.gap_width
        else:
            break
    return best


def analyze(rows: list[dict[str, Any]], reliable: float = 0.8) -> list[dict[str, Any]]:
    """Per planner and box width: the measured threshold gap (m)."""
    pts = gap_points(rows)
    out = []
    for p in dict.fromkeys(x.planner for x in pts):
        for w in sorted({x.box_width for x in pts if x.planner == p}):
            sel = [x for x in pts if x.planner == p and x.box_width == w]
            out.append(
                {
                    "planner": p,
                    "box_width_m": w,
                    "threshold_gap_m": threshold(sel, reliable),
                    "gaps_tested": len(sel),
                    "episodes": sum(x.episodes for x in sel),
                }
            )
    return out


def _agent_radius(out: Path, default: float) -> float:
    for f in sorted((out / "trajectories").rglob("*.npz"))[:1]:
        return float(load_trajectory(f)["agent_radius"])
    return default


def write_gap_report(out_dir: str | os.PathLike, reliable: float = 0.8) -> list[dict[str, Any]]:
    """gap_summary.csv, gap_summary.md and plots/gap_experiment.png for a gap sweep dir."""
    from sh_gym.scenarios import NOMINAL_AGENT_RADIUS

    out = Path(out_dir)
    rows = read_episodes(out / "episodes.csv")
    res = analyze(rows, reliable)
    r = _agent_radius(out, NOMINAL_AGENT_RADIUS)
    for x in res:
        x["ellipsoid_bound_m"] = ellipsoid_bound(x["box_width_m"], r)
        x["diameter_m"] = 2 * r
    cols = [
        "planner",
        "box_width_m",
        "threshold_gap_m",
        "diameter_m",
        "ellipsoid_bound_m",
        "gaps_tested",
        "episodes",
    ]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(cols)
    for x in res:
        w.writerow([f"{x[c]:.4g}" if isinstance(x[c], float) else x[c] for c in cols])
    atomic_write_text(out / "gap_summary.csv", buf.getvalue())
    md = [
        "# Gap experiment (NarrowGap)",
        "",
        f"Smallest gap passed reliably (success rate >= {reliable:.0%} there and at every wider "
        f"gap tested), agent radius r = {r:.3g} m. Ellipsoid bound = 2r + w(sqrt(3) - 1).",
        "",
        "| planner | box width w (m) | measured threshold (m) | 2r (m) | ellipsoid bound (m) |",
        "|---|---|---|---|---|",
    ]
    for x in res:
        t = x["threshold_gap_m"]
        md.append(
            f"| {x['planner']} | {x['box_width_m']:g} | {'none' if math.isnan(t) else f'{t:g}'} "
            f"| {2 * r:.3g} | {x['ellipsoid_bound_m']:.3g} |"
        )
    pts = gap_points(rows)
    if pts:
        _plot(out, pts, res, r)
        md += ["", "![gap experiment](plots/gap_experiment.png)", ""]
    atomic_write_text(out / "gap_summary.md", "\n".join(md) + "\n")
    return res


def _plot(out: Path, pts: list[GapPoint], res: list[dict[str, Any]], r: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from evaluation.plots import planner_colors

    planners = list(dict.fromkeys(p.planner for p in pts))
    colors = planner_colors(planners)
    boxes = sorted({p.box_width for p in pts})
    fig, axes = plt.subplots(1, len(boxes) + 1, figsize=(4.6 * (len(boxes) + 1), 4.0))
    for ax, w in zip(axes[:-1], boxes, strict=True):
        for p in planners:
            sel = sorted(
                (x for x in pts if x.planner == p and x.box_width == w), key=lambda x: x.gap_width
            )
            if not sel:
                continue
            g = np.array([x.gap_width for x in sel])
            ci = np.array([x.ci95 for x in sel])
            ax.plot(g, [x.rate for x in sel], "o-", color=colors[p], label=p)
            ax.fill_between(g, ci[:, 0], ci[:, 1], color=colors[p], alpha=0.15)
        ax.axvline(2 * r, color="k", ls=":", label="2r (drone)")
        ax.axvline(ellipsoid_bound(w, r), color="k", ls="--", label="ellipsoid bound")
        ax.set_title(f"box width w = {w:g} m")
        ax.set_xlabel("gap width (m)")
        ax.set_ylabel("success rate")
        ax.set_ylim(-0.03, 1.03)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    ax = axes[-1]
    wl = np.linspace(0, max(boxes) * 1.15, 50)
    ax.plot(wl, 2 * r + 0 * wl, "k:", label="2r")
    ax.plot(wl, ellipsoid_bound(wl, r), "k--", label="2r + w(sqrt(3)-1)")
    for i, p in enumerate(planners):
        sel = [x for x in res if x["planner"] == p]
        ws = np.array([x["box_width_m"] for x in sel]) + (i - len(planners) / 2) * 0.01
        th = np.array([x["threshold_gap_m"] for x in sel])
        ax.plot(ws, th, "o-", color=colors[p], ms=8, label=p)
        # never passed reliably: a hollow up-triangle at the widest gap tested
        widest = max(x.gap_width for x in pts)
        none = np.isnan(th)
        if none.any():
            ax.plot(
                ws[none], np.full(none.sum(), widest), "^", mfc="none", mec=colors[p], ms=10, mew=2
            )
    ax.set_xlabel("box width w (m)")
    ax.set_ylabel("smallest reliable gap (m)")
    ax.set_title("measured thresholds (hollow ^: none up to the widest gap)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    (out / "plots").mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "plots" / "gap_experiment.png", dpi=110)
    plt.close(fig)
