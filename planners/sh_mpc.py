"""SH-MPC: receding-horizon MPC inside the spherical-harmonic free space (Patrick & Bakolas).

Each decision step: lidar cloud (drone-centred, world-aligned axes) -> SH
free-space fit (`planners.sh.SHFreeSpace`, default order 4, radius of concern
v_max * horizon + agent radius, geometric erosion by the agent radius plus the
angular margin) -> MPC with the star-convex constraint at knots and
intermediate samples (`planners.mpc.sh_constraint`) -> first input as action.

    planner = planners.make("sh-mpc", env, horizon=2.0, steps=4, solver="sqp")
    action, _ = planner.predict(obs)
    planner.last_record.solve_ms, planner.last_record.fallback
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.mpc.planner import MPCPlannerConfig, RecedingHorizonPlanner
from planners.mpc.sh_constraint import SHConstraint


@dataclass(frozen=True)
class SHMPCConfig(MPCPlannerConfig):
    """SH-MPC settings: the common MPC fields (see `MPCPlannerConfig`) plus

    sh_order: SH degree L. region_radius: radius of concern (m); None means
    v_max * horizon + agent radius. eps: smoothing length of the constraint's
    direction (m). fit_options: extra keyword arguments for `SHFreeSpace`
    (e.g. {"margin_scale": 1.0, "solver": "daqp"}), as a tuple of (key, value)
    pairs or a dict.
    """

    sh_order: int = 4
    region_radius: float | None = None
    eps: float = 1e-3
    fit_options: Any = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        if int(self.sh_order) != self.sh_order or self.sh_order < 0:
            raise ValueError(f"sh_order must be a non-negative integer, got {self.sh_order!r}")
        if self.region_radius is not None and not self.region_radius > 0:
            raise ValueError(f"region_radius must be > 0 m, got {self.region_radius!r}")
        if not (np.isfinite(self.eps) and self.eps > 0):
            raise ValueError(f"eps must be > 0 m, got {self.eps!r}")
        opts = dict(self.fit_options)
        object.__setattr__(self, "fit_options", tuple(sorted(opts.items())))


class SHMPCPlanner(RecedingHorizonPlanner):
    """SH-MPC policy; `predict`/`reset`/`records`/`last_record` from `RecedingHorizonPlanner`.

    `free_space` is the `SHFreeSpace` estimator; `last_region` the latest `SHRegion`
    (drone-centred, world-aligned), fitted at the position in `last_record.plan`'s step.
    """

    def __init__(self, interface: Any, config: SHMPCConfig | None = None) -> None:
        from planners.sh import SHFreeSpace, radius_of_concern

        config = SHMPCConfig() if config is None else config
        v_max = float(interface.action_scaling.v_max)
        r_agent = float(interface.agent_radius)
        radius = config.region_radius
        if radius is None:
            radius = radius_of_concern(v_max, config.horizon, r_agent)
        self.free_space = SHFreeSpace(
            order=config.sh_order, radius=radius, agent_radius=r_agent, **dict(config.fit_options)
        )
        self.sh_constraint = SHConstraint(
            config.sh_order, lambda points, ctx: self.free_space.fit(points), eps=config.eps
        )
        super().__init__(interface, config, [self.sh_constraint])

    @property
    def last_region(self):
        return self.sh_constraint.last_region


def make_sh_mpc(env: Any, **config: Any) -> SHMPCPlanner:
    """Factory registered as "sh-mpc": reads `env.unwrapped.planner_interface()` only."""
    return SHMPCPlanner(env.unwrapped.planner_interface(), SHMPCConfig(**config))
