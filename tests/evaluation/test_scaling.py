"""The scaling benchmark: power-law fits, the grid, and an end-to-end run on a tiny grid
(real PyBullet env, real SH-MPC and ellipsoid planners, real solvers)."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import runpy
from pathlib import Path

import numpy as np
import pytest

from evaluation.results_io import load_trajectory, trajectory_path
from evaluation.rollout import _stage_times
from evaluation.scaling.fit import power_law
from evaluation.scaling.grid import (
    TINY_GRID,
    Axis,
    ScalingError,
    ScalingGrid,
    cells,
    parse_axes,
    parse_env_backends,
    parse_variant,
)

ROOT = Path(__file__).resolve().parents[2]


def test_power_law_recovers_a_known_exponent_and_its_uncertainty():
    x = np.array([5, 10, 20, 40, 80, 160], float)
    exact = power_law(x, 3.0 * x**0.7)
    assert exact.exponent == pytest.approx(0.7, abs=1e-12)
    assert exact.prefactor == pytest.approx(3.0, rel=1e-12)
    assert exact.stderr == pytest.approx(0.0, abs=1e-12)
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(200):  # the 95 % interval covers the true exponent about 95 % of the time
        f = power_law(x, 3.0 * x**0.7 * np.exp(rng.normal(0, 0.2, x.size)))
        hits += f.ci95[0] <= 0.7 <= f.ci95[1]
        assert f.stderr > 0
    assert 0.88 <= hits / 200 <= 0.99
    flat = power_law(x, np.full(x.size, 4.0))
    assert flat.exponent == pytest.approx(0.0, abs=1e-12)


def test_power_law_drops_non_positive_points_and_reports_too_few():
    f = power_law([1, 2, 4, 8], [0.0, 2.0, np.nan, 8.0])  # only (2, 2) and (8, 8) remain
    assert f.n == 2 and f.exponent == pytest.approx(1.0) and math.isnan(f.stderr)
    assert math.isnan(power_law([1], [1]).exponent)
    with pytest.raises(ValueError, match="same length"):
        power_law([1, 2], [1, 2, 3])


def test_variants_and_axes_are_validated_with_the_valid_names():
    v = parse_variant("ellipsoid-mpc@lidar")
    assert (v.label, v.planner, v.config) == (
        "ellipsoid-mpc@lidar",
        "ellipsoid-mpc",
        {"perception.kind": "lidar"},
    )
    assert parse_variant("sh-mpc").config == {}
    with pytest.raises(ScalingError, match="registered: .*sh-mpc"):
        parse_variant("sfc-mpc-not-there")
    with pytest.raises(ScalingError, match="oracle, lidar"):
        parse_variant("ellipsoid-mpc@radar")
    with pytest.raises(ScalingError, match="valid: all, obstacles"):
        parse_axes("obstacles,speed")
    with pytest.raises(ScalingError, match="rays"):
        ScalingGrid(rays=(256, 256))
    with pytest.raises(ScalingError, match="not registered"):
        ScalingGrid(obstacle_variants=("sh-mpc", "nope"))
    assert parse_env_backends("pybullet,batched:64") == (("pybullet", 1), ("batched", 64))
    with pytest.raises(ScalingError, match="one of pybullet, batched"):
        parse_env_backends("pybullet,isaac:8")
    with pytest.raises(ScalingError, match="worlds must be 1 for the pybullet"):
        ScalingGrid(env_backends=(("pybullet", 4),))
    with pytest.raises(ScalingError, match="backend or backend:worlds"):
        parse_env_backends("batched:many")


def test_default_grid_covers_the_issue_ranges():
    g = ScalingGrid()
    assert all(len(levels) >= 6 for _, levels in g.densities)
    assert {s for s, _ in g.densities} == {"Forest", "Clutter"}
    assert (min(g.rays), max(g.rays)) == (256, 4096)
    assert (min(g.sh_orders), max(g.sh_orders)) == (2, 10)
    assert (min(g.horizon_steps), max(g.horizon_steps)) == (4, 16)
    # every MPC planner, each ellipsoid one with both obstacle sources
    for name in ("ellipsoid-mpc", "ellipsoid-disjunctive", "ellipsoid-tangent"):
        assert {name, f"{name}@lidar"} <= set(g.obstacle_variants)
    assert {"sh-mpc", "sh-mpc-moving", "sh-mpc-guided", "sh-mpc-static", "sfc-mpc"} <= set(
        g.obstacle_variants
    )
    cs = cells(g, (Axis.OBSTACLES,))
    assert len(cs) == len(g.obstacle_variants) * sum(len(v) for _, v in g.densities)
    assert len({c.directory for c in cells(g)}) == len(cells(g))  # one directory per cell
    assert {b for b, _ in g.env_backends} == {"pybullet", "batched"}  # both env families
    horizon = cells(g, (Axis.HORIZON,))
    assert {c.episodes[0].config.planner_config["mpc.horizon"] for c in horizon} == {g.horizon_s}


def test_stage_times_keep_wall_cpu_and_info_times():
    from planners.mpc.planner import StepRecord

    rec = StepRecord(
        step=0,
        time=0.0,
        solver="sqp",
        iterations=1,
        violation=0.0,
        command=np.zeros(3),
        solve_ms=2.0,
        cpu_ms={"total": 3.0},
        info={"sh_fit_ms": 1.5, "region_status": "ok", "flag_ms": True},
    )
    t = _stage_times(rec)
    assert t["stage_solve_ms"] == 2.0 and t["stage_total_ms"] == 0.0
    assert t["extra_cpu_total_ms"] == 3.0 and t["extra_sh_fit_ms"] == 1.5
    assert not any("region_status" in k or "flag" in k for k in t)


def _read_csv(path: Path) -> list[dict[str, str]]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_tiny_grid_runs_end_to_end_resumes_and_reports(tmp_path, capsys):
    cli = runpy.run_path(str(ROOT / "benchmarks" / "scaling.py"), run_name="scaling_cli")
    out = tmp_path / "run"
    assert cli["main"](["--out", str(out), "--tiny", "--time-limit", "1.0"]) == 0
    first = capsys.readouterr().out
    assert "'errors': 0" in first and "'episodes_ran': 12" in first
    # resumable: the same command runs nothing again and gives the same rows
    levels_before = (out / "levels.csv").read_text()
    assert cli["main"](["--out", str(out), "--tiny", "--time-limit", "1.0"]) == 0
    assert "'episodes_ran': 0" in capsys.readouterr().out
    assert _strip_times(out / "levels.csv") == _strip_times_text(levels_before)

    levels = _read_csv(out / "levels.csv")
    assert {r["axis"] for r in levels} == {a.value for a in Axis}
    obst = [r for r in levels if r["axis"] == "obstacles"]
    assert sorted(float(r["n_obstacles"]) for r in obst if r["variant"] == "sh-mpc") == [5, 20]
    for r in levels:
        assert int(r["episodes"]) >= 1 and int(r["errors"]) == 0
        assert float(r["plan_p50"]) > 0 and float(r["plan_cpu_p50"]) > 0
        if r["variant"] == "sh-mpc":  # the SH erosion and fit times reach the tables
            assert float(r["erosion_p50"]) > 0 and float(r["sh_fit_p50"]) > 0
            assert float(r["erosion_cpu_p50"]) > 0 and float(r["sh_fit_cpu_p50"]) > 0
    # the trajectories hold the per-step series the statistics were pooled from
    rays_cell = next(
        c for c in cells(dataclasses.replace(TINY_GRID, time_limit_s=1.0)) if c.axis is Axis.RAYS
    )
    t = load_trajectory(trajectory_path(out / rays_cell.directory, "sh-mpc", "Forest", 0))
    assert t["extra_sh_erosion_cpu_ms"].shape == t["plan_ms"].shape == (10,)

    fits = _read_csv(out / "fits.csv")
    assert {f["axis"] for f in fits} == {"obstacles", "rays", "sh_order", "horizon"}
    p50 = [f for f in fits if f["metric"] == "plan_p50" and f["axis"] == "obstacles"]
    assert len(p50) == 2 and all(math.isfinite(float(f["exponent"])) for f in p50)
    env = _read_csv(out / "env_step.csv")
    for backend, worlds in (("pybullet", "1"), ("batched", "4")):  # both env families
        mine = [r for r in env if (r["backend"], r["worlds"]) == (backend, worlds)]
        assert sorted(float(r["n_obstacles"]) for r in mine if r["density"] != "") == [5, 20]
        assert sorted(int(r["n_rays"]) for r in mine if r["density"] == "") == [256, 512]
        for r in mine:
            assert int(r["steps"]) == 5 and float(r["step_cpu_ms_p50"]) > 0
            per_world = float(r["step_wall_ms_max"]) / int(worlds)
            assert float(r["world_step_wall_ms_max"]) == pytest.approx(per_world, rel=1e-3)
    env_fits = _read_csv(out / "env_fits.csv")
    assert {(f["backend"], f["x"]) for f in env_fits} == {
        (b, x) for b in ("pybullet", "batched") for x in ("n_obstacles", "n_rays")
    }
    summary = (out / "summary.md").read_text()
    assert "## The paper's claim" in summary and "over sh-mpc's, same run" in summary
    ratios = _read_csv(out / "ratios.csv")
    assert [(r["variant"], float(r["x"])) for r in ratios] == [
        ("ellipsoid-mpc@lidar", 0.05),
        ("ellipsoid-mpc@lidar", 0.2),
    ]
    assert all(float(r["plan_cpu_p50_ratio"]) > 0 for r in ratios)
    for name in ("obstacles_forest", "rays", "sh_order", "horizon", "env_step"):
        png = out / "plots" / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
        assert f"plots/{name}.png" in summary
    manifest = json.loads((out / "cells.json").read_text())
    assert len(manifest) == 12


def _strip_times_text(text: str) -> list[tuple[str, ...]]:
    rows = list(csv.DictReader(text.splitlines()))
    keep = ("axis", "variant", "scenario", "x", "episodes", "success", "n_obstacles")
    return [tuple(r[k] for k in keep) for r in rows]


def _strip_times(path: Path) -> list[tuple[str, ...]]:
    return _strip_times_text(path.read_text())


def test_archived_curves_are_kept_whole_and_only_where_the_run_has_none(tmp_path):
    from evaluation.scaling.analysis import fit_rows
    from evaluation.scaling.archive import THIS_RUN, archived_levels, merge

    path = tmp_path / "levels.csv"
    path.write_text(
        "axis,variant,scenario,x,episodes,success,n_obstacles,plan_cpu_p50,gap_threshold_m\n"
        "obstacles,sh-mpc,Forest,0.05,3,3,5,4.0,\n"
        "obstacles,sh-mpc,Forest,0.6,3,2,60,8.0,\n"
        "obstacles,ellipsoid-mpc,Forest,0.05,3,3,5,4.0,\n"
        "gap,sh-mpc,NarrowGap,4,12,10,,,0.6\n"
    )
    old = archived_levels(path, "abc1234")
    assert old[1]["success"] == 2 and old[1]["plan_cpu_p50"] == 8.0
    assert math.isnan(old[0]["gap_threshold_m"]) and old[3]["gap_threshold_m"] == 0.6
    now = [dict(old[2], plan_cpu_p50=5.0, source="")]  # this run re-measured ellipsoid-mpc
    rows = merge(now, old)
    assert [(r["variant"], r["x"], r["source"]) for r in rows] == [
        ("ellipsoid-mpc", 0.05, THIS_RUN),
        ("sh-mpc", 0.05, "abc1234"),
        ("sh-mpc", 0.6, "abc1234"),
        ("sh-mpc", 4.0, "abc1234"),
    ]
    fit = next(
        f for f in fit_rows(rows) if f["variant"] == "sh-mpc" and f["metric"] == "plan_cpu_p50"
    )
    assert (
        fit["exponent"] == pytest.approx(math.log(2) / math.log(12)) and fit["source"] == "abc1234"
    )
    with pytest.raises(FileNotFoundError, match="not found"):
        archived_levels(tmp_path / "missing.csv", "x")


def test_ratios_to_sh_mpc_pair_rows_of_the_same_run_and_level_only():
    from evaluation.scaling.analysis import ratio_rows

    def row(variant, x, p50, source="this run"):
        return {"axis": "obstacles", "variant": variant, "scenario": "Forest", "x": x,
                "n_obstacles": 100 * x, "plan_cpu_p50": p50, "plan_cpu_p95": 2 * p50,
                "source": source}  # fmt: skip

    levels = [row("sh-mpc", 0.1, 4.0), row("sh-mpc", 0.6, 5.0), row("ellipsoid-mpc", 0.1, 6.0)]
    levels += [row("ellipsoid-mpc", 0.6, 15.0), row("sfc-mpc", 0.6, 9.0, source="older run")]
    rows = ratio_rows(levels)
    assert [(r["variant"], r["x"]) for r in rows] == [
        ("ellipsoid-mpc", 0.1),
        ("ellipsoid-mpc", 0.6),
    ]
    assert [r["plan_cpu_p50_ratio"] for r in rows] == pytest.approx([1.5, 3.0])
    assert [r["plan_cpu_p95_ratio"] for r in rows] == pytest.approx([1.5, 3.0])
