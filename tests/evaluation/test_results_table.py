"""evaluation.results_table: the README block is replaced between its markers only."""

import pytest

from evaluation.results_table import END, START, replace_block, table

ROW = {
    "label": "sh-mpc",
    "planner": "sh-mpc",
    "scenario": "NarrowGap",
    "episodes": "50",
    "success_rate": "0.98",
    "success_ci95_low": "0.895",
    "success_ci95_high": "0.996",
    "collision_rate": "0",
    "stuck_rate": "0.02",
    "other_rate": "0",
    "timeout_rate": "0",
    "optimality_factor_median": "1.07",
    "avg_goal_velocity_mps_median": "1.15",
    "plan_ms_p50_median": "3.61",
}


def test_table_row_and_provenance():
    block = table([ROW], {"commit": "abc1234", "cpu": "Some CPU", "command": "make results"})
    assert "| NarrowGap | sh-mpc | 98% [90%, 100%] of 50 | 0% | 2% | 1.07 | 1.15 | 3.6 |" in block
    assert "`abc1234`" in block and "Some CPU" in block


def test_replace_block_keeps_the_rest():
    text = f"intro\n{START}\nold table\n{END}\noutro\n"
    out = replace_block(text, "NEW\n")
    assert out == f"intro\n{START}\nNEW\n{END}\noutro\n"
    with pytest.raises(ValueError, match="markers"):
        replace_block("no markers here", "NEW")
