"""SH-MPC's fast paths against today's path, alternated in one process (issue 21).

    .venv/bin/python benchmarks/fast_paths.py --scenarios NarrowGap Forest Clutter --seeds 20
    .venv/bin/python benchmarks/fast_paths.py --rates 10 20 50 --scenarios NarrowGap Dynamic
    .venv/bin/python benchmarks/fast_paths.py --planner sh-mpc-tracking --scenarios Dynamic

"old" is the path before issue 21 (`solver.compiled="off"`, fit `method="working_set"`,
`erosion_backend="numpy"`, the SH basis on numpy: `planners.sh.basis._COMPILED = False`
during its episodes; the third pass's switches off too: dict solver calls and a separate g
check, `solver.prepared_calls=False`, the local goal's numpy loops,
`planners.mpc.step_kernels._COMPILED = False`, the previous plan's samples every step,
`planners.mpc.planner._SKIP_UNREAD_SAMPLES = False`; the fourth pass's: every track row in
every solve, `solver.drop_vacuous=False`, and the tracker on numpy,
`planners.perception.track_kernels._COMPILED = False`), "new" the defaults with the compiled
MPC built first (`solver.compiled="blocking"`; the default "background" swaps the same
libraries in at the first episode start after gcc has built them). For every seed the two
run back to back in this process, pinned to one core (one BLAS thread), so machine load
hits both alike; per-step times are the planner thread's CPU time (`StepRecord.cpu_ms`,
`time.thread_time`), robust to other processes. Prints per-scenario outcomes (success /
collision / stuck-or-timeout, time to goal), whether the two paths gave the same outcome on
every seed, and the stage table (median / p95 ms), with the load average before and after.
`--pass3` adds "pass3", the defaults before the fourth pass (`PASS3`), for that pass's own
ratio. `--rates` instead runs only the new path at each `decision_hz`. `--planner` picks the
registered planner (default sh-mpc). JSON with --out.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from evaluation.machine import cpu_model, git_commit  # noqa: E402

OLD = {
    "solver.compiled": "off",
    "solver.prepared_calls": False,
    "solver.drop_vacuous": False,
    "sh.fit_options": {"method": "working_set", "erosion_backend": "numpy"},
}
NEW = {"solver.compiled": "blocking"}
# the fast paths before issue 21's fourth pass: every track row in every solve, the tracker
# on numpy (`planners.perception.track_kernels._COMPILED = False` during its episodes)
PASS3 = {"solver.compiled": "blocking", "solver.drop_vacuous": False}
STAGES = ("preprocess", "fit", "solve", "total")


def step_times(record, clock: str) -> dict:
    """A step's stage times (ms): thread CPU time ("cpu") or wall clock ("wall")."""
    if clock == "cpu":
        return record.cpu_ms
    return {
        "preprocess": record.preprocess_ms,
        "fit": record.fit_ms,
        "solve": record.solve_ms,
        "total": record.total_ms,
    }


def episode(env, planner, seed: int, clock: str = "cpu") -> tuple[dict, list]:
    obs, _ = env.reset(seed=seed)
    planner.reset()
    done, info, steps, min_clear = False, {}, 0, np.inf
    while not done:
        action, _ = planner.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        min_clear = min(min_clear, float(info.get("min_clearance", np.inf)))
        done, steps = terminated or truncated, steps + 1
    out = {
        "seed": seed,
        "success": bool(info.get("is_success", False)),
        "collision": bool(info.get("collision", False)),
        "sim_time": float(info.get("sim_time", np.nan)),
        "steps": steps,
        "min_clearance": min_clear,
    }
    return out, [step_times(r, clock) for r in planner.records]


def outcome_row(outs: list[dict]) -> dict:
    ok = [o for o in outs if o["success"]]
    return {
        "episodes": len(outs),
        "success": len(ok),
        "collision": sum(o["collision"] for o in outs),
        "other": len(outs) - len(ok) - sum(o["collision"] for o in outs),
        "time_to_goal_median": float(np.median([o["sim_time"] for o in ok])) if ok else None,
        "min_clearance_median": float(np.median([o["min_clearance"] for o in outs])),
    }


def stage_stats(cpu: list[dict]) -> dict:
    return {
        s: [float(np.median([c[s] for c in cpu])), float(np.percentile([c[s] for c in cpu], 95))]
        for s in STAGES
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=["NarrowGap", "Forest", "Clutter"])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0, help="seeds first .. first + seeds - 1")
    ap.add_argument("--rates", nargs="*", type=int, default=None, help="decision_hz values")
    ap.add_argument("--core", type=int, default=None)
    ap.add_argument("--planner", default="sh-mpc", help="registered name, e.g. sh-mpc-tracking")
    ap.add_argument(
        "--clock", choices=("cpu", "wall"), default="cpu", help="stage times: thread CPU or wall"
    )
    ap.add_argument(
        "--pass3", action="store_true", help="also the path before the fourth pass (PASS3)"
    )
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cores[-1] if args.core is None else args.core})
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from planners.mpc import planner as rhc
    from planners.mpc import step_kernels
    from planners.perception import track_kernels
    from planners.sh import basis
    from sh_gym.sim.lidar import LidarConfig

    load0 = os.getloadavg()
    result = {
        "cpu": cpu_model(),
        "commit": git_commit(),
        "planner": args.planner,
        "clock": args.clock,
        "load_before": load0,
        "rows": [],
    }
    lines = []
    for scen in args.scenarios:
        rates = args.rates or [None]
        for hz in rates:
            kw = {} if hz is None else {"decision_hz": hz}
            env = gym.make(f"ShGym/{scen}-v1", lidar=LidarConfig(noise_std=0.02), **kw)
            env.reset(seed=0)
            paths = {"new": planners.make(args.planner, env, **NEW)}
            if hz is None:
                paths["old"] = planners.make(args.planner, env, **OLD)
                if args.pass3:
                    paths["pass3"] = planners.make(args.planner, env, **PASS3)
            outs = {k: [] for k in paths}
            cpu = {k: [] for k in paths}
            for seed in range(args.first_seed, args.first_seed + args.seeds):
                for name, planner in paths.items():  # alternated, same process and core
                    fast = name != "old"  # the numba SH basis and local goal (same values)
                    basis._COMPILED = step_kernels._COMPILED = rhc._SKIP_UNREAD_SAMPLES = fast
                    track_kernels._COMPILED = name == "new"
                    o, c = episode(env, planner, seed, args.clock)
                    outs[name].append(o)
                    cpu[name] += c
                print(
                    scen,
                    hz,
                    seed,
                    {k: (v[-1]["success"], v[-1]["collision"]) for k, v in outs.items()},
                    flush=True,
                )
            env.close()
            for name in paths:
                row = {"scenario": scen, "path": name, "decision_hz": hz or 10}
                row |= outcome_row(outs[name]) | {"stages_cpu_ms": stage_stats(cpu[name])}
                row["steps_timed"] = len(cpu[name])
                result["rows"].append(row)
                print("ROW", json.dumps(row), flush=True)  # partial results as they come
            new_row = next(r for r in result["rows"][-len(paths) :] if r["path"] == "new")
            for ref in ("old", "pass3"):
                if ref not in outs:
                    continue
                same = [
                    (a["success"], a["collision"]) == (b["success"], b["collision"])
                    for a, b in zip(outs[ref], outs["new"], strict=True)
                ]
                ratio = np.median([c["total"] for c in cpu[ref]]) / np.median(
                    [c["total"] for c in cpu["new"]]
                )
                suffix = "" if ref == "old" else f"_{ref}"
                new_row[f"same_outcome_seeds{suffix}"] = int(sum(same))
                new_row[f"total_p50_ratio_{ref}_over_new"] = float(ratio)
    result["load_after"] = os.getloadavg()
    lines.append(
        f"{args.planner} at {result['commit']}; CPU: {result['cpu']}; load average before "
        f"{load0}, after {result['load_after']}"
    )
    lines.append("")
    lines.append(
        "| scenario | Hz | path | success | collision | other | time to goal (s) "
        f"| preprocess | fit | solve | **total** ({args.clock} ms, p50 / p95) |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in result["rows"]:
        st = r["stages_cpu_ms"]
        ttg = "–" if r["time_to_goal_median"] is None else f"{r['time_to_goal_median']:.1f}"
        cells = " | ".join(f"{st[s][0]:.2f} / {st[s][1]:.2f}" for s in STAGES)
        lines.append(
            f"| {r['scenario']} | {r['decision_hz']} | {r['path']} | {r['success']}/{r['episodes']}"
            f" | {r['collision']} | {r['other']} | {ttg} | {cells} |"
        )
    for r in result["rows"]:
        for ref, suffix in (("old", ""), ("pass3", "_pass3")):
            if f"same_outcome_seeds{suffix}" in r:
                lines.append(
                    f"{r['scenario']}: same outcome as {ref} on "
                    f"{r[f'same_outcome_seeds{suffix}']}/{r['episodes']} seeds; total p50 "
                    f"{ref} / new = {r[f'total_p50_ratio_{ref}_over_new']:.2f}"
                )
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
