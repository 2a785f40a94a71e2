"""The benchmark CLI as a user meets it: plug-ins with workers, variants, validation, exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from evaluation.cli import main as cli_main
from evaluation.results_io import read_episodes
from tests.evaluation.plugin_helpers import LONG

ROOT = Path(__file__).resolve().parents[2]
PLUGIN_SRC = ROOT / "examples" / "plugin" / "src"
EMPTY = {
    "name": "open_room",
    "bounds": {"min": [-1, -3, 0], "max": [8, 3, 3]},
    "start": {"position": [0, 0, 1.5]},
    "goal": {"position": [5, 0, 1.5]},
    "time_limit": 8.0,
    "obstacles": [{"type": "sphere", "center": [2.5, 2.0, 1.5], "radius": 0.4}],
}


def _scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "scenes" / "open_room.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps(EMPTY))
    return path


def _bench_argv(planners: str, scenarios: str, seeds: str, out: Path, *extra: str) -> list[str]:
    """`sh-gym bench` in this process (workers 0), no progress bar and no plots."""
    return [
        "bench", "--planners", planners, "--scenarios", scenarios, "--seeds", seeds,
        "--workers", "0", "--out", str(out), "--no-progress", "--no-plots", *extra,
    ]  # fmt: skip


def _installed_plugin(tmp_path: Path) -> Path:
    """What `pip install examples/plugin` leaves for entry-point discovery: a dist-info."""
    site = tmp_path / "site"
    dist = site / "shgym_example_plugin-0.1.0.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text(
        "Metadata-Version: 2.1\nName: shgym-example-plugin\nVersion: 0.1.0\n"
    )
    (dist / "entry_points.txt").write_text(
        "[sh_gym.planners]\n"
        "potential-field = shgym_example_plugin.potential_field:make_potential_field\n\n"
        "[sh_gym.scenarios]\nRoom = shgym_example_plugin.room:ROOM\n"
    )
    return site


def test_plugin_package_through_the_cli_with_two_workers(tmp_path):
    site = _installed_plugin(tmp_path)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(PLUGIN_SRC), str(ROOT)])}
    out = tmp_path / "out"
    cmd = [
        sys.executable,
        "-m",
        "evaluation",
        "bench",
        "--planners",
        "potential-field,PF2=shgym_example_plugin.potential_field:make_potential_field:speed=0.8",
        "--scenarios",
        "Room:n_pillars=2,shgym_example_plugin.room:ROOM:n_pillars=3",
        "--seeds",
        "0-1",
        "--workers",
        "2",
        "--time-limit",
        "4",
        "--out",
        str(out),
        "--no-progress",
        "--no-plots",
    ]
    proc = subprocess.run(cmd, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = read_episodes(out / "episodes.csv")
    assert sorted((r["label"], r["scenario"], r["seed"]) for r in rows) == sorted(
        (p, s, seed)
        for p in ("potential-field", "PF2")
        for s in ("Room:n_pillars=2", "Room:n_pillars=3")
        for seed in (0, 1)
    )
    assert all(r["error"] == "" and r["steps"] > 0 for r in rows)
    by = {r["label"]: r for r in rows}
    assert by["PF2"]["planner"] == "shgym_example_plugin.potential_field:make_potential_field"
    assert by["potential-field"]["config_hash"] != by["PF2"]["config_hash"]
    # the gym id from the entry point, in a fresh interpreter
    code = (
        "import gymnasium as gym, sh_gym; e = gym.make('ShGym/Room-v1', n_pillars=1); "
        "print(e.reset(seed=3)[0]['goal'].shape); e.close()"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0 and "(3,)" in proc.stdout, proc.stderr[-2000:]


def test_variants_of_one_planner_in_one_sweep_and_resume_checks_config(tmp_path, capsys):
    scen = _scenario_file(tmp_path)
    out = tmp_path / "out"
    argv = _bench_argv("fast=goal-seeker,slow=goal-seeker:cruise_speed=0.8", str(scen), "0", out)
    assert cli_main(argv) == 0
    rows = {r["label"]: r for r in read_episodes(out / "episodes.csv")}
    assert set(rows) == {"fast", "slow"} and rows["fast"]["scenario"] == "open_room"  # stem
    assert rows["fast"]["success"] and rows["slow"]["success"]
    assert rows["slow"]["time_to_goal_s"] > rows["fast"]["time_to_goal_s"] * 1.5
    assert rows["fast"]["config_hash"] != rows["slow"]["config_hash"]
    md = (out / "summary.md").read_text()
    assert "| open_room | fast |" in md and "| open_room | slow |" in md
    # the same label with another config may not resume into this directory
    argv = _bench_argv("fast=goal-seeker,slow=goal-seeker:cruise_speed=0.5", str(scen), "0", out)
    assert cli_main(argv) == 2
    assert "'slow'" in capsys.readouterr().err
    # two unlabelled copies of one planner are refused with a hint
    assert cli_main(_bench_argv("goal-seeker,goal-seeker", str(scen), "0", out)) == 2
    assert "label" in capsys.readouterr().err


def test_sweep_file(tmp_path):
    scen = _scenario_file(tmp_path)
    study = tmp_path / "study.toml"
    study.write_text(
        f'scenarios = ["{scen}"]\nseeds = "0"\nout = "{tmp_path / "o"}"\nworkers = 0\n'
        "no_plots = true\n"
        '[[planners]]\nlabel = "slow"\nname = "goal-seeker"\n'
        "[planners.overrides]\ncruise_speed = 0.8\n"
        '[[planners]]\nname = "goal-seeker"\n'
    )
    assert cli_main(["bench", "--sweep", str(study), "--no-progress"]) == 0
    rows = read_episodes(tmp_path / "o" / "episodes.csv")
    assert sorted(r["label"] for r in rows) == ["goal-seeker", "slow"]
    study.write_text('scenarios = ["NarrowGap"]\nsedes = "0-3"\n')
    assert cli_main(["bench", "--sweep", str(study)]) == 2


@pytest.mark.parametrize(
    "planners, scenarios, expect",
    [
        ("goal-seeker", "Forest:densty=0.2", ["Forest", "densty", "density"]),
        ("G=goal-seeker:cruse_speed=1", "NarrowGap", ["'G'", "cruse_speed"]),
        ("no_such_module:make", "NarrowGap", ["no_such_module"]),
        ("goal-seeker", "NarrowGap:gap_width=-1", ["gap_width"]),
    ],
)
def test_bad_parameters_are_caught_before_the_first_episode(
    tmp_path, capsys, planners, scenarios, expect
):
    out = tmp_path / "out"
    assert cli_main(_bench_argv(planners, scenarios, "0-3", out)) == 2
    err = capsys.readouterr().err
    for word in expect:
        assert word in err
    assert not (out / "episodes.csv").exists()


def test_errored_episodes_give_exit_1_and_each_distinct_error_once_whole(tmp_path, capsys):
    scen = _scenario_file(tmp_path)
    planners = "R=tests.evaluation.plugin_helpers:make_raiser,goal-seeker"
    argv = _bench_argv(planners, str(scen), "0-2", tmp_path / "out")
    assert cli_main(argv) == 1
    err = capsys.readouterr().err
    assert err.count(LONG) == 1 and "3 episode(s)" in err and "1 distinct error" in err
    rows = read_episodes(tmp_path / "out" / "episodes.csv")
    assert sum(bool(r["error"]) for r in rows) == 3 and all(
        LONG in r["error"] for r in rows if r["error"]
    )
    assert LONG in (tmp_path / "out" / "summary.md").read_text()
    # resuming a sweep that holds errors still says so
    assert cli_main(argv) == 1


def test_identical_episodes_count_as_one_trial(tmp_path, capsys):
    """A JSON scenario without randomness: three seeds, one trial, no interval."""
    scen = _scenario_file(tmp_path)
    assert cli_main(_bench_argv("goal-seeker", str(scen), "0-2", tmp_path / "out")) == 0
    md = (tmp_path / "out" / "summary.md").read_text()
    assert "| open_room | goal-seeker | 1 (3) | 100 [one trial] |" in md
    # a randomised scenario keeps one trial per seed, with its interval
    cli_main(_bench_argv("goal-seeker", "NarrowGap", "0-2", tmp_path / "gap", "--time-limit", "1"))
    md = (tmp_path / "gap" / "summary.md").read_text()
    assert "| NarrowGap | goal-seeker | 3 | 0 [0, 56.1] |" in md


def test_list_and_validate(tmp_path, capsys):
    assert cli_main(["list"]) == 0
    text = capsys.readouterr().out
    for word in (
        "goal-seeker",
        "sh-mpc",
        "alias of ellipsoid-tangent",
        "NarrowGap",
        "gap_width=0.9",
        "Forest",
        "density=0.3",
    ):
        assert word in text
    scen = _scenario_file(tmp_path)
    png = tmp_path / "prev.png"
    assert cli_main(["validate", str(scen), "--out", str(png)]) == 0
    text = capsys.readouterr().out
    assert "valid scenario 'open_room'" in text and "shortest path" in text
    assert png.is_file() and png.stat().st_size > 10_000
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**EMPTY, "obstacles": [{"type": "sphere", "center": [1, 1, 1]}]}))
    assert cli_main(["validate", str(bad), "--out", str(tmp_path / "b.png")]) == 2
    assert "obstacles[0]" in capsys.readouterr().err


def test_every_flag_has_help():
    from evaluation.cli import build_parser

    ap = build_parser()
    for name, sub in ap._subparsers._group_actions[0].choices.items():
        for action in sub._actions:
            if action.option_strings and action.dest != "help" or action.dest == "dir":
                assert action.help, f"sh-gym {name} {action.option_strings or action.dest}"


def test_dotted_overrides_reach_the_nested_planner_config(tmp_path, capsys):
    """`L2=sh-mpc:sh.order=2` builds SH-MPC with order 2 (planners.make's dotted keys) next
    to the default in one sweep; a misspelt dotted key is refused before any episode."""
    import planners
    from evaluation.sweep import resolved_config

    scen = _scenario_file(tmp_path)
    out = tmp_path / "out"
    argv = _bench_argv("L2=sh-mpc:sh.order=2,sh-mpc", str(scen), "0", out, "--time-limit", "1.5")
    assert cli_main(argv) == 0
    rows = {r["label"]: r for r in read_episodes(out / "episodes.csv")}
    assert set(rows) == {"L2", "sh-mpc"} and rows["L2"]["planner"] == "sh-mpc"
    assert rows["L2"]["config_hash"] != rows["sh-mpc"]["config_hash"]
    assert resolved_config("sh-mpc", '{"sh.order": 2}')["sh"]["order"] == 2
    assert planners.config_of("sh-mpc").sh.order != 2  # the variant differs from the default
    argv = _bench_argv(
        "L2=sh-mpc:sh.ordr=2", str(scen), "0", tmp_path / "bad", "--time-limit", "1.5"
    )
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert "'L2'" in err and "sh.ordr" in err and "sh.order" in err
    assert not (tmp_path / "bad" / "episodes.csv").exists()
