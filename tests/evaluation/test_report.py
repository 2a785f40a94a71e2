"""Summary tables and the gap-experiment analysis from hand-made rows."""

from __future__ import annotations

import math

import pytest

from evaluation.gap_experiment import (
    GapPoint,
    analyze,
    ellipsoid_bound,
    gap_episodes,
    gap_label,
    parse_widths,
    threshold,
)
from evaluation.metrics import EpisodeResult
from evaluation.report import SUMMARY_COLUMNS, summarize, write_report
from evaluation.results_io import CsvAppender


def _rows(planner, scenario, outcomes):
    out = []
    for seed, o in enumerate(outcomes):
        r = EpisodeResult(planner=planner, scenario=scenario, seed=seed, steps=10)
        if o == "err":
            r = EpisodeResult.failed(planner, scenario, seed, "boom")
        else:
            r.success, r.collision = o == "s", o == "c"
            r.path_length_m = float(seed)
            r.time_to_goal_s = 1.0 + seed if o == "s" else math.nan
        out.append(r.row())
    return out


def test_summarize_rates_intervals_medians():
    rows = _rows("a", "X", ["s", "s", "c", "err", "s"]) + _rows("b", "X", ["c", "c"])
    a, b = summarize(rows)
    assert (a["planner"], a["episodes"], a["errors"]) == ("a", 5, 1)
    assert a["success_rate"] == pytest.approx(0.6) and a["collision_rate"] == pytest.approx(0.2)
    assert a["success_ci95_low"] == pytest.approx(0.2307, abs=1e-3)
    assert a["time_to_goal_s_median"] == 2.0  # successes only: 1, 2, 5
    assert a["path_length_m_median"] == 1.5  # no error rows: 0, 1, 2, 4
    assert b["success_rate"] == 0 and b["collision_rate"] == 1
    assert a["other_rate"] == 0.0
    assert math.isnan(b["time_to_goal_s_median"])


def test_write_report_tables(tmp_path):
    with CsvAppender(tmp_path / "episodes.csv") as out:
        for row in _rows("a", "X", ["s", "c"]):
            out.append(EpisodeResult(**row))
    write_report(tmp_path, plots=False)
    lines = (tmp_path / "summary.csv").read_text().splitlines()
    assert lines[0].split(",") == list(SUMMARY_COLUMNS) and len(lines) == 2
    md = (tmp_path / "summary.md").read_text()
    assert "| X | a | 2 | 50 [9.5, 90.5] | 50 | 0 | 0 | 0 | 0 |" in md


def test_gap_threshold_and_analysis():
    pts = [
        GapPoint("p", 1.0, g, 5, k) for g, k in [(0.4, 0), (0.6, 5), (0.8, 3), (1.0, 5), (1.2, 5)]
    ]
    assert threshold(pts, 0.8) == 1.0  # 0.6 passes but 0.8 does not: not reliable from 0.6
    assert math.isnan(threshold([GapPoint("p", 1.0, 0.5, 2, 0)]))
    rows = []
    for g, k in [(0.5, 0), (0.7, 2), (0.9, 2)]:
        rows += _rows("p", gap_label(g, 0.6), ["s"] * k + ["c"] * (2 - k))
    rows += _rows("p", "Forest", ["s"])  # not a gap row: ignored
    (res,) = analyze(rows)
    assert (res["box_width_m"], res["threshold_gap_m"], res["episodes"]) == (0.6, 0.7, 6)


def test_gap_episodes_and_widths():
    assert parse_widths("0.3:0.6:0.1") == [0.3, 0.4, 0.5, 0.6]
    assert parse_widths("0.6,1.2") == [0.6, 1.2]
    with pytest.raises(ValueError):
        parse_widths("1:0:0.1")
    eps = gap_episodes(["a", "b"], [0.8, 0.6], [1.0], [0, 1])
    assert len(eps) == 8
    assert eps[0].scenario.kwargs == {"gap_width": 0.6, "box_width": 1.0}
    assert ellipsoid_bound(1.0, 0.2) == pytest.approx(0.4 + 0.7320508)


def test_markdown_never_rounds_a_rare_collision_to_zero():
    from evaluation.report import summary_markdown

    rows = _rows("a", "X", ["c"] + ["s"] * 299)
    line = next(ln for ln in summary_markdown(summarize(rows)).splitlines() if "| X | a |" in ln)
    cells = [c.strip() for c in line.split("|")]
    assert cells[5] == "0.3"  # collision %: 1 of 300
    assert cells[4].startswith("99.7 [")  # success %
    assert cells[6] == "0"  # timeout %: exactly none


def test_success_vs_gap_bins_pool_scenarios():
    from evaluation.plot_gap import gap_bins

    rows = []
    for i, (gap, ok) in enumerate([(1.2, 0), (1.3, 1), (2.2, 1), (2.25, 1), (12.0, 1)]):
        r = EpisodeResult(planner="a", scenario=f"S{i % 2}", seed=i, success=bool(ok))
        r.relative_gap = gap
        rows.append(r.row())
    nan = EpisodeResult(planner="a", scenario="S", seed=9).row()  # no reference: left out
    assert gap_bins(rows + [nan], "a") == [(1.25, 2, 1), (2.225, 2, 2), (12.0, 1, 1)]
