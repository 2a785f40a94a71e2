"""Run a scaling grid: every cell as a resumable sweep, then the env-step timings.

    run_grid(ScalingGrid(...), "results/scaling", axes=(Axis.OBSTACLES,), env_step=True)

Writes `<out>/cells.json` (what each sweep directory holds: axis, variant, scenario,
level), one sweep directory per cell (`Cell.directory`), and `<out>/env_step/*.json`.
Rerunning the same call skips finished episodes and levels; a grid that changes a
finished cell's planner config is refused by the sweep (`evaluation.sweep`).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from evaluation.results_io import atomic_write_text
from evaluation.scaling.envstep import EnvLevel, run_levels
from evaluation.scaling.grid import Axis, Cell, ScalingGrid, cells
from evaluation.sweep import run_sweep

MANIFEST = "cells.json"


def cell_record(cell: Cell) -> dict[str, Any]:
    """The manifest entry of a cell (plain JSON)."""
    return {
        "axis": cell.axis.value,
        "variant": cell.variant.label,
        "planner": cell.variant.planner,
        "scenario": cell.scenario,
        "x": cell.x,
        "directory": cell.directory,
        "planner_config": cell.episodes[0].config.planner_config if cell.episodes else {},
    }


def _write_manifest(out: Path, todo: list[Cell]) -> None:
    path = out / MANIFEST
    old = json.loads(path.read_text()) if path.is_file() else []
    by_dir = {r["directory"]: r for r in old}
    for c in todo:
        by_dir[c.directory] = json.loads(json.dumps(cell_record(c), default=str))
    rows = sorted(by_dir.values(), key=lambda r: (r["axis"], r["variant"], r["scenario"], r["x"]))
    atomic_write_text(path, json.dumps(rows, indent=1) + "\n")


def env_levels(grid: ScalingGrid) -> list[EnvLevel]:
    """Env-step levels, for each of `grid.env_backends`: every density of every scenario
    (1024 rays), and every ray count in the first closed-loop scenario at its default
    density."""
    scen = grid.closed_loop_scenarios[0] if grid.closed_loop_scenarios else "Forest"
    out = []
    for backend, worlds in grid.env_backends:
        out += [EnvLevel(s, d, 1024, backend, worlds) for s, lv in grid.densities for d in lv]
        out += [EnvLevel(scen, None, n, backend, worlds) for n in grid.rays]
    return out


def run_grid(
    grid: ScalingGrid,
    out_dir: str | Path,
    axes: tuple[Axis, ...] | None = None,
    *,
    env_step: bool = True,
    workers: int = 0,
    episode_timeout_s: float | None = 600.0,
    log=print,
) -> dict[str, Any]:
    """Run the chosen axes' cells (all by default) and the env-step levels; see module doc.

    workers=0 runs episodes in this process (env and planner builds are cached across
    cells; no wall-clock timeout); workers >= 1 isolates each cell's episodes in worker
    processes with `episode_timeout_s`.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    todo = cells(grid, axes)
    _write_manifest(out, todo)
    t0 = time.monotonic()
    ran = errors = 0
    for i, cell in enumerate(todo):
        rep = run_sweep(
            list(cell.episodes),
            out / cell.directory,
            workers=workers,
            episode_timeout_s=episode_timeout_s,
            progress=False,
        )
        ran += rep.ran
        errors += rep.errors
        if rep.ran:
            log(
                f"[{i + 1}/{len(todo)}] {cell.directory}: {rep.ran} ran, {rep.successes} ok, "
                f"{rep.errors} errors, {rep.wall_s:.0f} s (total {time.monotonic() - t0:.0f} s)"
            )
    env = []
    if env_step:
        env = run_levels(env_levels(grid), out / "env_step", grid.env_steps, grid.env_repeats, log)
    return {"cells": len(todo), "episodes_ran": ran, "errors": errors, "env_levels": len(env)}
