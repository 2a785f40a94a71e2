"""Evaluate the shipped RL policies on held-out seeds (until the benchmark harness has them).

    python -m planners.rl.evaluate --algos ppo,sac --scenarios Forest,Clutter --seeds 50
        [--out results/rl_eval.json]

Seeds 0..N-1 are held out from training (training episodes draw their seeds from
[2**20, 2**31), see `wrappers.TRAIN_SEED_LOW`). Per algorithm and scenario: success
rate, collision rate, timeout/out-of-bounds rate, and mean time to goal (s, successful
episodes only). Prints a markdown table and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import planners
import sh_gym  # noqa: F401  (registers the ShGym ids)
from planners.rl.wrappers import scenario_id


def run_episode(env: gym.Env, planner: Any, seed: int) -> dict[str, Any]:
    obs, info = env.reset(seed=seed)
    planner.reset()
    steps, done = 0, False
    terminated = truncated = False
    while not done:
        action, _ = planner.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        done = terminated or truncated
    dt = env.unwrapped.planner_interface().decision_dt
    return {
        "seed": seed,
        "success": bool(info.get("is_success", False)),
        "collision": bool(info.get("collision", False)),
        "timeout": bool(truncated and not terminated),
        "time_s": steps * dt,
    }


def evaluate(algo: str, scenario: str, seeds: range, env_kwargs: dict | None = None) -> dict:
    env = gym.make(scenario_id(scenario), **(env_kwargs or {}))
    planner = planners.make(algo, env)
    t0 = time.monotonic()
    eps = [run_episode(env, planner, s) for s in seeds]
    env.close()
    succ = [e["time_s"] for e in eps if e["success"]]
    return {
        "algo": algo,
        "scenario": scenario,
        "n": len(eps),
        "success_rate": float(np.mean([e["success"] for e in eps])),
        "collision_rate": float(np.mean([e["collision"] for e in eps])),
        "timeout_rate": float(np.mean([e["timeout"] for e in eps])),
        "mean_time_to_goal_s": float(np.mean(succ)) if succ else None,
        "checkpoint_steps": planner.meta.get("steps"),
        "wall_s": round(time.monotonic() - t0, 1),
        "episodes": eps,
    }


def markdown(results: list[dict]) -> str:
    lines = [
        "| policy | scenario | seeds | success | collision | timeout/out | time to goal (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in results:
        other = 1.0 - r["success_rate"] - r["collision_rate"]
        ttg = f"{r['mean_time_to_goal_s']:.1f}" if r["mean_time_to_goal_s"] is not None else "-"
        lines.append(
            f"| {r['algo'].upper()} ({r['checkpoint_steps'] // 1000}k steps) | {r['scenario']} "
            f"| {r['n']} | {r['success_rate']:.0%} | {r['collision_rate']:.0%} | {other:.0%} "
            f"| {ttg} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m planners.rl.evaluate")
    p.add_argument("--algos", default="ppo,sac")
    p.add_argument("--scenarios", default="Forest,Clutter")
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--env-kwargs", default="{}", help='JSON per scenario, {"Forest": {...}}')
    p.add_argument("--out", default="results/rl_eval.json")
    args = p.parse_args(argv)
    kwargs = json.loads(args.env_kwargs)
    results = [
        evaluate(a, s, range(args.seeds), kwargs.get(s))
        for a in args.algos.split(",")
        for s in args.scenarios.split(",")
    ]
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
