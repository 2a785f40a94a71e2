"""SH-MPC demo: one NarrowGap episode, plotted.

    .venv/bin/python -m evaluation.demo_sh_mpc --out results

Writes to `--out`: sh_mpc_path.png (top-down and side view of the path with the
obstacles), sh_mpc_regions.png (the fitted SH region's x-y and x-z sections at a
few steps, with the plan), sh_mpc_timing.png (per-step fit / solve / total ms),
sh_mpc.gif (top-down animation) and sh_mpc_records.json (the step records).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches as mpatches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _draw_obstacles(ax, obstacles, plane: str) -> None:
    """Each obstacle's outline (`Primitive.outline`) in the x-y or x-z plane."""
    for o in obstacles:
        ax.add_patch(mpatches.Polygon(o.outline(plane), closed=True, color="0.45", alpha=0.8))


def run_episode(seed: int, noise: float):
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from sh_gym.sim.lidar import LidarConfig

    env = gym.make("ShGym/NarrowGap-v1", lidar=LidarConfig(noise_std=noise))
    obs, _ = env.reset(seed=seed)
    iface = env.unwrapped.planner_interface()
    planner = planners.make("sh-mpc", env)
    goal = np.asarray(obs["goal"], dtype=float) + obs["state"][:3]  # obs goal is relative
    path, regions, done, info = [obs["state"][:3].copy()], [], False, {}
    while not done:
        action, _ = planner.predict(obs)
        regions.append((obs["state"][:3].copy(), np.asarray(planner.last_region.coefficients)))
        obs, _, term, trunc, info = env.step(action)
        path.append(obs["state"][:3].copy())
        done = term or trunc
    env.close()
    return iface, np.array(path), regions, list(planner.records), info, planner, goal


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", type=float, default=0.02, help="lidar range noise std (m)")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    iface, path, regions, recs, info, planner, goal = run_episode(args.seed, args.noise)
    lo, hi = np.asarray(iface.bounds_min), np.asarray(iface.bounds_max)
    outcome = (
        "reached goal"
        if info.get("is_success")
        else ("COLLISION" if info.get("collision") else "did not reach")
    )

    # Path: top-down and side.
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for ax, plane, (i, j), lab in (
        (axes[0], "xy", (0, 1), "y (m)"),
        (axes[1], "xz", (0, 2), "z (m)"),
    ):
        _draw_obstacles(ax, iface.obstacles, plane)
        ax.plot(path[:, i], path[:, j], "-", color="tab:blue", lw=2, label="SH-MPC path")
        ax.plot(path[0, i], path[0, j], "o", color="tab:green", label="start")
        ax.plot(path[-1, i], path[-1, j], "s", color="tab:red", ms=6, label="end")
        ax.add_patch(
            mpatches.Circle(
                goal[[i, j]], iface.goal_tolerance, fill=False, ls="--", color="goldenrod"
            )
        )
        ax.plot(goal[i], goal[j], "*", color="goldenrod", mec="k", ms=14, label="goal")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[j], hi[j])
        ax.set_aspect("equal")
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].set_title(
        f"SH-MPC through NarrowGap (seed {args.seed}, lidar noise {args.noise} m): "
        f"{outcome}, {len(recs)} steps"
    )
    axes[0].legend(loc="upper left", fontsize=8)
    axes[1].set_xlabel("x (m)")
    fig.tight_layout()
    fig.savefig(args.out / "sh_mpc_path.png", dpi=120)
    plt.close(fig)

    # Region snapshots: x-y section (z = drone height) at four steps.
    from planners.sh import real_sh

    phi = np.linspace(-np.pi, np.pi, 361)
    ring_xy = np.stack([np.cos(phi), np.sin(phi), 0 * phi], axis=1)
    ring_xz = np.stack([np.cos(phi), 0 * phi, np.sin(phi)], axis=1)
    order = planner.config.sh_order
    picks = np.linspace(0, len(regions) - 1, 4).round().astype(int)
    fig, axes = plt.subplots(2, 4, figsize=(14, 6.5))
    for col, k in enumerate(picks):
        p0, c = regions[k]
        plan = recs[k].plan
        for row, (ring, (i, j), plane) in enumerate(
            ((ring_xy, (0, 1), "xy"), (ring_xz, (0, 2), "xz"))
        ):
            ax = axes[row, col]
            _draw_obstacles(ax, iface.obstacles, plane)
            r = np.maximum(real_sh(order, ring) @ c, 0.0)
            ax.fill(
                p0[i] + r * ring[:, i],
                p0[j] + r * ring[:, j],
                color="tab:cyan",
                alpha=0.35,
                label="SH region (eroded)",
            )
            ax.plot(path[:, i], path[:, j], color="tab:blue", lw=1, alpha=0.5)
            if plan is not None:
                ax.plot(plan[:, i], plan[:, j], ".-", color="tab:orange", ms=4, label="plan")
            ax.plot(p0[i], p0[j], "ko", ms=3)
            ax.set_xlim(p0[0] - 4.5, p0[0] + 4.5)
            ax.set_ylim(p0[j] - 3, p0[j] + 3)
            ax.set_aspect("equal")
            ax.set_title(f"step {k} ({plane})", fontsize=9)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(args.out / "sh_mpc_regions.png", dpi=110)
    plt.close(fig)

    # Timing.
    fig, ax = plt.subplots(figsize=(9, 3.5))
    steps = np.arange(len(recs))
    for name, key in (("fit", "fit_ms"), ("solve", "solve_ms"), ("total", "total_ms")):
        v = np.array([getattr(r, key) for r in recs])
        ax.plot(steps, v, label=f"{name} wall (median {np.median(v):.1f} ms)")
    cpu = np.array([r.cpu_ms.get("total", np.nan) for r in recs])
    ax.plot(steps, cpu, "k:", label=f"total CPU (median {np.nanmedian(cpu):.1f} ms)")
    fb = [k for k, r in enumerate(recs) if r.fallback != "none"]
    if fb:
        kinds = ", ".join(sorted({recs[k].fallback for k in fb}))
        ax.plot(fb, [recs[k].total_ms for k in fb], "rx", label=f"fallback used ({kinds})")
    ax.set_xlabel("decision step (0.1 s)")
    ax.set_ylabel("ms")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("SH-MPC per-step latency (wall clock on shared cores; CPU time is load-robust)")
    fig.tight_layout()
    fig.savefig(args.out / "sh_mpc_timing.png", dpi=120)
    plt.close(fig)

    # Animation (top-down).
    import imageio.v2 as imageio

    frames = []
    fig, ax = plt.subplots(figsize=(8, 2.6))
    for k in range(0, len(regions), 2):
        ax.clear()
        _draw_obstacles(ax, iface.obstacles, "xy")
        p0, c = regions[k]
        r = np.maximum(real_sh(order, ring_xy) @ c, 0.0)
        ax.fill(p0[0] + r * ring_xy[:, 0], p0[1] + r * ring_xy[:, 1], color="tab:cyan", alpha=0.35)
        ax.plot(path[: k + 1, 0], path[: k + 1, 1], color="tab:blue")
        if recs[k].plan is not None:
            ax.plot(recs[k].plan[:, 0], recs[k].plan[:, 1], ".-", color="tab:orange", ms=3)
        ax.add_patch(mpatches.Circle(p0[:2], iface.agent_radius, color="tab:blue"))
        ax.plot(goal[0], goal[1], "*", color="goldenrod", mec="k", ms=12)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(f"t = {0.1 * k:.1f} s", fontsize=9)
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    imageio.mimsave(args.out / "sh_mpc.gif", frames, duration=0.1, loop=0)

    (args.out / "sh_mpc_records.json").write_text(
        json.dumps(
            {
                "outcome": outcome,
                "info": {k: float(v) for k, v in info.items()},
                "records": [r.as_dict() for r in recs],
            },
            default=str,
        )
    )
    print(f"SH-MPC demo: {outcome}; wrote {args.out}/sh_mpc_*.png, sh_mpc.gif")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
