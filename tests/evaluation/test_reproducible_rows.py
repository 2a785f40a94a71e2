"""Reproducible rows (issue 14, item 6): a row must not depend on the episodes before it.

The same 24 episodes (SH-MPC and the goal seeker, NarrowGap and Forest, 6 seeds, short
time limit) run serially, in reverse order, with 2 local workers (which take episodes
dynamically, so each worker's history differs) and with Ray must give identical rows
apart from the timing columns. Workers reuse their env and planner between episodes
(`RolloutConfig.reuse`), so this tests that `reset()` returns a planner to its
just-built state.
"""

from __future__ import annotations

import pytest

from evaluation.metrics import CSV_COLUMNS, StuckRule
from evaluation.results_io import read_episodes
from evaluation.rollout import RolloutConfig, clear_cache, resolve_scenario
from evaluation.sweep import episode_list, run_sweep

TIMING = {c for c in CSV_COLUMNS if c.startswith("plan_ms")}


def _episodes():
    cfg = RolloutConfig(time_limit_s=3.0, stuck=StuckRule(window_s=2.5))
    scen = [resolve_scenario("NarrowGap"), resolve_scenario("Forest")]
    return episode_list(["sh-mpc", "goal-seeker"], scen, range(6), cfg)


def _rows(path):
    rows = read_episodes(path / "episodes.csv")
    return {
        (r["label"], r["scenario"], r["seed"]): {k: v for k, v in r.items() if k not in TIMING}
        for r in rows
    }


def _assert_same(a, b):
    assert set(a) == set(b) and len(a) == 24
    for k in a:
        assert repr(a[k]) == repr(b[k]), k  # repr: NaN == NaN


@pytest.mark.slow  # ~2-3 min on 2 busy cores
def test_rows_do_not_depend_on_order_workers_or_backend(tmp_path):
    eps = _episodes()
    clear_cache()
    run_sweep(eps, tmp_path / "serial", workers=0, progress=False)
    clear_cache()
    run_sweep(eps[::-1], tmp_path / "reverse", workers=0, progress=False)
    clear_cache()
    run_sweep(eps, tmp_path / "two", workers=2, progress=False)
    serial = _rows(tmp_path / "serial")
    assert all(r["error"] == "" and r["steps"] > 0 for r in serial.values())
    _assert_same(serial, _rows(tmp_path / "reverse"))
    _assert_same(serial, _rows(tmp_path / "two"))
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        run_sweep(eps, tmp_path / "ray", workers=2, backend="ray", progress=False)
    finally:
        ray.shutdown()
    _assert_same(serial, _rows(tmp_path / "ray"))
