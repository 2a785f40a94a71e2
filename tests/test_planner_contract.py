"""The planner contract (planners.protocol), the nested configs (planners.config) and
`planners.make` on a fresh env, for every registered planner."""

import inspect

import gymnasium as gym
import numpy as np
import pytest

import planners
import sh_gym  # noqa: F401
from evaluation.rollout import RolloutConfig, clear_cache, run_episode
from planners.config import ConfigError
from planners.sh_mpc import SHMPCConfig

SB3_PARAMS = ["observation", "state", "episode_start", "deterministic"]
# The shipped planners (planners/__init__.py); other test modules register "test-*" helpers.
SHIPPED = [n for n in planners.registered() if not n.startswith("test-")]


@pytest.fixture(scope="module")
def fresh_env():
    env = gym.make("ShGym/NarrowGap-v1")
    yield env
    env.close()


def test_planner_interface_works_before_reset(fresh_env):
    pi = fresh_env.unwrapped.planner_interface()
    assert pi.lidar.directions.shape[1] == 3 and pi.agent_radius > 0 and pi.decision_dt > 0
    assert pi.closed_loop.tau > 0 and pi.action_scaling.v_max > 0
    assert pi.obstacles == () and np.all(np.isinf(pi.bounds_max))
    fresh_env.reset(seed=0)
    after = fresh_env.unwrapped.planner_interface()
    assert len(after.obstacles) > 0 and np.all(np.isfinite(after.bounds_max))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_registered_planner_conforms_and_builds_on_a_fresh_env(name):
    env = gym.make("ShGym/NarrowGap-v1")
    try:
        planner = planners.make(name, env)  # before any reset
        assert isinstance(planner, planners.Planner)
        params = list(inspect.signature(planner.predict).parameters)
        assert params == SB3_PARAMS
        sig = inspect.signature(planner.predict).parameters
        assert sig["state"].default is None and sig["episode_start"].default is None
        obs, _ = env.reset(seed=1)
        if hasattr(planner, "reset"):
            assert callable(planner.reset)
            planner.reset()
        for step in range(2):
            action, state = planner.predict(
                obs, state=None, episode_start=np.array([step == 0]), deterministic=True
            )
            assert state is None
            assert env.action_space.contains(np.asarray(action, dtype=np.float32))
            rec = getattr(planner, "last_record", None)
            assert rec is None or isinstance(rec, planners.StepRecord)
            if rec is not None:
                assert all(k.endswith("_ms") for k in rec.timings_ms())
                assert isinstance(rec.success, bool) and isinstance(rec.fallback, str)
                assert isinstance(rec.status, str) and isinstance(rec.error, str)
            obs, *_ = env.step(action)
    finally:
        env.close()


class OnlyPredict:
    """A user planner with nothing but `predict`: straight at the goal, slowly."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        g = np.asarray(observation["goal"], dtype=float)
        a = np.zeros(4, dtype=np.float32)
        a[:3] = 0.3 * g / max(np.linalg.norm(g), 1e-9)
        return a, state


def test_a_planner_with_only_predict_runs_through_the_harness():
    assert isinstance(OnlyPredict(), planners.Planner)
    planners.register("test-only-predict", lambda env: OnlyPredict())
    try:
        r = run_episode("Forest", "test-only-predict", 0, RolloutConfig(time_limit_s=1.0))
    finally:
        clear_cache()
        planners.registry._REGISTRY.pop("test-only-predict")
    assert r.steps == 10
    assert r.solver_failures == 0 and r.fallbacks == 0
    assert not any(k.startswith("stage_") for k in r.trajectory)


def test_harness_reads_the_record_fields():
    rec = planners.StepRecord(success=False, fallback="stop", status="x")
    assert rec.solver_failed and rec.fell_back and rec.timings_ms() == {}
    assert not planners.StepRecord().fell_back and not planners.StepRecord().solver_failed


# ---- configs ---------------------------------------------------------------------------


def test_dotted_and_nested_overrides_agree_and_merge():
    a = planners.config_of("sh-mpc", **{"sh.order": 6, "mpc.horizon": 3.0})
    b = planners.config_of("sh-mpc", sh={"order": 6}, mpc={"horizon": 3.0})
    c = planners.config_of("sh-mpc", sh={"order": 6}, **{"mpc.horizon": 3.0})
    assert a == b == c and a.sh.order == 6 and a.mpc.horizon == 3.0
    assert a.sh.eps == SHMPCConfig().sh.eps and a.mpc.steps == SHMPCConfig().mpc.steps
    merged = planners.config_of("sh-mpc", sh={"order": 6}, **{"sh.eps": 2e-3})
    assert merged.sh.order == 6 and merged.sh.eps == 2e-3


def test_make_applies_overrides(fresh_env):
    p = planners.make("sh-mpc", fresh_env, **{"sh.order": 6})
    assert p.config.sh.order == 6 and p.sh_constraint.order == 6


@pytest.mark.parametrize("key", ["order", "sh.ordr", "mpc.horizon.x", "nope"])
def test_unknown_keys_raise_listing_the_valid_ones(key):
    with pytest.raises(ConfigError) as err:
        planners.config_of("sh-mpc", **{key: 6})
    msg = str(err.value)
    assert isinstance(err.value, ValueError)
    assert "valid keys" in msg and "sh.order" in msg and "mpc.horizon" in msg
    if key == "order":
        assert "did you mean sh.order" in msg


def test_a_section_needs_a_mapping():
    with pytest.raises(ConfigError, match="section"):
        planners.config_of("sh-mpc", sh=6)


def test_the_moving_variant_is_a_preset():
    assert planners.config_of("sh-mpc-moving").moving.speed == 0.8
    assert planners.config_of("sh-mpc").moving.speed == 0.0
    moving = {k.name: k.default for k in planners.describe("sh-mpc-moving")}
    assert moving["moving.speed"] == 0.8
    assert planners.config_of("sh-mpc-moving", **{"moving.speed": 0.5}).moving.speed == 0.5


@pytest.mark.parametrize("name", SHIPPED)
def test_describe_lists_every_field_with_unit_default_and_doc(name):
    knobs = planners.describe(name)
    cfg = planners.config_of(name)
    if cfg is None:
        assert knobs == []
        return
    names = [k.name for k in knobs]
    assert len(names) == len(set(names)) > 0
    for k in knobs:
        assert k.doc and isinstance(k.unit, str), k
        value = cfg
        for part in k.name.split("."):
            value = getattr(value, part)
        assert getattr(value, "value", value) == k.default, k.name
        planners.config_of(name, **{k.name: value})  # every listed key is accepted


def test_describe_units():
    units = {k.name: k.unit for k in planners.describe("sh-mpc")}
    assert units["mpc.horizon"] == "s" and units["sh.region_radius"] == "m"
    assert units["moving.speed"] == "m/s" and units["sh.order"] == ""
