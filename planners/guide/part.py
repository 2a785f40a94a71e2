"""The guide as a perception part: `percept.parts["guide"]` is the step's `GuideStep`.

`GuidePart` owns the per-episode `Guide` (map, search, replanning state); `reset()` clears it.
It reads the percept's drone position, world-aligned cloud, hits and goal, and the flight
volume from the planner interface (plain data); see `planners.perception`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from planners.guide.guide import Guide, GuideConfig, GuideStep

if TYPE_CHECKING:
    from planners.mpc.constraints import StepContext


class GuidePart:
    """Perception part "guide": one `Guide.step` per step (map update, path, replans).

    agent_radius (m), config (`GuideConfig`), bounds_margin and inflation_margin (m): see
    `Guide`.
    """

    def __init__(
        self,
        agent_radius: float,
        config: GuideConfig,
        bounds_margin: float,
        inflation_margin: float,
        name: str = "guide",
    ) -> None:
        self.name = name
        self.guide = Guide(agent_radius, config, bounds_margin, inflation_margin)

    def reset(self) -> None:
        """Forget the map and the path (episode start)."""
        self.guide.reset()

    def __call__(self, percept: StepContext) -> GuideStep:
        iface = percept.interface
        return self.guide.step(
            percept.x0[:3],
            percept.points,
            percept.hits,
            percept.goal,
            iface.bounds_min,
            iface.bounds_max,
        )
