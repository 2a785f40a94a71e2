"""Soak test (issue 9): many SH-MPC episodes across scenarios in one process.

    .venv/bin/python benchmarks/soak.py                  # 2000 episodes (hours)
    .venv/bin/python benchmarks/soak.py --episodes 100 --out bench_results/soak.json

Episodes cycle through the built-in scenarios (seed = episode index) with
`evaluation.rollout.run_episode` in this process, the normal cached env/planner mode, so
anything that leaks per episode (memory, file descriptors, PyBullet clients, solver
state) accumulates. Seven scenarios cycling through the 4-entry cache miss every time, so
each episode also builds one env and planner and closes another: the hardest case.
Reports RSS (psutil) and open file descriptors at start (after two rounds of the
scenarios, so every env and planner has been built) and end, PyBullet clients still
connected at the end, per-step planning latency drift (median of the first 10 % of steps
vs the last 10 %, wall clock and planner CPU time), and the outcomes, overall and per
scenario, with the scenario and seed of every collision (replay one with
``evaluation.rollout.run_episode(scenario, planner, seed)``). Exits 1 if a check
fails: RSS growth after the warm-up above --max-rss-growth-mb, any fd growth, more
clients than the rollout cache holds, a CPU-time median drift over --max-drift (ratio),
or any episode error.
Not part of CI (minutes to hours); the README's reliability section quotes it.

Faults (issue 15): `--fault-every K` gives every K-th episode a fault switched on
mid-flight (`evaluation.faults`), alternating the solver disabled and lidar noise /
dropout / NaN bursts, each triggered when flying toward an obstacle within 2 m; the
report counts, per fault kind, the episodes, how many triggered, and the outcomes.
`--block B` runs B consecutive episodes of one scenario and planner before moving on
(fewer env/planner rebuilds; seeds stay the episode index). `--scenarios static` is
every built-in scenario but Dynamic. Every collision and every step whose flown position
left its planned region (`region_violations`) is listed with its scenario and seed.

    nice -n 10 .venv/bin/python benchmarks/soak.py --episodes 10000 --scenarios static \
        --fault-every 5 --block 25 --time-limit 20 --out docs/bench/soak_faults/soak.json
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import psutil  # noqa: E402

from evaluation.machine import git_commit  # noqa: E402


def connected_pybullet_clients(max_id: int = 256) -> int:
    """PyBullet physics clients of this process that are still connected."""
    import pybullet

    return sum(bool(pybullet.isConnected(physicsClientId=i)) for i in range(max_id))


def snapshot(proc: psutil.Process) -> dict:
    return {"rss_mb": proc.memory_info().rss / 2**20, "open_fds": proc.num_fds()}


def main() -> int:
    from evaluation.metrics import StuckRule
    from evaluation.rollout import _CACHE_SIZE, RolloutConfig, clear_cache, run_episode
    from sh_gym.scenarios import scenario_names, static_scenario_names

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--episodes", type=int, default=2000)
    ap.add_argument("--planner", default="sh-mpc")
    ap.add_argument("--scenarios", nargs="*", default=scenario_names())
    ap.add_argument("--fault-every", type=int, default=0, help="every K-th episode faulted")
    ap.add_argument("--block", type=int, default=1, help="episodes per scenario in a row")
    ap.add_argument("--first", type=int, default=0, help="first episode index (to resume)")
    ap.add_argument("--time-limit", type=float, default=10.0, help="s of sim time per episode")
    ap.add_argument("--max-rss-growth-mb", type=float, default=50.0)
    ap.add_argument("--max-drift", type=float, default=1.5, help="last/first CPU median ratio")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    ap.add_argument(
        "--log", type=Path, default=None, help="append one JSON line per episode (partial runs)"
    )
    args = ap.parse_args()
    if args.scenarios == ["static"]:
        args.scenarios = static_scenario_names()
    from evaluation.faults import FaultKind, FaultSpec, register_faulty

    faulty = {
        k: register_faulty(args.planner, FaultSpec(kind=k)) for k in FaultKind
    }  # FaultKind -> registered planner name
    fault_stats: dict[str, Counter[str]] = {k.value: Counter() for k in FaultKind}
    violations: list[dict] = []

    proc = psutil.Process()
    cfg = RolloutConfig(time_limit_s=args.time_limit, stuck=StuckRule(window_s=4.0))
    n_warm = min(2 * len(args.scenarios) * max(1, args.block), args.episodes)  # two rounds
    trace: list[dict] = []
    outcomes: Counter[str] = Counter()
    by_scenario: dict[str, Counter[str]] = {s: Counter() for s in args.scenarios}
    collisions: list[dict] = []
    errors: list[str] = []
    wall_ms: list[np.ndarray] = []
    cpu_ms: list[np.ndarray] = []
    start = mid = None
    t0 = time.perf_counter()
    commit = git_commit()
    block = max(1, args.block)
    for i in range(args.first, args.first + args.episodes):
        scenario = args.scenarios[(i // block) % len(args.scenarios)]
        planner, kind = args.planner, None
        if args.fault_every and i % args.fault_every == args.fault_every - 1:
            kind = list(FaultKind)[(i // args.fault_every) % len(FaultKind)]
            planner = faulty[kind]
        try:
            r = run_episode(scenario, planner, seed=i, config=cfg)
        except Exception as exc:  # a soak counts failures, it does not stop at one
            errors.append(f"{scenario} seed {i}: {type(exc).__name__}: {exc}")
            traceback.print_exc()
            continue
        outcome = next(
            (k for k in ("success", "collision", "stuck", "timeout") if getattr(r, k)), "other"
        )
        outcomes[outcome] += 1
        by_scenario[scenario][outcome] += 1
        fault = None if kind is None else kind.value
        if args.log:
            line = {
                "episode": i,
                "commit": commit,
                "scenario": scenario,
                "planner": planner,
                "fault": fault,
                "triggered": bool(np.any(r.trajectory["fault_active"])),
                "outcome": outcome,
                "collision": r.collision,
                "region_violations": r.region_violations,
                "min_region_margin_m": r.min_region_margin_m,
                "min_clearance_m": r.min_clearance_m,
                "error": r.error,
            }
            with args.log.open("a") as fh:
                fh.write(json.dumps(line) + "\n")
        if kind is not None:
            fault_stats[fault]["episodes"] += 1
            fault_stats[fault]["triggered"] += bool(np.any(r.trajectory["fault_active"]))
            fault_stats[fault][outcome] += 1
        if r.error:
            errors.append(f"{scenario} seed {i} ({planner}): {r.error}")
        if r.collision:
            collisions.append(
                {
                    "scenario": scenario,
                    "seed": i,
                    "planner": planner,
                    "steps": r.steps,
                    "fallbacks": r.fallbacks,
                }
            )
        if r.region_violations:
            violations.append(
                {
                    "scenario": scenario,
                    "seed": i,
                    "planner": planner,
                    "steps": r.region_violations,
                    "min_margin_m": r.min_region_margin_m,
                }
            )
        wall_ms.append(np.asarray(r.trajectory["plan_ms"], dtype=float))
        cpu_ms.append(np.asarray(r.trajectory.get("stage_total_ms", []), dtype=float))
        done = i + 1 - args.first
        if done == n_warm:  # every env/planner built (and, cache of 4, rebuilt) once
            start = {**snapshot(proc), "after_episodes": n_warm}
        if done == max(n_warm, args.episodes // 2):
            mid = {**snapshot(proc), "after_episodes": done}
        if done % max(1, args.episodes // 20) == 0:
            s = snapshot(proc)
            trace.append({**s, "episodes": done})
            print(
                f"{done}/{args.episodes} episodes, {time.perf_counter() - t0:.0f} s, "
                f"RSS {s['rss_mb']:.1f} MB, fds {s['open_fds']}, {dict(outcomes)}",
                flush=True,
            )
    end = {**snapshot(proc), "after_episodes": args.episodes}
    clients_cached = connected_pybullet_clients()
    clear_cache()
    clients_after_clear = connected_pybullet_clients()

    def drift(chunks: list[np.ndarray]) -> dict:
        steps = np.concatenate(chunks) if chunks else np.array([])
        steps = steps[np.isfinite(steps)]
        k = max(1, len(steps) // 10)
        first, last = float(np.median(steps[:k])), float(np.median(steps[-k:]))
        return {
            "steps": int(len(steps)),
            "first10_median_ms": first,
            "last10_median_ms": last,
            "ratio": last / first,
            "p95_ms": float(np.percentile(steps, 95)),
        }

    start, mid = start or end, mid or end
    res = {
        "planner": args.planner,
        "episodes": args.episodes,
        "scenarios": args.scenarios,
        "time_limit_s": args.time_limit,
        "wall_s": time.perf_counter() - t0,
        "start": start,
        "end": end,
        "mid": mid,
        "rss_growth_mb": end["rss_mb"] - start["rss_mb"],
        "rss_growth_second_half_mb": end["rss_mb"] - mid["rss_mb"],
        "fd_growth": end["open_fds"] - start["open_fds"],
        "pybullet_clients_connected_end": clients_cached,
        "pybullet_clients_after_clear_cache": clients_after_clear,
        "rollout_cache_size": _CACHE_SIZE,
        "latency_wall": drift(wall_ms),
        "latency_cpu": drift(cpu_ms),
        "outcomes": dict(outcomes),
        "outcomes_by_scenario": {k: dict(v) for k, v in by_scenario.items()},
        "collisions": collisions,
        "faults": {k: dict(v) for k, v in fault_stats.items()},
        "region_violation_episodes": violations,
        "first_episode": args.first,
        "block": block,
        "fault_every": args.fault_every,
        "errors": errors,
        "trace": trace,
        "machine": f"{os.cpu_count()} cores (shared)",
    }
    print(json.dumps(res, indent=2))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(res, indent=2))
    checks = {
        # after the warm-up rounds (every env and planner built once); the rollout cache
        # trims the heap when it closes a pair (evaluation/heap.py), else glibc holds ~1 GB
        # of freed memory and RSS climbs for ~100 episodes before it plateaus
        "rss": res["rss_growth_mb"] <= args.max_rss_growth_mb,
        "fds": res["fd_growth"] <= 0,
        "clients": clients_cached <= _CACHE_SIZE and clients_after_clear == 0,
        "drift": res["latency_cpu"]["ratio"] <= args.max_drift,
        "errors": not errors,
    }
    print("checks:", checks)
    return 0 if all(checks.values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
