"""Where PPO's CPU time goes on the batched backend: rollout collection against the update,
in µs of process CPU time per env step, for three network / epoch settings.

    nice -n 10 python benchmarks/ppo_step_breakdown.py

64 worlds, the five-scenario mix, rollouts of 8192 env steps (n_steps 128), batch 2048; one
warm-up rollout, then 3 timed (`time.process_time` around SB3's `collect_rollouts` and
`train`). Under load the numbers move by ~25% between runs: compare within one run.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import torch


def main() -> None:
    from stable_baselines3 import PPO

    from planners.rl.config import PolicyConfig, PPOConfig
    from planners.rl.policy import policy_kwargs

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from batched_throughput import build

    torch.set_num_threads(1)
    for epochs, arch in ((5, (256, 256)), (5, (128, 128)), (2, (256, 256))):
        _, env = build("sb3", "ppo", 64, 8192)
        cfg = dataclasses.replace(PPOConfig(), n_steps=128, batch_size=2048, n_epochs=epochs,
                                  policy=PolicyConfig(net_arch=arch))  # fmt: skip
        kw = policy_kwargs(cfg.policy, cfg.obs, "ppo") | {"log_std_init": cfg.log_std_init}
        model = PPO("MlpPolicy", env, policy_kwargs=kw, seed=0, device="cpu", verbose=0,
                    **cfg.sb3_kwargs())  # fmt: skip
        spent = {"collect": 0.0, "train": 0.0}

        model.collect_rollouts = _timed(spent, "collect", model.collect_rollouts)
        model.train = _timed(spent, "train", model.train)
        model.learn(8192)
        spent.update(collect=0.0, train=0.0)
        model.learn(3 * 8192, reset_num_timesteps=False)
        per_step = {k: round(v / (3 * 8192) * 1e6, 1) for k, v in spent.items()}
        print(f"epochs {epochs}, net {arch}: {per_step} µs CPU per env step", flush=True)
        env.close()


def _timed(spent: dict[str, float], name: str, fn):
    """`fn`, adding its CPU time (s) to spent[name]."""

    def wrapper(*args, **kwargs):
        t0 = time.process_time()
        out = fn(*args, **kwargs)
        spent[name] += time.process_time() - t0
        return out

    return wrapper


if __name__ == "__main__":
    main()
