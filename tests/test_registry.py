"""The planner registry: names, aliases and errors."""

import pytest

import planners


def test_aliases_are_listed_once_by_distinct():
    names = planners.registered()
    assert {"halfspace-mpc", "ellipsoid-tangent", "sh-mpc", "sh-mpc-moving"} <= set(names)
    once = planners.distinct()
    assert "ellipsoid-tangent" in once and "halfspace-mpc" not in once  # same factory
    assert "sh-mpc-moving" in once and "sh-mpc-static" in once  # presets, not aliases
    assert "sh-mpc" in once and "sh-mpc-tracking" not in once  # the default's former name
    assert set(once) <= set(names) and len(once) == len(names) - 2


def test_unknown_and_duplicate_names_are_errors():
    with pytest.raises(ValueError, match="unknown planner 'nope'"):
        planners.make("nope", env=None)
    with pytest.raises(ValueError, match="already registered"):
        planners.register("sh-mpc", "planners.sh_mpc:make_sh_mpc")
