"""Every lazily built numba kernel loads from numba's disk cache in the next process.

A kernel that misses the cache compiles again in every process: seconds on the first
planner step of every run and evaluation worker, and a new cache file each time. That
happened to the tracker's clustering (a jitted closure calling another jitted closure is
keyed by a dispatcher that differs per process). The test builds every `LazyKernel` in one
fresh process (populating an empty cache directory), then again in a second one, and
requires the second to load every compiled signature from the cache and compile none.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytest.importorskip("numba")

_BUILD_ALL = """
import gc, json
from numba.core.dispatcher import Dispatcher
from planners.mpc import step_kernels
from planners.perception import cluster_kernels, track_kernels
from planners.sh import basis_kernels, erosion_kernels
from sh_gym.scenarios import _accept
kernels = [step_kernels._KERNELS, basis_kernels._KERNEL, erosion_kernels._KERNEL,
           track_kernels.FEATURES, track_kernels.CROP, track_kernels.KF,
           cluster_kernels.KERNEL, _accept._KERNEL]
errors = {k.what: k.error for k in kernels if not k.available()}
stats = {}
for obj in gc.get_objects():
    if not isinstance(obj, Dispatcher) or not obj.signatures:
        continue
    name = f"{obj.py_func.__module__}.{obj.py_func.__qualname__}"
    if name.startswith(("planners.", "sh_gym.")):  # not numba's own overloads
        stats[name] = [sum(obj.stats.cache_hits.values()), sum(obj.stats.cache_misses.values())]
print(json.dumps({"errors": errors, "stats": stats}))
"""


def _build_in_fresh_process(cache_dir) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir)}
    out = subprocess.run(
        [sys.executable, "-c", _BUILD_ALL], capture_output=True, text=True, check=True, env=env
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_every_lazy_kernel_is_loaded_from_the_cache_in_the_next_process(tmp_path):
    first = _build_in_fresh_process(tmp_path)
    assert first["errors"] == {}
    # the first process compiled its kernels: the cache was empty
    assert sum(miss for _, miss in first["stats"].values()) > 0
    second = _build_in_fresh_process(tmp_path)
    assert second["errors"] == {}
    # the same kernels again, but for one only ever called from other kernels (its code
    # comes inside theirs from the cache); kernels compiled at first call are not here
    assert set(second["stats"]) <= set(first["stats"])
    assert set(first["stats"]) - set(second["stats"]) <= {"planners.perception.cluster_jit._root"}
    compiled_again = {name: s for name, s in second["stats"].items() if s[1] > 0}
    assert compiled_again == {}, f"kernels that missed numba's cache: {compiled_again}"
    for name, (hits, _) in second["stats"].items():
        assert hits > 0, name
