"""Matplotlib plot of one episode: top-down (x-y) and side-on (x-z) views.

Draws the scenario's bounds, obstacles (at their initial poses; moving ones
dashed, with their pose at the end of the path drawn solid), the flown path, the
agent's bounding circle at the start and end, the start and the goal with its
tolerance. Uses `matplotlib.figure.Figure` directly (no pyplot state, any backend).
Units: metres; world frame, z up.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon, Rectangle

from sh_gym.scenarios.primitives import check_primitive
from sh_gym.scenarios.types import Obstacle, ScenarioSpec, at_time

_OBSTACLE_STYLE = {"facecolor": "0.55", "edgecolor": "0.2", "alpha": 0.8}


def _draw_obstacle(ax_top, ax_side, ob: Obstacle, **style) -> None:
    """The obstacle's outline (`Primitive.outline`) in the top and the side view."""
    check_primitive(ob)
    ax_top.add_patch(Polygon(ob.outline("xy"), closed=True, **style))
    ax_side.add_patch(Polygon(ob.outline("xz"), closed=True, **style))


def plot_episode(
    scenario: ScenarioSpec,
    path: np.ndarray | Sequence[Sequence[float]],
    out_path: str | os.PathLike | None = None,
    *,
    agent_radius: float = 0.2,
    end_time: float | None = None,
    title: str | None = None,
) -> Figure:
    """Plot an episode; returns the figure and writes it to `out_path` (PNG, ...) if given.

    Args:
        scenario: the episode's scenario (obstacles at t = 0).
        path: drone positions (n, 3), world frame, m.
        out_path: file to save to (the format follows the suffix).
        agent_radius: radius (m) of the agent's bounding ball, drawn at start and end.
        end_time: sim time (s) at the end of the path, to draw moving obstacles there.
        title: figure title (default: the scenario name).
    """
    pts = np.asarray(path, dtype=float).reshape(-1, 3)
    lo, hi = np.asarray(scenario.bounds_min), np.asarray(scenario.bounds_max)
    span_x, span_y, span_z = hi - lo
    width = 10.0
    fig = Figure(figsize=(width, width * (span_y + span_z) / span_x * 1.0 + 1.2))
    ax_top, ax_side = fig.subplots(
        2, 1, gridspec_kw={"height_ratios": [max(span_y, 1e-3), max(span_z, 1e-3)]}
    )
    for ob in scenario.obstacles:
        if ob.motion is not None:
            _draw_obstacle(ax_top, ax_side, ob, fill=False, edgecolor="0.4", linestyle="--")
            if end_time is not None:
                _draw_obstacle(ax_top, ax_side, at_time(ob, end_time), **_OBSTACLE_STYLE)
        else:
            _draw_obstacle(ax_top, ax_side, ob, **_OBSTACLE_STYLE)
    start, goal = np.asarray(scenario.start_position), np.asarray(scenario.goal_position)
    for ax, (i, j), name in ((ax_top, (0, 1), "y"), (ax_side, (0, 2), "z")):
        ax.add_patch(
            Rectangle(
                (lo[i], lo[j]),
                hi[i] - lo[i],
                hi[j] - lo[j],
                fill=False,
                edgecolor="k",
                linewidth=0.8,
                linestyle=":",
            )
        )
        if len(pts):
            ax.plot(pts[:, i], pts[:, j], color="tab:blue", linewidth=1.8, label="path")
            for p in (pts[0], pts[-1]):
                ax.add_patch(Circle((p[i], p[j]), agent_radius, fill=False, edgecolor="tab:blue"))
        ax.add_patch(
            Circle((goal[i], goal[j]), scenario.goal_tolerance, color="tab:green", alpha=0.3)
        )
        ax.plot(start[i], start[j], "o", color="tab:orange", markersize=7, label="start")
        ax.plot(goal[i], goal[j], "*", color="tab:green", markersize=12, label="goal")
        ax.set_xlim(lo[i] - 0.2, hi[i] + 0.2)
        ax.set_ylim(lo[j] - 0.2, hi[j] + 0.2)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel(f"{name} (m)")
        ax.grid(True, linewidth=0.3)
    ax_top.set_title("top-down", fontsize=10, loc="left")
    ax_side.set_title("side-on (looking along +y)", fontsize=10, loc="left")
    ax_top.legend(loc="upper right", fontsize=8)
    fig.suptitle(title if title is not None else scenario.name)
    fig.tight_layout()
    if out_path is not None:
        fig.savefig(out_path, dpi=120)
    return fig
