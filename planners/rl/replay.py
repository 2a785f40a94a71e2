"""Failure replay for training on the batched backend: some new episodes re-fly a recent
episode that ended in a collision.

A policy that collides in a few percent of its episodes sees a collision in a few of the
~100 episodes of a PPO rollout (64 worlds x 128 steps), each once; an off-policy learner
replays them from its buffer. `FailureReplayMix` is a `ScenarioMix` that keeps the last
`capacity` scenarios (start, goal and obstacles: a `ScenarioSpec`) whose episodes collided
and, with probability `replay` per new episode, draws one of them again instead of a fresh
scenario, so the states near the policy's own mistakes come back into the rollouts (in the
spirit of prioritised level replay, Jiang et al. 2021, with the collision as the score).

The draw uses the world's own generator (`ScenarioMix.draw`), so a run is reproducible
from its seed; the buffer is not saved, so a resumed run starts it empty. Training worlds
only: evaluations draw fresh scenarios by seed.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sh_gym.batched.mix import ScenarioMix
from sh_gym.scenarios.motion import ScenarioError
from sh_gym.scenarios.types import ScenarioSpec


@dataclass(frozen=True)
class FailureReplayMix(ScenarioMix):
    """A `ScenarioMix` that re-draws recent collision scenarios.

    replay: probability in [0, 1) that a new episode re-flies a recorded scenario (while
    any is recorded); 0 draws exactly as `ScenarioMix`.
    capacity: how many of the most recent collision scenarios are kept.
    """

    replay: float = 0.0
    capacity: int = 256
    _buffer: deque = field(default_factory=deque, compare=False, repr=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        p = float(self.replay)
        if not (0.0 <= p < 1.0):
            raise ScenarioError(f"FailureReplayMix.replay must be in [0, 1), got {self.replay!r}")
        if int(self.capacity) < 1:
            raise ScenarioError(f"FailureReplayMix.capacity must be >= 1, got {self.capacity!r}")
        object.__setattr__(self, "replay", p)
        object.__setattr__(self, "capacity", int(self.capacity))
        object.__setattr__(self, "_buffer", deque(self._buffer, maxlen=self.capacity))

    def __len__(self) -> int:
        """How many collision scenarios are recorded."""
        return len(self._buffer)

    def record(self, index: int, spec: ScenarioSpec) -> None:
        """Keep `spec` (an episode of `names[index]` that collided) for replay."""
        if not 0 <= int(index) < len(self.names):
            raise IndexError(f"index {index} is not one of the {len(self.names)} names")
        self._buffer.append((int(index), spec))

    def draw(self, rng: np.random.Generator) -> tuple[int, ScenarioSpec]:
        """A recorded scenario with probability `replay`, else `ScenarioMix.draw`."""
        if self.replay > 0.0 and rng.random() < self.replay and self._buffer:
            return self._buffer[int(rng.integers(len(self._buffer)))]
        return super().draw(rng)

    def with_weights(self, weights) -> FailureReplayMix:
        """The same mix (and recorded scenarios) with new weights (a curriculum stage)."""
        w = ScenarioMix.with_weights(self, weights).weights
        return dataclasses.replace(self, weights=w, _buffer=deque(self._buffer))
