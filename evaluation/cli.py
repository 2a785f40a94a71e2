"""The `sh-gym` command line (also `python -m evaluation`).

    sh-gym bench --planners sh-mpc,goal-seeker --scenarios NarrowGap,Forest,my.json \\
                 --seeds 0-49 --out DIR [--workers K] [--backend local|ray]
    sh-gym bench --planners 'L6=sh-mpc:sh.order=6,my_pkg.pf:make_pf' --scenarios ...
    sh-gym bench --sweep study.toml          (planners, scenarios, seeds, ... from a file)
    sh-gym list                (planners; scenarios with their parameters and defaults)
    sh-gym validate FILE       (check a scenario file; write a top and side preview PNG)
    sh-gym gap-sweep --planners sh-mpc,ellipsoid-mpc --box-widths 0.6,1.2 \\
                 --gap-widths 0.3:1.6:0.1 --seeds 0-4 --out DIR
    sh-gym run --planner sh-mpc --scenario NarrowGap --seed 0 --out DIR [--video]
    sh-gym report DIR          (redraw summary and plots from DIR/episodes.csv)
    sh-gym demo --out results  (what `make demo` runs)
    sh-gym train ...           (planners.rl.cli:train_main)

Scenario names are built-in ids (`NarrowGap` -> ShGym/NarrowGap-v1, with optional
`:key=value` kwargs, e.g. `NarrowGap:gap_width=0.8`), plug-in generators (an entry
point of the group `sh_gym.scenarios`, or an import path `package.module:generator`)
or paths to JSON scenario files (labelled by their stem). Planners are registered
names, entry points of the group `sh_gym.planners`, or import paths
`package.module:factory`, each optionally `LABEL=NAME:key=value:...`
(`evaluation.variants`). Every scenario's parameters and every planner's overrides
are validated before the first episode starts; `bench` exits with status 1 if any
episode of the sweep has an error, and prints each distinct error once, whole.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from evaluation.items import ItemError, parse_planner_items, parse_scenario_items
from evaluation.metrics import StuckRule
from evaluation.rollout import RolloutConfig, ScenarioRef
from evaluation.sweep import episode_list, parse_seeds, run_sweep
from evaluation.variants import PlannerVariant

DEMO_SCENARIOS = "NarrowGap,Forest,Clutter"


class CliError(Exception):
    """A bad command line: printed as `sh-gym: error: ...`, exit status 2."""


def _planners(text: str | list) -> list[PlannerVariant]:
    try:
        return parse_planner_items(text)
    except ItemError as exc:
        raise CliError(str(exc)) from None


def _scenarios(text: str | list) -> list[ScenarioRef]:
    try:
        return parse_scenario_items(text)
    except ItemError as exc:
        raise CliError(str(exc)) from None


def _rollout_configs(args, variants: list[PlannerVariant]) -> dict[str, RolloutConfig]:
    """label -> RolloutConfig; --planner-config applies to all, or per label or name."""
    try:
        raw = json.loads(args.planner_config) if args.planner_config else {}
    except json.JSONDecodeError as exc:
        raise CliError(f"--planner-config is not JSON: {exc}") from None
    if not isinstance(raw, dict):
        raise CliError("--planner-config must be a JSON object")
    keys = {v.label for v in variants} | {v.name for v in variants}
    per_planner = bool(raw) and all(k in keys and isinstance(v, dict) for k, v in raw.items())
    try:
        stuck = StuckRule(window_s=args.stuck_window, min_progress_m=args.stuck_progress)
    except ValueError as exc:
        raise CliError(str(exc)) from None

    def base(v: PlannerVariant) -> dict:
        if not per_planner:
            return dict(raw)
        return {**raw.get(v.name, {}), **raw.get(v.label, {})}

    try:
        return {
            v.label: RolloutConfig(
                planner_config=base(v), time_limit_s=args.time_limit, stuck=stuck
            )
            for v in variants
        }
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _seeds(text: str) -> list[int]:
    try:
        return parse_seeds(text)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def _add_rollout_args(p: argparse.ArgumentParser, out_required: bool = True) -> None:
    p.add_argument("--out", required=out_required, type=Path, default=None, help="output directory")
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


def _add_sweep_args(
    p: argparse.ArgumentParser, planners_default: str | None = None, required: bool = True
) -> None:
    p.add_argument(
        "--planners",
        required=required and planners_default is None,
        default=planners_default,
        help="comma-separated planner items [LABEL=]NAME[:key=value...]: registered names, "
        "entry points (group sh_gym.planners) or import paths package.module:factory, e.g. "
        "'L6=sh-mpc:sh.order=6,sh-mpc'; or 'all' (the registered ones, aliases once)",
    )
    p.add_argument("--seeds", default="0-4", help="e.g. 0-49 or 0,3,7 (default 0-4)")
    p.add_argument(
        "--workers",
        type=int,
        default=1,
        help="parallel episodes (local processes or Ray tasks); 0 = in this process",
    )
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local worker processes (default) or Ray tasks (pip install 'sh-gym[ray]')",
    )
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
    p.add_argument(
        "--no-validate",
        action="store_true",
        help="skip building every scenario and planner variant once before the sweep",
    )
    _add_rollout_args(p, out_required=required)


def _validate(scenarios: list[ScenarioRef], eps) -> None:
    from evaluation.validate import SweepConfigError, validate_planners, validate_scenarios

    try:
        validate_scenarios(scenarios)
        seen = {}
        for e in eps:
            seen.setdefault(e.row_label, (e.row_label, e.planner, e.config))
        validate_planners(list(seen.values()), scenarios[0])
    except SweepConfigError as exc:
        raise CliError(f"invalid sweep (nothing was run):\n{exc}") from None


def _sweep(args, variants, scenarios, seeds, title: str):
    """Validate, run, report; returns the rows of this sweep's episodes."""
    configs = _rollout_configs(args, variants)
    eps = episode_list(variants, scenarios, seeds, configs)
    if not getattr(args, "no_validate", False):
        _validate(scenarios, eps)
    print(
        f"{len(eps)} episodes: {len(variants)} planners x {len(scenarios)} scenarios x "
        f"{len(seeds)} seeds -> {args.out}",
        file=sys.stderr,
    )
    from evaluation.results_io import ResultsFileError, read_episodes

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
    keys = {e.key for e in eps}
    return [
        r
        for r in read_episodes(args.out / "episodes.csv")
        if (r["label"], r["scenario"], r["seed"]) in keys
    ]


def _exit_status(rows) -> int:
    """1 if any episode of the sweep has an error (each distinct one printed once, whole)."""
    from evaluation.report import format_errors

    if any(r["error"] for r in rows):
        print(format_errors(rows), file=sys.stderr)
        return 1
    return 0


def cmd_bench(args) -> int:
    if args.sweep is not None:
        _apply_sweep_file(args)
    for flag in ("planners", "scenarios", "out"):
        if getattr(args, flag) is None:
            raise CliError(f"--{flag} is required (on the command line or in the --sweep file)")
    variants = args.variants if args.variants is not None else _planners(args.planners)
    scenarios = _scenarios(args.scenarios)
    seeds = _seeds(args.seeds)
    rows = _sweep(args, variants, scenarios, seeds, "Benchmark summary")
    print((args.out / "summary.md").read_text().split("\n## Figures")[0])
    return _exit_status(rows)


def _apply_sweep_file(args) -> None:
    """Fill the bench options from a TOML sweep file; the command line wins where given."""
    from evaluation.sweep_file import SweepFileError, load_sweep_file

    try:
        options, variants = load_sweep_file(args.sweep)
    except SweepFileError as exc:
        raise CliError(str(exc)) from None
    given = set(args.explicit)
    for key, value in options.items():
        if key not in given:
            setattr(args, key, value)
    if variants is not None and "planners" not in given:
        _planners(",".join(dict.fromkeys(v.name for v in variants)))  # the names exist
        args.variants = variants


def cmd_gap(args) -> int:
    from evaluation.gap_experiment import gap_label, parse_widths, write_gap_report

    variants = _planners(args.planners)
    try:
        gaps, boxes = parse_widths(args.gap_widths), parse_widths(args.box_widths)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    scenarios = _scenarios(",".join(gap_label(g, w) for w in boxes for g in gaps))
    rows = _sweep(args, variants, scenarios, _seeds(args.seeds), "Gap sweep summary")
    write_gap_report(args.out, reliable=args.reliable)
    print((args.out / "gap_summary.md").read_text())
    return _exit_status(rows)


def cmd_run(args) -> int:
    from dataclasses import replace

    from evaluation.field_metrics import ReferenceCache, add_field_metrics
    from evaluation.report import write_report
    from evaluation.results_io import CsvAppender, safe_name, save_trajectory, trajectory_path
    from evaluation.sweep import EpisodeSpec, run_spec, safe_call

    variant = _planners(args.planner)[0]
    scenario = _scenarios(args.scenario)[0]
    cfg = replace(_rollout_configs(args, [variant])[variant.label], render=args.video, reuse=False)
    cfg = replace(cfg, planner_config={**cfg.planner_config, **variant.overrides})
    label = "" if variant.label == variant.name else variant.label
    spec = EpisodeSpec(variant.name, scenario, int(args.seed), cfg, label)
    result = safe_call(run_spec, spec)
    add_field_metrics(result, ReferenceCache(args.out / "reference_paths.json"))
    if result.trajectory:
        save_trajectory(
            trajectory_path(args.out, result.label, scenario.label, spec.seed), result.trajectory
        )
    with CsvAppender(args.out / "episodes.csv") as csv_out:
        csv_out.append(result)
    write_report(args.out, plots=not args.no_plots, title="Single episode")
    if args.video and result.frames:
        import imageio.v2 as imageio

        path = args.out / f"{safe_name(result.label)}_{safe_name(scenario.label)}_{spec.seed}.gif"
        dt = float(result.trajectory.get("decision_dt", 0.1))
        imageio.mimsave(path, result.frames, duration=1000 * dt, loop=0)
        print(f"video: {path}", file=sys.stderr)
    for k, v in result.row().items():
        print(f"{k:>22}: {v}")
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


def cmd_list(args) -> int:
    from evaluation.catalog import describe_planners, describe_scenarios
    from evaluation.plugins import load_planner_plugins

    load_planner_plugins()
    if args.what in ("all", "planners"):
        print(describe_planners())
    if args.what in ("all", "scenarios"):
        print(describe_scenarios())
    if args.what not in ("all", "planners", "scenarios"):
        import planners
        from evaluation.catalog import describe_planner
        from evaluation.plugins import PluginError, ensure_planner

        try:
            ensure_planner(args.what)
        except PluginError as exc:
            raise CliError(f"{exc}; or list all, planners or scenarios") from None
        print(describe_planner(args.what) if args.what in planners.registered() else "")
    return 0


def cmd_validate(args) -> int:
    from evaluation.catalog import validate_scenario_file

    try:
        text = validate_scenario_file(
            args.file, out=args.out, seed=args.seed, resolution_m=args.resolution
        )
    except ValueError as exc:
        raise CliError(str(exc)) from None
    print(text)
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
    _add_sweep_args(b, planners_default=None, required=False)
    b.add_argument(
        "--scenarios",
        default=None,
        help="comma-separated built-in names with optional :key=value parameters "
        "(NarrowGap:gap_width=0.8), plug-in generators (entry point name or "
        "package.module:generator) or .json paths (labelled by their stem)",
    )
    b.add_argument(
        "--sweep",
        type=Path,
        default=None,
        help="TOML sweep file: planners, scenarios, seeds, out and other bench options "
        "(options given on the command line win); see README 'Sweep files'",
    )
    b.set_defaults(func=cmd_bench, variants=None)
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
    r.add_argument(
        "--planner",
        required=True,
        help="one planner item, e.g. sh-mpc or L6=sh-mpc:sh.order=6 or package.module:factory",
    )
    r.add_argument("--scenario", required=True, help="one scenario item (as in bench)")
    r.add_argument("--seed", type=int, default=0, help="episode seed (default 0)")
    r.add_argument("--video", action="store_true", help="render rgb_array frames to a GIF")
    r.set_defaults(func=cmd_run)
    rep = sub.add_parser("report", help="redraw summary.md/csv and plots from DIR")
    rep.add_argument("dir", type=Path, help="a sweep directory (with episodes.csv)")
    rep.add_argument("--gap", action="store_true", help="also the gap-experiment report")
    rep.add_argument("--no-plots", action="store_true", help="tables only")
    rep.set_defaults(func=cmd_report)
    ls = sub.add_parser("list", help="registered planners and scenarios (with parameters)")
    ls.add_argument(
        "what",
        nargs="?",
        default="all",
        help="all (default), planners, scenarios, or a planner name for its config knobs",
    )
    ls.set_defaults(func=cmd_list)
    v = sub.add_parser("validate", help="check a scenario file and write a preview PNG")
    v.add_argument("file", help="a scenario .json file (or a built-in name with parameters)")
    v.add_argument(
        "--out", type=Path, default=None, help="preview PNG path (default: ./<stem>_preview.png)"
    )
    v.add_argument("--seed", type=int, default=0, help="seed for a built-in generator (default 0)")
    v.add_argument(
        "--resolution",
        type=float,
        default=None,
        help="reference-path voxel size in m (default 0.15)",
    )
    v.set_defaults(func=cmd_validate)
    d = sub.add_parser("demo", help=f"small bench: all planners on {DEMO_SCENARIOS}")
    _add_sweep_args(d, planners_default="all")
    d.set_defaults(func=cmd_demo, workers=2, sweep=None, variants=None)
    sub.add_parser("train", help="train an RL policy (planners.rl.cli)", add_help=False)
    return ap


def _explicit_dests(parser: argparse.ArgumentParser, argv: list[str]) -> set[str]:
    """Dest names of the options given on the command line (for sweep-file precedence)."""
    out = set()
    for action in parser._subparsers._group_actions[0].choices["bench"]._actions:
        if any(a == o or a.startswith(o + "=") for a in argv for o in action.option_strings):
            out.add(action.dest)
    return out


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv and argv[0] == "train":
            return cmd_train(argv[1:])
        parser = build_parser()
        args = parser.parse_args(argv)
        args.explicit = _explicit_dests(parser, argv) if args.command == "bench" else set()
        return args.func(args)
    except CliError as exc:
        print(f"sh-gym: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sh-gym: interrupted; rerun the same command to resume", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
