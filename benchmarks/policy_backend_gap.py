"""Is there a sim-to-sim gap for a trained policy? One checkpoint flown closed loop on both
backends, same scenario and seed, each through its own observation path (issue 20).

    nice -n 10 python benchmarks/policy_backend_gap.py --algo ppo --scenario Forest \
        --seeds 35,42 [--checkpoint CKPT.zip] [--json OUT.json]

PyBullet: `gym.make(id)` with the planner of `planners.rl.loading.load_policy` (the path of
the reported evaluation). Batched: world 0 of a `DroneNavVectorEnv` with the training path
(`planners.rl.batched.BatchedObservationEncoder` and `decode_actions`, SB3's `predict`).
Per seed: the decision steps each backend ran, how each episode ended, and the largest
differences (before the last step) of the encoded observation, the policy's env action
and the position (m). Differences of 0 mean the policy sees and does the same in both.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def fly_pair(algo: str, checkpoint: Path | None, scenario: str, seed: int, max_steps: int):
    import gymnasium as gym

    import sh_gym  # noqa: F401
    from planners.rl.batched import BatchedObservationEncoder, decode_actions
    from planners.rl.loading import load_policy
    from sh_gym.batched.vector_env import DroneNavVectorEnv

    env = gym.make(f"ShGym/{scenario}-v1")
    planner = load_policy(algo, env, checkpoint)
    obs, _ = env.reset(seed=seed)
    planner.reset()
    p_enc, p_act, p_pos, p_end = [], [], [], "running"
    for _ in range(max_steps):
        last = np.zeros(3) if planner.previous is None else planner.previous[0]
        p_enc.append(planner.encoder(obs, last))  # what predict encodes next
        a, _ = planner.predict(obs, deterministic=True)
        p_act.append(np.asarray(a, dtype=float))
        p_pos.append(np.asarray(obs["state"][:3], dtype=float))
        obs, _, term, trunc, info = env.step(a)
        if term or trunc:
            p_end = _end(term, info.get("collision"), info.get("is_success"))
            break
    env.close()

    vec = DroneNavVectorEnv(1, scenario, autoreset_mode="disabled", num_threads=1)
    spec = vec.lidar_spec
    enc = BatchedObservationEncoder(spec.directions, spec.max_range, vec.v_max, planner.obs_cfg)
    raw, _ = vec.reset(seed=[seed])
    b_enc, b_act, b_pos, b_end = [], [], [], "running"
    last_b = np.zeros((1, 3))  # the previous action, for a policy that reads it
    for _ in range(max_steps):
        x = enc(raw, *vec.world_bounds(), last_b)
        act, _ = planner.model.predict(x, deterministic=True)
        last_b = act
        a = decode_actions(act, raw["state"][:, 6:10])
        b_enc.append(x[0].astype(float))
        b_act.append(a[0].astype(float))
        b_pos.append(np.asarray(raw["state"][0, :3], dtype=float))
        raw, _, term, trunc, info = vec.step(a)
        if term[0] or trunc[0]:
            b_end = _end(term[0], info["collision"][0], info["is_success"][0])
            break
    vec.close()
    n = min(len(p_act), len(b_act))

    def gap(p, b):
        return float(np.max(np.abs(np.asarray(p[:n]) - np.asarray(b[:n])))) if n else 0.0

    return {
        "scenario": scenario, "seed": seed,
        "steps_pybullet": len(p_act), "steps_batched": len(b_act),
        "end_pybullet": p_end, "end_batched": b_end,
        "max_obs_gap": gap(p_enc, b_enc), "max_action_gap": gap(p_act, b_act),
        "max_position_gap_m": gap(p_pos, b_pos),
    }  # fmt: skip


def _end(terminated: bool, collision, success) -> str:
    if not terminated:
        return "truncated"
    return "collision" if collision else ("success" if success else "out_of_bounds")


def main(argv: list[str] | None = None) -> None:
    import torch

    from evaluation.sweep import parse_seeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algo", default="ppo")
    ap.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped one")
    ap.add_argument("--scenario", default="Forest")
    ap.add_argument("--seeds", default="35,42")
    ap.add_argument("--max-steps", type=int, default=600)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    rows = []
    for seed in parse_seeds(args.seeds):
        r = fly_pair(args.algo, args.checkpoint, args.scenario, seed, args.max_steps)
        rows.append(r)
        print(json.dumps(r), flush=True)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        meta = {"algo": args.algo, "checkpoint": str(args.checkpoint or "shipped")}
        args.json.write_text(json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")


if __name__ == "__main__":
    main()
