"""Figure of the guide (issue 18): the voxel map, the guide path and the SH region at one step.

One panel per scenario (BugTrap, Maze, Rooms; seed 0, `sh-mpc-guided`), top-down at the
flight altitude: the true walls (outlines), the map's occupied cells near that height (grey),
the path flown so far (black) and the rest of the episode (dotted), at the chosen step the
guide path (green), the SH region's horizontal slice (blue) and the local goal (star).

    .venv/bin/python benchmarks/guide_figure.py --out docs/img/guide_map_path_region.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

PANELS = (("BugTrap", 30), ("Maze", 45), ("Rooms", 45))  # (scenario, step drawn)


def _episode(env, planner, seed: int, at: int):
    """Fly one episode; keep the guide's output, a copy of its map, the SH region and the
    local goal at step `at`."""
    import copy

    obs, _ = env.reset(seed=seed)
    planner.reset()
    pts, snap, done, info, step = [np.array(obs["state"][:3], float)], None, False, {}, 0
    while not done:
        action, _ = planner.predict(obs)
        if step == at:
            snap = {
                "p0": pts[-1].copy(),
                "path": planner.last_percept.parts["guide"].path.copy(),
                "map": copy.deepcopy(planner.guide_part.guide.map),
                "region": planner.last_region,
                "goal": np.asarray(planner.last_record.info["local_goal"]),
                "point": planner.last_record.info.get("guide_point"),
            }
        obs, _, term, trunc, info = env.step(action)
        pts.append(np.array(obs["state"][:3], float))
        done, step = term or trunc, step + 1
    return np.array(pts), snap, info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/img/guide_map_path_region.png"))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    import gymnasium as gym
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    import planners
    import sh_gym  # noqa: F401
    from planners.guide.plot import draw_map_slice, draw_path, draw_region_slice
    from sh_gym.scenarios import geometry

    fig = Figure(figsize=(15, 5.2))
    axes = fig.subplots(1, len(PANELS))
    for ax, (name, at) in zip(axes, PANELS, strict=True):
        env = gym.make(f"ShGym/{name}-v1")
        env.reset(seed=args.seed)
        planner = planners.make("sh-mpc-guided", env)
        pts, snap, info = _episode(env, planner, args.seed, at)
        spec = env.unwrapped.spec_scenario
        vmap = None if snap is None else snap["map"]
        env.close()
        for ob in spec.obstacles:
            lo, hi = geometry.aabb(ob)
            ax.add_patch(
                Rectangle(lo[:2], *(hi - lo)[:2], fill=False, edgecolor="0.3", lw=0.8, zorder=3)
            )
        if vmap is not None:
            draw_map_slice(ax, vmap, float(snap["p0"][2]))
        ax.plot(pts[: at + 1, 0], pts[: at + 1, 1], "k-", lw=1.2, label="flown")
        ax.plot(pts[at:, 0], pts[at:, 1], "k:", lw=1.0, label="rest of the episode")
        if snap is not None:
            draw_path(ax, snap["path"], label="guide path")
            draw_region_slice(ax, snap["region"].radius, snap["p0"], label="SH region (slice)")
            if snap["point"] is not None:
                q = snap["point"]
                ax.plot(q[0], q[1], "D", color="tab:green", ms=6, label="path point chosen")
            ax.plot(*snap["goal"][:2], "*", color="tab:orange", ms=13, label="local goal")
            ax.plot(*snap["p0"][:2], "o", color="tab:blue", ms=5)
        ax.plot(*spec.goal_position[:2], "X", color="tab:red", ms=10, label="goal")
        outcome = "success" if info.get("is_success") else "failure"
        ax.set_title(f"{name}, seed {args.seed}: step {at} ({outcome})")
        ax.set_xlim(spec.bounds_min[0], spec.bounds_max[0])
        ax.set_ylim(spec.bounds_min[1], spec.bounds_max[1])
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
    axes[0].set_ylabel("y (m)")
    axes[0].legend(loc="lower left", fontsize=7)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
