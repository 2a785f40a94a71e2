"""A map of what the drone has seen and a guide path through it (issue 18).

- `VoxelMap`: world-frame voxel occupancy over the flight volume, from the scans' hits.
- `GridSearch` / `cell_costs`: Dijkstra (`scipy.sparse.csgraph`) on the map inflated by the
  agent radius, unknown space free.
- `Guide`: both per episode, with the replanning rule (blocked, off the path, every k steps).
- `guided_local_goal`: the farthest guide-path point inside the current free region, the MPC
  planners' local goal when the guide is on (`planners.make("sh-mpc-guided", env)`).

Pure numpy/scipy; no simulator.
"""

from planners.guide.guide import Guide, GuideConfig, GuideStep
from planners.guide.local_goal import (
    GuidedGoal,
    carrot,
    guide_goal,
    guided_local_goal,
    ray_radius,
)
from planners.guide.search import CostField, GridSearch, cell_costs
from planners.guide.voxel_map import VoxelMap, VoxelMapConfig

__all__ = [
    "CostField",
    "GridSearch",
    "Guide",
    "GuideConfig",
    "GuideStep",
    "GuidedGoal",
    "VoxelMap",
    "VoxelMapConfig",
    "carrot",
    "cell_costs",
    "guide_goal",
    "guided_local_goal",
    "ray_radius",
]
