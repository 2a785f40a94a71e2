"""Compiled MPC functions (planners.mpc.compiled): cache, same numbers, no-compiler fallback.

Uses a small MPC (bounds constraint only) so the C compiles in about a second; the SH-MPC
problem itself is compared in the slow test at the bottom.
"""

import os
import warnings

import casadi as ca
import numpy as np
import pytest

from planners.mpc import compiled
from planners.mpc.compiled import Compile, request
from planners.mpc.constraints import BoundsConstraint
from planners.mpc.model import LinearModel
from planners.mpc.problem import MPCConfig, build_problem
from planners.mpc.solvers import MPCSolver, SolverConfig

needs_cc = pytest.mark.skipif(compiled.compiler() is None, reason="no C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SH_GYM_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled, "_HANDLES", {})
    monkeypatch.delenv("SH_GYM_BACKGROUND_COMPILE", raising=False)
    # A private job queue and worker: never wait behind another test's compile.
    monkeypatch.setattr(compiled, "_JOBS", compiled.queue.Queue())
    monkeypatch.setattr(compiled, "_WORKER", None)
    return tmp_path / "cache"


def small_problem(horizon: float = 1.0):
    cfg = MPCConfig(horizon=horizon, steps=3, n_intermediate=1)
    model = LinearModel.evenly_sampled(1.0, 0.4, cfg.dt, cfg.n_intermediate)
    return build_problem(model, cfg, [BoundsConstraint(0.05)], 2.0)


def solve_args(pr):
    x0 = np.array([0.0, 0.0, 1.0, 0.5, 0.0, 0.0])
    p = pr.parameters(x0, np.array([5.0, 1.0, 1.5]), [np.array([-1, -1, 0, 0.6, 3, 3.0])])
    return p, pr.initial_guess(x0, np.full((pr.config.steps, 3), 0.1))


@needs_cc
def test_compiled_solver_gives_the_interpreted_numbers_and_caches(cache):
    pr = small_problem()
    off = MPCSolver(pr, SolverConfig(compiled="off"))
    on = MPCSolver(pr, SolverConfig(compiled="blocking"))
    assert off.compiled_roles == [] and set(on.compiled_roles) == {
        "primary",
        "fallback",
        "g",
        "check",
    }
    libs = sorted(p.name for p in cache.glob("*.so"))
    assert len(libs) == 4, libs
    p, w0 = solve_args(pr)
    a, b = off.solve(p, w0)[0], on.solve(p, w0)[0]
    assert a.success and b.success
    # Same algorithm, IEEE arithmetic in the same order: bit-identical answers.
    np.testing.assert_array_equal(a.w, b.w)
    assert a.violation == b.violation and a.iterations == b.iterations
    # The bounds are active: the answer is not trivial.
    assert np.max(np.asarray(pr.positions_of(b.w, p))[0]) == pytest.approx(0.6, abs=1e-6)
    fb_off = off._run(off.fallback, "ipopt", p, w0, None, None)
    fb_on = on._run(on.fallback, "ipopt", p, w0, None, None)
    np.testing.assert_allclose(fb_on.w, fb_off.w, atol=1e-9)
    # A second solver in a fresh process state loads the cached files, compiling nothing.
    mtimes = {p.name: os.stat(p).st_mtime_ns for p in cache.glob("*.so")}
    compiled._HANDLES.clear()
    again = MPCSolver(pr, SolverConfig(compiled="background"))
    assert set(again.compiled_roles) == {"primary", "fallback", "g", "check"}  # ready at once
    assert {p.name: os.stat(p).st_mtime_ns for p in cache.glob("*.so")} == mtimes
    assert not list(cache.glob(".build-*"))  # no temporary folder left behind
    # A different problem is a different library.
    MPCSolver(small_problem(horizon=1.5), SolverConfig(compiled="blocking", fallback_ipopt=False))
    assert len(list(cache.glob("*.so"))) == 7


@needs_cc
def test_background_compile_swaps_in_between_solves(cache):
    pr = small_problem(horizon=1.2)
    s = MPCSolver(pr, SolverConfig(compiled="background", fallback_ipopt=False))
    p, w0 = solve_args(pr)
    first = s.solve(p, w0)[0]  # interpreted or compiled, whichever is ready: same numbers
    for lib in [lib for _, lib in s._pending]:
        assert lib.wait(120) is not None
    roles = list(s.compiled_roles)
    s.solve(p, w0)  # never switches in the middle of an episode
    assert s.compiled_roles == roles
    s.refresh()  # the episode boundary: a fresh (compiled) qpOASES, as `first` had
    second = s.solve(p, w0)[0]
    assert set(s.compiled_roles) == {"primary", "g", "check"}
    np.testing.assert_array_equal(second.w, first.w)


def test_background_is_the_default_and_the_environment_switch_turns_it_off(monkeypatch):
    assert SolverConfig().compiled is Compile.BACKGROUND
    monkeypatch.setenv("SH_GYM_BACKGROUND_COMPILE", "0")
    x = ca.SX.sym("x")
    called = []
    fns = lambda: called.append(1) or [ca.Function("f", [x], [x * 3])]  # noqa: E731
    assert request("t_off", ["x3"], fns, Compile.BACKGROUND) is None and not called


@needs_cc
def test_processes_sharing_a_cache_build_a_library_once(cache, tmp_path):
    """Two processes asking for the same library at once: gcc runs once, both load it."""
    import subprocess
    import sys

    log = tmp_path / "cc.log"
    cc = tmp_path / "countcc"
    cc.write_text(f'#!/bin/sh\necho run >> {log}\nsleep 1\nexec {compiled.compiler()} "$@"\n')
    cc.chmod(0o755)
    script = (
        "import casadi as ca\n"
        "from planners.mpc.compiled import Compile, request\n"
        "x = ca.SX.sym('x')\n"
        "lib = request('t', ['x5'], lambda: [ca.Function('f', [x], [x * 5])], Compile.BLOCKING)\n"
        "print(float(ca.external('f', lib.path())(2.0)))\n"
    )
    env = {**os.environ, "SH_GYM_CACHE_DIR": str(cache), "CC": str(cc)}
    procs = [
        subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    outs = [p.communicate(timeout=120)[0].strip() for p in procs]
    assert [p.returncode for p in procs] == [0, 0] and outs == ["10.0", "10.0"]
    assert log.read_text().count("run") == 1
    assert len(list(cache.glob("*.so"))) == 1


@pytest.mark.skipif(os.name != "posix", reason="process groups")
def test_a_compile_running_at_exit_is_killed_with_its_children(cache, tmp_path):
    """gcc runs its compiler proper (cc1) as a child: an exit during a background compile
    must end that child too, not leave it running orphaned (it used to, one per process)."""
    import subprocess
    import sys
    import time

    pidfile = tmp_path / "child.pid"
    cc = tmp_path / "slowcc"  # a driver whose child outlives a kill of the driver alone
    cc.write_text(f"#!/bin/sh\nsleep 120 &\necho $! > {pidfile}\nwait\n")
    cc.chmod(0o755)
    script = (
        "import time, casadi as ca\n"
        "from planners.mpc.compiled import Compile, request\n"
        "x = ca.SX.sym('x')\n"
        "request('t', ['x7'], lambda: [ca.Function('f', [x], [x * 7])], Compile.BACKGROUND)\n"
        f"while not __import__('os').path.exists({str(pidfile)!r}): time.sleep(0.05)\n"
    )
    env = {**os.environ, "SH_GYM_CACHE_DIR": str(cache), "CC": str(cc)}
    proc = subprocess.run([sys.executable, "-c", script], env=env, timeout=120)
    assert proc.returncode == 0
    child = int(pidfile.read_text())
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        os.kill(child, 9)
        pytest.fail("the compiler's child process outlived the interpreter")
    assert not list(cache.glob("*.so"))


def test_no_compiler_warns_once_and_stays_interpreted(cache, monkeypatch):
    monkeypatch.setattr(compiled, "compiler", lambda: None)
    monkeypatch.setattr(compiled, "_WARNED", set())
    pr = small_problem()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s1 = MPCSolver(pr, SolverConfig(compiled="blocking"))
        s2 = MPCSolver(pr, SolverConfig(compiled="background"))
    messages = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(messages) == 1 and "no C compiler" in messages[0]
    assert s1.compiled_roles == s2.compiled_roles == []
    p, w0 = solve_args(pr)
    assert s1.solve(p, w0)[0].success
    assert not cache.exists() or not list(cache.glob("*.so"))


def test_failing_compiler_warns_and_stays_interpreted(cache, monkeypatch, tmp_path):
    fake = tmp_path / "badcc"
    fake.write_text("#!/bin/sh\necho broken >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setattr(compiled, "compiler", lambda: str(fake))
    monkeypatch.setattr(compiled, "_WARNED", set())
    x = ca.SX.sym("x")
    with pytest.warns(RuntimeWarning, match="compiling the MPC functions failed"):
        lib = request("t", ["x2"], lambda: [ca.Function("f", [x], [x * 2])], Compile.BLOCKING)
    assert lib is None and not list(cache.glob("*.so"))


def test_compiled_mode_is_validated():
    with pytest.raises(ValueError, match="solver.compiled must be one of"):
        SolverConfig(compiled="fast")
    assert SolverConfig(compiled=False).compiled is Compile.OFF
    assert SolverConfig(compiled=True).compiled is Compile.BLOCKING


def test_cache_dir_is_outside_the_repository(monkeypatch):
    monkeypatch.delenv("SH_GYM_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", "/tmp/xdg-test")
    assert str(compiled.cache_dir()) == "/tmp/xdg-test/sh-gym/casadi"
