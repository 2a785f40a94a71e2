"""Planning latency of the whole SH-MPC pipeline (observation in, action out), per stage,
over full closed-loop episodes, and the episodes' outcomes (success / collision / timeout).

    .venv/bin/python benchmarks/plan_latency.py  # NarrowGap + Clutter, 3 seeds
    .venv/bin/python benchmarks/plan_latency.py --scenarios NarrowGap --seeds 10 --solvers sqp ipopt
    .venv/bin/python benchmarks/plan_latency.py --planner ellipsoid-mpc  # any MPC planner

Pinned to one CPU core (and one BLAS thread) so the numbers mean "one core"; --core
picks which (run two scenarios side by side on cores 0 and 1). Prints a markdown table
(median / p95 / max per stage, in ms) of wall-clock time and of the planner thread's CPU
time (`StepRecord.cpu_ms`: load-robust on a shared machine), and writes JSON with --out;
--traj-dir saves each episode's positions and per-step fallbacks (npz) for diagnosis.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

STAGES = ("preprocess_ms", "guide_ms", "fit_ms", "solve_ms", "total_ms")
CPU_STAGES = ("preprocess", "guide", "fit", "solve", "total")


def run_episode(env, planner, seed: int, traj: Path | None = None) -> tuple[dict, list]:
    """One closed-loop episode; returns the outcome and the planner's step records."""
    obs, _ = env.reset(seed=seed)
    planner.reset()
    done, info, steps = False, {}, 0
    min_clear = np.inf
    positions = []
    while not done:
        positions.append(np.array(obs["state"][0:3], dtype=float))
        action, _ = planner.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        min_clear = min(min_clear, float(info.get("min_clearance", np.inf)))
        done, steps = terminated or truncated, steps + 1
    recs = list(planner.records)
    fallbacks = {}
    for r in recs:
        fallbacks[r.fallback] = fallbacks.get(r.fallback, 0) + 1
    outcome = {
        "seed": seed,
        "success": bool(info.get("is_success", False)),
        "collision": bool(info.get("collision", False)),
        "out_of_bounds": bool(info.get("out_of_bounds", False)),
        "timeout": bool(truncated and not terminated),
        "steps": steps,
        "sim_time": float(info.get("sim_time", np.nan)),
        "min_clearance": min_clear,
        "distance_to_goal": float(info.get("distance_to_goal", np.nan)),
        "fallbacks": fallbacks,
    }
    if traj is not None:
        positions.append(np.array(obs["state"][0:3], dtype=float))
        traj.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            traj,
            positions=np.array(positions),
            goal=np.asarray(obs["goal"], dtype=float) + positions[-1],
            fallback=np.array([r.fallback for r in recs]),
            region_status=np.array([str(r.info.get("region_status")) for r in recs]),
            outcome=json.dumps(outcome),
        )
    return outcome, recs


def summarise(values: np.ndarray) -> dict:
    return {
        "median": float(np.median(values)),
        "p95": float(np.percentile(values, 95)),
        "max": float(np.max(values)),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=["NarrowGap", "Clutter"])
    ap.add_argument("--solvers", nargs="+", default=["sqp", "sqp-qpoases", "ipopt"])
    ap.add_argument("--planner", default="sh-mpc")
    ap.add_argument("--seeds", type=int, default=3, help="episodes per scenario (seeds 0..n-1)")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--no-pin", action="store_true", help="do not pin to one core")
    ap.add_argument("--core", type=int, default=None, help="core to pin to (default: first)")
    ap.add_argument("--traj-dir", type=Path, default=None, help="save episode npz files here")
    ap.add_argument("--out", type=Path, default=None, help="JSON output path")
    ap.add_argument(
        "--env-kwargs", type=json.loads, default={}, help='JSON, e.g. {"gap_width": 0.8}'
    )
    ap.add_argument("--lidar-noise", type=float, default=0.02, help="range noise std (m)")
    args = ap.parse_args(argv)

    if not args.no_pin and hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cores[0] if args.core is None else args.core})
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401  (registers the ids)

    results, lines = [], []
    header = (
        "| scenario | solver | episodes | success | collision | stage "
        "| wall median | wall p95 | wall max | CPU median | CPU p95 | CPU max |"
    )
    lines += [header, "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for scen in args.scenarios:
        from sh_gym.sim.lidar import LidarConfig

        lidar = LidarConfig(noise_std=args.lidar_noise)
        env = gym.make(f"ShGym/{scen}-v1", lidar=lidar, **args.env_kwargs)
        env.reset(seed=args.first_seed)  # the interface is read after a reset
        for solver in args.solvers:
            t0 = time.perf_counter()
            planner = planners.make(args.planner, env, **{"solver.kind": solver})
            build_s = time.perf_counter() - t0
            outcomes, recs = [], []
            for k in range(args.seeds):
                seed = args.first_seed + k
                traj = None
                if args.traj_dir is not None:
                    traj = args.traj_dir / f"{scen}_{solver}_seed{seed}.npz"
                out, r = run_episode(env, planner, seed, traj)
                outcomes.append(out)
                recs += r
                print(
                    f"{scen} {solver} seed {out['seed']}: success={out['success']} "
                    f"collision={out['collision']} steps={out['steps']} "
                    f"min_clear={out['min_clearance']:.3f} fallbacks={out['fallbacks']}",
                    flush=True,
                )
            stages = {s: summarise(np.array([getattr(r, s) for r in recs])) for s in STAGES}
            cpu = {
                s: summarise(np.array([r.cpu_ms.get(s, np.nan) for r in recs]))
                for s in CPU_STAGES
                if all(s in r.cpu_ms for r in recs)
            }
            n_ok = sum(o["success"] for o in outcomes)
            n_col = sum(o["collision"] for o in outcomes)
            solver_fail = float(np.mean([r.fallback != "none" for r in recs]))
            results.append(
                {
                    "scenario": scen,
                    "solver": solver,
                    "planner": args.planner,
                    "build_s": build_s,
                    "episodes": outcomes,
                    "stages_ms": stages,
                    "cpu_ms": cpu,
                    "steps": len(recs),
                    "fraction_steps_not_primary": solver_fail,
                }
            )
            for s in STAGES:
                st = stages[s]
                c = cpu.get(s[:-3])
                cpu_txt = (
                    f"{c['median']:.2f} | {c['p95']:.2f} | {c['max']:.2f}" if c else "- | - | -"
                )
                lines.append(
                    f"| {scen} | {solver} | {len(outcomes)} | {n_ok} | {n_col} | "
                    f"{s[:-3]} | {st['median']:.2f} | {st['p95']:.2f} | {st['max']:.2f} | "
                    f"{cpu_txt} |"
                )
            print(
                f"  steps not solved by the primary solver: {100 * solver_fail:.1f}% "
                f"(build {build_s:.2f} s)",
                flush=True,
            )
        env.close()
    print("\n".join(lines))
    print(f"load average: {os.getloadavg()}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"results": results, "table": lines}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
