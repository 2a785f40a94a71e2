"""Forest seed 6's scene, started at rest where the braking-room run stopped (1.84, -0.16, 1.48)."""

import gymnasium as gym

import sh_gym  # noqa: F401  (registers the envs)
from evaluation.rollout import RolloutConfig, run_episode
from sh_gym.scenarios.loader import scenario_to_dict

env = gym.make("ShGym/Forest-v1")
env.reset(seed=6)
d = scenario_to_dict(env.unwrapped.spec_scenario)
env.close()
d["start"]["position"] = [1.84, -0.16, 1.48]
d["name"] = "forest6_stuck"
for planner, kw in [
    ("sfc-mpc", {}),
    ("sfc-mpc", {"sfc.margin_scale": 0.0}),
    ("sfc-mpc", {"sfc.braking_time": 0.0, "sfc.margin_scale": 0.0}),
    ("sh-mpc", {}),
    ("ellipsoid-mpc", {}),
]:
    res = run_episode(d, planner, seed=0, config=RolloutConfig(planner_config=kw))
    r = res.row()
    print(
        planner,
        kw,
        {
            k: r[k]
            for k in (
                "success",
                "collision",
                "stuck",
                "steps",
                "path_length_m",
                "min_clearance_m",
                "solver_failures",
            )
        },
        flush=True,
    )
