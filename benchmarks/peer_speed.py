"""sh-gym's env speed as a ratio to a peer simulator measured in the same run.

    python benchmarks/peer_speed.py --peer-python /path/to/venv/bin/python \
        [--envs ShGym/NarrowGap-v1 ShGym/Forest-v1 ShGym/Dynamic-v1] [--steps 400] [--repeats 5]

Absolute steps/s differ between machines (the same code ran 2.4-3.4x slower on one of
these machines than another), so the figure to quote is the ratio to a peer timed in
the same run, beside the absolute numbers and the CPU model. The peer is PyFlyt
(QuadX-Hover and QuadX-Waypoints: a quadrotor on PyBullet, no range sensor, 30 Hz
agent steps by default). PyFlyt pins numpy < 2, so it lives in its own virtualenv:

    python3 -m venv /tmp/peer && /tmp/peer/bin/pip install pyflyt==0.29.0

Runs alternate (ours, peer, ours, ...), `repeats` times each, so a change in machine load
hits both; each run is `steps` steps with uniform random actions (reset on episode end).
Reported: the median and p95-slowest run, in env steps per wall-clock second and in
simulated seconds per wall-clock second (real-time factor), and the ratios of medians.
The agents step at different rates (sh-gym 10 Hz with 24 physics substeps and a
1024-ray lidar; PyFlyt 30 Hz with 8), so the real-time ratio is the like-for-like one.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import numpy as np

from evaluation.machine import cpu_model, git_commit

PEER_SNIPPET = r"""
import json, sys, time, warnings
warnings.filterwarnings("ignore")
import gymnasium as gym, numpy as np
import PyFlyt.gym_envs  # noqa: F401
env_id, steps = sys.argv[1], int(sys.argv[2])
env = gym.make(env_id)
env.action_space.seed(0)
env.reset(seed=0)
t0 = time.perf_counter()
for _ in range(steps):
    _, _, term, trunc, _ = env.step(env.action_space.sample())
    if term or trunc:
        env.reset()
dt = time.perf_counter() - t0
agent_hz = getattr(env.unwrapped, "agent_hz", 30)
print(json.dumps({"seconds": dt, "agent_hz": agent_hz}))
env.close()
"""


def _ours(env_id: str, steps: int) -> tuple[float, float]:
    """Wall seconds for `steps` random-action steps, and the decision rate (Hz)."""
    import gymnasium as gym

    import sh_gym  # noqa: F401

    env = gym.make(env_id)
    env.action_space.seed(0)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    dt = time.perf_counter() - t0
    hz = float(env.unwrapped.decision_hz)
    env.close()
    return dt, hz


def _peer(python: str, env_id: str, steps: int) -> tuple[float, float]:
    out = subprocess.run(
        [python, "-c", PEER_SNIPPET, env_id, str(steps)],
        capture_output=True,
        text=True,
        check=True,
        timeout=1800,
    )
    d = json.loads(out.stdout.strip().splitlines()[-1])
    return float(d["seconds"]), float(d["agent_hz"])


def _summary(seconds: list[float], steps: int, hz: float) -> dict[str, float]:
    rates = steps / np.asarray(seconds)
    return {
        "steps_per_s_median": float(np.median(rates)),
        "steps_per_s_p95_slowest": float(np.percentile(rates, 5)),
        "real_time_factor_median": float(np.median(rates) / hz),
        "decision_hz": hz,
    }


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--peer-python", required=True, help="python of a venv with pyflyt")
    ap.add_argument(
        "--envs", nargs="+", default=["ShGym/NarrowGap-v1", "ShGym/Forest-v1", "ShGym/Dynamic-v1"]
    )
    ap.add_argument(
        "--peers", nargs="+", default=["PyFlyt/QuadX-Hover-v4", "PyFlyt/QuadX-Waypoints-v4"]
    )
    ap.add_argument("--steps", type=int, default=400, help="steps per timed run")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per env")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    timings: dict[str, list[float]] = {e: [] for e in args.envs + args.peers}
    hz: dict[str, float] = {}
    for _ in range(args.repeats):
        for env_id in args.envs:
            dt, hz[env_id] = _ours(env_id, args.steps)
            timings[env_id].append(dt)
        for env_id in args.peers:
            dt, hz[env_id] = _peer(args.peer_python, env_id, args.steps)
            timings[env_id].append(dt)
    rows = {e: _summary(t, args.steps, hz[e]) for e, t in timings.items()}
    ref = args.peers[0]
    for e in args.envs:
        rows[e]["ratio_to_" + ref] = rows[e]["steps_per_s_median"] / rows[ref]["steps_per_s_median"]
        rows[e]["rtf_ratio_to_" + ref] = (
            rows[e]["real_time_factor_median"] / rows[ref]["real_time_factor_median"]
        )
    result = {
        "cpu": cpu_model(),
        "python": sys.version.split()[0],
        "commit": git_commit(),
        "steps": args.steps,
        "repeats": args.repeats,
        "rows": rows,
    }
    print(f"{result['cpu']}, commit {result['commit']}, {args.repeats} x {args.steps} steps")
    print(f"| env | Hz | steps/s median | p95-slowest | real-time x | vs {ref}: steps/s, sim s/s |")
    print("|---|---|---|---|---|---|")
    for e, r in rows.items():
        ratio, rtf = r.get("ratio_to_" + ref), r.get("rtf_ratio_to_" + ref)
        rel = "" if ratio is None else f"{ratio:.2f}x, {rtf:.2f}x"
        print(
            f"| {e} | {r['decision_hz']:.0f} | {r['steps_per_s_median']:.0f} | "
            f"{r['steps_per_s_p95_slowest']:.0f} | {r['real_time_factor_median']:.1f} | {rel} |"
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return result


if __name__ == "__main__":
    main()
