"""The batched backend against the PyBullet env: same scenario, seed and actions, compared.

`compare(env_id, seed, steps)` flies one closed-loop episode in both backends
(`gym.make(env_id)` and world 0 of `gym.make_vec(env_id, 1, "vector_entry_point")`)
under the same action sequence, a seeded random walk around the direction to the goal
(so flights meet obstacles), and returns the largest position difference (m) over the
steps both backends ran, the step and kind of each backend's episode end, and the largest
lidar and clearance differences. `python -m evaluation.backend_fidelity` prints the
distribution over scenarios and seeds (and writes it as JSON with `--out`).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np

import sh_gym  # noqa: F401  (registers the ids)


@dataclass(frozen=True)
class Comparison:
    """One episode in both backends. Distances in metres."""

    env_id: str
    seed: int
    steps: int  # decision steps both backends ran
    max_position_error: float  # over every step, the last included
    max_position_error_before_end: float  # over the steps before the last one
    max_lidar_error_before_end: float  # over the rays of the steps before the last one
    max_clearance_error: float  # PyBullet's getClosestPoints vs exact GJK, before the end
    end_pybullet: str  # "success", "collision", "out_of_bounds", "truncated" or "running"
    end_batched: str
    end_step_pybullet: int
    end_step_batched: int


def _end(terminated: bool, truncated: bool, info: dict, i: int | None = None) -> str:
    def get(k):
        return bool(info[k] if i is None else info[k][i])

    if terminated:
        if get("collision"):
            return "collision"
        if get("is_success"):
            return "success"
        return "out_of_bounds"
    return "truncated" if truncated else "running"


def actions_for(goal: np.ndarray, rng: np.random.Generator, a_prev: np.ndarray) -> np.ndarray:
    """Next action: toward the goal (world frame, obs["goal"]) plus a seeded random walk."""
    g = np.asarray(goal, dtype=float)
    toward = 0.8 * g / max(float(np.linalg.norm(g)), 1e-9)
    a = 0.7 * a_prev + 0.3 * rng.normal(0.0, 0.6, 4)
    a[:3] += 0.3 * toward
    return np.clip(a, -1.0, 1.0)


def compare(env_id: str, seed: int, steps: int = 100, **kwargs) -> Comparison:
    """One episode of at most `steps` decision steps (10 Hz) in both backends."""
    ref = gym.make(env_id, **kwargs).unwrapped
    vec = gym.make_vec(env_id, num_envs=1, vectorization_mode="vector_entry_point", **kwargs)
    rng = np.random.default_rng(10_000 + seed)
    try:
        o_r, _ = ref.reset(seed=seed)
        o_b, _ = vec.reset(seed=seed)
        a = np.zeros(4)
        pos_err, lidar_err, clear_err = [0.0], [0.0], [0.0]
        end_r = end_b = "running"
        step_r = step_b = steps
        n = 0
        for k in range(steps):
            a = actions_for(o_r["goal"], rng, a).astype(np.float32)
            o_r, _, te_r, tr_r, i_r = ref.step(a)
            o_b, _, te_b, tr_b, i_b = vec.step(a[None])
            n = k + 1
            pos_err.append(float(np.linalg.norm(o_r["state"][:3] - o_b["state"][0, :3])))
            lidar_err.append(float(np.abs(o_r["lidar"] - o_b["lidar"][0]).max()))
            done_r, done_b = te_r or tr_r, bool(te_b[0] or tr_b[0])
            if np.isfinite(i_r["min_clearance"]) and not (done_r or done_b):
                clear_err.append(abs(i_r["min_clearance"] - float(i_b["min_clearance"][0])))
            if done_r:
                end_r, step_r = _end(te_r, tr_r, i_r), n
            if done_b:
                end_b, step_b = _end(bool(te_b[0]), bool(tr_b[0]), i_b, 0), n
            if done_r or done_b:
                break
        return Comparison(
            env_id, seed, n, max(pos_err), max(pos_err[:-1]), max(lidar_err[:-1]),
            max(clear_err), end_r, end_b, step_r, step_b,
        )  # fmt: skip
    finally:
        ref.close()
        vec.close()


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", default="NarrowGap,Forest,Dynamic,Clutter,Window")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--out", default=None, help="write the rows and summary as JSON here")
    args = ap.parse_args(argv)
    rows = []
    for name in args.scenarios.split(","):
        for seed in range(args.seeds):
            c = compare(f"ShGym/{name}-v1", seed, args.steps)
            rows.append(asdict(c))
            print(
                f"{name:10s} seed {seed:2d}: {c.steps:3d} steps, max |dp| "
                f"{c.max_position_error:.2e} m ({c.max_position_error_before_end:.2e} m before "
                f"the last step), end {c.end_pybullet}@{c.end_step_pybullet} / "
                f"{c.end_batched}@{c.end_step_batched}, lidar before the last step "
                f"{c.max_lidar_error_before_end:.1e} m, clearance {c.max_clearance_error:.1e} m"
            )
    err = np.array([r["max_position_error"] for r in rows])
    same_end = sum(
        r["end_pybullet"] == r["end_batched"] and r["end_step_pybullet"] == r["end_step_batched"]
        for r in rows
    )
    before = np.array([r["max_position_error_before_end"] for r in rows])
    summary = {
        "episodes": len(rows),
        "position_error_before_last_step_max_m": float(before.max()),
        "lidar_error_before_last_step_max_m": max(r["max_lidar_error_before_end"] for r in rows),
        "pybullet_clearance_error_max_m": max(r["max_clearance_error"] for r in rows),
        "position_error_m": {
            "median": float(np.median(err)),
            "p95": float(np.percentile(err, 95)),
            "max": float(err.max()),
        },
        "within_2cm": int((err <= 0.02).sum()),
        "same_end_and_step": int(same_end),
    }
    print(json.dumps(summary, indent=2))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"summary": summary, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
