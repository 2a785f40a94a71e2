"""SFC-MPC's LP infeasibility screen (`sfc.screen`) off and on, alternated in one process.

For each episode (scenario label and seed), flies it with the screen off, then on, and
prints: whether the two sent the same actions at every step (bit for bit), success, the
steps the screen ended, the thread CPU time (ms) of the whole episode's `predict` calls and
the median CPU solve time (ms) of the steps whose solver chain failed (the infeasible ones).

    .venv/bin/python benchmarks/sfc_screen.py "NarrowGap:gap_width=0.6:box_width=0.6@0" \\
        "NarrowGap:gap_width=0.55:box_width=1.2@0" "Forest@6"

Thread CPU time (`time.thread_time`, recorded per stage in each `StepRecord.cpu_ms`) is what
the load of other processes does not inflate.
"""

from __future__ import annotations

import argparse

import numpy as np


def fly(label: str, seed: int, overrides: dict, max_steps: int = 1000) -> dict:
    """One episode of sfc-mpc; its actions (steps, 4), success and CPU numbers."""
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from evaluation.rollout import resolve_scenario

    ref = resolve_scenario(label)
    env = gym.make(ref.env_id, **ref.kwargs)
    planner = planners.make("sfc-mpc", env, **overrides)
    obs, info = env.reset(seed=seed)
    planner.reset()
    actions = []
    for _ in range(max_steps):
        action, _ = planner.predict(obs)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    env.close()
    recs = planner.records
    failed = [r for r in recs if not r.success and r.status != "skipped"]
    return {
        "actions": np.array(actions),
        "success": bool(info.get("is_success")),
        "screened": sum(r.status.endswith("| infeasible") for r in recs),
        "failed": len(failed),
        "cpu_ms": sum(r.cpu_ms["total"] for r in recs),
        "failed_solve_ms": float(np.median([r.cpu_ms["solve"] for r in failed])) if failed else 0,
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("episodes", nargs="+", help="LABEL@SEED, e.g. Forest@6")
    args = ap.parse_args(argv)
    print(
        "| episode | steps | success off / on | identical actions | failed steps | screened "
        "| CPU ms off / on | failed-step solve CPU ms off / on |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for item in args.episodes:
        label, seed = item.rsplit("@", 1)
        off = fly(label, int(seed), {"sfc.screen": False})
        on = fly(label, int(seed), {})
        same = off["actions"].shape == on["actions"].shape and np.array_equal(
            off["actions"], on["actions"]
        )
        print(
            f"| {label} seed {seed} | {len(on['actions'])} | {off['success']} / {on['success']} "
            f"| {same} | {on['failed']} | {on['screened']} | {off['cpu_ms']:.0f} / "
            f"{on['cpu_ms']:.0f} | {off['failed_solve_ms']:.0f} / {on['failed_solve_ms']:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
