"""Sweeps on the real PyBullet env with the goal-seeker: local workers vs Ray, and the CLI."""

from __future__ import annotations

import json

import pytest

from evaluation.cli import main as cli_main
from evaluation.results_io import load_trajectory, read_episodes, trajectory_path
from evaluation.rollout import RolloutConfig, resolve_scenario
from evaluation.sweep import episode_list, run_sweep

TIMING = ("plan_ms_p50", "plan_ms_p95", "plan_ms_max", "plan_ms_mean")


def _strip(rows):
    return sorted(repr({k: v for k, v in r.items() if k not in TIMING}) for r in rows)


def _tiny():
    scen = [resolve_scenario("NarrowGap"), resolve_scenario("Clutter")]
    return episode_list(["goal-seeker"], scen, [0, 1], RolloutConfig(time_limit_s=3.0))


@pytest.mark.slow  # ~30 s on 2 busy cores (Ray start + workers importing PyBullet); CI runs
# the stand-in version in test_sweep.py::test_ray_backend_matches_local
def test_ray_and_local_give_identical_results(tmp_path):
    ray = pytest.importorskip("ray")
    eps = _tiny()
    run_sweep(eps, tmp_path / "local", workers=1, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_sweep(eps, tmp_path / "ray", workers=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    a = read_episodes(tmp_path / "local" / "episodes.csv")
    b = read_episodes(tmp_path / "ray" / "episodes.csv")
    assert len(a) == 4 and all(r["error"] == "" for r in a)
    assert _strip(a) == _strip(b)
    for e in eps:
        ta = load_trajectory(trajectory_path(tmp_path / "local", *e.key))
        tb = load_trajectory(trajectory_path(tmp_path / "ray", *e.key))
        assert (ta["pos"] == tb["pos"]).all()


def test_cli_bench_end_to_end_and_resume(tmp_path, capsys):
    scen = tmp_path / "two_boxes.json"
    scen.write_text(
        json.dumps(
            {
                "name": "two_boxes",
                "bounds": {"min": [-2, -4, 0], "max": [10, 4, 4]},
                "start": {"position": [0, 0, 1.5]},
                "goal": {"position": [8, 0, 1.5]},
                "time_limit": 10.0,
                "obstacles": [
                    {"type": "box", "center": [4, 1.5, 1.5], "half_extents": [0.5, 0.5, 1.5]}
                ],
            }
        )
    )
    out = tmp_path / "bench"
    argv = [
        "bench",
        "--planners",
        "goal-seeker",
        "--scenarios",
        f"NarrowGap,{scen}",
        "--seeds",
        "0-1",
        "--out",
        str(out),
        "--workers",
        "0",
        "--no-progress",
    ]
    assert cli_main(argv) == 0
    rows = {(r["scenario"], r["seed"]): r for r in read_episodes(out / "episodes.csv")}
    assert len(rows) == 4
    assert rows[("two_boxes", 0)]["success"]  # nothing in its way (labelled by the stem)
    assert rows[("NarrowGap", 0)]["collision"]  # it flies into the box it starts behind
    for name in (
        "summary.md",
        "summary.csv",
        "plots/rates.png",
        "plots/timing_goal-seeker.png",
        "plots/portrait_NarrowGap.png",
    ):
        assert (out / name).is_file(), name
    assert "| NarrowGap | goal-seeker | 2 | 0 [0, 65.8] | 100 |" in (out / "summary.md").read_text()
    capsys.readouterr()
    assert cli_main(argv) == 0
    assert "ran 0 (skipped 4" in capsys.readouterr().err
