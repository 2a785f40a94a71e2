"""Scenarios as plain data: obstacle primitives (one module each, `primitives`), built-in
seeded generators, and a JSON loader.

    >>> import numpy as np
    >>> from sh_gym.scenarios import make_scenario, scenario_names
    >>> spec = make_scenario("NarrowGap", np.random.default_rng(0), gap_width=0.8)

Nothing here imports PyBullet.
"""

from sh_gym.scenarios import geometry, primitives
from sh_gym.scenarios._params import (
    BugTrapParams,
    ClutterParams,
    CorridorParams,
    CrowdParams,
    DynamicParams,
    ForestParams,
    NarrowGapParams,
    WindowParams,
)
from sh_gym.scenarios.builtin import (
    CLEARANCE,
    NOMINAL_AGENT_RADIUS,
    SCENARIOS,
    ScenarioGenerator,
    default_params,
    ellipsoid_required_width,
    get_generator,
    make_scenario,
    scenario_names,
    static_scenario_names,
)
from sh_gym.scenarios.loader import bundled_scenarios, load_scenario, scenario_to_dict
from sh_gym.scenarios.maze import MazeParams
from sh_gym.scenarios.primitives import PRIMITIVES, Primitive, primitive_class
from sh_gym.scenarios.rooms import RoomsParams
from sh_gym.scenarios.types import (
    Box,
    Capsule,
    Cylinder,
    Motion,
    Obstacle,
    PathKind,
    ScenarioError,
    ScenarioSpec,
    Sphere,
    at_time,
)

__all__ = [
    "CLEARANCE",
    "NOMINAL_AGENT_RADIUS",
    "PRIMITIVES",
    "SCENARIOS",
    "Box",
    "BugTrapParams",
    "Capsule",
    "ClutterParams",
    "CorridorParams",
    "Cylinder",
    "CrowdParams",
    "DynamicParams",
    "ForestParams",
    "MazeParams",
    "Motion",
    "NarrowGapParams",
    "Obstacle",
    "PathKind",
    "RoomsParams",
    "Primitive",
    "ScenarioError",
    "ScenarioGenerator",
    "ScenarioSpec",
    "Sphere",
    "WindowParams",
    "at_time",
    "static_scenario_names",
    "bundled_scenarios",
    "default_params",
    "ellipsoid_required_width",
    "geometry",
    "get_generator",
    "load_scenario",
    "make_scenario",
    "primitive_class",
    "primitives",
    "scenario_names",
    "scenario_to_dict",
]
