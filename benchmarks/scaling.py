"""The scaling benchmark (issue 23): how planning and simulation cost grow with the work.

    python benchmarks/scaling.py --out results/scaling                   # the full grid
    python benchmarks/scaling.py --out results/scaling --axes obstacles --seeds 0-1
    python benchmarks/scaling.py --out results/scaling --obstacle-planners sh-mpc,sfc-mpc
    python benchmarks/scaling.py --out results/scaling --report-only --dest docs/bench/scaling
    python benchmarks/scaling.py --out /tmp/tiny --tiny                   # a smoke test

Resumable: rerun the same command and finished episodes and env-step levels are skipped.
Every episode goes through the harness (`evaluation.sweep`, `evaluation.rollout`); the
grid and its defaults are `evaluation.scaling.grid.ScalingGrid`. Run it niced, one worker.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

from evaluation.scaling.grid import TINY_GRID, ScalingGrid, parse_axes, parse_env_backends
from evaluation.scaling.report import write_report
from evaluation.scaling.run import run_grid
from evaluation.sweep import parse_seeds


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(",") if v.strip())


def _ints(text: str) -> tuple[int, ...]:
    return tuple(int(v) for v in text.split(",") if v.strip())


def _names(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def _densities(text: str) -> tuple[tuple[str, tuple[float, ...]], ...]:
    """ "Forest=0.05,0.1;Clutter=0.02,0.04" """
    out = []
    for part in text.split(";"):
        name, sep, levels = part.partition("=")
        if not sep:
            raise ValueError(f"--densities part {part!r} must be Scenario=l1,l2,...")
        out.append((name.strip(), _floats(levels)))
    return tuple(out)


OVERRIDES = {
    "seeds": ("--seeds", lambda t: tuple(parse_seeds(t))),
    "obstacle_variants": ("--obstacle-planners", _names),
    "densities": ("--densities", _densities),
    "rays": ("--rays", _ints),
    "sh_orders": ("--sh-orders", _ints),
    "horizon_steps": ("--horizon-steps", _ints),
    "horizon_variants": ("--horizon-planners", _names),
    "closed_loop_scenarios": ("--closed-loop-scenarios", _names),
    "gap_widths": ("--gap-widths", _floats),
    "gap_seeds": ("--gap-seeds", lambda t: tuple(parse_seeds(t))),
    "time_limit_s": ("--time-limit", float),
    "env_backends": ("--env-backends", parse_env_backends),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", required=True, help="run directory (sweeps, env_step/, report)")
    ap.add_argument(
        "--axes", default="all", help="all, or some of obstacles,rays,sh_order,gap,horizon"
    )
    ap.add_argument("--tiny", action="store_true", help="the test grid (seconds-long episodes)")
    ap.add_argument("--no-env-step", action="store_true", help="skip the env-step timings")
    ap.add_argument("--report-only", action="store_true", help="only redraw tables and plots")
    ap.add_argument("--dest", default=None, help="write the report here (default: --out)")
    ap.add_argument(
        "--archive", default=None, help="an earlier run's levels.csv: its curves this run lacks"
    )
    ap.add_argument("--archive-label", default="archive", help="source label of those rows")
    ap.add_argument("--workers", type=int, default=0, help="0: in this process (default)")
    ap.add_argument(
        "--episode-timeout",
        type=float,
        default=600.0,
        help="wall-clock s per episode with --workers >= 1 (a timed-out episode is an error)",
    )
    for field, (flag, _conv) in OVERRIDES.items():
        ap.add_argument(flag, dest=field, default=None, help=f"ScalingGrid.{field}")
    args = ap.parse_args(argv)
    grid = TINY_GRID if args.tiny else ScalingGrid()
    changes = {}
    for field, (_flag, conv) in OVERRIDES.items():
        text = getattr(args, field)
        if text is not None:
            changes[field] = conv(text)
    grid = dataclasses.replace(grid, **changes)
    if not args.report_only:
        t0 = time.monotonic()
        res = run_grid(
            grid,
            args.out,
            parse_axes(args.axes),
            env_step=not args.no_env_step,
            workers=args.workers,
            episode_timeout_s=args.episode_timeout,
        )
        print(f"{res} in {time.monotonic() - t0:.0f} s", flush=True)
    path = write_report(args.out, args.dest, args.archive, args.archive_label)
    print(f"report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
