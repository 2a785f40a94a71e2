"""A numba kernel compiled at first use, with the reason kept when it cannot be.

The SH package's compiled paths (`planners.sh.erosion_kernels`, `basis_kernels`) and the
scenario generators' candidate screening (`sh_gym.scenarios._accept`) each build one kernel
lazily, so importing them never imports numba; where numba is missing or the build fails,
`available()` is False, `error` says why, and the caller keeps its numpy path.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class LazyKernel:
    """`build()` -> the compiled kernel, called once per process on the first `available()`."""

    def __init__(self, build: Callable[[], Callable[..., Any]], what: str) -> None:
        self._build, self.what = build, what
        self._kernel: Callable[..., Any] | None = None
        self.error: str | None = None

    def available(self) -> bool:
        """True when the kernel compiled (tried once; then cached by numba on disk)."""
        if self._kernel is None and self.error is None:
            try:
                self._kernel = self._build()
            except Exception as exc:  # numba missing or broken: the numpy path stays
                self.error = f"{type(exc).__name__}: {exc}"
        return self._kernel is not None

    def __call__(self, *args: Any) -> Any:
        """Run the kernel; a RuntimeError naming the reason where it is unavailable."""
        if not self.available():
            raise RuntimeError(f"{self.what} unavailable: {self.error}")
        return self._kernel(*args)
