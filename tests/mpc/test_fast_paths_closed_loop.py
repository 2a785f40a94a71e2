"""SH-MPC's fast paths (compiled MPC, hot-started fit, numba erosion) fly like today's path.

The same observations through both planners give the same actions; a closed-loop episode
on NarrowGap with the simulator as the plant ends the same way. Slow: the first run on a
machine compiles the SH-MPC problem's C (about a minute), later runs load the cache.
"""

import gymnasium as gym
import numpy as np
import pytest

import planners
import sh_gym  # noqa: F401

OLD = {
    "solver.compiled": "off",
    "sh.fit_options": {"method": "working_set", "erosion_backend": "numpy"},
}


@pytest.mark.slow
def test_fast_paths_give_todays_actions_and_outcome():
    env = gym.make("ShGym/NarrowGap-v1")
    env.reset(seed=1)
    new = planners.make("sh-mpc", env, **{"solver.compiled": "blocking"})
    old = planners.make("sh-mpc", env, **OLD)
    assert set(new.solver.compiled_roles) == {"primary", "fallback", "g", "check"}
    assert old.solver.compiled_roles == [] and old.free_space.method.value == "working_set"
    obs, _ = env.reset(seed=1)
    diffs, done, info = [], False, {}
    while not done:
        a_new, _ = new.predict(obs)
        a_old, _ = old.predict(obs)
        diffs.append(float(np.max(np.abs(a_new - a_old))))
        obs, _, terminated, truncated, info = env.step(a_new)
        done = terminated or truncated
    assert info["is_success"] and not info["collision"]
    # Same fit (to the QP tolerance) and the same SQP on the same numbers: the actions agree.
    assert max(diffs) <= 1e-6, max(diffs)
    env.close()
