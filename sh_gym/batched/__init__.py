"""The batched backend: N worlds (one drone each) stepped together in numba-compiled numpy.

Same airframe, motors, drag, controller and 240 Hz substeps as the PyBullet env
(`sh_gym.sim`), exact collision and clearance against the scenario's primitives, the
lidar ray-cast over worlds x rays x primitives. Nothing here imports PyBullet.

- `params`: airframe and controller constants as flat arrays for the kernels.
- `scene`: the obstacles of N worlds as padded arrays, their motion.
- `dynamics`: controller, motors and Bullet's semi-implicit Euler step.
- `collision`: GJK distance between the drone's collision shape and the primitives.
- `raycast`: the batched lidar.
- `observe`: the per-step observation pass (lidar, float32 lidar, clearance).
- `mix`: `ScenarioMix`, a weighted mix of scenarios drawn per world and episode.
- `vector_env`: `DroneNavVectorEnv`, a native `gymnasium.vector.VectorEnv`.
- `sb3`: a thin stable-baselines3 `VecEnv` adapter.
"""
