"""The guide: a voxel map of every scan this episode and a graph-search path to the goal.

Per decision step (`Guide.step`): the scan's hits go into the map (`VoxelMap`, world frame,
bounded by the flight volume); the path from the drone's cell to the goal is read off the
last search's successor field (`GridSearch`); a new search runs when there is none yet, when
the goal moved by more than a cell or the flight volume changed, every `replan_every` steps,
when a cell the scan just marked occupied lies within the inflation of the current path
(blocked), or when the drone's cell has no way to the goal on the last search. The output is
plain data (`GuideStep`): the path as world points (metres) from the drone to the goal, and
why and how long. All state is per episode: `reset()` forgets it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from planners.guide.search import CONNECTIVITY, CostField, GridSearch, cell_costs
from planners.guide.voxel_map import VoxelMap, VoxelMapConfig

__all__ = ["Guide", "GuideConfig", "GuideStep"]


@dataclass(frozen=True)
class GuideConfig:
    """Guide settings (metres, decision steps).

    resolution: voxel edge (m). carve: rays carve free space (`VoxelMapConfig`).
    inflation_margin: the map is inflated by the agent radius plus this (m).
    inflated_cost, clearance (m), proximity_weight: the search's cell costs
    (`planners.guide.search.cell_costs`): paths keep `clearance` from walls where they can.
    replan_every: search again at least every this many steps (>= 1); the map's new hits
    trigger a search sooner when they block the path.
    connectivity: lattice neighbours (6, 10, 18 or 26; `planners.guide.search`).
    min_reach (m), carrot (m): when the last path point inside the region is closer than
    min_reach, the local goal aims at the path point `carrot` along the path instead
    (`planners.guide.local_goal`).
    lookahead: path points farther than this (m, along the path) are not handed out
    (no free region reaches that far).
    """

    resolution: float = 0.2
    carve: bool = False
    inflation_margin: float = 0.05
    inflated_cost: float = 25.0
    clearance: float = 0.8
    proximity_weight: float = 1.0
    replan_every: int = 20
    lookahead: float = 8.0
    connectivity: int = 10
    min_reach: float = 0.5
    carrot: float = 1.0

    def __post_init__(self) -> None:
        self.map_config()  # validates resolution
        for name in ("inflation_margin", "clearance", "proximity_weight", "min_reach", "carrot"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"GuideConfig.{name} must be >= 0, got {v!r}")
        if not (np.isfinite(self.inflated_cost) and self.inflated_cost >= 1):
            raise ValueError(f"GuideConfig.inflated_cost must be >= 1, got {self.inflated_cost!r}")
        if int(self.replan_every) != self.replan_every or self.replan_every < 1:
            raise ValueError(
                f"GuideConfig.replan_every must be a positive integer, got {self.replan_every!r}"
            )
        if self.connectivity not in CONNECTIVITY:
            raise ValueError(
                f"GuideConfig.connectivity must be one of {CONNECTIVITY}, got {self.connectivity!r}"
            )
        if not (np.isfinite(self.lookahead) and self.lookahead > 0):
            raise ValueError(f"GuideConfig.lookahead must be > 0 m, got {self.lookahead!r}")

    @classmethod
    def coerce(cls, value) -> GuideConfig | None:
        """None / False: no guide; True: defaults; a dict: overrides (unknown keys are an
        error listing the valid ones); a GuideConfig as is."""
        if value is None or value is False:
            return None
        if value is True:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            valid = sorted(cls.__dataclass_fields__)
            unknown = sorted(set(value) - set(valid))
            if unknown:
                raise ValueError(f"unknown guide setting(s) {unknown}; valid: {valid}")
            return cls(**value)
        raise ValueError(f"guide must be None, a bool, a dict or a GuideConfig, got {value!r}")

    def map_config(self) -> VoxelMapConfig:
        return VoxelMapConfig(resolution=self.resolution, carve=self.carve)


@dataclass
class GuideStep:
    """One step's guide output. path: (m, 3) world points (m), the drone's entry cell's
    centre first and the goal last ((0, 3) when the goal is unreachable on the map).
    replanned: a search ran this step; reason: why ("first", "periodic", "blocked",
    "off-path", "volume", "goal", or ""). map_ms / search_ms: wall time of the map update
    and of the search plus path walk (ms). new_occupied: cells the scan turned occupied."""

    path: np.ndarray
    replanned: bool = False
    reason: str = ""
    map_ms: float = 0.0
    search_ms: float = 0.0
    new_occupied: int = 0
    info: dict = field(default_factory=dict)


class Guide:
    """Map plus guide path for one episode (see the module docstring).

    agent_radius (m): the drone's radius; bounds_margin (m): how far inside the flight bounds
    the drone must stay beyond its radius (the planner's `bounds_margin`).
    """

    def __init__(
        self, agent_radius: float, config: GuideConfig | None = None, bounds_margin: float = 0.05
    ) -> None:
        self.config = GuideConfig() if config is None else config
        self.agent_radius = float(agent_radius)
        self.bounds_margin = float(bounds_margin)
        self.map: VoxelMap | None = None
        self._search: GridSearch | None = None
        self.reset()

    @property
    def inflation(self) -> float:
        return self.agent_radius + self.config.inflation_margin

    def reset(self) -> None:
        """Forget the map, the search and the step count (episode start)."""
        if self.map is not None:
            self.map.reset()
        self.field: CostField | None = None
        self._goal = np.full(3, np.nan)
        self.path_cells = np.zeros(0, dtype=np.int64)
        self._steps_since = 0
        self.n_searches = 0

    def _ensure_volume(self, lo, hi) -> bool:
        """(Re)allocate the map for the flight volume; True if it changed."""
        if self.map is not None and self.map.same_volume(lo, hi):
            return False
        self.map = VoxelMap(lo, hi, self.config.map_config())
        if self._search is None or self._search.shape != self.map.shape:
            self._search = GridSearch(self.map.shape, self.config.connectivity)
        self._edge = self._bounds_strip()
        self.field = None
        return True

    def _bounds_strip(self) -> np.ndarray:
        """Cells whose centre lies within the agent radius plus bounds margin of a face of the
        flight volume (the drone must not go there)."""
        m = self.map
        keep = self.agent_radius + self.bounds_margin
        axes = []
        for a in range(3):
            c = m.lo[a] + (np.arange(m.shape[a]) + 0.5) * m.resolution
            axes.append((c - m.lo[a] < keep) | (m.hi[a] - c < keep))
        return axes[0][:, None, None] | axes[1][None, :, None] | axes[2][None, None, :]

    def step(self, position, points, hits, goal, bounds_lo, bounds_hi) -> GuideStep:
        """Add a scan and return the path (see `GuideStep`).

        position: (3,) drone position (world, m); points: (n, 3) ray end points relative to
        it, world-aligned axes (m); hits: (n,) bool; goal: (3,) world (m); bounds_lo/hi:
        the flight volume (world, m).
        """
        t0 = time.perf_counter()
        p0 = np.asarray(position, dtype=float).reshape(3)
        g = np.asarray(goal, dtype=float).reshape(3)
        reason = "volume" if self._ensure_volume(bounds_lo, bounds_hi) else ""
        m = self.map
        before = m.occupied
        n_new = m.update(p0, np.asarray(points, dtype=float) + p0, hits)
        t1 = time.perf_counter()
        goal_cell = int(np.ravel_multi_index(m.cell_of(g)[0], m.shape))
        start_ijk = m.cell_of(p0)[0]
        if not reason:
            if self.field is None:
                reason = "first"
            elif np.linalg.norm(g - self._goal) > m.resolution:
                reason = "goal"
            elif n_new and self._blocked(before):
                reason = "blocked"
            elif self._steps_since + 1 >= self.config.replan_every:
                reason = "periodic"
        entry = None if reason else self._search.entry_cell(self.field, start_ijk)
        if not reason and entry is None:
            reason = "off-path"
        if reason:
            self._replan(goal_cell)
            self._goal = g
            entry = self._search.entry_cell(self.field, start_ijk)
        else:
            self._steps_since += 1
        cells = np.zeros(0, np.int64) if entry is None else self._search.path(self.field, entry)
        self.path_cells = cells
        path = self._points(cells, g)
        t2 = time.perf_counter()
        return GuideStep(
            path,
            bool(reason),
            reason,
            1e3 * (t1 - t0),
            1e3 * (t2 - t1),
            n_new,
            {"guide_cost_to_go": self._cost_to_go(entry)},
        )

    def _replan(self, goal_cell: int) -> None:
        cfg = self.config
        costs = cell_costs(
            self.map.occupied,
            self.map.resolution,
            self.inflation,
            cfg.inflated_cost,
            cfg.clearance,
            cfg.proximity_weight,
            self._edge,
        )
        self.field = self._search.search(costs, goal_cell)
        self._steps_since = 0
        self.n_searches += 1

    def _blocked(self, before: np.ndarray) -> bool:
        """True if a cell that just turned occupied lies within the inflation of the path."""
        if self.path_cells.size == 0:
            return True
        m = self.map
        new = np.flatnonzero((m.occupied & ~before).reshape(-1))
        pc = m.centers(np.stack(np.unravel_index(self.path_cells, m.shape), axis=1))
        nc = m.centers(np.stack(np.unravel_index(new, m.shape), axis=1))
        d2 = np.sum((pc[:, None, :] - nc[None, :, :]) ** 2, axis=2)
        return bool(d2.min() <= self.inflation**2)

    def _points(self, cells: np.ndarray, goal: np.ndarray) -> np.ndarray:
        if cells.size == 0:
            return np.zeros((0, 3))
        m = self.map
        pts = m.centers(np.stack(np.unravel_index(cells, m.shape), axis=1))
        pts = np.vstack([pts, goal])
        along = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        return pts[along <= self.config.lookahead]

    def _cost_to_go(self, entry: int | None) -> float:
        if entry is None or self.field is None:
            return float("inf")
        return float(self.field.cost_to_go[entry])
