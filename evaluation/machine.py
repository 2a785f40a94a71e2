"""Where a measurement ran: the CPU model and the code's commit, for benchmark records.

One place for both, so every benchmark, sweep report and the README's results table names
the machine and the commit the same way.
"""

from __future__ import annotations

import platform
import subprocess
from pathlib import Path

__all__ = ["cpu_model", "git_commit"]


def cpu_model() -> str:
    """The CPU's model name (`/proc/cpuinfo`), else what `platform` knows of it."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def git_commit(
    dirty: bool = False, cwd: str | Path | None = None, exclude: tuple[str, ...] = ()
) -> str:
    """The short hash of HEAD ("" outside a git checkout); with `dirty`, "-dirty" appended
    when tracked files differ from it, apart from the paths in `exclude` (a command's own
    outputs: a sweep that rewrites its committed results is not a change of the code)."""

    def git(*args: str) -> str:
        out = subprocess.run(["git", *args], capture_output=True, text=True, check=False, cwd=cwd)
        return out.stdout.strip()

    commit = git("rev-parse", "--short", "HEAD")
    skip = [f":(exclude){p}" for p in exclude]
    if commit and dirty and git("status", "--porcelain", "--untracked-files=no", "--", ".", *skip):
        commit += "-dirty"
    return commit
