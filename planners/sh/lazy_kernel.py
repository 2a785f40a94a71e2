"""`LazyKernel` lives in `sh_gym.lazy_kernel` (the scenario generators use it too, and
`sh_gym` never imports `planners`); re-exported here for the SH kernels."""

from sh_gym.lazy_kernel import LazyKernel

__all__ = ["LazyKernel"]
