"""Generated scenarios are bit-identical to the reference fixture (`tests.scenario_fingerprint`).

The fixture was written from the generators before they were made fast (issue 19); any
change to a scenario, to the random numbers it draws or their order, or to a value's type
fails here. Rebuild it (`python -m tests.scenario_fingerprint --write`) only for a change
that is meant to alter the scenarios, with a Version History entry.
"""

import json

import pytest

from tests.scenario_fingerprint import (
    FIXTURE,
    LONG_SEEDS,
    SEEDS,
    VARIANTS,
    check,
    seed_fingerprint,
    variant_key,
)

REFERENCE = json.loads(FIXTURE.read_text())["variants"]


@pytest.mark.parametrize(("name", "params"), VARIANTS, ids=[variant_key(*v) for v in VARIANTS])
def test_scenarios_match_the_reference_bit_for_bit(name, params):
    want = REFERENCE[variant_key(name, params)]["per_seed"]
    got = [seed_fingerprint(name, params, s)[:16] for s in range(SEEDS)]
    bad = [s for s in range(SEEDS) if got[s] != want[s]]
    assert not bad, f"{variant_key(name, params)}: seeds {bad[:10]} differ from the reference"


@pytest.mark.slow
def test_scenarios_match_the_reference_over_1000_seeds():
    assert check(LONG_SEEDS) == []


def test_a_changed_scenario_changes_its_fingerprint():
    # the check can fail: another seed, or another parameter value, gives another print
    assert seed_fingerprint("Forest", {}, 0) != seed_fingerprint("Forest", {}, 1)
    assert seed_fingerprint("Forest", {}, 0) != seed_fingerprint("Forest", {"min_gap": 0.61}, 0)
