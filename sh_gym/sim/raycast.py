"""The env's exact ray caster; it lives in `sh_gym.scenarios.raycast` (pure numpy, no
PyBullet), with each primitive's intersection in its own module. Re-exported here."""

from sh_gym.scenarios.raycast import PrimitiveRaycaster, cast_rays

__all__ = ["PrimitiveRaycaster", "cast_rays"]
