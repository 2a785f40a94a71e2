"""Planners for sh_gym envs: SH-MPC, ellipsoid baselines, RL policies.

`planners.make(name, env, **overrides)` builds a registered planner (on a fresh or a
reset env); overrides are nested dicts or dotted keys of its config
(`planners.describe(name)` lists every field with unit, default and doc). Every planner
is a `planners.Planner`: the stable-baselines3 `predict(obs, state=None,
episode_start=None, deterministic=True) -> (action, state)`, with optional `reset()`
and `last_record` (a `planners.StepRecord`); see `planners.protocol`.
"""

from planners.config import ConfigError, Knob
from planners.protocol import Planner, StepRecord
from planners.registry import config_of, describe, distinct, make, register, registered

__all__ = [
    "ConfigError",
    "Knob",
    "Planner",
    "StepRecord",
    "config_of",
    "describe",
    "distinct",
    "make",
    "register",
    "registered",
]

# SH-MPC: the static SH region plus lidar tracks of moving obstacles (issue 17): one
# default for static and moving scenes.
register("sh-mpc", "planners.sh_mpc:make_sh_mpc", config="planners.sh_mpc:SHMPCConfig")
# Ablations and variants, as documented presets of the registered planner:
# the paper's static-world planner (no tracks; the default before issue 17),
register(
    "sh-mpc-static",
    "planners.sh_mpc:make_sh_mpc",
    config="planners.sh_mpc:SHMPCConfig",
    preset={"tracks.enabled": False},
)
# fixed moving-obstacle margins for obstacles up to 0.8 m/s (the built-in Dynamic
# scenario's default top speed) instead of tracks,
register(
    "sh-mpc-moving",
    "planners.sh_mpc:make_sh_mpc",
    config="planners.sh_mpc:SHMPCConfig",
    preset={"moving.speed": 0.8, "tracks.enabled": False},
)
# the voxel map and guide path picking the local goal (issue 18),
register(
    "sh-mpc-guided",
    "planners.sh_mpc:make_sh_mpc",
    config="planners.sh_mpc:SHMPCConfig",
    preset={"guide.enabled": True},
)
# the default's former name (kept so that earlier sweeps and scripts still run), and the
# same planner fed the env's true obstacle positions and velocities (the tracker's bound).
register("sh-mpc-tracking", "planners.sh_mpc:make_sh_mpc", config="planners.sh_mpc:SHMPCConfig")
register(
    "sh-mpc-tracking-truth",
    "planners.sh_mpc:make_sh_mpc",
    config="planners.sh_mpc:SHMPCConfig",
    preset={"tracks.enabled": True, "tracks.source": "truth"},
)
register(
    "goal-seeker", "planners.greedy:make_goal_seeker", config="planners.greedy:GoalSeekerConfig"
)
_ELL = "planners.ellipsoid_mpc:"
register(
    "ellipsoid-disjunctive",
    _ELL + "make_ellipsoid_disjunctive",
    config=_ELL + "DisjunctiveMPCConfig",
)
register("ellipsoid-mpc", _ELL + "make_ellipsoid_mpc", config=_ELL + "EllipsoidMPCConfig")
register("ellipsoid-tangent", _ELL + "make_ellipsoid_tangent", config=_ELL + "EllipsoidMPCConfig")
# the name for the tangent baseline
register("halfspace-mpc", _ELL + "make_ellipsoid_tangent", config=_ELL + "EllipsoidMPCConfig")
# Safe flight corridors (Liu et al. 2017) via pydecomp: needs the `sfc` extra.
register("sfc-mpc", "planners.sfc_mpc:make_sfc_mpc", config="planners.sfc_mpc:SFCMPCConfig")

register("ppo", "planners.rl.loading:make_ppo")
register("sac", "planners.rl.loading:make_sac")
# The shipped RL policies behind the SH safety shield (issue 20, `planners.shield`).
_SHIELD = "planners.shield.shield:"
register(
    "ppo+shield",
    _SHIELD + "make_ppo_shield",
    config="planners.shield:ShieldConfig",
    doc="the shipped PPO policy behind the SH safety shield (planners.shield)",
)
register(
    "sac+shield",
    _SHIELD + "make_sac_shield",
    config="planners.shield:ShieldConfig",
    doc="the shipped SAC policy behind the SH safety shield (planners.shield)",
)
