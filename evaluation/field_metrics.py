"""The field's metrics per episode (AvoidBench, Yu et al. 2022), beside sh-gym's own.

Per episode, from its trajectory and the scenario's reference (`evaluation.shortest_path`,
computed once per scenario and seed and cached):

- `shortest_path_m` L*: the shortest collision-free path for the agent radius from the
  start to the goal region (the ball of the goal tolerance, where an episode succeeds),
  i.e. the shortest path to the goal centre less the tolerance.
- `optimality_factor` = flown path length / L* (successful episodes; NaN otherwise).
  AvoidBench reports the path excess factor, optimality factor - 1.
- `mission_progress`: 1 on success, else the share of the geodesic distance to the
  goal covered, 1 - D(final position) / D(start), clipped to [0, 1], with D the
  grid geodesic distance to the goal (AvoidBench measures the share of the straight
  start-goal line; ours follows the obstacles).
- `avg_goal_velocity_mps` = L* / time to goal (successful episodes; AvoidBench
  divides by the mission time).
- `plan_ms_mean`: mean planning time per step (AvoidBench's processing time).

Per scenario and seed (the same in every row of that scenario and seed):
`relative_gap` (narrowest passage a route must pass / agent diameter) and
`traversability` (AvoidBench's, divided by the agent diameter). Definitions and the
citations: docs/metrics.md. Moving obstacles are left out of the reference.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections import OrderedDict
from pathlib import Path
from typing import Any

import numpy as np

from evaluation.metrics import EpisodeResult
from evaluation.results_io import atomic_write_text
from evaluation.shortest_path import GridConfig, Reference, compute_reference

_MEMORY = 8  # references with distance fields kept in memory (LRU)


def obstacles_from_json(items: list[dict[str, Any]]) -> list:
    """Static obstacles from a trajectory's `obstacles_json` (moving ones are dropped),
    rebuilt through the primitive registry (`sh_gym.scenarios.primitives`)."""
    from sh_gym.scenarios.primitives import obstacle_from_record

    return [obstacle_from_record(d) for d in items if d.get("motion") is None]


def _scene(traj: dict[str, Any]) -> dict[str, Any]:
    return {
        "obstacles": json.loads(str(traj["obstacles_json"])),
        "start": np.round(np.asarray(traj["pos"][0], float), 9).tolist(),
        "goal": np.round(np.asarray(traj["goal"], float), 9).tolist(),
        "bounds_min": np.asarray(traj["bounds_min"], float).tolist(),
        "bounds_max": np.asarray(traj["bounds_max"], float).tolist(),
        "agent_radius": float(traj["agent_radius"]),
    }


class ReferenceCache:
    """References by scene digest: in memory (with distance fields) and in a JSON file.

    The file keeps the scalars and the path of each reference (not the distance field),
    so a resumed sweep or `sh-gym report` reuses them; a missing field is recomputed
    when an unsuccessful episode needs its mission progress.
    """

    def __init__(self, path: str | os.PathLike | None, grid: GridConfig | None = None):
        self.path = Path(path) if path is not None else None
        self.grid = grid or GridConfig()
        self._mem: OrderedDict[str, Reference] = OrderedDict()
        self._disk: dict[str, Any] = {}
        if self.path is not None and self.path.is_file():
            try:
                self._disk = json.loads(self.path.read_text())
            except (OSError, json.JSONDecodeError):
                self._disk = {}

    def _key(self, scene: dict[str, Any]) -> str:
        rec = {**scene, "resolution_m": self.grid.resolution_m}
        return hashlib.sha256(json.dumps(rec, sort_keys=True).encode()).hexdigest()[:16]

    def get(self, traj: dict[str, Any], label: str = "", need_field: bool = False) -> Reference:
        scene = _scene(traj)
        key = self._key(scene)
        if key in self._mem:
            self._mem.move_to_end(key)
            return self._mem[key]
        d = self._disk.get(key)
        if d is not None and not need_field:
            return Reference(
                float(d["length_m"]),
                np.asarray(d["path"], float).reshape(-1, 3),
                float(d["gap_m"]),
                float(d["relative_gap"]),
                float(d["traversability"]),
            )
        ref = compute_reference(
            obstacles_from_json(scene["obstacles"]),
            scene["start"],
            scene["goal"],
            scene["bounds_min"],
            scene["bounds_max"],
            scene["agent_radius"],
            self.grid,
        )
        self._mem[key] = ref
        while len(self._mem) > _MEMORY:
            self._mem.popitem(last=False)
        if key not in self._disk:
            self._disk[key] = {
                "scenario": label,
                "length_m": ref.length_m if math.isfinite(ref.length_m) else "inf",
                "path": np.round(ref.path, 4).tolist(),
                "gap_m": ref.gap_m,
                "relative_gap": ref.relative_gap,
                "traversability": ref.traversability,
                "resolution_m": self.grid.resolution_m,
                "agent_radius": scene["agent_radius"],
            }
            if self.path is not None:
                atomic_write_text(self.path, json.dumps(self._disk, indent=1, sort_keys=True))
        return ref


def _progress(ref: Reference, pos: np.ndarray, tol: float) -> float:
    d0 = ref.field.at(pos[0]) - tol
    if not (math.isfinite(d0) and d0 > 0):
        return math.nan
    for p in pos[::-1][:50]:  # after a collision the last point may touch an obstacle
        d = ref.field.at(p) - tol
        if math.isfinite(d):
            return float(min(1.0, max(0.0, 1.0 - d / d0)))
    return math.nan


def add_field_metrics(result: EpisodeResult, cache: ReferenceCache) -> EpisodeResult:
    """Fill the field's metrics of `result` in place from its trajectory (see module doc).

    Rows with an error or without a trajectory keep NaN.
    """
    tr = result.trajectory
    if result.error or not tr or "obstacles_json" not in tr:
        return result
    plan = np.asarray(tr.get("plan_ms", []), float)
    result.plan_ms_mean = float(plan.mean()) if plan.size else math.nan
    ref = cache.get(tr, label=result.scenario, need_field=not result.success)
    tol = float(tr.get("goal_tolerance", 0.0))
    L = max(0.0, ref.length_m - tol)
    result.shortest_path_m = L
    result.relative_gap = ref.relative_gap
    result.traversability = ref.traversability
    if result.success:
        result.mission_progress = 1.0
        if math.isfinite(L) and L > 0:
            result.optimality_factor = result.path_length_m / L
            if result.time_to_goal_s > 0:
                result.avg_goal_velocity_mps = L / result.time_to_goal_s
    elif ref.field is not None:
        result.mission_progress = _progress(ref, np.asarray(tr["pos"], float), tol)
    return result
