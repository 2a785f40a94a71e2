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

from planners.config import knob
from planners.guide.search import CONNECTIVITY, CostField, GridSearch, cell_costs
from planners.guide.voxel_map import VoxelMap, VoxelMapConfig

__all__ = ["Guide", "GuideConfig", "GuideStep"]


@dataclass(frozen=True)
class GuideConfig:
    """The voxel map and guide path (issue 18), a planner config section (`guide`).

    enabled: keep the map and take the MPC's local goal from the guide path (`sh-mpc-guided`
    is `sh-mpc` with guide.enabled). resolution: voxel edge (m). carve: rays carve free space
    (`VoxelMapConfig`). inflated_cost, clearance (m), proximity_weight: the search's cell
    costs (`planners.guide.search.cell_costs`; the inflation is the agent radius plus the
    planner's margins.safety, the bounds strip its margins.bounds). replan_every: search
    again at least every this many steps; new hits that block the path trigger a search
    sooner. connectivity: lattice neighbours. min_reach (m), carrot (m): when the last path
    point inside the region is closer than min_reach, aim at the path point `carrot` along
    the path (`planners.guide.local_goal`). lookahead (m): path points farther along the
    path are not handed out (no region reaches that far).
    """

    enabled: bool = knob(False, "-", "voxel map + guide path pick the local goal")
    resolution: float = knob(0.2, "m", "voxel edge of the map and the search grid")
    carve: bool = knob(False, "-", "rays carve free space in the map (counts per cell)")
    inflated_cost: float = knob(25.0, "", "cost of a cell within the agent's inflation")
    clearance: float = knob(0.8, "m", "paths keep this far from walls where they can")
    proximity_weight: float = knob(1.0, "", "weight of the clearance term in the cell cost")
    replan_every: int = knob(20, "steps", "search again at least this often")
    lookahead: float = knob(8.0, "m", "path handed out up to this far along it")
    connectivity: int = knob(10, "", "lattice neighbours: 6, 10, 18 or 26")
    min_reach: float = knob(0.5, "m", "nearer than this, the path point is too close to aim at")
    carrot: float = knob(1.0, "m", "then aim at the path point this far along the path")

    def __post_init__(self) -> None:
        self.map_config()  # validates resolution
        for name in ("clearance", "proximity_weight", "min_reach", "carrot"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"guide.{name} must be >= 0, got {v!r}")
        if not (np.isfinite(self.inflated_cost) and self.inflated_cost >= 1):
            raise ValueError(f"guide.inflated_cost must be >= 1, got {self.inflated_cost!r}")
        if int(self.replan_every) != self.replan_every or self.replan_every < 1:
            raise ValueError(
                f"guide.replan_every must be a positive integer, got {self.replan_every!r}"
            )
        if self.connectivity not in CONNECTIVITY:
            raise ValueError(
                f"guide.connectivity must be one of {CONNECTIVITY}, got {self.connectivity!r}"
            )
        if not (np.isfinite(self.lookahead) and self.lookahead > 0):
            raise ValueError(f"guide.lookahead must be > 0 m, got {self.lookahead!r}")

    def map_config(self) -> VoxelMapConfig:
        return VoxelMapConfig(resolution=self.resolution, carve=self.carve)


@dataclass
class GuideStep:
    """One step's guide output. path: (m, 3) world points (m), the drone's entry cell's
    centre first and the goal last ((0, 3) when the goal is unreachable on the map).
    replanned: a search ran this step; reason: why ("first", "periodic", "blocked",
    "off-path", "volume", "goal", or ""). map_ms / search_ms: wall time of the map update
    and of the search plus path walk (ms); cpu_ms: both in this thread's CPU time (ms).
    new_occupied: cells the scan turned occupied."""

    path: np.ndarray
    replanned: bool = False
    reason: str = ""
    map_ms: float = 0.0
    search_ms: float = 0.0
    cpu_ms: float = 0.0
    new_occupied: int = 0
    info: dict = field(default_factory=dict)


class Guide:
    """Map plus guide path for one episode (see the module docstring).

    agent_radius (m): the drone's radius; inflation_margin (m): the map is inflated by the
    radius plus this; bounds_margin (m): how far inside the flight bounds the drone must stay
    beyond its radius (the planner's margins.safety and margins.bounds).
    """

    def __init__(
        self,
        agent_radius: float,
        config: GuideConfig | None = None,
        bounds_margin: float = 0.05,
        inflation_margin: float = 0.05,
    ) -> None:
        self.config = GuideConfig() if config is None else config
        self.agent_radius = float(agent_radius)
        self.bounds_margin = float(bounds_margin)
        self.inflation_margin = float(inflation_margin)
        self.map: VoxelMap | None = None
        self._search: GridSearch | None = None
        self.reset()

    @property
    def inflation(self) -> float:
        return self.agent_radius + self.inflation_margin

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
        t0, c0 = time.perf_counter(), time.thread_time()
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
            1e3 * (time.thread_time() - c0),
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
