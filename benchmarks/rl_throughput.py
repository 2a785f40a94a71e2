"""Training throughput of PPO and SAC (env steps per second) with 1 and 2 envs.

    python benchmarks/rl_throughput.py [--scenario Forest] [--chunk 512] [--repeats 5]
        [--json bench_results/rl_throughput.json]

For each (algo, n_envs): build the training stack of `planners.rl.train` with the
shipped configs (SAC with learning_starts lowered to one chunk, so the timed chunks
include gradient updates), learn one warm-up chunk, then time `repeats` chunks of
`chunk` env steps each with `learn(chunk, reset_num_timesteps=False)`. Prints median
and p95 (of per-chunk time, reported as steps/s) per configuration. PPO chunks are
whole rollouts (n_steps = chunk / n_envs) so each includes its update epochs.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from planners.rl.config import PPOConfig, SACConfig
from planners.rl.train import RunSpec, TrainingRun, make_vec_env


def measure(algo: str, n_envs: int, scenario: str, chunk: int, repeats: int) -> dict:
    if algo == "sac":
        cfg = dataclasses.replace(SACConfig(), learning_starts=chunk, buffer_size=50_000)
    else:
        cfg = dataclasses.replace(PPOConfig(), n_steps=chunk // n_envs, batch_size=128)
    with tempfile.TemporaryDirectory() as tmp:
        spec = RunSpec(
            algo=algo, scenarios=(scenario,), timesteps=chunk, out=Path(tmp), n_envs=n_envs
        )
        run = TrainingRun(spec, cfg)
        env = make_vec_env(spec, cfg)
        try:
            model = run.build_model(env)
            model.learn(chunk)  # warm-up (SAC: fills learning_starts)
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                model.learn(chunk, reset_num_timesteps=False)
                times.append(time.perf_counter() - t0)
        finally:
            env.close()
    t = np.array(times)
    return {
        "algo": algo,
        "n_envs": n_envs,
        "scenario": scenario,
        "chunk_steps": chunk,
        "median_steps_per_s": float(chunk / np.median(t)),
        "p95_steps_per_s": float(chunk / np.percentile(t, 95)),  # the slow tail
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--scenario", default="Forest")
    p.add_argument("--chunk", type=int, default=512)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--algos", default="ppo,sac")
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    rows = [
        measure(a, n, args.scenario, args.chunk, args.repeats)
        for a in args.algos.split(",")
        for n in (1, 2)
    ]
    print("| algo | n_envs | median steps/s | p95 (slow tail) steps/s |")
    print("|---|---|---|---|")
    for r in rows:
        med, p95 = r["median_steps_per_s"], r["p95_steps_per_s"]
        print(f"| {r['algo']} | {r['n_envs']} | {med:.0f} | {p95:.0f} |")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
