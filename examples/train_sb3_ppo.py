"""Train PPO on an sh-gym env with stock stable-baselines3 (none of sh-gym's training code).

    python examples/train_sb3_ppo.py --env ShGym/Forest-v1 --timesteps 200000 --out runs/stock

The observation is a dict (state 13, goal 3, lidar 1024; see `sh_gym.contract`), so the
policy is SB3's "MultiInputPolicy". `VecNormalize` scales observations and rewards to unit
variance, which PPO needs here: lidar ranges reach 8 m, velocities a few m/s. The
`if __name__ == "__main__":` guard is required: `SubprocVecEnv` starts worker processes
that import this file again, and without the guard each worker would start training too.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv, VecNormalize

import sh_gym  # noqa: F401  (registers the ShGym/... ids)


def train(env_id: str, timesteps: int, n_envs: int, out: Path, n_steps: int, seed: int) -> Path:
    """Train and save the model and the normalisation statistics; returns the model path."""
    venv = make_vec_env(env_id, n_envs=n_envs, seed=seed, vec_env_cls=SubprocVecEnv)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True)
    model = PPO("MultiInputPolicy", venv, n_steps=n_steps, batch_size=64, seed=seed, verbose=0)
    model.learn(total_timesteps=timesteps)
    out.mkdir(parents=True, exist_ok=True)
    model.save(out / "ppo")
    venv.save(str(out / "vecnormalize.pkl"))  # needed to run the policy later
    venv.close()
    return out / "ppo.zip"


def evaluate(env_id: str, out: Path, episodes: int, seed: int) -> float:
    """Mean return of the saved policy over `episodes` episodes (observations normalised
    with the saved statistics, frozen)."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: gym.make(env_id)])
    venv.seed(seed)
    venv = VecNormalize.load(str(out / "vecnormalize.pkl"), venv)
    venv.training, venv.norm_reward = False, False
    model = PPO.load(out / "ppo", env=venv)
    mean, _ = evaluate_policy(model, venv, n_eval_episodes=episodes, deterministic=True)
    venv.close()
    return float(mean)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="ShGym/Forest-v1", help="a registered ShGym id")
    ap.add_argument("--timesteps", type=int, default=200_000, help="env steps in all")
    ap.add_argument("--envs", type=int, default=2, help="worker processes (SubprocVecEnv)")
    ap.add_argument("--n-steps", type=int, default=1024, help="PPO rollout length per env")
    ap.add_argument("--eval-episodes", type=int, default=5, help="episodes for the final eval")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/stock_ppo"))
    args = ap.parse_args(argv)
    train(args.env, args.timesteps, args.envs, args.out, args.n_steps, args.seed)
    mean = evaluate(args.env, args.out, args.eval_episodes, args.seed + 1000)
    print(f"mean return over {args.eval_episodes} episodes: {mean:.2f} ({args.out})")


if __name__ == "__main__":  # required: SubprocVecEnv's workers re-import this module
    main()
