"""Bit-exact fingerprints of generated scenarios, and the reference they are checked against.

A fingerprint is the sha256 of a canonical text of everything a generator returns: the
spec's name, start, goal, bounds, yaw, tolerance, time limit, metadata, every obstacle's
type and fields (motion included), and the rng's state after the draw (so a generator
that draws other random numbers, or in another order, changes it). Floats are written
with `float.hex` and every value is tagged with its type, so equal fingerprints mean
`==`-identical values of the same types, not `allclose` ones.

    python -m tests.scenario_fingerprint --write   # rebuild the fixture (from this code)
    python -m tests.scenario_fingerprint --check --seeds 1000   # the 1000-seed check

The fixture (`tests/data/scenario_fingerprints.json`) holds, per variant, the first 16
hex digits of each seed's fingerprint for seeds 0..SEEDS-1 and one digest over seeds
0..LONG_SEEDS-1 (the sha256 of their full fingerprints, concatenated in seed order).
"""

from __future__ import annotations

import argparse
import dataclasses
import enum
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

from sh_gym.scenarios import make_scenario
from sh_gym.scenarios.types import ScenarioSpec

FIXTURE = Path(__file__).parent / "data" / "scenario_fingerprints.json"
SEEDS = 200  # per-seed fingerprints in the fixture
LONG_SEEDS = 1000  # one digest over this many seeds

# every random built-in scenario at its defaults, and the parameterised variants that
# tests, benchmarks and the scaling grid use (name, params)
VARIANTS: tuple[tuple[str, dict], ...] = (
    ("NarrowGap", {}),
    ("NarrowGap", {"gap_width": 1.0}),
    ("NarrowGap", {"gap_width": 0.6, "box_width": 0.6}),
    ("NarrowGap", {"gap_width": 1.5, "box_width": 1.2}),
    ("NarrowGap", {"time_limit": 12.0}),
    ("Corridor", {}),
    ("Window", {}),
    ("Forest", {}),
    ("Forest", {"density": 0.05}),
    ("Forest", {"density": 0.1}),
    ("Forest", {"density": 0.2}),
    ("Forest", {"density": 0.45}),
    ("Forest", {"density": 0.6}),
    ("Clutter", {}),
    ("Clutter", {"density": 0.02}),
    ("Clutter", {"density": 0.04}),
    ("Clutter", {"density": 0.12}),
    ("Clutter", {"density": 0.18}),
    ("Clutter", {"density": 0.25}),
    ("BugTrap", {}),
    ("Dynamic", {}),
    ("Dynamic", {"speed": 1.2}),
    ("Dynamic", {"speed": 0.8}),
    ("Maze", {}),
    ("Rooms", {}),
    ("Crowd", {}),
    ("Crowd", {"density": 0.3}),
)


def variant_key(name: str, params: dict) -> str:
    """`Name` or `Name:k=v,...` (sorted keys), the fixture's key of a variant."""
    if not params:
        return name
    return name + ":" + ",".join(f"{k}={params[k]!r}" for k in sorted(params))


def _canon(x) -> object:
    """A JSON-able, type-tagged, bit-exact rendering of `x`."""
    if isinstance(x, (bool, np.bool_)):
        return ["b", bool(x)]
    if isinstance(x, enum.Enum):
        return ["e", type(x).__name__, _canon(x.value)]
    if isinstance(x, (int, np.integer)):
        return ["i" if isinstance(x, int) else "ni", int(x)]
    if isinstance(x, (float, np.floating)):
        return ["f" if isinstance(x, float) else "nf", float(x).hex()]
    if isinstance(x, str):
        return ["s", x]
    if x is None:
        return ["n"]
    if isinstance(x, np.ndarray):
        return ["a", str(x.dtype), list(x.shape), [_canon(v) for v in x.ravel().tolist()]]
    if isinstance(x, (tuple, list)):
        return ["t" if isinstance(x, tuple) else "l", [_canon(v) for v in x]]
    if isinstance(x, dict):
        items = sorted(x.items(), key=lambda kv: str(kv[0]))
        return ["d", [[_canon(k), _canon(v)] for k, v in items]]
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        fields = [[f.name, _canon(getattr(x, f.name))] for f in dataclasses.fields(x)]
        return ["o", type(x).__name__, fields]
    raise TypeError(f"no canonical form for {type(x).__name__}")


def fingerprint(spec: ScenarioSpec, rng: np.random.Generator) -> str:
    """sha256 (hex) of the spec (metadata included) and the rng's state after the draw."""
    state = rng.bit_generator.state
    record = [_canon(spec), _canon(spec.metadata), _canon(state)]
    text = json.dumps(record, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def seed_fingerprint(name: str, params: dict, seed: int) -> str:
    """Fingerprint of `make_scenario(name, default_rng(seed), **params)`."""
    rng = np.random.default_rng(seed)
    return fingerprint(make_scenario(name, rng, **params), rng)


def build(seeds: int = SEEDS, long_seeds: int = LONG_SEEDS) -> dict:
    """The fixture's content from the current code."""
    out = {"seeds": seeds, "long_seeds": long_seeds, "variants": {}}
    for name, params in VARIANTS:
        full = [seed_fingerprint(name, params, s) for s in range(max(seeds, long_seeds))]
        out["variants"][variant_key(name, params)] = {
            "per_seed": [h[:16] for h in full[:seeds]],
            "long_digest": hashlib.sha256("".join(full[:long_seeds]).encode()).hexdigest(),
        }
    return out


def check(n_seeds: int) -> list[str]:
    """Variants whose fingerprints over seeds 0..n_seeds-1 differ from the fixture."""
    ref = json.loads(FIXTURE.read_text())
    bad = []
    for name, params in VARIANTS:
        key = variant_key(name, params)
        want = ref["variants"][key]
        full = [seed_fingerprint(name, params, s) for s in range(n_seeds)]
        if n_seeds == ref["long_seeds"]:
            if hashlib.sha256("".join(full).encode()).hexdigest() != want["long_digest"]:
                bad.append(key)
        elif [h[:16] for h in full] != want["per_seed"][:n_seeds]:
            bad.append(key)
    return bad


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="rebuild the fixture from this code")
    ap.add_argument("--check", action="store_true", help="compare this code with the fixture")
    ap.add_argument("--seeds", type=int, default=SEEDS, help="with --check (SEEDS or LONG_SEEDS)")
    args = ap.parse_args(argv)
    if args.write:
        FIXTURE.parent.mkdir(exist_ok=True)
        FIXTURE.write_text(json.dumps(build(), indent=1) + "\n")
        print(f"wrote {FIXTURE}")
    if args.check:
        bad = check(args.seeds)
        n = len(VARIANTS)
        print(f"{n - len(bad)}/{n} variants identical over {args.seeds} seeds")
        for key in bad:
            print("DIFFERS:", key)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
