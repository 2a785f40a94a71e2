"""Planner items `[LABEL=]NAME[:key=value...]` and their config hashes (no env)."""

from __future__ import annotations

import pytest

from evaluation.rollout import RolloutConfig, ScenarioRef
from evaluation.sweep import EpisodeSpec, episode_list
from evaluation.variants import (
    PlannerVariant,
    VariantError,
    config_hash,
    parse_variant,
    parse_variants,
)


def test_parse_labels_names_import_paths_and_overrides():
    v = parse_variants("L6=sh-mpc:sh.order=6:mpc.steps=6,sh-mpc")
    assert v[0] == PlannerVariant("L6", "sh-mpc", {"sh.order": 6, "mpc.steps": 6})
    assert v[1] == PlannerVariant("sh-mpc", "sh-mpc", {})
    p = parse_variant("my_pkg.pf:make_pf")
    assert (p.label, p.name, p.overrides) == ("my_pkg.pf:make_pf", "my_pkg.pf:make_pf", {})
    p = parse_variant("PF=my_pkg.pf:make_pf:gain=2.5:on=true:mode=fast:cap=none")
    assert p.name == "my_pkg.pf:make_pf" and p.label == "PF"
    assert p.overrides == {"gain": 2.5, "on": True, "mode": "fast", "cap": None}
    for text in ("L6=sh-mpc:sh.order=6", "PF=my_pkg.pf:make_pf:gain=2.5", "sh-mpc"):
        assert parse_variant(parse_variant(text).text()) == parse_variant(text)


@pytest.mark.parametrize(
    "bad, match",
    [
        ("sh-mpc,sh-mpc", "given twice"),
        ("A=sh-mpc,A=goal-seeker", "given twice"),
        ("L=sh-mpc:order", "key=value"),
        ("L=sh-mpc:a=1:a=2", "twice"),
        ("=sh-mpc", "label"),
        ("L=:a=1", "no planner name"),
    ],
)
def test_bad_items_raise_naming_the_problem(bad, match):
    with pytest.raises(VariantError, match=match):
        parse_variants(bad)


def test_variants_share_a_sweep_with_their_own_labels_and_hashes():
    eps = episode_list(
        parse_variants("A=goal-seeker,B=goal-seeker:cruise_speed=1.0"),
        [ScenarioRef("X", "ShGym/X-v0")],
        [0, 1],
        RolloutConfig(planner_config={"slowdown_radius": 2.0}),
    )
    assert [e.key for e in eps] == [("A", "X", 0), ("A", "X", 1), ("B", "X", 0), ("B", "X", 1)]
    assert {e.planner for e in eps} == {"goal-seeker"}
    assert eps[2].config.planner_config == {"slowdown_radius": 2.0, "cruise_speed": 1.0}
    assert eps[0].config_hash == eps[1].config_hash != eps[2].config_hash
    plain = EpisodeSpec("goal-seeker", ScenarioRef("X", "ShGym/X-v0"), 0)
    assert plain.row_label == "goal-seeker" and len(plain.config_hash) == 12
    assert config_hash({"a": 1, "b": 2}) == config_hash({"b": 2, "a": 1})
