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


def test_provenance_names_the_cpu_and_this_checkout_commit():
    """evaluation.machine: the same CPU model and commit as /proc/cpuinfo and git say."""
    import os
    import subprocess
    from pathlib import Path

    from evaluation.machine import cpu_model, git_commit
    from evaluation.results_table import provenance

    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    assert git_commit() == head.stdout.strip() != ""
    assert git_commit(cwd="/") == ""  # outside a checkout: empty, not an exception
    meta = provenance("make results")
    assert meta["commit"].split("-dirty")[0] == git_commit()
    assert meta["cpu"] == f"{cpu_model()}, {os.cpu_count()} cores"
    info = Path("/proc/cpuinfo")
    if info.exists() and "model name" in info.read_text():
        assert cpu_model() in info.read_text()


def test_dirty_ignores_the_commands_own_outputs(tmp_path):
    import subprocess

    from evaluation.machine import git_commit

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "a.csv").write_text("1\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    git("add", "-A")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "init")
    clean = git_commit(dirty=True, cwd=tmp_path)
    assert clean and not clean.endswith("-dirty")
    (tmp_path / "results" / "a.csv").write_text("2\n")  # the sweep rewrote its results
    assert git_commit(dirty=True, cwd=tmp_path, exclude=("results",)) == clean
    assert git_commit(dirty=True, cwd=tmp_path).endswith("-dirty")
    (tmp_path / "code.py").write_text("x = 2\n")  # a change of the code is still dirty
    assert git_commit(dirty=True, cwd=tmp_path, exclude=("results",)).endswith("-dirty")
