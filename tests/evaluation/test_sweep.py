"""Sweep mechanics with stand-in episode functions: resume, kills, failures, backends."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from evaluation.metrics import CSV_COLUMNS
from evaluation.results_io import read_episodes, trajectory_path
from evaluation.rollout import RolloutConfig, ScenarioRef
from evaluation.sweep import episode_list, parse_seeds, run_sweep
from tests.evaluation.fake_episodes import fake_episode

ROOT = Path(__file__).resolve().parents[2]
SCEN = [ScenarioRef("A", "ShGym/A-v0"), ScenarioRef("Bee", "ShGym/Bee-v0")]


def _keys(rows):
    return sorted((r["planner"], r["scenario"], r["seed"]) for r in rows)


def test_parse_seeds():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,3,7") == [0, 3, 7]
    assert parse_seeds("2-3,7,2") == [2, 3, 7]
    for bad in ("", "a", "5-2", "1-"):
        with pytest.raises(ValueError):
            parse_seeds(bad)


def test_inline_sweep_writes_rows_and_trajectories_then_resumes(tmp_path):
    eps = episode_list(["fake", "fake2"], SCEN, range(3))
    rep = run_sweep(eps, tmp_path, workers=0, episode_fn=fake_episode, progress=False)
    assert (rep.ran, rep.skipped) == (12, 0)
    rows = read_episodes(tmp_path / "episodes.csv")
    assert _keys(rows) == sorted(e.key for e in eps)
    assert trajectory_path(tmp_path, "fake", "Bee", 2).is_file()
    rep = run_sweep(eps, tmp_path, workers=0, episode_fn=fake_episode, progress=False)
    assert (rep.ran, rep.skipped) == (0, 12)
    more = episode_list(["fake"], SCEN, range(5))
    rep = run_sweep(more, tmp_path, workers=0, episode_fn=fake_episode, progress=False)
    assert (rep.ran, rep.skipped) == (4, 6)
    assert len(read_episodes(tmp_path / "episodes.csv")) == 16


def test_duplicate_episodes_rejected(tmp_path):
    eps = episode_list(["fake"], SCEN, [0]) * 2
    with pytest.raises(ValueError, match="twice"):
        run_sweep(eps, tmp_path, workers=0, episode_fn=fake_episode, progress=False)


def test_failures_become_rows_and_the_sweep_goes_on(tmp_path):
    """A planner that raises, one that hangs past the timeout, one whose worker dies."""
    eps = episode_list(["fake-raise", "fake-hang", "fake-die"], SCEN[:1], range(3))
    rep = run_sweep(
        eps, tmp_path, workers=2, episode_timeout_s=4.0, episode_fn=fake_episode, progress=False
    )
    rows = {(r["planner"], r["seed"]): r for r in read_episodes(tmp_path / "episodes.csv")}
    assert len(rows) == 9 and rep.errors == 3
    assert "ValueError: planner exploded on purpose" in rows[("fake-raise", 1)]["error"]
    assert "fake_episodes.py" in rows[("fake-raise", 1)]["error"]
    assert "timeout" in rows[("fake-hang", 1)]["error"]
    assert "worker died (exit code 3)" in rows[("fake-die", 1)]["error"]
    for p in ("fake-raise", "fake-hang", "fake-die"):
        for s in (0, 2):
            assert rows[(p, s)]["error"] == "" and rows[(p, s)]["steps"] > 0


def test_local_workers_match_inline(tmp_path):
    eps = episode_list(["fake"], SCEN, range(4))
    run_sweep(eps, tmp_path / "a", workers=0, episode_fn=fake_episode, progress=False)
    run_sweep(eps, tmp_path / "b", workers=2, episode_fn=fake_episode, progress=False)
    a = sorted(read_episodes(tmp_path / "a" / "episodes.csv"), key=lambda r: str(r))
    b = sorted(read_episodes(tmp_path / "b" / "episodes.csv"), key=lambda r: str(r))
    assert repr(a) == repr(b)  # repr: NaN == NaN


def test_resume_after_kill_9(tmp_path):
    """kill -9 a sweep mid-way, rerun the same command: all episodes, no duplicates, no junk."""
    cmd = [sys.executable, "-m", "tests.evaluation.fake_episodes", str(tmp_path), "20", "0.15", "2"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    csv_path = tmp_path / "episodes.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if csv_path.exists() and len(read_episodes(csv_path)) >= 6:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_before = len(read_episodes(csv_path))
    assert 6 <= n_before < 40, "the kill should land mid-sweep"
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert f"skipped={n_before}" in out.stdout
    lines = csv_path.read_text().splitlines()
    assert lines[0] == ",".join(CSV_COLUMNS)
    keys = [tuple(line.split(",")[:3]) for line in lines[1:]]
    assert len(keys) == len(set(keys)) == 40
    assert all(len(line.split(",")) == len(CSV_COLUMNS) for line in lines)


def test_ray_backend_matches_local(tmp_path):
    ray = pytest.importorskip("ray")
    eps = episode_list(["fake", "fake-raise"], SCEN, range(3), RolloutConfig())
    run_sweep(eps, tmp_path / "local", workers=0, episode_fn=fake_episode, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_sweep(
            eps, tmp_path / "ray", workers=2, backend="ray", episode_fn=fake_episode, progress=False
        )
    finally:
        ray.shutdown()
    a = sorted(read_episodes(tmp_path / "local" / "episodes.csv"), key=str)
    b = sorted(read_episodes(tmp_path / "ray" / "episodes.csv"), key=str)
    assert repr(a) == repr(b)


def test_resuming_with_another_config_is_refused(tmp_path):
    eps = episode_list(["fake"], SCEN, [0], RolloutConfig(time_limit_s=5.0))
    run_sweep(eps, tmp_path, workers=0, episode_fn=fake_episode, progress=False)
    other = episode_list(["fake"], SCEN, [1], RolloutConfig(time_limit_s=9.0))
    with pytest.raises(ValueError, match="another --out"):
        run_sweep(other, tmp_path, workers=0, episode_fn=fake_episode, progress=False)
    more = episode_list(["fake2"], SCEN, [1], RolloutConfig(time_limit_s=9.0))
    assert run_sweep(more, tmp_path, workers=0, episode_fn=fake_episode, progress=False).ran == 2


def test_workers_share_the_cores_and_keep_the_callers_thread_settings(tmp_path, monkeypatch):
    """Each spawned worker starts with cpu_count // workers threads per pool (two workers
    each starting torch's default pool oversubscribed two cores), except where the caller
    set a variable; the sweep process's own environment is left as it was."""
    from evaluation.sweep import THREAD_ENV

    for k in THREAD_ENV:
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv("MKL_NUM_THREADS", "7")
    eps = episode_list(["fake-threads"], SCEN[:1], range(2))
    run_sweep(eps, tmp_path, workers=2, episode_fn=fake_episode, progress=False)
    share = str(max(1, (os.cpu_count() or 1) // 2))
    for row in read_episodes(tmp_path / "episodes.csv"):
        assert f"threads {share},{share},7,{share}" in row["error"], row["error"]
    assert "OMP_NUM_THREADS" not in os.environ and os.environ["MKL_NUM_THREADS"] == "7"
