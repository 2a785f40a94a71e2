"""The `sh-gym` command line (also `python -m evaluation`).

    sh-gym bench --planners sh-mpc,goal-seeker --scenarios NarrowGap,Forest,my.json \\
                 --seeds 0-49 --out DIR [--workers K] [--backend local|ray]
    sh-gym gap-sweep --planners sh-mpc,ellipsoid-mpc --box-widths 0.6,1.2 \\
                 --gap-widths 0.3:1.6:0.1 --seeds 0-4 --out DIR
    sh-gym run --planner sh-mpc --scenario NarrowGap --seed 0 --out DIR [--video]
    sh-gym report DIR          (redraw summary and plots from DIR/episodes.csv)
    sh-gym demo --out results  (what `make demo` runs)
    sh-gym train ...           (planners.rl.cli:train_main)

Scenario names are built-in ids (`NarrowGap` -> ShGym/NarrowGap-v0, with optional
`:key=value` kwargs, e.g. `NarrowGap:gap_width=0.8`) or paths to JSON scenario
files. Everything is validated before the first episode starts.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from evaluation.metrics import StuckRule
from evaluation.rollout import RolloutConfig, ScenarioRef, resolve_scenario
from evaluation.sweep import episode_list, parse_seeds, run_sweep

DEMO_SCENARIOS = "NarrowGap,Forest,Clutter"


class CliError(Exception):
    """A bad command line: printed as `sh-gym: error: ...`, exit status 2."""


def _planners(text: str) -> list[str]:
    import planners

    names = (
        planners.distinct()  # aliases once
        if text.strip() == "all"
        else [p.strip() for p in text.split(",") if p.strip()]
    )
    unknown = [p for p in names if p not in planners.registered()]
    if unknown or not names:
        raise CliError(
            f"unknown planner(s) {', '.join(unknown) or '(none given)'}; "
            f"registered: {', '.join(planners.registered())}"
        )
    return names


def _scenarios(text: str) -> list[ScenarioRef]:
    import gymnasium as gym

    import sh_gym  # noqa: F401  (registers the ids)
    from sh_gym.scenarios.types import ScenarioError

    refs = []
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        try:
            ref = resolve_scenario(item)
            gym.spec(ref.env_id)
        except ScenarioError as exc:
            raise CliError(f"scenario {item!r}: {exc}") from None
        except gym.error.Error as exc:
            ids = sorted(
                i.split("/")[1].rsplit("-v", 1)[0] for i in gym.registry if i.startswith("ShGym/")
            )
            raise CliError(f"scenario {item!r}: {exc}; built-in: {', '.join(ids)}") from None
        except ValueError as exc:
            raise CliError(f"scenario {item!r}: {exc}") from None
        refs.append(ref)
    if not refs:
        raise CliError("no scenarios given")
    return refs


def _rollout_configs(args, planner_names: list[str]) -> dict[str, RolloutConfig]:
    try:
        raw = json.loads(args.planner_config) if args.planner_config else {}
    except json.JSONDecodeError as exc:
        raise CliError(f"--planner-config is not JSON: {exc}") from None
    if not isinstance(raw, dict):
        raise CliError("--planner-config must be a JSON object")
    per_planner = bool(raw) and all(
        k in planner_names and isinstance(v, dict) for k, v in raw.items()
    )
    stuck = StuckRule(window_s=args.stuck_window, min_progress_m=args.stuck_progress)
    return {
        p: RolloutConfig(
            planner_config=dict(raw.get(p, {})) if per_planner else dict(raw),
            time_limit_s=args.time_limit,
            stuck=stuck,
        )
        for p in planner_names
    }


def _seeds(text: str) -> list[int]:
    try:
        return parse_seeds(text)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _add_rollout_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument(
        "--time-limit",
        type=float,
        default=None,
        help="simulated seconds per episode (default: the scenario's own limit)",
    )
    p.add_argument(
        "--stuck-window",
        type=float,
        default=10.0,
        help="s without --stuck-progress metres of progress = stuck (ends episode)",
    )
    p.add_argument("--stuck-progress", type=float, default=0.1, help="m (see --stuck-window)")
    p.add_argument(
        "--planner-config",
        default=None,
        help='JSON kwargs for planners.make, for all planners ({"horizon": 8}) or '
        'per planner ({"sh-mpc": {"horizon": 8}})',
    )
    p.add_argument("--no-plots", action="store_true", help="tables only")


def _add_sweep_args(p: argparse.ArgumentParser, planners_default: str | None = None) -> None:
    p.add_argument(
        "--planners",
        required=planners_default is None,
        default=planners_default,
        help="comma-separated planner names, or 'all' (the registered ones, aliases once)",
    )
    p.add_argument("--seeds", default="0-4", help="e.g. 0-49 or 0,3,7 (default 0-4)")
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="parallel episodes (local processes or Ray tasks); 0 = in this process",
    )
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster address (default: $RAY_ADDRESS, else a local Ray)",
    )
    p.add_argument(
        "--episode-timeout",
        type=float,
        default=900.0,
        help="wall-clock seconds per episode before it is killed and recorded as "
        "failed (default 900)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_rollout_args(p)


def _sweep(args, planner_names, scenarios, seeds, title: str):
    configs = _rollout_configs(args, planner_names)
    eps = episode_list(planner_names, scenarios, seeds, configs)
    print(
        f"{len(eps)} episodes: {len(planner_names)} planners x {len(scenarios)} scenarios x "
        f"{len(seeds)} seeds -> {args.out}",
        file=sys.stderr,
    )
    from evaluation.results_io import ResultsFileError

    try:
        rep = run_sweep(
            eps,
            args.out,
            workers=args.workers,
            backend=args.backend,
            ray_address=args.ray_address,
            episode_timeout_s=args.episode_timeout,
            progress=not args.no_progress,
        )
    except (ValueError, ResultsFileError, ImportError) as exc:
        raise CliError(str(exc)) from None
    print(
        f"ran {rep.ran} (skipped {rep.skipped} already done), {rep.successes} successes, "
        f"{rep.errors} errors, {rep.wall_s:.0f} s",
        file=sys.stderr,
    )
    from evaluation.report import write_report

    write_report(args.out, plots=not args.no_plots, title=title)
    return rep


def cmd_bench(args) -> int:
    planner_names = _planners(args.planners)
    scenarios = _scenarios(args.scenarios)
    seeds = _seeds(args.seeds)
    _sweep(args, planner_names, scenarios, seeds, "Benchmark summary")
    print((args.out / "summary.md").read_text().split("\n## Figures")[0])
    return 0


def cmd_gap(args) -> int:
    from evaluation.gap_experiment import gap_label, parse_widths, write_gap_report

    planner_names = _planners(args.planners)
    try:
        gaps, boxes = parse_widths(args.gap_widths), parse_widths(args.box_widths)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    scenarios = _scenarios(",".join(gap_label(g, w) for w in boxes for g in gaps))
    _sweep(args, planner_names, scenarios, _seeds(args.seeds), "Gap sweep summary")
    write_gap_report(args.out, reliable=args.reliable)
    print((args.out / "gap_summary.md").read_text())
    return 0


def cmd_run(args) -> int:
    from dataclasses import replace

    from evaluation.report import write_report
    from evaluation.results_io import CsvAppender, safe_name, save_trajectory, trajectory_path
    from evaluation.sweep import EpisodeSpec, run_spec, safe_call

    planner = _planners(args.planner)[0]
    scenario = _scenarios(args.scenario)[0]
    cfg = replace(_rollout_configs(args, [planner])[planner], render=args.video, reuse=False)
    spec = EpisodeSpec(planner, scenario, int(args.seed), cfg)
    result = safe_call(run_spec, spec)
    if result.trajectory:
        save_trajectory(
            trajectory_path(args.out, planner, scenario.label, spec.seed), result.trajectory
        )
    with CsvAppender(args.out / "episodes.csv") as csv_out:
        csv_out.append(result)
    write_report(args.out, plots=not args.no_plots, title="Single episode")
    if args.video and result.frames:
        import imageio.v2 as imageio

        path = args.out / f"{safe_name(planner)}_{safe_name(scenario.label)}_{spec.seed}.gif"
        dt = float(result.trajectory.get("decision_dt", 0.1))
        imageio.mimsave(path, result.frames, duration=1000 * dt, loop=0)
        print(f"video: {path}", file=sys.stderr)
    for k, v in result.row().items():
        print(f"{k:>16}: {v}")
    return 0 if not result.error else 1


def cmd_report(args) -> int:
    from evaluation.report import write_report

    if not (args.dir / "episodes.csv").is_file():
        raise CliError(f"{args.dir / 'episodes.csv'} does not exist")
    write_report(args.dir, plots=not args.no_plots)
    if args.gap:
        from evaluation.gap_experiment import write_gap_report

        write_gap_report(args.dir)
    print((args.dir / "summary.md").read_text().split("\n## Figures")[0])
    return 0


def cmd_demo(args) -> int:
    args.planners = args.planners or "all"
    args.scenarios = DEMO_SCENARIOS
    return cmd_bench(args)


def cmd_train(argv: list[str]) -> int:
    try:
        from planners.rl.cli import train_main
    except ImportError as exc:
        raise CliError(
            f"`sh-gym train` needs planners.rl.cli:train_main and the rl extra "
            f"(pip install 'sh-gym[rl]'): {exc}"
        ) from None
    return int(train_main(argv) or 0)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="sh-gym", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("bench", help="every planner on every scenario and seed")
    _add_sweep_args(b)
    b.add_argument(
        "--scenarios",
        required=True,
        help="comma-separated built-in names (NarrowGap, Forest, ...) or .json paths",
    )
    b.set_defaults(func=cmd_bench)
    g = sub.add_parser("gap-sweep", aliases=["gap"], help="success vs gap width on NarrowGap")
    _add_sweep_args(g)
    g.add_argument("--gap-widths", default="0.3:1.6:0.1", help="m; list or start:stop:step")
    g.add_argument("--box-widths", default="0.6,1.2", help="m; list or start:stop:step")
    g.add_argument(
        "--reliable",
        type=float,
        default=0.8,
        help="success rate that counts as passing a gap reliably (default 0.8)",
    )
    g.set_defaults(func=cmd_gap)
    r = sub.add_parser("run", help="one episode with its plots (and a GIF with --video)")
    _add_rollout_args(r)
    r.add_argument("--planner", required=True)
    r.add_argument("--scenario", required=True)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--video", action="store_true", help="render rgb_array frames to a GIF")
    r.set_defaults(func=cmd_run)
    rep = sub.add_parser("report", help="redraw summary.md/csv and plots from DIR")
    rep.add_argument("dir", type=Path)
    rep.add_argument("--gap", action="store_true", help="also the gap-experiment report")
    rep.add_argument("--no-plots", action="store_true")
    rep.set_defaults(func=cmd_report)
    d = sub.add_parser("demo", help=f"small bench: all planners on {DEMO_SCENARIOS}")
    _add_sweep_args(d, planners_default="all")
    d.set_defaults(func=cmd_demo, workers=2)
    sub.add_parser("train", help="train an RL policy (planners.rl.cli)", add_help=False)
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "train":
            return cmd_train(argv[1:])
        args = build_parser().parse_args(argv)
        return args.func(args)
    except CliError as exc:
        print(f"sh-gym: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sh-gym: interrupted; rerun the same command to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
