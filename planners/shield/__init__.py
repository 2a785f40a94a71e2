"""An SH safety shield for any policy (issue 20): `SHShield(policy, env)` and the
Gymnasium `SHShieldWrapper(env)`.

The shield changes a policy's velocity command as little as possible so that the
command, held for one decision step and followed by braking to rest, keeps the
predicted motion inside SH-MPC's spherical-harmonic free space at every sample: a small
QP (`planners.shield.projection`) on the same fit, model and constraint as SH-MPC; when
no command qualifies, SH-MPC's checked fallback (braking, re-checked) or its escape.
Registered as the planners "ppo+shield" and "sac+shield"; also `planners.sh.SHShield`.
"""

from planners.shield.config import ShieldConfig, ShieldError
from planners.shield.projection import CommandProjection, Projection
from planners.shield.shield import ShieldRecord, SHShield, make_shielded
from planners.shield.wrapper import SHShieldWrapper

__all__ = [
    "CommandProjection",
    "Projection",
    "SHShield",
    "SHShieldWrapper",
    "ShieldConfig",
    "ShieldError",
    "ShieldRecord",
    "make_shielded",
]
