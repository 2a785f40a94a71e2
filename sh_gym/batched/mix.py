"""`ScenarioMix`: a weighted list of built-in scenarios, one drawn per episode and world.

    mix = ScenarioMix(("Forest", "Clutter", "NarrowGap"), weights=(2, 1, 1))
    envs = DroneNavVectorEnv(num_envs=64, scenario=mix)

Each world draws its next episode's scenario from its own generator: first the index
(`rng.choice` with the normalised weights), then the scenario itself from the same
generator (`make_scenario(name, rng, **params[name])`). So the worlds after
`reset(seed=s)` depend on s only. A one-name mix draws no index, so its worlds are those
of `DroneNavEnv` after `reset(seed=s + i)`. Pure data: nothing here builds a world.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sh_gym.scenarios.motion import ScenarioError
from sh_gym.scenarios.types import ScenarioSpec


@dataclass(frozen=True)
class ScenarioMix:
    """A weighted mix of built-in scenarios.

    names: built-in scenario names (`sh_gym.scenarios.scenario_names()`), no repeats.
    weights: one non-negative weight per name (normalised; at least one > 0); None: equal.
    params: generator parameter overrides per name, e.g. {"Forest": {"density": 0.1}}.
    """

    names: tuple[str, ...]
    weights: tuple[float, ...] | None = None
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from sh_gym import scenarios

        names = (self.names,) if isinstance(self.names, str) else tuple(self.names)
        object.__setattr__(self, "names", names)
        valid = scenarios.scenario_names()
        if not names:
            raise ScenarioError(f"ScenarioMix.names must name at least one of {valid}")
        unknown = [n for n in names if n not in valid]
        if unknown:
            raise ScenarioError(f"ScenarioMix.names: unknown {unknown}; valid names: {valid}")
        if len(set(names)) != len(names):
            raise ScenarioError(f"ScenarioMix.names must not repeat a name, got {list(names)}")
        w = np.ones(len(names)) if self.weights is None else np.asarray(self.weights, float)
        if w.shape != (len(names),) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
            raise ScenarioError(
                f"ScenarioMix.weights must be {len(names)} finite weights >= 0 with a positive "
                f"sum, got {self.weights!r}"
            )
        object.__setattr__(self, "weights", tuple(float(x) for x in w / w.sum()))
        extra = sorted(set(self.params) - set(names))
        if extra:
            raise ScenarioError(f"ScenarioMix.params for names not in the mix: {extra}")
        object.__setattr__(self, "params", {k: dict(v) for k, v in self.params.items()})
        for name in names:  # the generators' own parameter checks, on a throwaway generator
            scenarios.make_scenario(name, np.random.default_rng(0), **self.params.get(name, {}))

    def draw(self, rng: np.random.Generator) -> tuple[int, ScenarioSpec]:
        """(index into `names`, the scenario) drawn from `rng`."""
        from sh_gym.scenarios import make_scenario

        k = int(rng.choice(len(self.names), p=self.weights)) if len(self.names) > 1 else 0
        return k, make_scenario(self.names[k], rng, **self.params.get(self.names[k], {}))

    def with_weights(self, weights: Sequence[float]) -> ScenarioMix:
        """The same mix with new weights (a curriculum stage)."""
        return ScenarioMix(self.names, tuple(weights), self.params)
