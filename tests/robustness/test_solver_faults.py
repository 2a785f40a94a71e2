"""Solver faults mid-flight, in the simulator (issue 15; replaces issue 9's start-at-rest cases).

The primary solver, its cold retry and Ipopt are disabled (`evaluation.faults`) at a
random step once SH-MPC flies at 1 m/s or more toward an obstacle within 2 m, on
NarrowGap, Window, Forest, Clutter and Corridor. The PyBullet drone is the plant. The
planner must then fly only checked commands (the last accepted plan, re-checked, which
ends at rest: `planners.mpc.fallback`), come to rest, and touch nothing. An exception
inside the planner mid-flight must be recorded (type, message, where) in the step record
and the CSV's `error` column, with the fallback's command still sent.
"""

from __future__ import annotations

import numpy as np
import pytest

import planners
from evaluation.faults import FaultKind, FaultSpec, faulty_factory
from evaluation.metrics import StuckRule
from evaluation.rollout import RolloutConfig, run_episode
from planners.mpc.fallback import Fallback
from planners.sh_mpc import make_sh_mpc

BUILT: dict[str, object] = {}


def _spy(name: str, factory):
    """Register `name` (once) so that the planner the rollout builds is kept in BUILT."""

    def make(env, **config):
        BUILT[name] = factory(env, **config)
        return BUILT[name]

    if name not in planners.registered():
        planners.register(name, make)
    return name


# The checked-braking guarantee is the static-world planner's (`sh-mpc-static`, the
# configuration of the issue-15 soak). The default `sh-mpc` also tracks moving obstacles:
# while it holds a moving track and braking now is not checked against that track's
# predictions, it escapes instead (not a checked command); `test_..._tracking_default`.
SOLVER_OFF = _spy(
    "test-sh-mpc-static+solver-off",
    faulty_factory("sh-mpc-static", FaultSpec(FaultKind.SOLVER_OFF)),
)
SOLVER_OFF_TRACKING = _spy(
    "test-sh-mpc+solver-off", faulty_factory("sh-mpc", FaultSpec(FaultKind.SOLVER_OFF))
)
CONFIG = RolloutConfig(time_limit_s=9.0, stuck=StuckRule(window_s=3.0), reuse=False)
CHECKED = {"newest", "planning"}

# (scenario, seed): NarrowGap 1 and Window 1 are cases where a plan without its braking
# segment (terminal="none") leads to unchecked stops after the solver dies.
CASES = [
    ("NarrowGap", 1),
    ("NarrowGap", 2),
    ("Window", 1),
    ("Forest", 1),
    ("Clutter", 0),
    ("Corridor", 0),
]


@pytest.mark.parametrize("scenario, seed", CASES)
def test_solver_disabled_at_speed_brakes_to_rest_on_checked_plans(scenario, seed):
    r = run_episode(scenario, SOLVER_OFF, seed=seed, config=CONFIG)
    planner = BUILT[SOLVER_OFF]
    k = planner.active_from
    assert k is not None, "the fault never switched on"
    assert np.linalg.norm(r.trajectory["vel"][k]) >= 1.0  # it was flying when it hit
    assert not r.collision and r.error == ""
    assert r.min_clearance_m > 0.0
    records = planner.records[k:]
    assert records and all(not rec.success for rec in records)
    assert all(rec.fallback in (Fallback.PLAN_TAIL.value, Fallback.STOP.value) for rec in records)
    # Every command after the fault was checked against a region, to rest:
    checked = [rec.info.get("fallback_checked") for rec in records]
    assert set(checked) <= CHECKED, checked
    assert np.linalg.norm(r.trajectory["vel"][-1]) < 0.05  # at rest
    assert r.region_violations == 0  # it flew inside the regions its commands were planned in


@pytest.mark.parametrize("scenario, seed", [("Corridor", 0), ("Forest", 1)])
def test_solver_disabled_at_speed_tracking_default(scenario, seed):
    r = run_episode(scenario, SOLVER_OFF_TRACKING, seed=seed, config=CONFIG)
    planner = BUILT[SOLVER_OFF_TRACKING]
    k = planner.active_from
    assert k is not None and np.linalg.norm(r.trajectory["vel"][k]) >= 1.0
    assert not r.collision and r.error == "" and r.min_clearance_m > 0.0
    records = planner.records[k:]
    assert records and all(not rec.success for rec in records)
    for rec in records:
        if rec.fallback == Fallback.ESCAPE.value:  # only for a held moving track
            assert rec.info.get("escape_reason") == "tracks"
        else:
            assert rec.fallback in (Fallback.PLAN_TAIL.value, Fallback.STOP.value)
            assert rec.info.get("fallback_checked") in CHECKED


class _Boom(RuntimeError):
    pass


def make_raising_after(env, **config):
    """SH-MPC whose region fit raises from its 25th step on (a coding bug mid-flight)."""
    planner = make_sh_mpc(env, **config)
    planner.sh_part.free_space = _BreaksAfter(planner.sh_part.free_space, 25)
    return planner


class _BreaksAfter:
    """The SH estimator, whose `fit_directions` raises after `n` calls."""

    def __init__(self, inner, n: int) -> None:
        self.inner, self.n, self.calls = inner, n, 0

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def fit_directions(self, *args, **kwargs):
        self.calls += 1
        if self.calls > self.n:
            raise _Boom("fit exploded")
        return self.inner.fit_directions(*args, **kwargs)


RAISING = _spy("test-sh-mpc-raising", make_raising_after)


def test_exception_in_predict_is_an_error_and_the_safe_command_is_sent():
    r = run_episode("NarrowGap", RAISING, seed=0, config=CONFIG)
    planner = BUILT[RAISING]
    rec = planner.records[25]
    assert rec.error.startswith("_Boom: fit exploded at ") and " in fit_directions" in rec.error
    assert "test_solver_faults.py" in rec.error
    assert r.error.startswith("planner error at step 25 (")
    assert "_Boom: fit exploded" in r.error
    assert np.linalg.norm(r.trajectory["vel"][25]) > 1.0  # mid-flight
    # the command is the last checked plan's, not a bare zero, and it brakes to rest
    assert rec.fallback == Fallback.PLAN_TAIL.value
    assert rec.info["fallback_checked"] in CHECKED
    assert np.linalg.norm(rec.command) > 0.5
    assert not r.collision and np.linalg.norm(r.trajectory["vel"][-1]) < 0.05
    errs = r.trajectory["planner_error"]
    assert errs[24] == "" and all(e for e in errs[25:])


class InfeasibleRegion:
    """SH-MPC fed a lidar that reads min range on every ray: an infeasible region."""

    def __init__(self, env, **config):
        self.inner = make_sh_mpc(env, **config)
        self.min_range = env.unwrapped.planner_interface().lidar.min_range

    def reset(self):
        self.inner.reset()

    @property
    def last_record(self):
        return self.inner.last_record

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        obs = dict(obs, lidar=np.full_like(obs["lidar"], self.min_range))
        return self.inner.predict(obs, state, episode_start, deterministic)


if "test-sh-mpc-infeasible-region" not in planners.registered():
    planners.register("test-sh-mpc-infeasible-region", InfeasibleRegion)


def test_infeasible_region_every_step_stops_without_escape():
    # all-min-range scans cost ~0.3-0.6 s per step in SH erosion (every ray meets every
    # point), so a short stuck window
    cfg = RolloutConfig(time_limit_s=4.0, stuck=StuckRule(window_s=1.0), reuse=False)
    r = run_episode("NarrowGap", "test-sh-mpc-infeasible-region", seed=0, config=cfg)
    assert r.error == "" and not r.collision and r.stuck
    assert set(r.trajectory["solver_status"]) == {"skipped"}
    assert np.allclose(r.trajectory["action"], 0.0)  # surrounded: no escape, so stop
