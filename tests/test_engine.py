"""The towed-solve engine (bem/batch.py): its cache keys, entry checks, permissions and signals.

References: the exact drag of a sphere, ``6 pi mu a``, for the breathing sphere and for two sizes
sharing one cache; real processes for Ctrl-C, SIGTERM and SIGKILL.
"""
from __future__ import annotations

import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest

import meshes
from bem.batch import entry_name, shape_key, solve_shapes
from bem.sampling import sample_period
from bem.swimmer import DeformingPart, Swimmer

MU = 0.9
REPO = Path(__file__).resolve().parents[1]


def breathing_sphere(amplitude: float = 0.2) -> Swimmer:
    """A sphere of radius ``a(t) = 1 + amplitude sin(t)``: only its size changes."""
    ref = meshes.sphere(1.0, 2)

    def nodes(t: float) -> np.ndarray:
        return (1.0 + amplitude * np.sin(t)) * ref.nodes

    return Swimmer((DeformingPart(ref.elements, nodes),), 2 * np.pi, 1.0, MU)


def test_breathing_sphere_solves_every_size(tmp_path) -> None:
    """Every sample has its own resistance: 6 pi mu a(t) to the 320-element mesh error (5e-4, measured 4e-4)."""
    swimmer = breathing_sphere()
    with pytest.warns(UserWarning, match="volume changes"):
        sampled = sample_period(swimmer, 8, workers=1, cache_dir=tmp_path)
    radius = 1.0 + 0.2 * np.sin(2 * np.pi * np.arange(8) / 8)
    drag = sampled.samples.resistance[:, 0, 0]
    assert sampled.distinct_shapes == 5  # sin takes 5 distinct values at 8 equispaced phases
    assert np.abs(drag / (6 * np.pi * MU * radius) - 1).max() < 5e-4


def test_two_sizes_share_a_cache_without_mixing(tmp_path) -> None:
    """A radius-2 run after a radius-1 run in the same cache gets radius-2 drag (4x the torque arm, 2x the force)."""
    small, large = meshes.sphere(1.0, 1), meshes.sphere(2.0, 1)
    first = solve_shapes({shape_key(small): small}, MU, workers=1, cache_dir=tmp_path)
    second = solve_shapes({shape_key(large): large}, MU, workers=1, cache_dir=tmp_path)
    assert shape_key(small) != shape_key(large)
    r1, r2 = first[shape_key(small)].resistance, second[shape_key(large)].resistance
    assert abs(r2[0, 0] / r1[0, 0] - 2.0) < 1e-12 and abs(r2[3, 3] / r1[3, 3] - 8.0) < 1e-12
    assert len(list(tmp_path.glob("*.npz"))) == 2


def test_key_separates_position_and_viscosity_but_not_rounding() -> None:
    s = meshes.sphere(1.0, 1)
    moved = s.translated(np.array([1e-3, 0, 0]))
    again = s.translated(np.array([1e-15, 0, 0]))  # the two visits of one shape differ by rounding
    assert shape_key(s) != shape_key(moved) and shape_key(s) == shape_key(again)
    assert entry_name(shape_key(s), 1.0) != entry_name(shape_key(s), 1.0 + 1e-12)


@pytest.mark.parametrize("damage", ["truncate", "garbage", "checksum", "center"])
def test_corrupt_entry_is_named_recomputed_and_replaced(tmp_path, damage) -> None:
    s = meshes.sphere(1.0, 1)
    key = shape_key(s)
    good = solve_shapes({key: s}, MU, workers=1, cache_dir=tmp_path)[key]
    path = tmp_path / entry_name(key, MU)
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[:200])
    elif damage == "garbage":
        path.write_bytes(b"not a numpy file")
    else:  # a changed resistance, or a changed reference point of R and the tractions
        with np.load(path) as data:
            arrays = dict(data)
        name = "resistance" if damage == "checksum" else "center"
        arrays[name] = arrays[name] + 1e-9 * np.abs(arrays["resistance"]).max()
        np.savez(path, **arrays)
    with pytest.warns(UserWarning, match=f"cache entry {path} is corrupt"):
        again = solve_shapes({key: s}, MU, workers=1, cache_dir=tmp_path)[key]
    assert again.seconds > 0 and np.array_equal(again.resistance, good.resistance)
    reread = solve_shapes({key: s}, MU, workers=1, cache_dir=tmp_path)[key]
    assert reread.seconds == 0 and np.array_equal(reread.resistance, good.resistance)


def test_cache_files_get_the_umask_permissions(tmp_path) -> None:
    s = meshes.sphere(1.0, 0)
    old = os.umask(0o022)
    try:
        solve_shapes({shape_key(s): s}, MU, workers=1, cache_dir=tmp_path)
    finally:
        os.umask(old)
    (path,) = tmp_path.glob("*.npz")
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


# --------------------------------------------------------------------------- signals, real processes

SWIM = [sys.executable, "-m", "cli.main", "swim", "--subdivisions", "2", "--samples", "16", "--workers", "2",
        "--quiet"]


def _default_interrupt() -> None:
    """In the child before it runs: SIGINT as a terminal's Ctrl-C finds it.  A shell that runs the
    tests as a background job starts them with SIGINT ignored (POSIX), which a child inherits and
    Python then leaves ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_swim(cache: Path) -> subprocess.Popen:
    return subprocess.Popen([*SWIM, "--cache", str(cache)], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_interrupt)


def entries(cache: Path) -> list[Path]:
    """The finished cache entries (the one being written is a hidden ``.<name>.<random>.npz``)."""
    return [p for p in cache.glob("*.npz") if not p.name.startswith(".")]


def wait_for_entries(process: subprocess.Popen, cache: Path, count: int, timeout: float = 300) -> list[int]:
    """Wait until ``count`` solves are cached and the worker processes are alive; their pids."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        workers = [c.pid for c in psutil.Process(process.pid).children(recursive=True)]
        if len(entries(cache)) >= count and len(workers) >= 2:
            return workers
        time.sleep(0.1)
    process.kill()
    raise AssertionError("no cache entries in time")


def gone(pids: list[int], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not any(psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE for p in pids):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupt_stops_fast_keeps_solves_and_resumes(tmp_path, signum) -> None:
    cache = tmp_path / "cache"
    process = start_swim(cache)
    workers = wait_for_entries(process, cache, 1)
    sent = time.monotonic()
    process.send_signal(signum)
    _, err = process.communicate(timeout=30)
    stopped = time.monotonic() - sent
    assert process.returncode == 130 and stopped < 2.0, (stopped, err)
    assert err.strip().splitlines()[-1] == (f"bem swim: interrupted; finished solves are kept in {cache}: "
                                            "run the same command again to resume")
    assert "Traceback" not in err
    assert gone(workers, 2.0)
    kept = len(entries(cache))
    assert kept >= 1 and not list(cache.glob(".*"))  # no temporary files left
    resumed = subprocess.run([*SWIM, "--cache", str(cache), "--json"], cwd=REPO, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    import json
    record = json.loads(resumed.stdout)
    assert record["distinct_shapes"] == 9 and len(entries(cache)) == 9


def test_workers_exit_when_the_main_process_is_killed(tmp_path) -> None:
    cache = tmp_path / "cache"
    process = start_swim(cache)
    workers = wait_for_entries(process, cache, 1)  # the workers are computing
    process.kill()
    process.wait(timeout=10)
    assert gone(workers, 2.0)


def test_kernels_compile_once_in_the_parent_and_say_so(tmp_path) -> None:
    """With an empty numba cache the first solve compiles (and says how long); the next run loads."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    code = "from bem.batch import compile_kernels; print(compile_kernels())"
    first = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True)
    second = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=env, capture_output=True, text=True)
    assert first.returncode == 0 and second.returncode == 0, first.stderr + second.stderr
    assert float(first.stdout) > 0 and second.stdout.strip() == "None"


POOL_WHILE_COMPILING = """
import numba, numpy as np, threadpoolctl
from bem.batch import worker_pool

@numba.njit(parallel=True)
def total(x):
    s = 0.0
    for i in numba.prange(x.size):
        s += x[i]
    return s

total(np.ones(8))  # this process's numba threads run, as after any towed solve here
with worker_pool(1) as pool:
    threads = pool.submit(numba.get_num_threads).result()
    blas = pool.submit(threadpoolctl.threadpool_info).result()
    numba.njit(lambda x: x + 1)(1)  # compiled here while the pool is open (a kernel not yet in the cache)
print(threads, sorted({lib["num_threads"] for lib in blas}))
"""


def test_this_process_compiles_while_the_pool_is_open(tmp_path) -> None:
    """The pool sets its workers' threads in the workers, not through this process's environment: with an
    empty numba cache (a fresh install) this process compiles while the pool is open (numba refuses a
    changed NUMBA_NUM_THREADS once its threads run), and each worker has one numba and one BLAS thread."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    env.pop("NUMBA_NUM_THREADS", None)
    run = subprocess.run([sys.executable, "-c", POOL_WHILE_COMPILING], cwd=REPO, env=env, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr
    assert run.stdout.split(None, 1) == ["1", "[1]\n"]
