"""Both free-space models at the same scan (issue 16): the SH region and the SFC polytope.

For NarrowGap (default 0.9 m gap) and Window, SH-MPC flies the episode until a lidar hit ahead
is within --near m; at that observation both `sh-mpc` and `sfc-mpc` plan once. Two slices
through the drone per scenario: top-down at its height and side-on at its y. Drawn: the
obstacles cut by the plane (grey), the hits within 0.1 m of it (red dots), the SH region for
the centre (blue), the SFC polytope for the centre (orange), each planner's plan, the agent's
radius at the drone. World frame, metres.

    .venv/bin/python benchmarks/sfc_figure.py --out docs/img/sfc_vs_sh_regions.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

CASES = (("NarrowGap", 0), ("Window", 0))


def _scan_near(env, planner, seed: int, near: float):
    """Fly SH-MPC until a hit in front (towards the goal) is within `near` m; that obs."""
    from sh_gym.contract import lidar_points

    obs, _ = env.reset(seed=seed)
    planner.reset()
    lidar = env.unwrapped.planner_interface().lidar
    for _ in range(400):
        pts = lidar_points(obs, lidar, frame="world-aligned")
        hit = obs["lidar"] < lidar.max_range * (1 - 1e-6)
        ahead = pts[hit] @ (obs["goal"] / np.linalg.norm(obs["goal"])) > 0
        if ahead.any() and np.linalg.norm(pts[hit][ahead], axis=1).min() < near:
            return obs
        obs, *_ = env.step(planner.predict(obs)[0])
    raise RuntimeError("never came near an obstacle")


def _draw_boxes(ax, obstacles, axis: int, level: float, dims: tuple[int, int]) -> None:
    """Axis-aligned boxes cut by the plane coordinate[axis] = level (yaw 0 assumed)."""
    from matplotlib.patches import Rectangle

    for ob in obstacles:
        c, h = np.asarray(ob.center), np.asarray(ob.half_extents)
        if abs(level - c[axis]) <= h[axis]:
            i, j = dims
            ax.add_patch(Rectangle((c[i] - h[i], c[j] - h[j]), 2 * h[i], 2 * h[j], color="0.6"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/img/sfc_vs_sh_regions.png"))
    ap.add_argument("--near", type=float, default=1.2, help="m: hit distance ahead to stop at")
    args = ap.parse_args(argv)
    import gymnasium as gym
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    import planners
    import sh_gym  # noqa: F401
    from planners.sfc.plot import polytope_slice, star_slice
    from sh_gym.contract import lidar_points

    fig = Figure(figsize=(12, 9.5))
    axes = fig.subplots(2, 2)
    ex, ey, ez = np.eye(3)
    for row, (scenario, seed) in zip(axes, CASES, strict=True):
        env = gym.make(f"ShGym/{scenario}-v1")
        env.reset(seed=seed)
        sh, sfc = planners.make("sh-mpc", env), planners.make("sfc-mpc", env)
        obs = _scan_near(env, sh, seed, args.near)
        sh.predict(obs)
        sfc.reset()
        sfc.predict(obs)
        iface = env.unwrapped.planner_interface()
        p0 = np.asarray(obs["state"][0:3], dtype=float)
        pts = lidar_points(obs, iface.lidar, frame="world")
        hit = obs["lidar"] < iface.lidar.max_range * (1 - 1e-6)
        region, poly = sh.last_region, sfc.last_polytope
        planes = (
            ("top-down at the drone's z", ex, ey, 2, (0, 1), "y (m)"),
            ("side-on at the drone's y", ex, ez, 1, (0, 2), "z (m)"),
        )
        for ax, (label, e1, e2, axis, dims, ylabel) in zip(row, planes, strict=True):
            _draw_boxes(ax, iface.obstacles, axis, p0[axis], dims)
            band = hit & (np.abs(pts[:, axis] - p0[axis]) < 0.1)
            ax.plot(pts[band, dims[0]], pts[band, dims[1]], ".", color="tab:red", ms=3)
            sh_xy = star_slice(region.radius, e1, e2) + p0[list(dims)]
            sfc_xy = polytope_slice(poly, p0, e1, e2) + p0[list(dims)]
            ax.plot(*sh_xy.T, color="tab:blue", lw=1.8, label="SH region (centre)")
            ax.plot(*sfc_xy.T, color="tab:orange", lw=1.8, label="SFC polytope (centre)")
            for planner, color in ((sh, "tab:blue"), (sfc, "tab:orange")):
                plan = planner.last_record.plan
                if plan is not None:
                    ax.plot(plan[:, dims[0]], plan[:, dims[1]], ".--", color=color, ms=4, lw=0.8)
            ax.add_patch(Circle(p0[list(dims)], iface.agent_radius, fill=False, color="k"))
            ax.plot(*p0[list(dims)], "k+", ms=8)
            ax.set_aspect("equal")
            ax.set_xlim(p0[dims[0]] - 1.5, p0[dims[0]] + 4.5)
            ax.set_ylim(p0[dims[1]] - 3.0, p0[dims[1]] + 3.0)
            ax.set_xlabel("x (m)")
            ax.set_ylabel(ylabel)
            ax.set_title(
                f"{scenario} seed {seed}, t = {sh.last_record.time:.1f} s: {label}\n"
                f"SFC {poly.n_faces} faces ({poly.status.value}); SH {region.status.value}",
                fontsize=9,
            )
            ax.legend(loc="lower right", fontsize=7)
        env.close()
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
