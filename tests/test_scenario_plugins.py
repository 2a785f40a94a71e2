"""Scenario generators from outside the package: `sh_gym.register_scenario` and import paths."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import sh_gym
from sh_gym.registration import import_generator
from sh_gym.scenarios import SCENARIOS, ScenarioError, ScenarioGenerator, scenario_names

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "examples" / "plugin" / "src"))
from shgym_example_plugin.room import ROOM, RoomParams, build_room  # noqa: E402


@pytest.fixture(autouse=True)
def _unregister_plugins():
    """Leave the scenario registry and Gymnasium's as each test found them: a plug-in
    registered here must not leak into other modules' tests (test_scenarios lists the
    built-in names)."""
    names, ids = set(SCENARIOS), set(gym.registry)
    yield
    for name in set(SCENARIOS) - names:
        del SCENARIOS[name]
    for env_id in set(gym.registry) - ids:
        del gym.registry[env_id]


def test_register_scenario_gives_a_gym_id_with_validated_parameters():
    assert sh_gym.register_scenario(ROOM) == "ShGym/Room-v1"
    assert sh_gym.register_scenario(ROOM) == "ShGym/Room-v1"  # the same object again: no-op
    assert "Room" in scenario_names()
    env = gym.make("ShGym/Room-v1", n_pillars=2, width=4.0)
    try:
        a = env.reset(seed=5)[0]["goal"]
        b = env.reset(seed=5)[0]["goal"]
        np.testing.assert_array_equal(a, b)
        assert len(env.unwrapped.spec_scenario.obstacles) == 2
    finally:
        env.close()
    with pytest.raises(ScenarioError, match="widht"):
        gym.make("ShGym/Room-v1", widht=4.0)


def test_names_cannot_be_taken_and_only_generators_register():
    fake = ScenarioGenerator("NarrowGap", RoomParams, build_room)
    with pytest.raises(ScenarioError, match="built-in"):
        sh_gym.register_scenario(fake)
    with pytest.raises(ScenarioError, match="ScenarioGenerator"):
        sh_gym.register_scenario(build_room)
    assert SCENARIOS["NarrowGap"] is not fake
    with pytest.raises(ScenarioError, match="cannot import"):
        import_generator("no_such_pkg.mod:GEN")
    assert import_generator("shgym_example_plugin.room:ROOM") is ROOM
