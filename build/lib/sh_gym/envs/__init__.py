"""Gymnasium env classes. Importing this module loads no simulator; `DroneNavEnv()` does."""

from sh_gym.envs.config import ActionType, CameraView, RewardConfig
from sh_gym.envs.drone_env import DroneNavEnv

__all__ = ["ActionType", "CameraView", "DroneNavEnv", "RewardConfig"]
