"""Ctrl-C and SIGTERM for every ``bem`` command: exit 130 within about a second, no process left.

The first SIGINT or SIGTERM raises ``KeyboardInterrupt`` in the main thread, so the command unwinds
as any exception unwinds it: worker pools terminate their processes (:func:`bem.batch.worker_pool`),
a local Dask cluster closes, atomic writes remove their temporaries (:mod:`bem.atomic`), and
:func:`cli.main.main` prints one line and returns 130.

Two things can hold that path up: a call that does not come back to the interpreter for seconds
(one LAPACK factorization of a large dense matrix, a numba loop over every element) and a cleanup
that waits on other processes (a Dask cluster closing its workers gracefully).  Neither may delay the
exit, so a watch thread, woken by the signal itself (:func:`signal.set_wakeup_fd`: the interpreter's
C-level handler writes the signal number to a pipe whether or not the main thread runs Python code),
allows the main thread :data:`GRACE_SECONDS`; then (at once on a second signal) it kills every process
this one started (with their children), removes the files and folders still being written
(:func:`bem.atomic.remove_unfinished`), prints the same line and ends the process with status 130.
The program does the same once the main thread has unwound: the interpreter's own teardown would
take another second.

SIGINT is caught even if the process was started with it ignored (a job a non-interactive shell
put in the background): a user who sends it means to stop the run.
"""
from __future__ import annotations

import os
import select
import signal
import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType

GRACE_SECONDS = 1.0
"""How long the main thread has to unwind after the first signal before the process is ended for it."""

INTERRUPTED = 130
"""Exit status of an interrupted command (128 + SIGINT, the shells' convention), for SIGTERM too."""

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupts:
    """Context of one command run: its signal handlers and the watch thread (see the module).

    line : the one line printed on stderr when the run is interrupted (without its newline).
    """

    def __init__(self, line: str) -> None:
        self.line = line
        self._reported = threading.Lock()
        self._said = False
        self._stderr = 2  # a copy of it once the process is silenced (end_now)
        self._raised = False
        self._active = threading.current_thread() is threading.main_thread()  # signals are the main thread's

    def __enter__(self) -> Interrupts:
        if not self._active:
            return self
        self._read, self._write = os.pipe()
        os.set_blocking(self._write, False)
        self._previous_fd = signal.set_wakeup_fd(self._write, warn_on_full_buffer=False)
        self._previous = {s: signal.signal(s, self._handle) for s in _STOP_SIGNALS}
        self._watch = threading.Thread(target=self._watch_signals, name="bem-interrupts", daemon=True)
        self._watch.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if not self._active or (self._raised and kind is not None):  # a signal not yet handled keeps
            return  # its handlers and the watch (and its deadline) to the end of the process
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        signal.set_wakeup_fd(self._previous_fd)
        os.write(self._write, b"\0")  # wakes the watch thread to end
        self._watch.join()
        os.close(self._read)
        os.close(self._write)

    def _handle(self, signum: int, frame: object) -> None:
        """The Python-level handler (main thread): the first signal unwinds the command; the watch
        thread, woken by the same signal, handles any later one."""
        if not self._raised:
            self._raised = True
            raise KeyboardInterrupt

    def report(self) -> int:
        """Print the interrupted line on stderr once (whichever thread comes first), on a line of its
        own (the signal may have cut a status line or a progress bar short); returns the exit status."""
        with self._reported:
            if not self._said:
                self._said = True
                os.write(self._stderr, f"\n{self.line}\n".encode(errors="replace"))
        return INTERRUPTED

    def _watch_signals(self) -> None:
        deadline = None
        while True:
            timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
            ready, _, _ = select.select([self._read], [], [], timeout)
            if not ready:  # the grace is over
                break
            numbers = os.read(self._read, 64)
            if b"\0" in numbers:
                return
            stops = [n for n in numbers if n in _STOP_SIGNALS]
            if stops and deadline is not None:  # a second signal: no more waiting
                break
            if stops:
                deadline = time.monotonic() + GRACE_SECONDS
        self.end_now()

    def end_now(self) -> None:
        """Silence this process (the main thread may still print, for instance that a worker it waits
        for died), kill its descendants, remove unfinished outputs, report, and end it with status
        130 at once (``os._exit``: no interpreter teardown, which takes a second once numba and the
        thread pools are loaded)."""
        if threading.current_thread() is threading.main_thread():  # the watch thread must not wait on
            for stream in (sys.stdout, sys.stderr):  # a buffer the main thread may hold
                try:
                    stream.flush()
                except (OSError, ValueError):
                    pass
        with self._reported:
            if self._stderr == 2:  # not yet silenced (both threads may come here)
                self._stderr = os.dup(2)
                silent = os.open(os.devnull, os.O_WRONLY)
                os.dup2(silent, 1)
                os.dup2(silent, 2)
        try:
            kill_descendants()
            from bem.atomic import remove_unfinished
            remove_unfinished()
        finally:
            self.report()
            os._exit(INTERRUPTED)


def kill_descendants() -> None:
    """SIGKILL every process this one started and their children (a Dask nanny may start a new
    worker as its old one dies: a second pass takes those)."""
    import psutil
    me = psutil.Process()
    for _ in range(2):
        for child in me.children(recursive=True):
            try:
                child.kill()
            except psutil.NoSuchProcess:
                pass
        time.sleep(0.05)


def run(command: Callable[[], int], line: str, exit_process: bool) -> int:
    """``command()`` under :class:`Interrupts`: its status, or 130 with ``line`` on stderr if a
    signal stopped it.

    exit_process : once an interrupted command has unwound, end the process
        (:meth:`Interrupts.end_now`) instead of returning 130 (for the program; a caller in the
        same process gets the status).
    """
    with Interrupts(line) as interrupts:
        try:
            return command()
        except KeyboardInterrupt:
            if exit_process:
                interrupts.end_now()
            sys.stderr.flush()
            return interrupts.report()
