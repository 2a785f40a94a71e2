"""Training throughput of PPO and SAC on the batched backend (env steps per second of wall
and of CPU time), SB3 and optionally sbx-rl, at several numbers of worlds.

    nice -n 10 python benchmarks/batched_throughput.py --n-envs 16,64,256 --repeats 3 \
        [--libs sb3,sbx] [--json docs/bench/batched_training/throughput.json]

Each configuration (library, algo, n_envs) is built once on the training stack of
`sh-gym train --backend batched` (`planners.rl.batched.make_batched_vec_env`, the five-
scenario mix, 1 numba thread, torch 1 thread; sbx: XLA on 1 thread), learns one warm-up
chunk (compiles; SAC: fills learning_starts), then the configurations take turns, one
timed chunk of `chunk` env steps each per round, `repeats` rounds: alternating keeps a
changing machine load from favouring one of them. CPU time is the process's
(`time.process_time`, all threads), the comparable number on a loaded machine.

PPO: n_steps = chunk / n_envs (one rollout per chunk, so each includes its update),
batch 2048, 5 epochs, the (256, 256) MLP (the config of the long batched run). SAC: the
shipped config ((128, 128), batch 128, one gradient step per vec-env step, so
gradient steps per env step = 1 / n_envs).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

import numpy as np

MIX = ("Forest", "Clutter", "NarrowGap", "Window", "Corridor")


def build(lib: str, algo: str, n_envs: int, chunk: int, seed: int = 0):
    from planners.rl.batched import make_batched_vec_env
    from planners.rl.config import PPOConfig, SACConfig
    from planners.rl.policy import policy_kwargs

    if algo == "ppo":
        cfg = dataclasses.replace(PPOConfig(), n_steps=chunk // n_envs, batch_size=2048,
                                  n_epochs=5)  # fmt: skip
    else:
        cfg = dataclasses.replace(SACConfig(), learning_starts=chunk, buffer_size=100_000)
    env = make_batched_vec_env(MIX, n_envs, cfg.obs, cfg.reward, num_threads=1)
    kwargs = policy_kwargs(cfg.policy, cfg.obs, algo)
    if lib == "sb3":
        import stable_baselines3 as mod

        if algo == "ppo":
            kwargs["log_std_init"] = cfg.log_std_init
        extra = {"device": "cpu"}
    else:
        import sbx as mod

        extra = {}
    cls = getattr(mod, algo.upper())
    model = cls("MlpPolicy", env, policy_kwargs=kwargs, seed=seed, verbose=0, **extra,
                **cfg.sb3_kwargs())  # fmt: skip
    return model, env


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--n-envs", default="16,64,256")
    p.add_argument("--algos", default="ppo,sac")
    p.add_argument("--libs", default="sb3", help="sb3 and/or sbx (sbx-rl, if installed)")
    p.add_argument("--chunk", type=int, default=8192, help="env steps per timed chunk")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--json", default=None)
    args = p.parse_args(argv)
    libs = args.libs.split(",")
    if "sbx" in libs:  # before jax is imported: one XLA thread, like torch's one
        os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false "
                              "intra_op_parallelism_threads=1")  # fmt: skip
    import torch

    torch.set_num_threads(1)
    configs = [(lib, a, int(n)) for lib in libs for a in args.algos.split(",")
               for n in args.n_envs.split(",")]  # fmt: skip
    models = {}
    for c in configs:
        model, env = build(*c, chunk=args.chunk)
        model.learn(args.chunk)  # warm-up: compiles, fills SAC's learning_starts
        models[c] = (model, env)
    times: dict[tuple, list[tuple[float, float]]] = {c: [] for c in configs}
    for _ in range(args.repeats):
        for c in configs:
            model = models[c][0]
            w0, c0 = time.perf_counter(), time.process_time()
            model.learn(args.chunk, reset_num_timesteps=False)
            times[c].append((time.perf_counter() - w0, time.process_time() - c0))
    rows = []
    for (lib, algo, n), t in times.items():
        wall, cpu = np.array(t).T
        rows.append({"lib": lib, "algo": algo, "n_envs": n, "chunk_steps": args.chunk,
                     "repeats": args.repeats,
                     "wall_steps_per_s": float(args.chunk / np.median(wall)),
                     "cpu_steps_per_s": float(args.chunk / np.median(cpu)),
                     "grad_steps_per_env_step": _grad_ratio(algo, n, args.chunk)})  # fmt: skip
        models[(lib, algo, n)][1].close()
    print("| lib | algo | worlds | env steps/s (wall) | env steps/s (CPU) | grad steps/env step |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['lib']} | {r['algo']} | {r['n_envs']} | {r['wall_steps_per_s']:.0f} | "
              f"{r['cpu_steps_per_s']:.0f} | {r['grad_steps_per_env_step']:.4f} |")  # fmt: skip
    if args.json:
        import sys

        from evaluation.machine import cpu_model, git_commit

        used = sys.argv[1:] if argv is None else argv
        meta = {"command": "python benchmarks/batched_throughput.py " + " ".join(used),
                "cpu": cpu_model(), "commit": git_commit(), "load_avg": os.getloadavg(),
                "rows": rows}  # fmt: skip
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(meta, indent=2) + "\n")
    return 0


def _grad_ratio(algo: str, n_envs: int, chunk: int) -> float:
    if algo == "ppo":  # 5 epochs of chunk / 2048 minibatches per rollout of chunk steps
        return 5 * max(chunk // 2048, 1) / chunk
    return 1.0 / n_envs


if __name__ == "__main__":
    raise SystemExit(main())
