"""sh_gym: Gymnasium drone environments on PyBullet with a 3D lidar and obstacle scenarios.

`import sh_gym` registers the Gymnasium ids below; no simulator is loaded until
`gym.make` (string entry points, and nothing here imports PyBullet):

- `ShGym/<Name>-v0` for every built-in scenario (`sh_gym.scenarios.scenario_names()`:
  NarrowGap, Corridor, Window, Forest, Clutter, BugTrap, Dynamic); the generator's
  parameters are `gym.make` kwargs, e.g. `gym.make("ShGym/NarrowGap-v0", gap_width=0.8)`.
- `ShGym/Scenario-v0` with `scenario=` a JSON file path or an equivalent dict
  (default: the bundled `two_boxes.json` example).

The episode time limit is each scenario's `time_limit` (s), applied by the env
itself (see `DroneNavEnv`), so the ids carry `max_episode_steps=None`.
"""

from importlib import resources

import gymnasium as gym

from sh_gym.scenarios import scenario_names

__version__ = "0.2.0"

ENTRY_POINT = "sh_gym.envs.drone_env:DroneNavEnv"
EXAMPLE_SCENARIO = str(resources.files("sh_gym.scenarios") / "files" / "two_boxes.json")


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
