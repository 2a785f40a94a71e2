"""Environment demo without a planner: a scripted velocity command through ShGym/NarrowGap-v1.

    python -m evaluation.demo_env --out results [--seed 0] [--camera chase|top_down]

The drone climbs to the gap's height, slides sideways into the gap and flies
through it to the goal, with a proportional velocity command computed from the
scenario's known geometry (the env's obstacles via `planner_interface()`).
Writes `<out>/env_demo_narrowgap.png` (top-down and side-on plot of the path) and
`<out>/env_demo_narrowgap.gif` (rgb_array frames, TinyRenderer).
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import numpy as np

import sh_gym  # noqa: F401
from sh_gym.contract import POS
from sh_gym.plotting import plot_episode


def scripted_velocity(pos: np.ndarray, gap_y: float, gap_x: float, goal: np.ndarray) -> np.ndarray:
    """Waypoint-following velocity command (m/s): line up with the gap, then go through."""
    if pos[0] < gap_x - 1.5 and abs(pos[1] - gap_y) > 0.05:
        target = np.array([gap_x - 1.5, gap_y, goal[2]])
    elif pos[0] < gap_x + 1.0:
        target = np.array([gap_x + 1.0, gap_y, goal[2]])
    else:
        target = goal
    return np.clip(1.2 * (target - pos), -1.5, 1.5)


def run(out: str, seed: int = 0, camera: str = "chase", max_frames: int = 400) -> dict:
    os.makedirs(out, exist_ok=True)
    env = gym.make("ShGym/NarrowGap-v1", render_mode="rgb_array", camera=camera)
    obs, info = env.reset(seed=seed)
    pi = env.unwrapped.planner_interface()
    spec = env.unwrapped.spec_scenario
    boxes = sorted(pi.obstacles, key=lambda b: b.center[1])
    gap_y = 0.5 * (
        boxes[0].center[1]
        + boxes[0].half_extents[1]
        + boxes[1].center[1]
        - boxes[1].half_extents[1]
    )
    gap_x = boxes[0].center[0]
    goal = np.asarray(spec.goal_position)
    path, frames = [obs["state"][POS].copy()], [env.render()]
    terminated = truncated = False
    while not (terminated or truncated) and len(frames) < max_frames:
        v = scripted_velocity(obs["state"][POS].astype(float), gap_y, gap_x, goal)
        obs, reward, terminated, truncated, info = env.step(pi.action_scaling.to_action(v))
        path.append(obs["state"][POS].copy())
        frames.append(env.render())
    env.close()
    png = os.path.join(out, "env_demo_narrowgap.png")
    gif = os.path.join(out, "env_demo_narrowgap.gif")
    outcome = "success" if info["is_success"] else ("collision" if info["collision"] else "no goal")
    plot_episode(
        spec,
        np.array(path),
        png,
        agent_radius=pi.agent_radius,
        title=f"NarrowGap (gap {spec.metadata.get('gap_width', float('nan')):.2f} m), "
        f"scripted velocity command: {outcome} after {info['sim_time']:.1f} s",
    )
    import imageio.v2 as imageio

    imageio.mimsave(gif, frames[::2], duration=2 * 1000 * pi.decision_dt, loop=0)
    return {"png": png, "gif": gif, "outcome": outcome, "sim_time": info["sim_time"]}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="results")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--camera", default="chase", choices=["chase", "top_down"])
    args = parser.parse_args(argv)
    r = run(args.out, args.seed, args.camera)
    print(f"{r['outcome']} after {r['sim_time']:.1f} s; wrote {r['png']} and {r['gif']}")


if __name__ == "__main__":
    main()
