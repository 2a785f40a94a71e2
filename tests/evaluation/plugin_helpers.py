"""Planner factories the CLI tests reach by import path (`tests.evaluation.plugin_helpers:X`)."""

from __future__ import annotations

import numpy as np

LONG = "the solver exploded: " + "x" * 700 + " (end of a long message)"


class _Raiser:
    def __init__(self, env, **config):
        self.config = config

    def reset(self):
        pass

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        raise RuntimeError(LONG)


def make_raiser(env, **config):
    """Builds fine; every predict raises a RuntimeError with a 700-character message."""
    return _Raiser(env, **config)


def make_hover(env, *, height: float = 0.0):
    """Hovers in place (a zero action); `height` is accepted and ignored."""

    class _Hover:
        def reset(self):
            pass

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros(4, np.float32), state

    return _Hover()
