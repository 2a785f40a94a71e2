"""sh_gym: Gymnasium drone environments on PyBullet with a 3D lidar and obstacle scenarios.

`import sh_gym` registers the `ShGym/*` ids; no simulator is loaded until `gym.make`.
"""

__version__ = "0.1.0"
