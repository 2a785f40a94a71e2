"""The MPC's CasADi functions compiled to C at first use, cached on disk by their content.

A CasADi `nlpsol` evaluates its problem's functions (objective and constraints, their
Jacobian, the Hessian of the Lagrangian) in CasADi's interpreted virtual machine. Here the
functions an interpreted solver asks for (`Function.get_function()`: for sqpmethod
`nlp_fg`, `nlp_jac_fg`, `nlp_hess_l`, `nlp_grad`) plus the problem itself (`nlp`) are
generated as one C file, compiled with the system C compiler (`-O1 -ffp-contract=off`:
IEEE arithmetic in CasADi's own operation order, so the same numbers as the interpreter)
into a shared library and loaded with `casadi.external`; `nlpsol(name, plugin,
external_nlp, opts)` finds the derivative functions by name in that library. The solver's
algorithm (and qpOASES, which CasADi cannot code-generate) is unchanged: only the
arithmetic is compiled.

Cache: `<cache dir>/<label>_<sha256>.so`, the hash over the serialised problem, the names
of the requested functions, the CasADi version, compiler and flags; the cache dir is
`$SH_GYM_CACHE_DIR`, else `$XDG_CACHE_HOME/sh-gym/casadi`, else `~/.cache/sh-gym/casadi`
(never the repository). A library is compiled in a private temporary folder and moved
into place with `os.replace` (atomic), so parallel workers and CI jobs sharing a cache
never load a half-written file; two that miss at once both compile and one file wins.

`Compile.BACKGROUND` (the default of `SolverConfig.compiled`) compiles in one daemon
worker thread (gcc runs as a subprocess, one at a time; killed at interpreter exit) while
the caller keeps its interpreted solver and swaps when `CompiledLibrary.path()` is ready;
`BLOCKING` waits (benchmarks); `OFF` never compiles. `SH_GYM_BACKGROUND_COMPILE=0` in
the environment turns BACKGROUND into OFF (the test suite sets it: compiling each test's
problem would only load CI's cores; the compiled path's own tests ask for it explicitly).
Without a working compiler, `request` returns None after one `RuntimeWarning` and the
interpreted solver stays.
"""

from __future__ import annotations

import atexit
import contextlib
import enum
import hashlib
import os
import queue
import shutil
import signal
import subprocess
import tempfile
import threading
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path

import casadi as ca

__all__ = ["Compile", "CompiledLibrary", "cache_dir", "compiler", "request"]

FLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")


class Compile(str, enum.Enum):
    """When the MPC's functions are compiled: OFF (interpreted, the old path), BACKGROUND
    (interpreted until the library is built, then compiled), BLOCKING (build first)."""

    OFF = "off"
    BACKGROUND = "background"
    BLOCKING = "blocking"


_WARNED: set[str] = set()
_LOCK = threading.Lock()
_HANDLES: dict[str, CompiledLibrary] = {}
_JOBS: queue.Queue = queue.Queue()
_RUNNING: set[subprocess.Popen] = set()
_WORKER: threading.Thread | None = None
_STOP = threading.Event()


def _warn_once(message: str) -> None:
    if message not in _WARNED:
        _WARNED.add(message)
        warnings.warn(message, RuntimeWarning, stacklevel=3)


def cache_dir() -> Path:
    """Where compiled libraries live: `$SH_GYM_CACHE_DIR`, else the user cache."""
    env = os.environ.get("SH_GYM_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "sh-gym" / "casadi"


def compiler() -> str | None:
    """The C compiler (`$CC`, else gcc, else cc) as a path, or None if none is found."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


class CompiledLibrary:
    """One library being built or built: `path()` is its file once ready, else None."""

    def __init__(self, key: str, lib: Path) -> None:
        self.key, self.lib = key, lib
        self._done = threading.Event()
        self._ok = False

    def _finish(self, ok: bool) -> None:
        self._ok = ok
        self._done.set()

    def path(self) -> str | None:
        """The library's path if it is built, else None (still compiling, or failed)."""
        return str(self.lib) if self._done.is_set() and self._ok else None

    def failed(self) -> bool:
        """True once compiling has ended without a library."""
        return self._done.is_set() and not self._ok

    def wait(self, timeout: float | None = None) -> str | None:
        """Block until built (or `timeout` s); then as `path()`."""
        self._done.wait(timeout)
        return self.path()


@contextlib.contextmanager
def _build_lock(lib: Path):
    """Hold `<lib>.lock` exclusively (POSIX `flock`): one build of a library at a time
    across processes sharing the cache; without `fcntl` (Windows) no lock is taken."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(lib.with_name(f".{lib.name}.lock"), "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)  # released when the file closes
        yield


def _compile(handle: CompiledLibrary, src: str, cc: str) -> None:
    folder = handle.lib.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with _build_lock(handle.lib):
            if handle.lib.exists():  # another process built it while this one waited
                handle._finish(True)
                return
            _build(handle, src, cc)
        handle._finish(True)
    except OSError as exc:
        if not _STOP.is_set():
            _warn_once(f"compiling the MPC functions failed ({exc}); they stay interpreted")
        handle._finish(False)


def _build(handle: CompiledLibrary, src: str, cc: str) -> None:
    """Compile `src` into `handle.lib` (raises OSError on failure)."""
    folder = handle.lib.parent
    with tempfile.TemporaryDirectory(dir=folder, prefix=".build-") as tmp:
        c_file = Path(tmp) / f"{handle.key}.c"
        c_file.write_text(src)
        out = Path(tmp) / f"{handle.key}.so"
        if _STOP.is_set():
            raise OSError("interpreter exiting")
        proc = subprocess.Popen(
            [cc, *FLAGS, str(c_file), "-o", str(out), "-lm"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            # Its own process group, so that a kill at exit reaches the compiler proper
            # (cc1, a child of the gcc driver) too instead of orphaning it.
            start_new_session=os.name == "posix",
        )
        _RUNNING.add(proc)
        try:
            _, err = proc.communicate()
        finally:
            _RUNNING.discard(proc)
        if proc.returncode != 0:
            raise OSError(f"{os.path.basename(cc)} exit {proc.returncode}: {err.strip()[:300]}")
        os.replace(out, handle.lib)  # atomic: readers see no file or the whole one


def _worker() -> None:
    while not _STOP.is_set():
        handle, src, cc = _JOBS.get()
        _compile(handle, src, cc)


@atexit.register
def _stop_compiles() -> None:
    """Kill a compile still running at exit, with every process of it (its temporary folder
    is left, no library)."""
    _STOP.set()
    for proc in list(_RUNNING):
        try:
            if os.name == "posix":
                os.killpg(proc.pid, signal.SIGKILL)  # the driver and cc1 / as / ld
            else:
                proc.kill()
        except (ProcessLookupError, PermissionError):
            pass


def request(
    label: str,
    key_parts: Sequence[str],
    functions: Callable[[], Sequence[ca.Function]],
    mode: Compile,
) -> CompiledLibrary | None:
    """A library holding `functions()` as compiled C, built at most once per content.

    label: file-name prefix. key_parts: strings that determine the functions (e.g. the
    serialised problem and the requested names); `functions` is called (in this thread:
    CasADi's code generator is not thread-safe) only when the library must be built.
    Returns None when `mode` is OFF or no compiler is found (warned once); otherwise a
    handle, already ready when the cache has the library.
    """
    mode = Compile(mode)
    if mode is Compile.BACKGROUND and os.environ.get("SH_GYM_BACKGROUND_COMPILE") == "0":
        mode = Compile.OFF
    if mode is Compile.OFF:
        return None
    cc = compiler()
    if cc is None:
        _warn_once(
            "no C compiler found (set CC or install gcc): the MPC runs CasADi's "
            "interpreted functions, about 2.5 times slower"
        )
        return None
    digest = hashlib.sha256(
        "\0".join([*key_parts, ca.__version__, os.path.basename(cc), *FLAGS]).encode()
    ).hexdigest()
    key = f"{label}_{digest[:32]}"
    global _WORKER
    with _LOCK:
        handle = _HANDLES.get(key)
        if handle is None:
            handle = CompiledLibrary(key, cache_dir() / f"{key}.so")
            _HANDLES[key] = handle
            if handle.lib.exists():
                handle._finish(True)
            else:
                cg = ca.CodeGenerator(f"{key}.c", {"with_header": False})
                for f in functions():
                    cg.add(f)
                src = cg.dump()
                if mode is Compile.BLOCKING:
                    _compile(handle, src, cc)
                else:
                    if _WORKER is None or not _WORKER.is_alive():
                        _WORKER = threading.Thread(target=_worker, name="casadi-cc", daemon=True)
                        _WORKER.start()
                    _JOBS.put((handle, src, cc))
    if mode is Compile.BLOCKING:
        handle.wait()
    return None if handle.failed() else handle


def solver_library(
    label: str, nlp: dict, solver: ca.Function, mode: Compile
) -> CompiledLibrary | None:
    """`request` for the problem `nlp` ({"x", "p", "f", "g"}) and every function the
    interpreted nlpsol `solver` built from it; load with `casadi.external("nlp", path)`."""
    oracle = ca.Function("nlp", [nlp["x"], nlp["p"]], [nlp["f"], nlp["g"]], ["x", "p"], ["f", "g"])
    names = list(solver.get_function())
    return request(
        label,
        [label, oracle.serialize(), ",".join(names)],
        lambda: [oracle] + [solver.get_function(n) for n in names],
        mode,
    )
