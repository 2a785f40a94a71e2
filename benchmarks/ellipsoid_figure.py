"""Top-down figure of the ellipsoid baselines and SH-MPC through NarrowGap (issue 5).

Two panels: the default 0.9 m gap (closed for the bounding ellipsoids) and the gap 20 %
wider than 2 r + w (sqrt(3) - 1). Each shows the boxes, the r-inflated bounding
ellipsoids sliced at the flight altitude (light orange; `planners.ellipsoid.plot`) and
one episode's path per planner (same seed).

    .venv/bin/python benchmarks/ellipsoid_figure.py --out docs/img/ellipsoid_narrow_gap.png
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

PLANNERS = ("ellipsoid-disjunctive", "ellipsoid-mpc", "ellipsoid-tangent", "sh-mpc")
COLORS = ("tab:red", "tab:purple", "tab:brown", "tab:blue")
STYLES = ("-", "--", ":", "-")
WIDE_GAP = 1.2 * (2 * 0.2 + 1.0 * (math.sqrt(3.0) - 1.0))


def _path(env, planner, seed: int):
    obs, _ = env.reset(seed=seed)
    planner.reset()
    pts, done, info = [np.array(obs["state"][0:3], float)], False, {}
    while not done:
        obs, _, term, trunc, info = env.step(planner.predict(obs)[0])
        pts.append(np.array(obs["state"][0:3], float))
        done = term or trunc
    label = (
        "success" if info.get("is_success") else ("collision" if info.get("collision") else "stuck")
    )
    return np.array(pts), label


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("docs/img/ellipsoid_narrow_gap.png"))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    import gymnasium as gym
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    import planners
    import sh_gym  # noqa: F401
    from planners.ellipsoid.plot import draw_ellipsoid_slices
    from planners.ellipsoid.sources import oracle_ellipsoids

    fig = Figure(figsize=(11, 6.6))
    axes = fig.subplots(2, 1)
    for ax, (title, kw) in zip(
        axes,
        (("default gap 0.90 m", {}), (f"gap {WIDE_GAP:.3f} m", {"gap_width": WIDE_GAP})),
        strict=True,
    ):
        env = gym.make("ShGym/NarrowGap-v1", **kw)
        env.reset(seed=args.seed)
        it = env.unwrapped.planner_interface()
        spec = env.unwrapped.spec_scenario
        z = spec.start_position[2]
        draw_ellipsoid_slices(ax, oracle_ellipsoids(it.obstacles, it.agent_radius), z)
        for ob in spec.obstacles:
            (cx, cy, _), (hx, hy, _) = ob.center, ob.half_extents
            ax.add_patch(Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.45"))
        lo, hi = np.array(spec.bounds_min), np.array(spec.bounds_max)
        ax.add_patch(Rectangle(lo[:2], *(hi - lo)[:2], fill=False, ls=":", ec="k", lw=0.8))
        for name, color, ls in zip(PLANNERS, COLORS, STYLES, strict=True):
            pts, label = _path(env, planners.make(name, env), args.seed)
            ax.plot(pts[:, 0], pts[:, 1], color=color, ls=ls, lw=1.6, label=f"{name}: {label}")
        ax.plot(*spec.start_position[:2], "o", color="tab:orange", ms=7)
        ax.plot(*spec.goal_position[:2], "*", color="tab:green", ms=12)
        ax.set_title(f"NarrowGap, {title}, seed {args.seed}; ellipsoids sliced at z = {z:.2f} m")
        ax.set_xlim(lo[0] - 0.2, hi[0] + 0.2)
        ax.set_ylim(lo[1] - 0.7, hi[1] + 0.7)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(loc="lower right", fontsize=7, ncol=2)
        env.close()
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
