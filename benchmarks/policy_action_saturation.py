"""Where does a PPO policy's Gaussian mean sit against the action bounds, near obstacles?
(issue 20: why the shipped PPO grazes trees at full speed)

    nice -n 10 python benchmarks/policy_action_saturation.py \
        --checkpoint planners/rl/checkpoints/ppo.zip [--scenario Forest] [--seeds 50] \
        [--steps 60] [--json OUT.json]

Flies the deterministic policy (the mean, clipped to [-1, 1] as SB3 sends it) on the batched
backend, model-selection seeds 100000 + i, and records at every decision step the mean of
the policy's Gaussian in the heading frame (x forward, y left, z up; 1 = v_max per axis)
and the clearance after the step (m). Per clearance band: percentiles of the forward mean,
the share of means inside the bounds, and the chance that an exploration sample (the
policy's own std) falls below the forward bound, i.e. that training ever tries a slower
forward command there. SB3's `MlpPolicy` lets the mean leave the bounds (the actions are
clipped when sent); `PolicyConfig.bounded_mean` keeps it inside with tanh.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

BANDS = ((np.inf, "all steps"), (0.4, "clearance < 0.4 m"), (0.25, "clearance < 0.25 m"))


def forward_means(checkpoint: Path, scenario: str, n_seeds: int, steps: int):
    """(forward mean per step (n,), clearance after it (n,) m, forward std)."""
    import torch
    from stable_baselines3 import PPO

    from planners.rl.batched import BatchedObservationEncoder, decode_actions
    from planners.rl.config import config_from_dict
    from planners.rl.wrappers import EVAL_SEED_BASE
    from sh_gym.batched.vector_env import DroneNavVectorEnv

    torch.set_num_threads(1)
    meta = json.loads(checkpoint.with_suffix(".json").read_text())
    cfg = config_from_dict("ppo", meta["config"])
    model = PPO.load(checkpoint, device="cpu")
    seeds = list(range(EVAL_SEED_BASE, EVAL_SEED_BASE + n_seeds))
    vec = DroneNavVectorEnv(n_seeds, scenario, autoreset_mode="next_step", num_threads=1)
    spec = vec.lidar_spec
    enc = BatchedObservationEncoder(spec.directions, spec.max_range, vec.v_max, cfg.obs)
    raw, _ = vec.reset(seed=seeds)
    live = np.ones(n_seeds, dtype=bool)
    means, clearances = [], []
    last = np.zeros((n_seeds, 3))  # the previous action, for a policy that reads it
    for _ in range(steps):
        x = torch.as_tensor(enc(raw, *vec.world_bounds(), last))
        with torch.no_grad():
            mean = model.policy.get_distribution(x).distribution.mean.numpy()
        last = mean  # the encoder clips it
        raw, _, term, trunc, info = vec.step(
            decode_actions(np.clip(mean, -1, 1), raw["state"][:, 6:10])
        )
        means.append(mean[live, 0])
        clearances.append(np.asarray(info["min_clearance"])[live])
        live &= ~(term | trunc)  # the first episode of each world only
        if not live.any():
            break
    vec.close()
    std = float(np.exp(model.policy.log_std.detach().numpy()[0]))
    return np.concatenate(means), np.concatenate(clearances), std


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--checkpoint", type=Path, required=True)
    p.add_argument("--scenario", default="Forest")
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    fwd, clear, std = forward_means(args.checkpoint, args.scenario, args.seeds, args.steps)
    rows = []
    for limit, label in BANDS:
        sel = fwd[clear < limit]
        below = [0.5 * (1 + math.erf((1 - m) / (std * math.sqrt(2)))) for m in sel]
        rows.append({"band": label, "steps": int(sel.size),
                     "forward_mean_p5_p50_p95": np.percentile(sel, [5, 50, 95]).round(3).tolist(),
                     "inside_bounds": float(np.mean(np.abs(sel) < 1)),
                     "p_sample_below_forward_bound": float(np.mean(below))})  # fmt: skip
    print(f"{args.checkpoint} on {args.scenario}, {args.seeds} seeds: forward std {std:.3f}")
    for r in rows:
        p5, p50, p95 = r["forward_mean_p5_p50_p95"]
        print(f"  {r['band']:<20} {r['steps']:>5} steps  forward mean p5/p50/p95 "
              f"{p5:.2f}/{p50:.2f}/{p95:.2f}  inside bounds {r['inside_bounds']:.0%}  "
              f"P(sample < 1) {r['p_sample_below_forward_bound']:.1%}")  # fmt: skip
    if args.json:
        out = {"checkpoint": str(args.checkpoint), "scenario": args.scenario,
               "seeds": args.seeds, "forward_std": std, "rows": rows}  # fmt: skip
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
