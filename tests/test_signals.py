"""Ctrl-C and SIGTERM stop every phase of every long command (cli/interrupts.py); a Dask scheduler
that dies under a run ends it with one line.

Each test starts a real ``bem`` command in a process group of its own (a terminal's Ctrl-C reaches the
whole process group: ``os.killpg``), waits for the line that marks the phase, sends the signal and
asserts: exit 130 within :data:`STOP_SECONDS`, the command's one interrupted line (naming only
options it has), no traceback from any process, no process it started left alive, nothing
half-written.  Phases are made long by their parameters on small meshes (Re_p = 3 for the dynamics,
many frames, a fine flow grid), not by large problems.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import psutil
import pytest

from cli import interrupts

REPO = Path(__file__).resolve().parents[1]

STOP_SECONDS = 2.5
"""The promise is 2 s: a command unwinds and ends itself, or is ended for it after
cli.interrupts.GRACE_SECONDS = 1 s (the local sweep, whose cluster closes slowly).  Measured on 2 cores
shared with other work: 0.17 to 0.7 s, the sweep 1.25 to 1.4 s; 0.5 s is left for a loaded machine."""

MARKER_SECONDS = 240
"""Most time a command may take to reach the phase under test (a cold start compiles the kernels)."""


@dataclass
class Stopped:
    status: int
    seconds: float
    stderr: str
    stdout: str
    survivors: list[psutil.Process]


def interrupt(argv: list[str], marker: str, signum: int, group: bool = True, ignored: bool = False,
              children: int = 0) -> Stopped:
    """Run ``bem argv``; when stderr matches ``marker`` (and at least ``children`` processes of
    it run) send ``signum`` to its process group (``group``) or to it alone; how it ended.

    ignored : start it with SIGINT ignored, as a non-interactive shell starts a background job.
    """
    def send(process: subprocess.Popen) -> None:
        os.killpg(process.pid, signum) if group else process.send_signal(signum)

    return run_until(argv, marker, send, ignored, children)


def run_until(argv: list[str], marker: str, act: Callable[[subprocess.Popen], None], ignored: bool = False,
              children: int = 0) -> Stopped:
    """Run ``bem argv``; when stderr matches ``marker`` (and at least ``children`` processes of it
    run) call ``act(process)``; how it ended, ``seconds`` counted from ``act``."""
    disposition = signal.SIG_IGN if ignored else signal.SIG_DFL

    def start() -> None:  # in the child: the SIGINT disposition a shell would give it
        signal.signal(signal.SIGINT, disposition)

    process = subprocess.Popen([sys.executable, "-m", "cli.main", *argv], cwd=REPO, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, start_new_session=True, preexec_fn=start)
    err, out = bytearray(), bytearray()
    readers = [threading.Thread(target=_drain, args=(stream, sink), daemon=True)
               for stream, sink in ((process.stderr, err), (process.stdout, out))]
    for reader in readers:
        reader.start()
    started: dict[int, psutil.Process] = {}
    deadline = time.monotonic() + MARKER_SECONDS
    try:
        while True:
            assert process.poll() is None, f"ended before {marker!r}: {bytes(err).decode(errors='replace')}"
            assert time.monotonic() < deadline, f"no {marker!r} in time: {bytes(err).decode(errors='replace')}"
            try:
                started.update({c.pid: c for c in psutil.Process(process.pid).children(recursive=True)})
            except psutil.NoSuchProcess:
                pass
            if re.search(marker, bytes(err).decode(errors="replace")) and len(started) >= children:
                break
            time.sleep(0.02)
        sent = time.monotonic()
        act(process)
        process.wait(timeout=60)
        seconds = time.monotonic() - sent
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    for reader in readers:
        reader.join(timeout=5)
    time.sleep(0.2)  # a process the command killed as it ended is reaped by init by now
    survivors = [p for p in started.values() if _alive(p)]
    for p in survivors:
        p.kill()
    return Stopped(process.returncode, seconds, bytes(err).decode(errors="replace"),
                   bytes(out).decode(errors="replace"), survivors)


def _drain(stream, sink: bytearray) -> None:
    while chunk := stream.read1(65536):
        sink.extend(chunk)


def _alive(p: psutil.Process) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def assert_stopped(run: Stopped, line: str) -> None:
    assert run.status == 130, (run.status, run.stderr)
    assert run.seconds < STOP_SECONDS, (run.seconds, run.stderr)
    assert "Traceback" not in run.stderr, run.stderr
    assert not run.survivors, [p.cmdline() for p in run.survivors]
    assert run.stderr.replace("\r", "\n").strip().splitlines()[-1] == line, run.stderr


SWIM = ["swim", "--subdivisions", "2", "--samples", "16", "--workers", "2"]
NO_CACHE = "give --cache DIR to keep finished solves across an interruption"


def test_swim_stops_during_the_towed_solves_with_its_workers() -> None:
    """Ctrl-C to the process group while two workers solve: they ignore it; the parent ends them."""
    run = interrupt(SWIM, r"towed solves:", signal.SIGINT, children=2)
    assert_stopped(run, f"bem swim: interrupted; {NO_CACHE}")
    assert run.stdout == ""


def test_swim_stops_during_the_dynamics_even_if_started_with_sigint_ignored() -> None:
    """After the towed solves (the dynamics at Re_p = 3: seconds of time integration), as a
    background job of a script: a SIGINT sent to it still stops it (it was ignored: the run went on)."""
    run = interrupt([*SWIM, "--Re-p", "3"], r"dynamics: ", signal.SIGINT, ignored=True)
    assert_stopped(run, f"bem swim: interrupted; {NO_CACHE}")
    assert run.stdout == ""


def test_resistance_stops_in_its_assembly_and_solve_and_names_no_cache(tmp_path) -> None:
    """SIGTERM to the process alone, while it assembles and factors (calls that do not return to
    Python for seconds on a large mesh); the line names no --cache, which this command has not.
    5120 elements: the default 1280 could finish before the signal on a quiet machine; the dense
    LU forced, which "auto" leaves to the hierarchical matrix at this size."""
    import meshes
    from bem.mesh_io import write
    write(meshes.sphere(1.0, 4), str(tmp_path / "ball.vtu"))
    run = interrupt(["resistance", str(tmp_path / "ball.vtu"), "--method", "lu"], r"lu solve \.\.\.", signal.SIGTERM,
                    group=False)
    assert_stopped(run, "bem resistance: interrupted")


def test_frames_stops_while_writing_and_leaves_no_folder(tmp_path) -> None:
    out = tmp_path / "frames"
    run = interrupt(["frames", "--subdivisions", "2", "--frames", "400", "-o", str(out)], r"frames -> ",
                    signal.SIGINT)
    assert_stopped(run, "bem frames: interrupted")
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its hidden staging copy


def test_flow_stops_at_its_field_points() -> None:
    run = interrupt(["flow", "--velocity", "1", "0", "0", "0", "0", "0", "--plane", "z=0", "--resolution", "150"],
                    r"field points:", signal.SIGTERM)
    assert_stopped(run, "bem flow: interrupted")


SWEEP = ["sweep", "--subdivisions", "2", "--samples", "8", "--vary", "beta=2,3,4", "--workers", "2"]


@pytest.mark.parametrize("signum, group", [(signal.SIGINT, True), (signal.SIGTERM, False)])
def test_local_sweep_stops_with_its_cluster(signum, group) -> None:
    """Ctrl-C to the group (the Dask workers ignore it: no worker traceback) or SIGTERM to the main
    process: the local cluster's worker processes are gone with it."""
    run = interrupt(SWEEP, r"sweep: +\d+%", signum, group=group, children=2)
    assert_stopped(run, f"bem sweep: interrupted; {NO_CACHE}")


def test_a_caller_in_the_same_process_gets_130_and_keeps_its_handlers(capfd) -> None:
    """``cli.main.main(argv)`` called in a program (the tests): an interrupted command returns 130 and
    the caller's own handlers and process outlive it (the watch thread does not end it later)."""
    def command() -> int:
        threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT)).start()
        time.sleep(30)
        return 0

    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert interrupts.run(command, "bem x: interrupted", exit_process=False) == 130
    time.sleep(interrupts.GRACE_SECONDS + 0.3)  # still here after the grace
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    assert capfd.readouterr().err == "\nbem x: interrupted\n"


STUCK = """
import subprocess, sys
import numba
from cli import interrupts

@numba.njit(nogil=True)
def spin(n):  # a call that does not come back to Python, as a large LU or a numba loop over elements
    s = 0.0
    for i in range(n):
        s += (i % 7) * 1e-9
    return s

def command():
    spin(10)
    subprocess.Popen(["sleep", "300"])  # a process this one started, as a worker
    print("spinning", file=sys.stderr, flush=True)
    spin(10**13)
    return 0

sys.exit(interrupts.run(command, "bem x: interrupted", exit_process=True))
"""


def test_a_call_that_does_not_return_is_cut_short_with_its_children() -> None:
    """The main thread in a compiled loop for minutes: 1 s after SIGTERM the watch thread kills the
    process it started, prints the line and ends the process with 130."""
    process = subprocess.Popen([sys.executable, "-c", STUCK], cwd=REPO, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    try:
        assert process.stderr.readline() == "spinning\n"
        children = psutil.Process(process.pid).children()
        time.sleep(0.5)  # into the compiled loop (a signal before it unwinds at once: on a busy machine)
        sent = time.monotonic()
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=60)
        seconds = time.monotonic() - sent
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
    err = process.stderr.read()
    assert process.returncode == 130 and seconds < STOP_SECONDS, (process.returncode, seconds, err)
    assert seconds >= interrupts.GRACE_SECONDS  # the grace was given
    assert err == "\nbem x: interrupted\n"
    assert len(children) == 1 and not _alive(children[0])


# --------------------------------------------------------------------------- a Dask scheduler that dies

LOST_SECONDS = 10.0
"""Promised: one line and exit 1 within 10 s of the scheduler's death (the client gives up
reconnecting within cli.swim.CONNECT_SECONDS = 5 s; measured 1.4 to 1.7 s)."""


@pytest.fixture
def doomed_scheduler() -> Iterator[tuple[str, subprocess.Popen]]:
    """A ``dask scheduler`` and one single-threaded ``dask worker`` on 127.0.0.1, for one test."""
    import socket
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    dask = [sys.executable, "-m", "dask"]
    quiet = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    scheduler = subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], **quiet)
    worker = subprocess.Popen([*dask, "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                               "--host", "127.0.0.1"], **quiet)
    try:
        yield address, scheduler
    finally:
        for p in (worker, scheduler):
            p.kill()
            p.wait()


@pytest.mark.parametrize("argv, marker", [
    (["sweep", "--subdivisions", "2", "--samples", "8", "--vary", "beta=2,3,4"], r"sweep: +\d+%"),
    (["swim", "--subdivisions", "2", "--samples", "8"], r"towed solves: +\d+%")], ids=["sweep", "swim"])
def test_a_scheduler_that_dies_under_a_run_ends_it_with_one_line(doomed_scheduler, argv, marker) -> None:
    address, scheduler = doomed_scheduler

    def kill(process: subprocess.Popen) -> None:
        time.sleep(0.5)  # the work is on the worker
        scheduler.kill()

    run = run_until([*argv, "--scheduler", address], marker, kill)
    assert run.status == 1, run.stderr
    assert run.seconds < LOST_SECONDS + 0.5, run.seconds
    assert "Traceback" not in run.stderr and "ERROR" not in run.stderr, run.stderr
    assert run.stderr.replace("\r", "\n").strip().splitlines()[-1] == (
        f"bem {argv[0]}: failed: the Dask scheduler at {address} stopped answering and the work it held is "
        "lost; give --cache DIR to keep finished solves across such a failure")
