"""Harness determinism (issue 9): the same sweep twice gives the same episodes.csv.

A real (tiny) sweep, SH-MPC and the goal seeker on NarrowGap, run twice in this
process: once with fresh envs and planners, once reusing the cached ones (the
normal mode: `RolloutConfig.reuse`). Every column but the wall-clock timing ones
(`plan_ms_*`) must match exactly. The per-episode wall-clock timeout for a planner
that hangs is covered in tests/evaluation/test_sweep.py (`fake-hang`).
"""

from __future__ import annotations

from evaluation.metrics import CSV_COLUMNS, StuckRule
from evaluation.results_io import read_episodes
from evaluation.rollout import RolloutConfig, clear_cache, resolve_scenario
from evaluation.sweep import episode_list, run_sweep

TIMING = {c for c in CSV_COLUMNS if c.startswith("plan_ms_")}


def _rows(path):
    rows = read_episodes(path / "episodes.csv")
    key = sorted((r["planner"], r["scenario"], r["seed"]) for r in rows)
    by_key = {(r["planner"], r["scenario"], r["seed"]): r for r in rows}
    return [{c: v for c, v in by_key[k].items() if c not in TIMING} for k in key]


def test_same_sweep_twice_gives_identical_episodes(tmp_path):
    cfg = RolloutConfig(time_limit_s=2.5, stuck=StuckRule(window_s=2.0))
    eps = episode_list(["sh-mpc", "goal-seeker"], [resolve_scenario("NarrowGap")], [0, 1], cfg)
    clear_cache()
    run_sweep(eps, tmp_path / "a", workers=0, progress=False)
    run_sweep(eps, tmp_path / "b", workers=0, progress=False)  # cached env + planner
    clear_cache()
    a, b = _rows(tmp_path / "a"), _rows(tmp_path / "b")
    assert len(a) == 4 and all(r["error"] == "" and r["steps"] > 0 for r in a)
    assert repr(a) == repr(b)  # repr: NaN == NaN
    # the episodes differ between seeds, so equality above is not vacuous
    assert a[0]["path_length_m"] != a[1]["path_length_m"]
    # the timing columns are there and were left out on purpose
    full = read_episodes(tmp_path / "a" / "episodes.csv")
    assert TIMING and all(c in full[0] for c in TIMING)
