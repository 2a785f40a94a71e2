"""Throughput probe for SB3 SAC on the batched backend (issue 20): env steps/s (wall and
process CPU) for a few (n_envs, train_freq, gradient_steps) settings, after learning_starts.

    nice -n 10 python benchmarks/sac_batched_probe.py --steps 4096 \
        --out docs/bench/batched_sac/probe.json

Each setting: a fresh SAC (the shipped SACConfig, 1 torch and 1 numba thread) on the five-
scenario mix, `learning_starts` random steps first (not timed), then `learn` for a fixed
number of env steps (--steps), timed with time.monotonic and time.process_time.
"""

from __future__ import annotations

import argparse
import json
import time

import torch
from stable_baselines3 import SAC

from planners.rl.batched import make_batched_vec_env
from planners.rl.config import SACConfig
from planners.rl.policy import policy_kwargs

SCENARIOS = ("Forest", "Clutter", "NarrowGap", "Window", "Corridor")


def probe(n_envs: int, train_freq: int, gradient_steps: int, steps: int, seed: int = 0) -> dict:
    cfg = SACConfig(train_freq=train_freq, gradient_steps=gradient_steps, learning_starts=2000)
    env = make_batched_vec_env(SCENARIOS, n_envs, cfg.obs, cfg.reward, num_threads=1)
    env.seed(seed)
    model = SAC("MlpPolicy", env, policy_kwargs=policy_kwargs(cfg.policy, cfg.obs, "sac"),
                seed=seed, device="cpu", verbose=0, **cfg.sb3_kwargs())  # fmt: skip
    model.learn(total_timesteps=cfg.learning_starts)  # random actions, not timed
    t0, c0, g0 = time.monotonic(), time.process_time(), model._n_updates
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    wall, cpu = time.monotonic() - t0, time.process_time() - c0
    updates = model._n_updates - g0
    env.close()
    return {"n_envs": n_envs, "train_freq": train_freq, "gradient_steps": gradient_steps,
            "env_steps": steps, "gradient_updates": int(updates),
            "updates_per_env_step": updates / steps, "wall_s": round(wall, 2),
            "cpu_s": round(cpu, 2), "env_steps_per_s_wall": round(steps / wall, 1),
            "env_steps_per_s_cpu": round(steps / cpu, 1),
            "ms_cpu_per_update": round(1000 * cpu / max(updates, 1), 3)}  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--steps", type=int, default=8192)
    p.add_argument("--out", default=None)
    args = p.parse_args()
    torch.set_num_threads(1)
    settings = [(16, 1, 1), (16, 1, 4), (16, 1, 8), (64, 1, 16), (64, 1, 8), (64, 1, 32)]
    rows = []
    for n, tf, gs in settings:
        row = probe(n, tf, gs, args.steps)
        print(json.dumps(row), flush=True)
        rows.append(row)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
