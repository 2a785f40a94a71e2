"""Where one SH-MPC step's time goes: per-call thread CPU time over recorded observations.

    .venv/bin/python benchmarks/step_profile.py --scenarios NarrowGap Clutter --seeds 2 \
        --out docs/bench/fast_paths/profile.md

Records the observations of `--seeds` closed-loop episodes per scenario (the defaults with
the compiled MPC built first, `solver.compiled="blocking"`, lidar noise 0.02 m), then
replays them through a fresh planner of the same configuration (the same inputs give the
same steps) twice: once with thin timers around the functions a step calls (inclusive
thread CPU time, `time.thread_time`, per call; nested rows are indented and included in
their parent) and once under `cProfile` (its own overhead inflates small calls; the
ranking by own time is what it is for). Pinned to one core (`--core`, default the last),
one BLAS thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import functools  # noqa: E402
import io  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

CONFIG = {"solver.compiled": "blocking"}


def targets():
    """(label, depth, owner, attribute) of every timed function, in step order."""
    from planners.mpc import planner, problem, solvers
    from planners.perception import stage, tracks
    from planners.sh import estimator, fit, hot_qp
    from planners.sh_mpc import SHMPCPlanner
    from sh_gym.contract import ActionScaling

    return [
        ("predict (whole step)", 0, planner.RecedingHorizonPlanner, "predict"),
        ("safety monitor (`_monitor`)", 1, planner.RecedingHorizonPlanner, "_monitor"),
        ("warm-start guess (`_guess`)", 1, planner.RecedingHorizonPlanner, "_guess"),
        ("previous plan's samples (`sample_positions`)", 1, problem.MPCProblem, "sample_positions"),
        ("perception (`Perception.perceive`)", 1, stage.Perception, "perceive"),
        ("cloud to world frame (`perceive_scan`)", 2, stage, "perceive_scan"),
        ("lidar tracks (`TrackerPart.__call__`)", 2, tracks.TrackerPart, "__call__"),
        ("SH fit (`SHFreeSpace._fit`)", 2, estimator.SHFreeSpace, "_fit"),
        (
            "preprocess: validity, erosion, margins (`_preprocess`)",
            3,
            estimator.SHFreeSpace,
            "_preprocess",
        ),
        ("erosion (`_erode`, rays + sphere points)", 4, estimator.SHFreeSpace, "_erode"),
        ("QP (`SphereLSQ.solve`)", 3, fit.SphereLSQ, "solve"),
        ("DAQP hot solve (`HotDAQP.solve`)", 4, hot_qp.HotDAQP, "solve"),
        ("rotation to world axes (`sh_rotation`)", 3, estimator, "sh_rotation"),
        ("objective (`SphereLSQ.objective`)", 3, fit.SphereLSQ, "objective"),
        ("factories' parameters (`numeric_parameters`)", 1, None, "numeric_parameters"),
        ("factories' `describe`", 1, None, "describe"),
        ("escape check (`_escape`)", 1, SHMPCPlanner, "_escape"),
        ("local goal (`_local_goal`)", 1, SHMPCPlanner, "_local_goal"),
        ("parameter vector (`MPCProblem.parameters`)", 1, problem.MPCProblem, "parameters"),
        ("initial guess (`initial_guess`)", 1, problem.MPCProblem, "initial_guess"),
        ("solve (`MPCSolver.solve`)", 1, solvers.MPCSolver, "solve"),
        ("solver call, stats, outputs (`_run`)", 2, solvers.MPCSolver, "_run"),
        ("violation check (`_violation`)", 3, solvers.MPCSolver, "_violation"),
        ("fused plan check (`_fused_check`)", 3, solvers.MPCSolver, "_fused_check"),
        ("command to action (`ActionScaling.to_action`)", 1, ActionScaling, "to_action"),
    ]


class Timers:
    """Wraps functions with inclusive thread-CPU timers; `restore()` unwraps them."""

    def __init__(self, factories) -> None:
        self.totals: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._saved = []
        for label, _, owner, attr in targets():
            owners = [owner] if owner is not None else [type(f) for f in factories]
            for own in owners:
                self._wrap(label, own, attr)

    def _wrap(self, label, owner, attr) -> None:
        if attr not in vars(owner):  # only where it is defined (not an inherited copy)
            return
        fn = vars(owner)[attr]
        if isinstance(fn, staticmethod):
            return
        self._saved.append((owner, attr, fn))
        totals, calls = self.totals, self.calls

        @functools.wraps(fn)
        def timed(*a, **k):
            c0 = time.thread_time()
            try:
                return fn(*a, **k)
            finally:
                totals[label] = totals.get(label, 0.0) + time.thread_time() - c0
                calls[label] = calls.get(label, 0) + 1

        setattr(owner, attr, timed)

    def restore(self) -> None:
        for owner, attr, fn in reversed(self._saved):
            setattr(owner, attr, fn)


def record(env, planner, seeds: int) -> list[list[dict]]:
    episodes = []
    for seed in range(seeds):
        obs, _ = env.reset(seed=seed)
        planner.reset()
        done, ep = False, []
        while not done:
            ep.append({k: np.array(v, copy=True) for k, v in obs.items()})
            action, _ = planner.predict(obs, deterministic=True)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
        episodes.append(ep)
    return episodes


def replay(planner, episodes) -> list[float]:
    cpu = []
    for ep in episodes:
        planner.reset()
        for obs in ep:
            planner.predict(obs, deterministic=True)
        cpu += [r.cpu_ms["total"] for r in planner.records]
    return cpu


def profile(scen: str, seeds: int, name: str = "sh-mpc") -> str:
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from sh_gym.sim.lidar import LidarConfig

    env = gym.make(f"ShGym/{scen}-v1", lidar=LidarConfig(noise_std=0.02))
    env.reset(seed=0)
    planner = planners.make(name, env, **CONFIG)
    episodes = record(env, planner, seeds)
    env.close()
    n = sum(len(e) for e in episodes)
    replay(planner, episodes)  # warm: numba, caches
    plain = replay(planner, episodes)
    timers = Timers(planner.factories)
    try:
        replay(planner, episodes)
    finally:
        timers.restore()
    prof = cProfile.Profile(time.thread_time)
    prof.enable()
    replay(planner, episodes)
    prof.disable()
    out = [f"### {name}, {scen} ({seeds} episodes, {n} steps)", ""]
    out.append(
        f"Untimed replay: step CPU ms p50 / p95 / mean {np.median(plain):.3f} / "
        f"{np.percentile(plain, 95):.3f} / {np.mean(plain):.3f}."
    )
    out += ["", "| function (inclusive) | calls / step | CPU ms / step |", "|---|---|---|"]
    for label, depth, _, _ in targets():
        if label not in timers.totals:
            continue
        pad = "&nbsp;&nbsp;" * 2 * depth
        out.append(
            f"| {pad}{label} | {timers.calls[label] / n:.2f} | "
            f"{1e3 * timers.totals[label] / n:.3f} |"
        )
    buf = io.StringIO()
    st = pstats.Stats(prof, stream=buf)
    st.sort_stats("tottime").print_stats(25)
    text = buf.getvalue()
    root = str(Path(__file__).resolve().parents[1]) + "/"
    text = text.replace(root, "")
    text = "\n".join(line.rstrip() for line in text.splitlines() if line.strip())
    out += ["", "cProfile, top 25 by own time (whole replay, seconds):", "", "```", text, "```", ""]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=["NarrowGap", "Clutter"])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--planner", nargs="+", default=["sh-mpc"], help="e.g. sh-mpc-tracking")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--core", type=int, default=None, help="pin to this core (default: last)")
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        core = max(os.sched_getaffinity(0)) if args.core is None else args.core
        os.sched_setaffinity(0, {core})
    from evaluation.machine import cpu_model

    head = f"CPU: {cpu_model()}; load average {os.getloadavg()}\n"
    runs = [profile(s, args.seeds, p) for p in args.planner for s in args.scenarios]
    text = head + "\n" + "\n".join(runs)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
