"""Forest seed 6's scene, started at rest where the braking-room run stopped (1.84, -0.16, 1.48)."""

import gymnasium as gym, numpy as np, sh_gym
from sh_gym.scenarios.loader import scenario_to_dict
from evaluation.rollout import run_episode, RolloutConfig

env = gym.make("ShGym/Forest-v1")
env.reset(seed=6)
d = scenario_to_dict(env.unwrapped.spec_scenario)
env.close()
d["start"]["position"] = [1.84, -0.16, 1.48]
d["name"] = "forest6_stuck"
for planner, kw in [
    ("sfc-mpc", {}),
    ("sfc-mpc", {"sfc.braking_time": 0.0}),
    ("sh-mpc", {}),
    ("ellipsoid-mpc", {}),
]:
    res = run_episode(d, planner, seed=0, config=RolloutConfig(planner_config=kw))
    r = res.row()
    tr = res.trajectory
    pos = np.asarray(tr["position"]) if isinstance(tr, dict) and "position" in tr else None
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
