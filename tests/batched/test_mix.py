"""`ScenarioMix`: per-world scenarios drawn by seed, weights honoured, bad input named."""

from __future__ import annotations

import numpy as np
import pytest

from sh_gym.batched.mix import ScenarioMix
from sh_gym.batched.vector_env import DroneNavVectorEnv
from sh_gym.scenarios.motion import ScenarioError
from sh_gym.sim.lidar import LidarConfig

FIVE = ("Forest", "Clutter", "NarrowGap", "Window", "Corridor")
SMALL_LIDAR = LidarConfig(n_rays=32)


def worlds(env):
    return [(s.name, s.start_position, s.goal_position, s.obstacles) for s in env.specs]


def test_same_seed_draws_the_same_worlds_and_another_seed_others():
    kw = dict(lidar=SMALL_LIDAR, autoreset_mode="same_step")
    a = DroneNavVectorEnv(12, ScenarioMix(FIVE), **kw)
    b = DroneNavVectorEnv(12, ScenarioMix(FIVE), **kw)
    a.reset(seed=7)
    b.reset(seed=7)
    assert worlds(a) == worlds(b)
    assert np.array_equal(a.scenario_index, b.scenario_index)
    assert [a.scenario_names[k] for k in a.scenario_index] == [s.name for s in a.specs]
    assert len(set(a.scenario_index.tolist())) >= 3  # a mix, not one scenario
    # the episodes after the first (autoresets) are drawn alike too
    act = np.zeros((12, 4))
    act[:, 0] = 1.0
    for _ in range(40):
        a.step(act)
        b.step(act)
    assert worlds(a) == worlds(b)
    b.reset(seed=8)
    assert worlds(a) != worlds(b)


def test_a_one_name_mix_is_the_scenario_itself():
    mixed = DroneNavVectorEnv(4, ScenarioMix(("Forest",)), lidar=SMALL_LIDAR)
    plain = DroneNavVectorEnv(4, "Forest", lidar=SMALL_LIDAR)
    mixed.reset(seed=3)
    plain.reset(seed=3)
    assert worlds(mixed) == worlds(plain)


def test_weights_and_a_curriculum_stage():
    env = DroneNavVectorEnv(
        32, ScenarioMix(("Forest", "Window"), weights=(0, 1)), lidar=SMALL_LIDAR
    )
    env.reset(seed=0)
    assert {s.name for s in env.specs} == {"Window"}
    env.set_scenario_mix(env.scenario_mix.with_weights((1, 0)))
    env.reset(seed=0)
    assert {s.name for s in env.specs} == {"Forest"} and env.scenario_mix.weights == (1.0, 0.0)
    with pytest.raises(ValueError, match="ScenarioMix over"):
        env.set_scenario_mix(ScenarioMix(("Forest", "Clutter")))


def test_params_reach_the_generator():
    mix = ScenarioMix(("NarrowGap",), params={"NarrowGap": {"gap_width": 0.9}})
    env = DroneNavVectorEnv(2, mix, lidar=SMALL_LIDAR)
    env.reset(seed=0)
    ref = DroneNavVectorEnv(2, "NarrowGap", lidar=SMALL_LIDAR, gap_width=0.9)
    ref.reset(seed=0)
    assert worlds(env) == worlds(ref)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"names": ("Forest", "Nope")}, "unknown.*valid names"),
        ({"names": ()}, "at least one"),
        ({"names": ("Forest", "Forest")}, "repeat"),
        ({"names": ("Forest", "Window"), "weights": (1,)}, "weights"),
        ({"names": ("Forest", "Window"), "weights": (0, 0)}, "weights"),
        ({"names": ("Forest", "Window"), "weights": (-1, 2)}, "weights"),
        ({"names": ("Forest",), "params": {"Window": {}}}, "params"),
    ],
)
def test_bad_mix_is_a_clear_error(kwargs, match):
    with pytest.raises(ScenarioError, match=match):
        ScenarioMix(**kwargs)
    assert issubclass(ScenarioError, ValueError)


def test_scenario_parameters_beside_a_mix_are_refused():
    with pytest.raises(TypeError, match="ScenarioMix.params"):
        DroneNavVectorEnv(2, ScenarioMix(("Forest",)), density=0.1)
