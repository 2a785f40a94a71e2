"""One SH-MPC step before and after this pass's changes, on the same observations (issue 21).

    .venv/bin/python benchmarks/step_ab.py --scenarios NarrowGap Clutter --seeds 2
    .venv/bin/python benchmarks/step_ab.py --planner sh-mpc-tracking --scenarios Dynamic

Records the observations of `--seeds` closed-loop episodes per scenario (the planner's
defaults with the compiled MPC built first, lidar noise 0.02 m), then replays them, episode
by episode alternately, through two fresh planners: "before" (this pass's switches off:
`solver.prepared_calls=False`, the numpy local-goal loops, the previous plan's samples
computed every step) and "after" (the defaults). The replay feeds both the same inputs, so
where the changes are exact the two send bit-identical commands: the script counts the
steps whose actions differ. Per-step thread CPU time (`StepRecord.cpu_ms["total"]`,
`time.thread_time`) p50 / p95 / mean per path, pinned to one core, one BLAS thread; the
load average before and after. `--old` adds the path before issue 21 (`fast_paths.OLD`).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

from fast_paths import OLD  # noqa: E402
from step_profile import record  # noqa: E402

NEW = {"solver.compiled": "blocking"}
BEFORE = {**NEW, "solver.prepared_calls": False}


@contextlib.contextmanager
def switches(path: str):
    """The module-level switches of `path`: "before"/"old" turn this pass's off."""
    from planners.mpc import planner, step_kernels
    from planners.sh import basis

    saved = (step_kernels._COMPILED, planner._SKIP_UNREAD_SAMPLES, basis._COMPILED)
    on = path == "after"
    step_kernels._COMPILED = planner._SKIP_UNREAD_SAMPLES = on
    basis._COMPILED = path != "old"
    try:
        yield
    finally:
        step_kernels._COMPILED, planner._SKIP_UNREAD_SAMPLES, basis._COMPILED = saved


def replay_episode(planner, episode) -> tuple[list[float], list[np.ndarray]]:
    planner.reset()
    actions = [np.asarray(planner.predict(obs, deterministic=True)[0]) for obs in episode]
    return [r.cpu_ms["total"] for r in planner.records], actions


def run(scen: str, name: str, seeds: int, with_old: bool) -> dict:
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from sh_gym.sim.lidar import LidarConfig

    env = gym.make(f"ShGym/{scen}-v1", lidar=LidarConfig(noise_std=0.02))
    env.reset(seed=0)
    with switches("after"):
        episodes = record(env, planners.make(name, env, **NEW), seeds)
    paths = {"before": BEFORE, "after": NEW} | ({"old": OLD} if with_old else {})
    made = {k: planners.make(name, env, **cfg) for k, cfg in paths.items()}
    env.close()
    for k, pl in made.items():  # warm: numba, caches (not timed)
        with switches(k):
            replay_episode(pl, episodes[0])
    cpu = {k: [] for k in made}
    acts = {k: [] for k in made}
    for ep in episodes:
        for k, pl in made.items():  # alternated per episode, same process and core
            with switches(k):
                c, a = replay_episode(pl, ep)
            cpu[k] += c
            acts[k] += a
    out = {"scenario": scen, "planner": name, "steps": len(cpu["after"])}
    for k, c in cpu.items():
        out[k] = [float(np.median(c)), float(np.percentile(c, 95)), float(np.mean(c))]
    out["actions_differ"] = int(
        sum(not np.array_equal(a, b) for a, b in zip(acts["before"], acts["after"], strict=True))
    )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=["NarrowGap", "Clutter"])
    ap.add_argument("--planner", nargs="+", default=["sh-mpc"])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--old", action="store_true", help="also the path before issue 21")
    ap.add_argument("--core", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cores[-1] if args.core is None else args.core})
    from evaluation.machine import cpu_model, git_commit

    result = {"cpu": cpu_model(), "commit": git_commit(), "load_before": os.getloadavg()}
    rows = []
    for name in args.planner:
        for scen in args.scenarios:
            row = run(scen, name, args.seeds, args.old)
            rows.append(row)
            print("ROW", json.dumps(row), flush=True)
    result["rows"], result["load_after"] = rows, os.getloadavg()
    print(f"CPU {result['cpu']}, commit {result['commit']}, load {result['load_before']}")
    print("| planner | scenario | steps | path | step CPU ms p50 / p95 / mean | actions differ |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        for k in ("old", "before", "after"):
            if k in r:
                p50, p95, mean = r[k]
                diff = r["actions_differ"] if k == "after" else ""
                print(
                    f"| {r['planner']} | {r['scenario']} | {r['steps']} | {k} | "
                    f"{p50:.3f} / {p95:.3f} / {mean:.3f} | {diff} |"
                )
    print(f"load after {result['load_after']}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
