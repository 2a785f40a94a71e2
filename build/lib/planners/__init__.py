"""Planners for sh_gym envs: SH-MPC, ellipsoid baselines, RL policies.

`planners.make(name, env, **config)` builds a registered planner; every planner
has the stable-baselines3 `predict(obs, state=None, episode_start=None,
deterministic=True) -> (action, state)` signature.
"""

from planners.registry import distinct, make, register, registered

register("sh-mpc", "planners.sh_mpc:make_sh_mpc")
register("sh-mpc-moving", "planners.sh_mpc:make_sh_mpc_moving")

__all__ = ["distinct", "make", "register", "registered"]

register("goal-seeker", "planners.greedy:make_goal_seeker")
register("ellipsoid-disjunctive", "planners.ellipsoid_mpc:make_ellipsoid_disjunctive")
register("ellipsoid-mpc", "planners.ellipsoid_mpc:make_ellipsoid_mpc")
register("ellipsoid-tangent", "planners.ellipsoid_mpc:make_ellipsoid_tangent")
register("halfspace-mpc", "planners.ellipsoid_mpc:make_ellipsoid_tangent")  # the name

register("ppo", "planners.rl.loading:make_ppo")
register("sac", "planners.rl.loading:make_sac")
