"""RL baselines: PPO and SAC (stable-baselines3) trained on the sh_gym envs.

- `planners.rl.config`: typed configs (`PPOConfig`, `SACConfig`, `ObsConfig`, `RewardConfig`).
- `planners.rl.wrappers`: observation encoding, reward shaping, mixed-scenario env.
- `planners.rl.train` / `planners.rl.cli`: resumable training (`sh-gym train ...`).
- `planners.rl.loading`: `make_ppo(env)`, `make_sac(env)`, the shipped checkpoints as planners
  (registered as "ppo" and "sac" in `planners`).

torch and stable-baselines3 are imported only by the modules that need them; without the
rl extra, loading a policy raises ImportError saying `pip install -e ".[rl]"`.
"""
