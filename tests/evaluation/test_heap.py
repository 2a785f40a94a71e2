"""release_free_heap hands fragmented free heap memory back to the OS (glibc)."""

import platform

import psutil
import pytest

from evaluation.heap import release_free_heap


@pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="malloc_trim is glibc's")
def test_fragmented_free_memory_goes_back_to_the_os():
    proc = psutil.Process()
    # ~200 MB of 1 KiB blocks from malloc's heap (below the mmap threshold); keeping every
    # 64th pins the heap's top, so glibc cannot shrink it by itself when the rest is freed.
    blocks = [bytes(1024) + bytes([i % 256]) for i in range(200_000)]
    kept = blocks[::64]
    del blocks
    before = proc.memory_info().rss
    assert release_free_heap() is True
    after = proc.memory_info().rss
    assert before - after > 100 * 2**20, (before / 2**20, after / 2**20)
    assert len(kept) == 3125


def test_closing_a_cached_pair_trims_the_heap(monkeypatch):
    import evaluation.rollout as rollout

    calls, closed = [], []

    class Closable:
        def close(self):
            closed.append(self)

    monkeypatch.setattr(rollout, "release_free_heap", lambda: calls.append(1) or True)
    rollout._close_pair((Closable(), Closable()))
    assert len(closed) == 2 and calls == [1]
