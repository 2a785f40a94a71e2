"""How far the MPC's closed-loop model is from the drone PyBullet flies (issue 15).

    PYTHONPATH=. .venv/bin/python benchmarks/model_error.py [--out docs/bench/model_error.json]

Aggressive velocity commands (world frame, m/s, held 0.5 s or longer like an MPC plan's
inputs) are flown in an empty scene with the env's default airframe, gains and 240 Hz
physics: full-speed reversals along x and on the diagonal, climbs and dives, a 3D
diagonal reversal, and random box commands in [-v_max, v_max]^3. From every decision
step the first-order model `v_dot = (k u - v)/tau` (the env's `closed_loop`, exact
discretisation) predicts the positions over the MPC's 2 s horizon under the commands
that were actually sent; the error is the distance to the flown positions (m).

"before": the commands as given (what the box input bound |u_i| <= v_max allows).
"after": each command first limited so that the model's acceleration lies inside the
controller's tilt cone, scaled by 0.85 (`planners.mpc.acceleration.limit_command`,
from the velocity measured at that step: what the MPC's acceleration constraint
allows). Table: per maneuver, max and p95 over start steps of the largest error over
the 2 s horizon, of the error 0.5 s ahead (one MPC step), and the max 0.1 s ahead (one
decision step).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

HORIZON_S = 2.0
MANEUVERS: dict[str, list[tuple[float, tuple[float, float, float]]]] = {
    "reversal x": [(3.0, (2, 0, 0)), (3.0, (-2, 0, 0)), (3.0, (2, 0, 0))],
    "reversal diagonal": [(3.0, (2, 2, 0)), (3.0, (-2, -2, 0)), (3.0, (2, 2, 0))],
    "climb / dive": [(2.5, (0, 0, 2)), (2.5, (0, 0, -2)), (2.5, (0, 0, 2))],
    "3D diagonal reversal": [(3.0, (2, 2, 2)), (3.0, (-2, -2, -2)), (3.0, (2, 2, 2))],
    "stop from diagonal": [(3.0, (2, 2, 0)), (3.0, (0, 0, 0))],
}


def random_maneuver(seed: int, n: int = 40, hold: float = 0.5, v_max: float = 2.0):
    rng = np.random.default_rng(seed)
    return [(hold, tuple(rng.uniform(-v_max, v_max, 3))) for _ in range(n)]


def fly(maneuver, limited: bool, scale: float):
    """Fly `maneuver`; return positions (T+1, 3), velocities (T+1, 3), commands (T, 3), dt."""
    from planners.mpc.acceleration import limit_command
    from sh_gym.contract import POS, VEL
    from sh_gym.envs import DroneNavEnv
    from sh_gym.scenarios.types import ScenarioSpec

    total = sum(d for d, _ in maneuver)
    spec = ScenarioSpec(
        name="model-error",
        start_position=(0.0, 0.0, 50.0),
        goal_position=(190.0, 190.0, 190.0),
        bounds_min=(-200.0, -200.0, 0.0),
        bounds_max=(200.0, 200.0, 200.0),
        goal_tolerance=0.01,
        time_limit=total + 1.0,
    )
    env = DroneNavEnv(scenario=spec)
    try:
        obs, _ = env.reset(seed=0)
        cl = env.closed_loop
        dt = env.dt
        pos, vel, cmds = [obs["state"][POS].astype(float)], [obs["state"][VEL].astype(float)], []
        for duration, u in maneuver:
            for _ in range(int(round(duration / dt))):
                u_cmd = np.asarray(u, dtype=float)
                if limited:
                    u_cmd = limit_command(u_cmd, vel[-1], cl.k, cl.tau, cl.limits, scale)
                obs, *_ = env.step(env.action_scaling.to_action(u_cmd))
                cmds.append(u_cmd)
                pos.append(obs["state"][POS].astype(float))
                vel.append(obs["state"][VEL].astype(float))
    finally:
        env.close()
    return np.array(pos), np.array(vel), np.array(cmds), dt, cl


def prediction_errors(pos, vel, cmds, dt, cl, horizon_s=HORIZON_S):
    """Per start step: (largest error over the horizon, errors (starts, n) at every lead
    time dt, 2 dt, ..., horizon), metres."""
    from planners.mpc.model import LinearModel

    model = LinearModel(k=cl.k, tau=cl.tau, dt=dt)
    n = int(round(horizon_s / dt))
    errs = []
    for s in range(len(cmds) - n + 1):
        xs = model.rollout(np.concatenate([pos[s], vel[s]]), cmds[s : s + n])
        errs.append(np.linalg.norm(xs[1:, :3] - pos[s + 1 : s + n + 1], axis=1))
    errs = np.array(errs)
    return errs.max(axis=1), errs


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=0.85, help="share of the envelope")
    ap.add_argument("--random-seeds", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    maneuvers = dict(MANEUVERS)
    for s in range(args.random_seeds):
        maneuvers[f"random box commands (seed {s})"] = random_maneuver(s)
    rows = []
    for name, man in maneuvers.items():
        row = {"maneuver": name}
        for mode in ("before", "after"):
            pos, vel, cmds, dt, cl = fly(man, limited=mode == "after", scale=args.scale)
            worst, errs = prediction_errors(pos, vel, cmds, dt, cl)
            lead_05 = errs[:, int(round(0.5 / dt)) - 1]
            row[mode] = {
                "max_m": float(worst.max()),
                "p95_m": float(np.percentile(worst, 95)),
                "lead_0.1s_max_m": float(errs[:, 0].max()),
                "lead_0.5s_max_m": float(lead_05.max()),
                "lead_0.5s_p95_m": float(np.percentile(lead_05, 95)),
                "starts": int(len(worst)),
            }
        rows.append(row)
    print(f"model: k = {cl.k:.4f}, tau = {cl.tau:.4f} s; horizon {HORIZON_S} s; scale {args.scale}")
    print(
        "| maneuver | before: 2 s max / p95 (m) | after: 2 s max / p95 (m) "
        "| before: 0.5 s max / p95 | after: 0.5 s max / p95 | 0.1 s max, before / after |"
    )
    print("|---|---|---|---|---|---|")
    for r in rows:
        b, a = r["before"], r["after"]
        print(
            f"| {r['maneuver']} | {b['max_m']:.3f} / {b['p95_m']:.3f} | {a['max_m']:.3f} / "
            f"{a['p95_m']:.3f} | {b['lead_0.5s_max_m']:.3f} / {b['lead_0.5s_p95_m']:.3f} | "
            f"{a['lead_0.5s_max_m']:.3f} / {a['lead_0.5s_p95_m']:.3f} | "
            f"{b['lead_0.1s_max_m']:.3f} / {a['lead_0.1s_max_m']:.3f} |"
        )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        meta = {"k": cl.k, "tau": cl.tau, "horizon_s": HORIZON_S, "scale": args.scale}
        args.out.write_text(json.dumps({"model": meta, "rows": rows}, indent=2))


if __name__ == "__main__":
    main()
