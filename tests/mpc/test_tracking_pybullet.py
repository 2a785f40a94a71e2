"""Moving obstacles seen through the lidar, in PyBullet (the simulator is the plant).

The issue's four cases: a wall closing in on a hovering drone, an obstacle crossing the
flight path, a static box flown past for 100 scans (its edges must never read as moving),
and a slow obstacle approaching a hovering drone. "Hovering" means the planner is given
its start position as the goal each step (the env's own goal is far away, so the episode
does not end). The default `sh-mpc` tracks; the static planner (`sh-mpc-static`) is
flown in the same scenes where it shows the test can fail.
"""

import gymnasium as gym
import numpy as np
import pytest

import planners
import sh_gym  # noqa: F401
from planners.perception import Perception
from planners.perception.tracks import TrackerPart

START = [0.0, 0.0, 1.5]
BOUNDS = {"min": [-8.0, -6.0, 0.0], "max": [12.0, 6.0, 4.0]}


def scene(obstacles, goal=(11.0, 5.0, 3.0), time_limit=30.0):
    return {
        "name": "tracking-test",
        "bounds": BOUNDS,
        "start": {"position": START},
        "goal": {"position": list(goal)},
        "time_limit": time_limit,
        "obstacles": obstacles,
    }


def fly(spec, planner_name, steps, hover=True, seed=0):
    """Fly `steps` decisions; returns (min clearance m, collided, planner, per-step tracks)."""
    env = gym.make("ShGym/Scenario-v1", scenario=spec)
    try:
        planner = planners.make(planner_name, env)
        obs, info = env.reset(seed=seed)
        planner.reset()
        clearance, collided, seen = np.inf, False, []
        for _ in range(steps):
            if hover:
                obs = dict(obs)
                obs["goal"] = (np.asarray(START) - obs["state"][0:3]).astype(np.float32)
            action, _ = planner.predict(obs)
            if "tracks" in planner.last_percept.parts:
                seen.append(planner.last_percept.parts["tracks"])
            obs, _, terminated, truncated, info = env.step(action)
            clearance = min(clearance, float(info["min_clearance"]))
            collided |= bool(info["collision"])
            if terminated or truncated:
                break
        return clearance, collided, info, seen
    finally:
        env.close()


def moving_speeds(seen):
    return [float(np.linalg.norm(t.velocity[:2])) for ts in seen for t in ts.moving()]


WALL = {
    "type": "box",
    "center": [3.0, 0.0, 1.5],
    "half_extents": [0.1, 1.5, 1.5],
    "velocity": [-0.6, 0.0, 0.0],
    "path": "linear",
}


def test_closing_wall_is_tracked_and_avoided():
    clearance, collided, _, seen = fly(scene([WALL]), "sh-mpc", 70)
    assert not collided and clearance > 0.1
    assert moving_speeds(seen) and np.median(moving_speeds(seen)) == pytest.approx(0.6, abs=0.2)


@pytest.mark.slow
def test_closing_wall_hits_the_static_planner():
    _, static_hit, _, _ = fly(scene([WALL]), "sh-mpc-static", 70)
    assert static_hit


def test_crossing_obstacle_is_tracked_and_avoided():
    crosser = {
        "type": "cylinder",
        "center": [5.0, 4.0, 1.5],
        "radius": 0.3,
        "height": 3.0,
        "velocity": [0.0, -1.0, 0.0],
        "path": "linear",
    }
    spec = scene([crosser], goal=(10.0, 0.0, 1.5))
    clearance, collided, info, seen = fly(spec, "sh-mpc", 150, hover=False)
    assert not collided and info["is_success"] and clearance > 0.1
    errors = [
        float(np.linalg.norm(t.velocity[:2] - [0.0, -1.0])) for ts in seen for t in ts.moving()
    ]
    assert errors and np.median(errors) < 0.3


def test_static_box_is_never_moving_over_100_scans_of_a_flyby():
    box = {"type": "box", "center": [5.0, 1.2, 1.5], "half_extents": [0.5, 0.5, 1.5]}
    box2 = {"type": "box", "center": [5.0, -1.9, 1.5], "half_extents": [0.5, 0.5, 1.5]}
    env = gym.make("ShGym/Scenario-v1", scenario=scene([box, box2]))
    try:
        iface = env.unwrapped.planner_interface()
        perception = Perception([TrackerPart()])
        obs, _ = env.reset(seed=0)
        n_tracks, moving = 0, []
        for k in range(100):
            percept = perception.perceive(obs, iface, None, 0.1 * k)
            tracks = percept.parts["tracks"]
            n_tracks = max(n_tracks, len(tracks.tracks))
            moving += [(k, t.id, t.velocity.round(2).tolist()) for t in tracks.moving()]
            # fly past the pair at 1 m/s along +x, 0.5 m from the first box's face
            obs, _, terminated, _, info = env.step(np.array([0.5, 0.0, 0.0, 0.0], np.float32))
            assert not info["collision"] and not terminated
        assert n_tracks >= 2  # both boxes were seen and tracked
        assert moving == []
    finally:
        env.close()


def test_hovering_drone_backs_away_from_a_slow_obstacle():
    ball = {
        "type": "sphere",
        "center": [2.5, 0.0, 1.5],
        "radius": 0.4,
        "velocity": [-0.35, 0.0, 0.0],
        "path": "linear",
    }
    clearance, collided, _, seen = fly(scene([ball]), "sh-mpc", 90)
    assert not collided and clearance > 0.1
    assert moving_speeds(seen) and np.median(moving_speeds(seen)) == pytest.approx(0.35, abs=0.15)


def test_corridor_walls_are_never_moving_pieces():
    # Corridor walls seen past a jog: the seen piece of a wall shrinks from structure (too
    # wide) to object size and its centroid slides with the drone; a track of such a piece
    # once read as moving at the drone's speed within a metre of it. The static planner
    # flies (the env is the plant), the tracker watches. Sparse far returns (2-4 points at
    # 2-4 m, where rays graze the walls) can still read as moving: not asserted here.
    for seed in (9, 11, 19):
        env = gym.make("ShGym/Corridor-v1")
        try:
            iface = env.unwrapped.planner_interface()
            pilot = planners.make("sh-mpc-static", env)
            perception = Perception([TrackerPart()])
            obs, _ = env.reset(seed=seed)
            pieces, terminated, truncated = [], False, False
            for k in range(120):
                tracks = perception.perceive(obs, iface, None, 0.1 * k).parts["tracks"]
                pieces += [(seed, k, t.n_points) for t in tracks.moving() if t.n_points >= 10]
                obs, _, terminated, truncated, info = env.step(pilot.predict(obs)[0])
                if terminated or truncated:
                    break
            assert info["is_success"]
            assert pieces == []
        finally:
            env.close()


@pytest.mark.parametrize("seed", [135, 222])
def test_dynamic_seeds_where_merged_clusters_once_dragged_a_tracks_velocity(seed):
    # Two obstacles read as one cluster for a few scans, then part: the merged centroid
    # jumps without either moving. With `tracks.extent_noise` 0 (the centroid noise not
    # grown by the change of the cluster's extent) both seeds end in a collision.
    from evaluation.rollout import RolloutConfig, run_episode

    result = run_episode("Dynamic", "sh-mpc", seed, RolloutConfig())
    assert not result.collision and result.success
