"""Tracking quality: the lidar tracker's tracks scored against the env's true obstacles.

`score_episode(scenario, planner_name, seed)` flies one episode (the planner must have a
"tracks" perception part, e.g. `sh-mpc-tracking`) and, at every step, matches each track
seen this scan to the true obstacle nearest its centroid (by signed distance, within
`match_distance` m of the surface). The env's obstacle velocities (finite differences of
their current poses, m/s, world frame) are used only here, to score:

- velocity error (m/s, horizontal) of tracks matched to moving obstacles, and of tracks
  classified moving on static ones;
- classification: a matched track is right when `moving` equals "its obstacle moves";
- perception latency per part (ms, wall clock, `record.info["perception_ms"]`).

`summarise(rows)` pools the per-step samples of many episodes: velocity RMSE, accuracy,
the false-moving rate on static obstacles, the missed-moving rate, and latency medians
and 95th percentiles per part. Used by `benchmarks/tracking_quality.py`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class TrackingSamples:
    """Per-step samples of one or more episodes (see the module docstring)."""

    vel_err_moving: list = field(default_factory=list)  # m/s, tracks on moving obstacles
    correct: list = field(default_factory=list)  # bool per matched track and step
    truth_moving: list = field(default_factory=list)  # bool, same order
    part_ms: dict = field(default_factory=dict)  # part -> [ms]
    episodes: int = 0
    successes: int = 0
    collisions: int = 0

    def extend(self, other: TrackingSamples) -> None:
        self.vel_err_moving += other.vel_err_moving
        self.correct += other.correct
        self.truth_moving += other.truth_moving
        for k, v in other.part_ms.items():
            self.part_ms.setdefault(k, []).extend(v)
        self.episodes += other.episodes
        self.successes += other.successes
        self.collisions += other.collisions


def score_episode(
    scenario: str, planner_name: str, seed: int, match_distance: float = 0.3, **planner_config
) -> TrackingSamples:
    """Fly one episode and collect its tracking samples (see the module docstring)."""
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401
    from evaluation.rollout import resolve_scenario
    from sh_gym.scenarios import geometry

    ref = resolve_scenario(scenario)
    env = gym.make(ref.env_id, **ref.kwargs)
    out = TrackingSamples(episodes=1)
    try:
        planner = planners.make(planner_name, env, **planner_config)
        obs, _ = env.reset(seed=seed)
        planner.reset()
        dt = float(env.unwrapped.planner_interface().decision_dt)
        last_centres = None
        done = False
        while not done:
            obstacles = env.unwrapped.planner_interface().obstacles
            centres = np.array([o.center for o in obstacles], dtype=float).reshape(-1, 3)
            action, _ = planner.predict(obs)
            rec = planner.last_record
            for k, v in rec.info.get("perception_ms", {}).items():
                out.part_ms.setdefault(k, []).append(float(v))
            if last_centres is not None and len(obstacles):
                vel = (centres - last_centres) / dt
                _score_step(
                    planner.last_percept.parts["tracks"],
                    obstacles,
                    vel,
                    geometry,
                    match_distance,
                    out,
                )
            last_centres = centres
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        out.successes = int(bool(info.get("is_success", False)))
        out.collisions = int(bool(info.get("collision", False)))
    finally:
        env.close()
    return out


def _score_step(trackset, obstacles, vel, geometry, match_distance, out) -> None:
    moving_truth = np.array([getattr(o, "motion", None) is not None for o in obstacles])
    moving_truth &= np.linalg.norm(vel[:, 0:2], axis=1) > 0.05
    for tr in trackset.tracks:
        if tr.missed > 0 or tr.age < 2:
            continue
        d = np.array([geometry.signed_distance(o, tr.centroid)[0] for o in obstacles])
        j = int(np.argmin(d))
        if d[j] > match_distance:
            continue
        out.correct.append(bool(tr.moving) == bool(moving_truth[j]))
        out.truth_moving.append(bool(moving_truth[j]))
        if moving_truth[j]:
            out.vel_err_moving.append(float(np.linalg.norm(tr.velocity[0:2] - vel[j, 0:2])))


def summarise(samples: TrackingSamples) -> dict:
    """Pooled numbers (see the module docstring)."""
    correct = np.asarray(samples.correct, dtype=bool)
    truth = np.asarray(samples.truth_moving, dtype=bool)
    err = np.asarray(samples.vel_err_moving, dtype=float)
    out = {
        "episodes": samples.episodes,
        "successes": samples.successes,
        "collisions": samples.collisions,
        "matched_samples": int(correct.size),
        "accuracy": float(correct.mean()) if correct.size else float("nan"),
        "false_moving_rate": float((~correct[~truth]).mean()) if (~truth).any() else float("nan"),
        "missed_moving_rate": float((~correct[truth]).mean()) if truth.any() else float("nan"),
        "velocity_rmse_mps": float(np.sqrt(np.mean(err**2))) if err.size else float("nan"),
    }
    for k, v in samples.part_ms.items():
        a = np.asarray(v, dtype=float)
        out[f"{k}_ms_p50"] = float(np.median(a))
        out[f"{k}_ms_p95"] = float(np.percentile(a, 95))
    return out
