"""Metrics, the CSV schema and the crash-safe results files (no env needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from evaluation.metrics import (
    CSV_COLUMNS,
    FIELD_COLUMNS,
    METRIC_COLUMNS,
    EpisodeResult,
    StuckRule,
    path_length,
    plan_time_stats,
    stuck_step,
    wilson_interval,
)
from evaluation.results_io import (
    HEADER_LINE,
    CsvAppender,
    ResultsFileError,
    load_trajectory,
    read_episodes,
    save_trajectory,
)

ISSUE_METRICS = (
    "success collision timeout stuck steps time_to_goal_s path_length_m min_clearance_m "
    "mean_speed_mps plan_ms_p50 plan_ms_p95 plan_ms_max solver_failures fallbacks"
).split() + ["region_violations", "min_region_margin_m"]  # issue 15's safety monitor


def test_schema_is_the_issues_metric_names_plus_keys_and_error():
    assert list(METRIC_COLUMNS) == ISSUE_METRICS
    assert list(CSV_COLUMNS) == [
        *("label", "scenario", "seed", "planner", "config_hash"),
        *ISSUE_METRICS,
        *FIELD_COLUMNS,
        "error",
    ]
    assert (
        list(FIELD_COLUMNS)
        == (
            "plan_ms_mean shortest_path_m optimality_factor mission_progress "
            "avg_goal_velocity_mps relative_gap traversability"
        ).split()
    )
    assert HEADER_LINE == ",".join(CSV_COLUMNS) + "\n"


def test_wilson_interval_known_values():
    # 8/10 at 95 %: textbook Wilson interval (0.490, 0.943)
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    lo, hi = wilson_interval(0, 20)
    assert lo == 0.0 and hi == pytest.approx(0.1611, abs=1e-3)
    lo, hi = wilson_interval(20, 20)
    assert hi == 1.0 and lo == pytest.approx(1 - 0.1611, abs=1e-3)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_path_length_and_plan_stats():
    p = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 2]], float)
    assert path_length(p) == pytest.approx(7.0)
    p50, p95, pmax = plan_time_stats(np.arange(1, 101, dtype=float))
    assert (p50, pmax) == (pytest.approx(50.5), 100.0) and 94 < p95 < 96
    assert all(math.isnan(x) for x in plan_time_stats(np.array([])))


def test_stuck_step_detects_freezing_not_slow_progress():
    rule = StuckRule(window_s=1.0, min_progress_m=0.1)
    moving = 10 - 0.05 * np.arange(100)  # 0.5 m per 1 s window: never stuck
    assert stuck_step(moving, 0.1, rule) is None
    frozen = np.concatenate([10 - 0.5 * np.arange(10), np.full(50, 5.5)])
    assert stuck_step(frozen, 0.1, rule) == 19  # 10 steps after the last progress
    wobble = np.concatenate([moving[:20], moving[19] + 0.3 * np.sin(np.arange(40))])
    assert stuck_step(wobble, 0.1, rule) is not None  # oscillation is not progress
    with pytest.raises(ValueError):
        StuckRule(window_s=0)


def _row(seed, **kw):
    return EpisodeResult(planner="p", scenario="s,with comma", seed=seed, steps=3, **kw)


def test_csv_roundtrip_types_nan_and_error_text(tmp_path):
    path = tmp_path / "episodes.csv"
    with CsvAppender(path) as out:
        out.append(_row(0, success=True, time_to_goal_s=1.5, path_length_m=2.25))
        out.append(EpisodeResult.failed("p", "s,with comma", 1, 'Boom: "bad"\nsecond line'))
    rows = read_episodes(path)
    assert [r["seed"] for r in rows] == [0, 1]
    assert rows[0]["success"] is True and rows[0]["time_to_goal_s"] == 1.5
    assert rows[0]["scenario"] == "s,with comma"
    assert math.isnan(rows[1]["path_length_m"]) and rows[1]["success"] is False
    assert rows[1]["error"] == 'Boom: "bad" second line'
    assert path.read_text().count("\n") == 3


def test_cut_off_last_line_is_dropped_and_repaired(tmp_path):
    path = tmp_path / "episodes.csv"
    with CsvAppender(path) as out:
        out.append(_row(0))
    with open(path, "a") as fh:
        fh.write("p,s,1,1,0,0")  # a write cut off by a kill: no newline
    assert [r["seed"] for r in read_episodes(path)] == [0]
    with CsvAppender(path) as out:  # reopening truncates the partial line
        out.append(_row(2))
    assert [r["seed"] for r in read_episodes(path)] == [0, 2]
    lines = path.read_text().splitlines()
    assert len(lines) == 3 and all(len(line.split(",")) >= len(CSV_COLUMNS) for line in lines)


def test_foreign_header_is_refused(tmp_path):
    path = tmp_path / "episodes.csv"
    path.write_text("a,b,c\n1,2,3\n")
    with pytest.raises(ResultsFileError, match="header"):
        CsvAppender(path)


def test_trajectory_npz_roundtrip(tmp_path):
    arrays = {"pos": np.random.default_rng(0).normal(size=(5, 3)), "obstacles_json": "[]"}
    save_trajectory(tmp_path / "a" / "t.npz", arrays)
    back = load_trajectory(tmp_path / "a" / "t.npz")
    np.testing.assert_array_equal(back["pos"], arrays["pos"])
    assert str(back["obstacles_json"]) == "[]"
    assert not list((tmp_path / "a").glob(".*tmp"))


def test_wilson_contains_the_rate_exactly_at_the_ends():
    for n in range(1, 80):
        for k in range(n + 1):
            lo, hi = wilson_interval(k, n)
            assert 0.0 <= lo <= k / n <= hi <= 1.0
        assert wilson_interval(0, n)[0] == 0.0 and wilson_interval(n, n)[1] == 1.0


def test_an_older_episodes_csv_is_still_read(tmp_path):
    from evaluation.metrics import ADDED_COLUMNS

    # the schema before the label, the field metrics and the safety-monitor columns
    old = ["planner", "scenario", "seed", *(c for c in ISSUE_METRICS if c not in ADDED_COLUMNS)]
    old.append("error")
    path = tmp_path / "episodes.csv"
    row = ["sh-mpc", "NarrowGap", "3", "1", "0", "0", "0", "90", "9", "12.5", "0.2", "1.3"]
    path.write_text(",".join(old) + "\n" + ",".join(row + ["1", "2", "3", "0", "0", ""]) + "\n")
    (r,) = read_episodes(path)
    assert (r["label"], r["planner"], r["seed"], r["success"]) == ("sh-mpc", "sh-mpc", 3, True)
    assert r["path_length_m"] == 12.5 and math.isnan(r["optimality_factor"])
    with pytest.raises(ResultsFileError):
        CsvAppender(path)  # but never appended to


def test_files_written_before_the_safety_columns_still_read(tmp_path):
    from evaluation.metrics import ADDED_COLUMNS

    old = [c for c in CSV_COLUMNS if c not in ADDED_COLUMNS]
    row = {c: "" for c in old} | {"planner": "p", "scenario": "s", "seed": "3", "steps": "7"}
    path = tmp_path / "episodes.csv"
    path.write_text(",".join(old) + "\n" + ",".join(row[c] for c in old) + "\n")
    (got,) = read_episodes(path)
    assert got["seed"] == 3 and got["steps"] == 7
    assert got["region_violations"] == 0 and math.isnan(got["min_region_margin_m"])
    path.write_text("planner,seed\np,1\n")
    with pytest.raises(ResultsFileError):
        read_episodes(path)
