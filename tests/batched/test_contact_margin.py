"""`DroneNavVectorEnv(contact_margin=...)`: a training-only margin of safety on contacts."""

from __future__ import annotations

import numpy as np
import pytest

from sh_gym.batched.vector_env import DroneNavVectorEnv


def _fly(margin: float, n: int = 6, steps: int = 80, seed: int = 3):
    """Straight at the goal through Forest: per world, the step of its first collision (-1:
    none) and min_clearance there, and the states of every step."""
    env = DroneNavVectorEnv(n, "Forest", contact_margin=margin)
    raw, _ = env.reset(seed=seed)
    end = np.full(n, -1)
    over = np.zeros(n, dtype=bool)
    clr = np.full(n, np.nan)
    states = []
    for k in range(steps):
        g = np.asarray(raw["goal"], dtype=float)
        a = np.zeros((n, 4), dtype=np.float32)
        a[:, :3] = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-9)
        raw, _, term, trunc, info = env.step(a)
        states.append(np.asarray(raw["state"]).copy())
        new = info["collision"] & ~over
        end[new], clr[new] = k, info["min_clearance"][new]
        over |= term | trunc
        if over.all():
            break
    env.close()
    return end, clr, np.stack(states)


def test_default_is_the_exact_contact_and_a_margin_ends_flights_earlier():
    end0, clr0, _ = _fly(0.0)
    end1, clr1, _ = _fly(0.3)  # m: 1.5 decision steps of flight at 2 m/s
    hit0 = end0 >= 0
    assert hit0.any()  # straight lines through Forest meet trees
    # every exact collision is also one with the margin, no later; some come earlier
    assert np.all(end1[hit0] >= 0) and np.all(end1[hit0] <= end0[hit0])
    assert np.any(end1[hit0] < end0[hit0])
    assert np.all(clr0[hit0] <= 1e-2)  # exact contact: touching (after the contact step)
    early = (end1 >= 0) & ((end1 < end0) | ~hit0)
    assert np.all(clr1[early] > 0.0)  # ended by the margin before any touch
    assert np.nanmax(clr1[end1 >= 0]) <= 0.3 + 1e-9  # contact decided at distance <= margin


def test_margin_is_seeded_and_reproducible():
    a, b = _fly(0.03), _fly(0.03)
    assert np.array_equal(a[0], b[0])
    assert np.array_equal(a[2], b[2])


def test_negative_margin_is_rejected():
    with pytest.raises(ValueError, match="contact_margin"):
        DroneNavVectorEnv(1, "Forest", contact_margin=-0.1)
