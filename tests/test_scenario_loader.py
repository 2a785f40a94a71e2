"""The JSON scenario loader: the issue's example, every malformed field, round trips, fuzz."""

from __future__ import annotations

import copy
import json
from importlib import resources

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sh_gym.scenarios import (
    Box,
    Cylinder,
    PathKind,
    ScenarioError,
    Sphere,
    bundled_scenarios,
    load_scenario,
    make_scenario,
    scenario_names,
    scenario_to_dict,
)
from sh_gym.scenarios.loader import loads_scenario, save_scenario

EXAMPLE = resources.files("sh_gym.scenarios") / "files" / "two_boxes.json"


def example() -> dict:
    return json.loads(EXAMPLE.read_text(encoding="utf-8"))


def test_issue_example_file_loads():
    spec = load_scenario(str(EXAMPLE))
    assert spec.name == "two_boxes"
    assert spec.bounds_min == (-2, -6, 0) and spec.bounds_max == (14, 6, 6)
    assert spec.start_position == (0, -1.0, 1.5) and spec.start_yaw == 0.0
    assert spec.goal_position == (12, -1.0, 1.5) and spec.goal_tolerance == 0.3
    assert spec.time_limit == 40.0
    box, cyl, sph, mover = spec.obstacles
    assert box == Box((6, -1.6, 1.5), (0.5, 0.5, 1.5), yaw=0.0)
    assert cyl == Cylinder((3, 2, 2.0), 0.3, 4.0)
    assert sph == Sphere((9, 1, 1.5), 0.5)
    assert mover.motion.kind is PathKind.BOUNCE and mover.motion.extent == 2.0
    assert mover.motion.velocity == (0, 0.5, 0)
    assert load_scenario(EXAMPLE) == spec  # a Path works too
    assert load_scenario(example()) == spec  # and the equivalent dict


def test_bundled_files_load_and_narrow_gap_file_matches_the_generator():
    files = bundled_scenarios()
    assert {"two_boxes", "narrow_gap"} <= set(files)
    for path in files.values():
        load_scenario(path)
    from_file = load_scenario(files["narrow_gap"])
    generated = make_scenario("NarrowGap", np.random.default_rng(0), jitter=0.0)
    assert from_file.obstacles == generated.obstacles
    assert from_file.start_position == generated.start_position
    assert from_file.bounds_min == generated.bounds_min
    assert from_file.bounds_max == generated.bounds_max


def test_optional_fields_take_their_defaults():
    d = example()
    del d["bounds"], d["time_limit"], d["start"]["yaw"], d["goal"]["tolerance"]
    del d["obstacles"][0]["yaw"]
    d["obstacles"][3].pop("path")
    d["obstacles"][3].pop("extent")
    spec = load_scenario(d)
    assert spec.time_limit == 40.0 and spec.start_yaw == 0.0 and spec.goal_tolerance == 0.3
    assert spec.obstacles[0].yaw == 0.0
    assert spec.obstacles[3].motion.kind is PathKind.LINEAR
    # default bounds: padded box around start, goal and obstacles, from the floor up
    assert spec.bounds_min[2] == 0.0
    assert spec.bounds_min[0] == pytest.approx(-2.0) and spec.bounds_max[0] == pytest.approx(14.0)
    assert spec.bounds_max[2] == pytest.approx(4.0 + 2.0)  # cylinder top + 2 m


def _set(path, value):
    def mutate(d):
        *head, last = path
        node = d
        for k in head:
            node = node[k]
        node[last] = value

    return mutate


def _delete(path):
    def mutate(d):
        *head, last = path
        node = d
        for k in head:
            node = node[k]
        del node[last]

    return mutate


OB = "obstacles"
MALFORMED = [
    (_delete(["name"]), "name"),
    (_set(["name"], ""), "name"),
    (_set(["name"], 3), "name"),
    (_delete(["start"]), "start"),
    (_delete(["start", "position"]), "start.position"),
    (_set(["start", "position"], [0, 1]), "start.position"),
    (_set(["start", "position"], [0, "1", 1.5]), "start.position[1]"),
    (_set(["start", "position"], [0, True, 1.5]), "start.position[1]"),
    (_set(["start", "yaw"], None), "start.yaw"),
    (_set(["start", "speed"], 1.0), "start.speed"),
    (_set(["start"], [0, 0, 1]), "start"),
    (_delete(["goal"]), "goal"),
    (_set(["goal", "position"], [12, -1, 1e400]), "goal.position[2]"),
    (_set(["goal", "tolerance"], 0.0), "goal.tolerance"),
    (_set(["goal", "position"], [1e300, -1, 1.5]), "goal.position[0]"),
    (_set(["goal", "tolerance"], -0.3), "goal.tolerance"),
    (_set(["time_limit"], -1), "time_limit"),
    (_set(["time_limit"], "40"), "time_limit"),
    (_set(["bounds"], {"min": [-2, -6, 0]}), "bounds.max"),
    (_set(["bounds", "min"], [20, -6, 0]), "bounds"),
    (_set(["bounds", "max"], [14, 6]), "bounds.max"),
    (_set(["bounds", "max"], [14, 6, 1.0]), "start.position"),  # start above the ceiling
    (_set(["bounds", "mid"], [0, 0, 0]), "bounds.mid"),
    (_set(["obstacles"], {"type": "box"}), "obstacles"),
    (_delete(["obstacles"]), "obstacles"),
    (_set([OB, 0], "box"), "obstacles[0]"),
    (_set([OB, 0, "type"], "cone"), "obstacles[0].type"),
    (_set([OB, 0, "type"], ["box"]), "obstacles[0].type"),
    (_delete([OB, 0, "type"]), "obstacles[0].type"),
    (_delete([OB, 0, "half_extents"]), "obstacles[0].half_extents"),
    (_set([OB, 0, "half_extents"], [0.5, -0.5, 1.5]), "obstacles[0].half_extents[1]"),
    (_set([OB, 0, "half_extents"], [0.5, 0, 1.5]), "obstacles[0].half_extents[1]"),
    (_set([OB, 0, "yaw"], "north"), "obstacles[0].yaw"),
    (_set([OB, 0, "radius"], 1.0), "obstacles[0].radius"),  # not a box key
    (_set([OB, 0, "center"], [6, -1.6]), "obstacles[0].center"),
    (_set([OB, 1, "radius"], -0.3), "obstacles[1].radius"),
    (_set([OB, 1, "radius"], 0), "obstacles[1].radius"),
    (_set([OB, 1, "height"], None), "obstacles[1].height"),
    (_set([OB, 1, "yaw"], 0.0), "obstacles[1].yaw"),  # cylinders have no yaw
    (_delete([OB, 1, "height"]), "obstacles[1].height"),
    (_set([OB, 2, "radius"], -0.5), "obstacles[2].radius"),
    (_set([OB, 2, "radius"], [0.5]), "obstacles[2].radius"),
    (_set([OB, 2, "colour"], "red"), "obstacles[2].colour"),
    (_set([OB, 3, "velocity"], [0, 0.5]), "obstacles[3].velocity"),
    (_set([OB, 3, "path"], "zigzag"), "obstacles[3].path"),
    (_set([OB, 3, "extent"], -2.0), "obstacles[3].extent"),
    (_set([OB, 3, "path"], "linear"), "obstacles[3].extent"),  # extent needs bounce
    (_delete([OB, 3, "velocity"]), "obstacles[3].path"),
    (_set(["extra"], 1), "extra"),
    (_set(["description"], 5), "description"),
]


@pytest.mark.parametrize("mutate,field", MALFORMED)
def test_malformed_field_raises_naming_it(mutate, field):
    d = example()
    mutate(d)
    with pytest.raises(ScenarioError) as err:
        load_scenario(d)
    msg = str(err.value)
    assert msg.startswith("<dict>: ")
    assert f" {field}:" in msg or f" {field} " in msg, msg


def test_errors_name_the_file(tmp_path):
    d = example()
    d["obstacles"][2]["radius"] = -1
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d))
    with pytest.raises(ScenarioError, match=r"bad\.json: obstacles\[2\]\.radius"):
        load_scenario(path)
    assert isinstance(ScenarioError("x"), ValueError)


@pytest.mark.parametrize(
    "where,position",
    [
        ("start", [6, -1.6, 1.5]),
        ("goal", [9, 1, 1.2]),
        ("start", [3.2, 2, 2.0]),
        ("goal", [6.55, -1.6, 1.5]),
    ],
)
def test_start_or_goal_inside_or_touching_an_obstacle_raises(where, position):
    d = example()
    d[where]["position"] = position
    with pytest.raises(ScenarioError, match=rf"{where}\.position: .* obstacles\[\d\]"):
        load_scenario(d)


@pytest.mark.parametrize(
    "raw,match",
    [
        (b"\xff\xfe{}", "UTF-8"),
        (b"{", "JSON"),
        (b"[]", "object"),
        (b'{"name": NaN}', "JSON"),
        (b'{"name": "a", "name": "b"}', "duplicate"),
        (b"[" * 100_000, "JSON"),
    ],
)
def test_bad_files(tmp_path, raw, match):
    path = tmp_path / "s.json"
    path.write_bytes(raw)
    with pytest.raises(ScenarioError, match=match):
        load_scenario(path)


def test_missing_file_and_wrong_source_type(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "nope.json")
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario("bad\x00name.json")
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path)  # a directory
    with pytest.raises(ScenarioError, match="path or a dict"):
        load_scenario(42)


def test_round_trip_dict_spec_dict(tmp_path):
    d0 = example()
    d0["description"] = "the issue's example"
    spec = load_scenario(d0)
    d1 = scenario_to_dict(spec)
    assert load_scenario(d1) == spec
    assert scenario_to_dict(load_scenario(d1)) == d1
    assert json.loads(json.dumps(d1)) == d1
    save_scenario(spec, tmp_path / "s.json")
    assert load_scenario(tmp_path / "s.json") == spec
    assert load_scenario(tmp_path / "s.json").metadata["description"] == "the issue's example"


@pytest.mark.parametrize("name", scenario_names())
def test_every_builtin_round_trips_through_the_file_format(name):
    spec = make_scenario(name, np.random.default_rng(3))
    again = load_scenario(scenario_to_dict(spec), clearance=0.0)
    assert again == spec


# ---------------------------------------------------------------- fuzz

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=12,
)
KEYS = [
    "name",
    "bounds",
    "start",
    "goal",
    "time_limit",
    "obstacles",
    "type",
    "center",
    "half_extents",
    "yaw",
    "radius",
    "height",
    "velocity",
    "path",
    "extent",
    "position",
    "tolerance",
    "min",
    "max",
]


def _leaf_paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaf_paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaf_paths(v, (*prefix, i))


def _must_load_or_raise_scenario_error(doc):
    try:
        load_scenario(doc)
    except ScenarioError:
        pass


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_fuzz_mutated_example(data):
    d = example()
    paths = list(_leaf_paths(d))[1:]
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        node = d
        try:
            for k in path[:-1]:
                node = node[k]
            if data.draw(st.booleans()):
                node[path[-1]] = data.draw(json_values)
            elif isinstance(node, dict):
                node[data.draw(st.sampled_from(KEYS))] = data.draw(json_values)
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation changed the structure under this path
    _must_load_or_raise_scenario_error(copy.deepcopy(d))


@settings(max_examples=60, deadline=None)
@given(doc=st.dictionaries(st.sampled_from(KEYS), json_values, max_size=7))
def test_fuzz_random_documents(doc):
    _must_load_or_raise_scenario_error(doc)


@settings(max_examples=60, deadline=None)
@given(raw=st.binary(max_size=200) | st.text(max_size=200).map(lambda s: s.encode("utf-8")))
def test_fuzz_random_bytes(raw):
    try:
        loads_scenario(raw, label="fuzz")
    except ScenarioError as e:
        assert str(e).startswith("fuzz: ")
