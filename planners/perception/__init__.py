"""The perception stage: one pass per decision step from an observation to plain data.

A planner step, as a block diagram (each arrow plain data):

    obs --> Perception.perceive --> Percept --> constraints + cost --> solve --> fallback --> action
            (state, goal, world-aligned      (each factory's numeric     (MPC)    (plan tail,
             cloud, then every part:          parameters, the local                stop, escape)
             SH region + status, free         goal and the escape are
             distances, ellipsoids, ...)      pure functions of it)

`Perception` holds the parts (objects with `name`, `reset()` and `__call__(percept) ->
value`) and is the only per-episode perception state: `reset()` clears every part. Each
step `perceive(obs, ...)` builds the `Percept` (`planners.mpc.constraints.StepContext`)
once; every part's output lands in `percept.parts[name]`, and everything downstream
(constraint factories, the local goal, the escape) reads that same object, so nothing
depends on call order and nothing keeps a hidden copy. Further parts plug in as more
entries of `parts`: "tracks" (`planners.perception.tracks`: lidar clusters tracked by a
constant-velocity Kalman filter, each classified static or moving; or the env's truth
for the upper bound). `Perception.last_part_ms` holds each part's latency (ms), which
the MPC planners copy into `record.info["perception_ms"]`.

Non-finite lidar ranges are *unknown* rays (`sh_gym.contract.ray_known`): counted in
`percept.n_unknown_rays`, dropped by the SH fit, free distance 0 along them.
"""

from planners.perception.stage import Percept, Perception, PerceptionPart, perceive_scan

__all__ = ["Percept", "Perception", "PerceptionPart", "perceive_scan"]
