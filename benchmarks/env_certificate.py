"""The SH region certified on the env's own 1024-ray lidar, every static scenario.

    PYTHONPATH=. .venv/bin/python benchmarks/env_certificate.py [--seeds 4] [--first-seed 0] \
        [--every 5] [--scales 0 0.5 1 1.5 2 2.5] [--out docs/bench/env_certificate/certificate.json]

Clouds: SH-MPC flies each static built-in scenario (`static_scenario_names()`; seeds
first..first+n-1,
default env and lidar: 1024-ray Fibonacci pattern, 8 m, default noise) and every `every`-th
observation of the first 150 steps is kept (position, attitude, ranges). For each the region
is fitted exactly as SH-MPC does (`SHFreeSpace`, order 4, R = v_max T + r, erosion radius r
+ safety margin = 0.25 m, in the lidar's body pattern rotated to world axes) with the
angular-resolution margin at several scales. The truth is a dense cloud from the env's exact
ray caster (`sh_gym.sim.raycast`, obstacles and floor): 50,000 Fibonacci rays from the same
position (0.9 deg apart: 6 cm at 4 m, where balls of 0.25 m around the points sag 2 mm
between them; thinned to 2 cm voxels near the drone). `certify` measures, on 10,000
directions (2 deg apart), how far each region reaches into the obstacles inflated by 0.25 m
(the region's own promise), and for the default margin also by 0.20 m (the drone's collision
radius); tolerance 0.

Table: per margin scale, the worst violation (m) over all clouds for both radii, the
share of clouds with any violation, the mean region volume and its cost against no
margin.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from evaluation.machine import git_commit

SCALES = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5)
DENSE_RAYS = 50_000
CERT_DIRECTIONS = 10_000


def collect_clouds(seeds: int, every: int, first_seed: int = 0) -> list[dict]:
    """Observations along SH-MPC flights: scenario, seed, step, position, rotation, ranges."""
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from sh_gym.contract import POS, QUAT, quat_to_matrix
    from sh_gym.registration import env_id
    from sh_gym.scenarios import static_scenario_names

    clouds = []
    for scenario in static_scenario_names():
        env = gym.make(env_id(scenario))
        try:
            for seed in range(first_seed, first_seed + seeds):
                obs, _ = env.reset(seed=seed)
                planner = planners.make("sh-mpc", env)
                planner.reset()
                for step in range(150):
                    if step % every == 0:
                        s = np.asarray(obs["state"], dtype=float)
                        clouds.append(
                            {
                                "scenario": scenario,
                                "seed": seed,
                                "step": step,
                                "position": s[POS].copy(),
                                "rotation": quat_to_matrix(s[QUAT]),
                                "ranges": np.asarray(obs["lidar"], dtype=float).copy(),
                                "obstacles": env.unwrapped.planner_interface().obstacles,
                            }
                        )
                    action, _ = planner.predict(obs)
                    obs, _, terminated, truncated, _ = env.step(action)
                    if terminated or truncated:
                        break
        finally:
            env.close()
    return clouds


def dense_cloud(cloud: dict, directions: np.ndarray, reach: float) -> np.ndarray:
    """Hit points (k, 3), body-centred world-aligned, of the dense rays (obstacles + floor)."""
    from sh_gym.sim.raycast import PrimitiveRaycaster

    d = PrimitiveRaycaster(cloud["obstacles"], floor=True).cast(
        cloud["position"], directions, reach
    )
    hit = np.isfinite(d) & (d <= reach)
    from planners.sh.certify import voxel_thin

    return voxel_thin(d[hit, None] * directions[hit], 0.02)


def main(argv=None) -> None:
    from planners.sh import SHFreeSpace, fibonacci_sphere, radius_of_concern
    from planners.sh.certify import certify
    from sh_gym.sim.lidar import Lidar

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--every", type=int, default=5, help="keep every k-th step's scan")
    ap.add_argument("--scales", type=float, nargs="+", default=list(SCALES))
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    clouds = collect_clouds(args.seeds, args.every, args.first_seed)
    scales = sorted(set(args.scales))
    default = SHFreeSpace().margin_scale
    pattern = Lidar().spec().directions
    r_fit, r_hit = 0.25, 0.20
    R = radius_of_concern(2.0, 2.0, 0.2)
    ests = {m: SHFreeSpace(order=4, radius=R, agent_radius=r_fit, margin_scale=m) for m in scales}
    for est in ests.values():
        est.prepare(pattern)
    dense_dirs = fibonacci_sphere(DENSE_RAYS)
    rows = {m: [] for m in scales}
    for c in clouds:
        dense = dense_cloud(c, dense_dirs, R + r_fit + 0.05)  # farther points cannot matter
        for m, est in ests.items():
            reg = est.fit_directions(pattern, c["ranges"], c["rotation"])
            a = certify(reg, dense, r_fit, n_directions=CERT_DIRECTIONS, tol=0.0)
            b = a
            if m == default:
                b = certify(reg, dense, r_hit, n_directions=CERT_DIRECTIONS, tol=0.0)
            rows[m].append(
                {
                    "scenario": c["scenario"],
                    "seed": c["seed"],
                    "step": c["step"],
                    "status": reg.status.value,
                    "worst_025": a.worst_violation,
                    "worst_020": b.worst_violation,
                    "frac_025": a.violating_fraction,
                    "volume": reg.volume(),
                }
            )
    base = np.mean([r["volume"] for r in rows[scales[0]]])
    names = ", ".join(dict.fromkeys(c["scenario"] for c in clouds))
    cpu = platform.processor() or platform.machine()
    lines = [
        f"{len(clouds)} clouds from SH-MPC flights on {names} (seeds {args.first_seed}-"
        f"{args.first_seed + args.seeds - 1}, every {args.every}th step), 1024-ray env pattern, "
        f"{DENSE_RAYS} dense rays, certified on {CERT_DIRECTIONS} directions, tolerance 0; "
        f"{time.perf_counter() - t0:.0f} s; commit {git_commit()}, {cpu}",
        "",
        "| margin scale | worst violation vs r + 0.05 = 0.25 m (m) | clouds violating | "
        "worst vs r = 0.20 m (m) | clouds violating | mean volume (m^3) | "
        f"vs scale {scales[0]:g} |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, vals in rows.items():
        w25 = np.array([v["worst_025"] for v in vals])
        w20 = np.array([v["worst_020"] for v in vals]) if m == default else np.array([np.nan])
        vol = np.mean([v["volume"] for v in vals])
        lines.append(
            f"| {m:g}{' (default)' if m == default else ''} | {w25.max():.4f} | "
            f"{int(np.sum(w25 > 0))}/{len(vals)} | {np.max(w20):.4f} | "
            f"{int(np.sum(w20 > 0))}/{len(w20)} | {vol:.1f} | {100 * (vol / base - 1):+.0f}% |"
        )
    per = {}
    for v in rows.get(default, rows[scales[-1]]):
        per.setdefault(v["scenario"], []).append(v["worst_025"])
    shown = default if default in rows else scales[-1]
    lines += ["", f"Margin x{shown:g}, per scenario: clouds, worst violation vs 0.25 m (m):", ""]
    lines += [f"- {k}: {len(w)} clouds, {max(w):.4f}" for k, w in per.items()]
    text = "\n".join(lines)
    print(text)
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({str(m): v for m, v in rows.items()}, indent=1))
        args.out.with_suffix(".md").write_text(text + "\n")


if __name__ == "__main__":
    main()
