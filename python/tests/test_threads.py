# The GIL is released while tamr works: many Python threads read one Container at once, and
# compresses from several threads each give what they give alone.

import sys
import threading
import time

import numpy as np
import pytest

import tamr
from conftest import CONTAINER_OPTIONS

THREADS = 6


@pytest.mark.parametrize("kind", list(CONTAINER_OPTIONS))
def test_threads_reading_one_container_get_what_one_thread_gets(containers, kind):
    c = tamr.open(containers[kind], cache_bytes=1 << 20)  # a small cache: bricks come and go
    requests = []
    for i in range(24):
        level, rank = i % c.levels, [None, 3, 7][i % 3]
        z, y, x = c.shape(level)
        box = (i % (x // 2), (2 * i) % (y // 2), (3 * i) % (z // 2), x - i % 3, y, z - i % 2)
        requests.append((level, rank, box))
    expected = [c.read(level, rank, box) for level, rank, box in requests]
    results = [[None] * len(requests) for _ in range(THREADS)]
    start = threading.Barrier(THREADS)

    def reader(t):
        start.wait()
        for k in range(len(requests)):
            i = (k + 5 * t) % len(requests)  # each thread its own order
            level, rank, box = requests[i]
            results[t][i] = c.at_rank(rank)[level].read(box) if rank else c.read(level, rank, box)

    threads = [threading.Thread(target=reader, args=(t,)) for t in range(THREADS)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for t in range(THREADS):
        for i, want in enumerate(expected):
            assert results[t][i] is not None and np.array_equal(results[t][i], want), (t, requests[i])


def seen_while_running(work, repeats=100):
    """How often this thread ran Python while another thread was inside work(), which it
    repeats until that is seen. With a switch interval of 100 s a thread only yields the GIL by
    blocking, or by C++ releasing it: 0 when work() holds the GIL throughout."""
    state = {"inside": False, "seen": 0, "error": None}

    def worker():
        try:
            for _ in range(repeats):
                state["inside"] = True
                work()
                state["inside"] = False
                if state["seen"]:
                    break
        except Exception as e:  # reported below
            state["error"] = e

    previous = sys.getswitchinterval()
    sys.setswitchinterval(100)
    try:
        thread = threading.Thread(target=worker)
        thread.start()
        while thread.is_alive():
            state["seen"] += state["inside"]
            time.sleep(0.0002)
        thread.join()
    finally:
        sys.setswitchinterval(previous)
    assert state["error"] is None
    return state["seen"]


def test_read_and_compress_release_the_gil(tmp_path, containers, volume):
    c = tamr.open(containers["global"], cache_bytes=0)
    assert seen_while_running(lambda: c.read(rank=4)) > 0
    assert seen_while_running(lambda: tamr.compress(volume, tmp_path / "g.tamr", brick=16, rank=8)) > 0


def test_compresses_in_threads_equal_one_at_a_time(tmp_path, volume):
    # Compresses from several threads run one at a time, each as it would alone (a build beside
    # another one would differ from it by a few units).
    alone = tmp_path / "alone.tamr"
    tamr.compress(volume, alone, brick=16, rank=8)
    paths = [tmp_path / f"t{i}.tamr" for i in range(4)]
    errors = []

    def run(path, threads):
        try:
            tamr.compress(volume, path, brick=16, rank=8, threads=threads)
        except Exception as e:  # reported below
            errors.append(e)

    threads = [threading.Thread(target=run, args=(p, [None, 1, 2, None][i])) for i, p in enumerate(paths)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    want = tamr.open(alone).read()
    for path in paths:
        assert np.array_equal(tamr.open(path).read(), want)


def openblas():
    import ctypes
    try:
        lib = ctypes.CDLL("libopenblas.so.0")
        lib.openblas_get_num_threads()
    except (OSError, AttributeError):
        pytest.skip("tamr is not linked with OpenBLAS here")
    return lib


def test_the_process_blas_thread_count_survives_concurrent_calls(tmp_path, containers, volume):
    # One setting for tamr and numpy alike: tamr's calls must leave it as they found it.
    blas = openblas()
    before = blas.openblas_get_num_threads()
    c = tamr.open(containers["global"], cache_bytes=1 << 20)
    threads = [threading.Thread(target=lambda: [c.read(level) for level in range(c.levels)]) for _ in range(THREADS)]
    threads.append(threading.Thread(target=tamr.compress, args=(volume, tmp_path / "b.tamr"), kwargs=dict(rank=8, threads=1)))
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert blas.openblas_get_num_threads() == before
