"""Solver faults for a whole episode (issue 9), through `evaluation.rollout.run_episode`.

SH-MPC on NarrowGap with its solver made to fail on every step (iteration limit 1 with
the retry and Ipopt fallbacks on, and every attempt then marked failed), with a
corrupt warm start (NaN/huge guesses and duals), after a few good steps (so the last
plan's tail is replayed), and with an infeasible region every step. Each episode must
end as `stuck` or `timeout` with no exception and no collision.
"""

from __future__ import annotations

import numpy as np
import pytest

import planners
from evaluation.metrics import StuckRule
from evaluation.rollout import RolloutConfig, run_episode
from planners.mpc.fallback import Fallback
from planners.sh_mpc import make_sh_mpc

FAILING = {"solver.max_iter": 1, "solver.fallback_ipopt": True, "solver.retry_cold": True}


def _force_failure(planner, after: int = 0):
    """Every solver attempt from step `after` on reports failure (the solves still run)."""
    solve, calls = planner.solver.solve, [0]

    def failing(*args, **kwargs):
        attempts = solve(*args, **kwargs)
        calls[0] += 1
        if calls[0] > after:
            for a in attempts:
                a.success = False
        return attempts

    planner.solver.solve = failing
    return planner


def make_always_failing(env, **config):
    return _force_failure(make_sh_mpc(env, planners.config_of("sh-mpc", **{**FAILING, **config})))


def make_failing_after_5(env, **config):
    return _force_failure(make_sh_mpc(env, planners.config_of("sh-mpc", **config)), after=5)


def make_corrupt_warm_start(env, **config):
    planner = make_sh_mpc(env, planners.config_of("sh-mpc", **{**FAILING, **config}))
    guess = planner._guess

    def corrupt(mem, x0, goal, t_now):
        g = guess(mem, x0, goal, t_now)
        mem.lam_x = None if mem.lam_x is None else np.full_like(mem.lam_x, np.nan)
        mem.lam_g = None if mem.lam_g is None else np.full_like(mem.lam_g, 1e12)
        g = np.array(g, dtype=float)
        g[0, 0] = np.nan
        g[1:] = 1e6
        return g

    planner._guess = corrupt
    return _force_failure(planner)


class InfeasibleRegion:
    """SH-MPC fed a lidar that reads min range on every ray: an infeasible region."""

    def __init__(self, env, **config):
        self.inner = make_sh_mpc(env, planners.config_of("sh-mpc", **config))
        self.min_range = env.unwrapped.planner_interface().lidar.min_range

    def reset(self):
        self.inner.reset()

    @property
    def last_record(self):
        return self.inner.last_record

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = dict(obs, lidar=np.full_like(obs["lidar"], self.min_range))
        return self.inner.predict(obs, state, episode_start, deterministic)


FACTORIES = {
    "test-sh-mpc-always-failing": make_always_failing,
    "test-sh-mpc-failing-after-5": make_failing_after_5,
    "test-sh-mpc-corrupt-warm-start": make_corrupt_warm_start,
    "test-sh-mpc-infeasible-region": InfeasibleRegion,
}
for _name, _factory in FACTORIES.items():
    if _name not in planners.registered():
        planners.register(_name, _factory)

CONFIG = RolloutConfig(time_limit_s=4.0, stuck=StuckRule(window_s=2.0), reuse=False)


@pytest.mark.parametrize("name", FACTORIES)
def test_whole_episode_of_solver_failures_ends_stuck_or_timeout(name):
    # all-min-range scans cost ~0.3-0.6 s per step in SH erosion (every ray meets every
    # point), so that case gets a shorter stuck window
    slow = name == "test-sh-mpc-infeasible-region"
    cfg = RolloutConfig(time_limit_s=4.0, stuck=StuckRule(window_s=1.0), reuse=False)
    r = run_episode("NarrowGap", name, seed=0, config=cfg if slow else CONFIG)
    assert r.error == ""
    assert not r.collision and not r.success
    assert r.stuck or r.timeout
    assert r.min_clearance_m > 0.0
    actions = r.trajectory["action"]
    assert np.all(np.isfinite(actions)) and np.all(np.abs(actions) <= 1.0)
    status = r.trajectory["solver_status"]
    if name == "test-sh-mpc-failing-after-5":
        assert r.solver_failures == r.steps - 5
        assert r.fallbacks >= r.steps - 5
        assert any("Solve_Succeeded" in s for s in status[:5])
    elif name == "test-sh-mpc-infeasible-region":
        assert r.fallbacks == r.steps and set(status) == {"skipped"}
        assert np.allclose(actions, 0.0)  # surrounded: no escape, so stop
    else:
        assert r.solver_failures == r.steps and r.fallbacks == r.steps
        assert all(" | " in s for s in status)  # the retry/Ipopt attempts ran and are recorded


def test_failing_after_5_replays_the_plan_tail_then_stops():
    env_planner = {}

    def spy(env, **config):
        env_planner["p"] = make_failing_after_5(env, **config)
        return env_planner["p"]

    if "test-spy-failing-after-5" not in planners.registered():
        planners.register("test-spy-failing-after-5", lambda env, **c: spy(env, **c))
    r = run_episode("NarrowGap", "test-spy-failing-after-5", seed=0, config=CONFIG)
    assert not r.collision
    fb = [rec.fallback for rec in env_planner["p"].records]
    assert fb[5] == Fallback.PLAN_TAIL.value
    assert fb[-1] == Fallback.STOP.value
    # the tail runs out (horizon 2 s = 20 steps) and every step after it is a stop
    first_stop = fb.index(Fallback.STOP.value)
    assert 5 < first_stop <= 26 and set(fb[first_stop:]) == {Fallback.STOP.value}
