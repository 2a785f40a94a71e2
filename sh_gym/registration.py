"""Scenario generators from outside the package: one registration call, entry points, import paths.

A plug-in scenario is a `sh_gym.scenarios.ScenarioGenerator`: a name, a frozen
parameter dataclass (its fields are the scenario's keyword parameters, validated
in `__post_init__`, raising `ScenarioError`) and a pure `build(rng, params) ->
ScenarioSpec`. Three ways in, all ending in `register_scenario`:

- the call itself: `sh_gym.register_scenario(ROOM)` adds the generator to the one
  scenario registry (`sh_gym.scenarios.scenario_names()`) and registers the
  Gymnasium id `ShGym/<name>-v1`, so `gym.make("ShGym/Room-v1", width=5)` works;
- an installed package's entry point in the group `sh_gym.scenarios`
  (`Room = "my_pkg.room:ROOM"` in its pyproject's
  `[project.entry-points."sh_gym.scenarios"]`), loaded by `import sh_gym`;
- an import path `my_pkg.room:ROOM` (`import_generator`), which the benchmark CLI
  accepts as a scenario name.

Built-in names cannot be replaced. Nothing here imports PyBullet.
"""

from __future__ import annotations

import importlib
import warnings
from importlib import metadata

import gymnasium as gym

from sh_gym.scenarios.builtin import SCENARIOS, ScenarioGenerator
from sh_gym.scenarios.types import ScenarioError

SCENARIO_GROUP = "sh_gym.scenarios"
ENTRY_POINT = "sh_gym.envs.drone_env:DroneNavEnv"
VECTOR_ENTRY_POINT = "sh_gym.batched.vector_env:DroneNavVectorEnv"
VERSION = 1  # the ids' version: bump with the env's Version History (sh_gym.envs.drone_env)
_BUILTIN = frozenset(SCENARIOS)


def env_id(name: str) -> str:
    """The Gymnasium id of scenario `name`: `ShGym/<name>-v1`."""
    return f"ShGym/{name}-v{VERSION}"


def register_scenario(generator: ScenarioGenerator) -> str:
    """Register a scenario generator under its name; returns its Gymnasium id.

    Registering the same generator object twice is a no-op; another generator under
    a name already taken (a built-in or another plug-in's) raises `ScenarioError`.
    """
    if not isinstance(generator, ScenarioGenerator):
        raise ScenarioError(
            "a plug-in scenario must be a sh_gym.scenarios.ScenarioGenerator "
            f"(name, params_cls, build), got {type(generator).__name__}"
        )
    name = generator.name
    if not isinstance(name, str) or not name.isidentifier():
        raise ScenarioError(f"scenario name must be an identifier (e.g. 'Room'), got {name!r}")
    have = SCENARIOS.get(name)
    if have is not None and have is not generator:
        kind = "a built-in scenario" if name in _BUILTIN else "another plug-in"
        raise ScenarioError(f"scenario name {name!r} is taken by {kind}")
    SCENARIOS[name] = generator
    return register_id(name, name)


def register_id(name: str, scenario: str) -> str:
    """Register `ShGym/<name>-v<VERSION>` for `scenario` (a scenario name or a file path),
    both backends, unless it exists; returns the id. The one place ids are registered."""
    eid = env_id(name)
    if eid not in gym.registry:
        gym.register(
            id=eid,
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            kwargs={"scenario": scenario},
        )
    return eid


def import_generator(path: str) -> ScenarioGenerator:
    """Import `package.module:attr` (a ScenarioGenerator) and register it."""
    module, sep, attr = str(path).partition(":")
    if not sep or not module or not attr:
        raise ScenarioError(f"scenario import path {path!r} must be 'package.module:attr'")
    try:
        obj = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ScenarioError(f"cannot import scenario generator {path!r}: {exc}") from None
    register_scenario(obj)
    return obj


def load_scenario_plugins() -> list[str]:
    """Register every generator of the `sh_gym.scenarios` entry-point group; their names.

    A plug-in that fails to load is skipped with a warning naming it (an installed but
    broken package must not break `import sh_gym`).
    """
    names = []
    for ep in metadata.entry_points(group=SCENARIO_GROUP):
        try:
            gen = ep.load()
            register_scenario(gen)
        except Exception as exc:  # third-party code: report, do not crash the import
            warnings.warn(
                f"sh_gym: scenario plug-in {ep.name!r} ({ep.value}) not loaded: {exc}",
                stacklevel=2,
            )
            continue
        names.append(gen.name)
    return names
