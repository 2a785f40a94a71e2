"""sh_gym: Gymnasium drone environments on PyBullet with a 3D lidar and obstacle scenarios.

`import sh_gym` registers the Gymnasium ids below; no simulator is loaded until
`gym.make` (string entry points, and nothing here imports PyBullet):

- `ShGym/<Name>-v1` for every built-in scenario (`sh_gym.scenarios.scenario_names()`:
  NarrowGap, Corridor, Window, Forest, Clutter, BugTrap, Dynamic, Maze, Rooms); the generator's
  parameters are `gym.make` kwargs, e.g. `gym.make("ShGym/NarrowGap-v1", gap_width=0.8)`.
- `ShGym/Scenario-v1` with `scenario=` a JSON file path or an equivalent dict
  (default: the bundled `two_boxes.json` example).

Scenario generators from other packages: `sh_gym.register_scenario(generator)` (or an
entry point in the group `sh_gym.scenarios`, loaded here) adds `ShGym/<Name>-v1`; see
`sh_gym.registration`.

The episode time limit is each scenario's `time_limit` (s), applied by the env
itself (see `DroneNavEnv`), so the ids carry `max_episode_steps=None`.
"""

from importlib import resources

from sh_gym.registration import ENTRY_POINT as ENTRY_POINT  # re-exported
from sh_gym.registration import VECTOR_ENTRY_POINT as VECTOR_ENTRY_POINT
from sh_gym.registration import env_id as env_id
from sh_gym.registration import register_id
from sh_gym.scenarios import scenario_names

__version__ = "0.2.0"
EXAMPLE_SCENARIO = str(resources.files("sh_gym.scenarios") / "files" / "two_boxes.json")


def _load_plugins() -> list[str]:
    from sh_gym.registration import load_scenario_plugins

    return load_scenario_plugins()


def _register_all() -> list[str]:
    ids = [register_id(name, name) for name in scenario_names()]
    ids.append(register_id("Scenario", EXAMPLE_SCENARIO))
    return ids


ENV_IDS: tuple[str, ...] = tuple(_register_all())

# after the built-ins, so a plug-in cannot take their names
from sh_gym.registration import register_scenario as register_scenario  # noqa: E402

PLUGIN_SCENARIOS: tuple[str, ...] = tuple(_load_plugins())
