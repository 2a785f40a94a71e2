"""sh_gym: Gymnasium drone environments on PyBullet with a 3D lidar and obstacle scenarios.

`import sh_gym` registers the Gymnasium ids below; no simulator is loaded until
`gym.make` (string entry points, and nothing here imports PyBullet):

- `ShGym/<Name>-v0` for every built-in scenario (`sh_gym.scenarios.scenario_names()`:
  NarrowGap, Corridor, Window, Forest, Clutter, BugTrap, Dynamic); the generator's
  parameters are `gym.make` kwargs, e.g. `gym.make("ShGym/NarrowGap-v0", gap_width=0.8)`.
- `ShGym/Scenario-v0` with `scenario=` a JSON file path or an equivalent dict
  (default: the bundled `two_boxes.json` example).

Scenario generators from other packages: `sh_gym.register_scenario(generator)` (or an
entry point in the group `sh_gym.scenarios`, loaded here) adds `ShGym/<Name>-v0`; see
`sh_gym.registration`.

The episode time limit is each scenario's `time_limit` (s), applied by the env
itself (see `DroneNavEnv`), so the ids carry `max_episode_steps=None`.
"""

from importlib import resources

import gymnasium as gym

from sh_gym.scenarios import scenario_names

__version__ = "0.1.0"

ENTRY_POINT = "sh_gym.envs.drone_env:DroneNavEnv"
EXAMPLE_SCENARIO = str(resources.files("sh_gym.scenarios") / "files" / "two_boxes.json")


def _load_plugins() -> list[str]:
    from sh_gym.registration import load_scenario_plugins

    return load_scenario_plugins()


def _register_all() -> list[str]:
    ids = []
    for name in scenario_names():
        env_id = f"ShGym/{name}-v0"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs={"scenario": name})
        ids.append(env_id)
    if "ShGym/Scenario-v0" not in gym.registry:
        gym.register(
            id="ShGym/Scenario-v0",
            entry_point=ENTRY_POINT,
            kwargs={"scenario": EXAMPLE_SCENARIO},
        )
    ids.append("ShGym/Scenario-v0")
    return ids


ENV_IDS: tuple[str, ...] = tuple(_register_all())

# after the built-ins, so a plug-in cannot take their names
from sh_gym.registration import register_scenario as register_scenario  # noqa: E402

PLUGIN_SCENARIOS: tuple[str, ...] = tuple(_load_plugins())
