"""The ``bem`` command: one subcommand per job (bem/DESIGN.md section 6).

Every subcommand prints a human table by default and one JSON object with
``--json``; bad input ends with a one-line ``bem <command>: error: ...`` on
stderr and exit code 2, and leaves no partial output file.  Here, for every
command: a job too large for this machine's memory or disk
(:class:`bem.failures.ProblemTooLarge`, raised before any work) is bad input
too; a file or the standard output that cannot be written (a full device,
an I/O error) ends with one line naming it and exit code 1.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import os
import sys

from bem.failures import ProblemTooLarge
from cli import flow, frames, interrupts, mesh, resistance, sweep, swim, validate


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("stokes-bem")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "(not installed)"


class _Parser(argparse.ArgumentParser):
    """argparse's parser, but a help, version or usage text that cannot be written raises (argparse's
    own ``_print_message`` drops the OSError, so ``bem --help > /dev/full`` ended with exit 0)."""

    def _print_message(self, message: str, file=None) -> None:
        if message:
            stream = file or sys.stderr
            try:
                stream.write(message)
                stream.flush()
            except OSError:
                if stream is sys.stdout:
                    raise
                # a usage error to a standard error that takes nothing: its exit status 2 still says it


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="bem", description="Boundary element Stokes flow: dense swimmers, parameter sweeps, resistance of rigid bodies, "
                                "flow fields, validation, meshes.")
    parser.add_argument("--version", action="version", version=f"stokes-bem {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (swim, sweep, resistance, flow, validate, mesh, frames):
        module.add_parser(sub)
    return parser


def _interrupted_line(args: argparse.Namespace) -> str:
    """The line an interrupted command prints: where its finished solves are kept, or the option of
    this command that would keep them (none for a command that has no cache)."""
    if args.command == "validate":
        cache, option = (f"{args.out}/cache" if args.out else None), "--out DIR"
    elif hasattr(args, "cache"):
        cache, option = args.cache, "--cache DIR"
    else:
        return f"bem {args.command}: interrupted"
    resume = (f"finished solves are kept in {cache}: run the same command again to resume" if cache
              else f"give {option} to keep finished solves across an interruption")
    return f"bem {args.command}: interrupted; {resume}"


class _NamedStdout:
    """``sys.stdout`` whose write errors (a full device, a closed pipe) name it as their file, so that
    :func:`main` can tell them from those of the output files."""

    NAME = "<stdout>"

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        with self._named():
            return self._stream.write(text)

    def flush(self) -> None:
        with self._named():
            self._stream.flush()

    def __getattr__(self, name: str):
        return getattr(self._stream, name)

    @contextlib.contextmanager
    def _named(self):
        try:
            yield
        except OSError as error:
            if error.filename is None:
                error.filename = self.NAME
            raise


_WRITE_ERRORS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EPIPE)
"""The errors of a write that the device, not the input, refuses: full, over quota, too large, read-only, closed."""


def _system_failure(error: OSError) -> str:
    """One line on an OSError: what could not be written (a file, the standard output) and why."""
    what = ("the standard output" if error.filename == _NamedStdout.NAME
            else None if error.filename is None else f"'{os.fsdecode(error.filename)}'")
    if what is None:
        return str(error)
    return f"{'could not write ' if error.errno in _WRITE_ERRORS else ''}{what}: {error.strerror or error}"


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; Ctrl-C and SIGTERM stop it within about a second with exit code 130 and a
    line on how to resume (:mod:`cli.interrupts`)."""
    try:
        args = build_parser().parse_args(argv)
    except OSError as error:  # --help or --version to a full device (_Parser)
        print(f"bem: failed: could not write the standard output: {error.strerror or error}", file=sys.stderr)
        return 1
    # as the program (no argv), an interrupted run ends the process itself; a caller gets 130
    return interrupts.run(lambda: _run(args), _interrupted_line(args), exit_process=argv is None)


def _run(args: argparse.Namespace) -> int:
    """``args.handler(args)`` with the standard output named in its write errors: an output that
    cannot be written is one line and exit 1, a job too large for the machine one line and exit 2."""
    stdout, sys.stdout = sys.stdout, _NamedStdout(sys.stdout)
    try:
        code = args.handler(args)
        sys.stdout.flush()  # a full device is found here, not by the interpreter's own flush at exit
        return code
    except ProblemTooLarge as error:  # estimated before any work: bad input
        print(f"bem {args.command}: error: {error}", file=sys.stderr)
        return 2
    except MemoryError:
        print(f"bem {args.command}: failed: ran out of memory: give a smaller problem (fewer elements, samples, "
              "points or frames)", file=sys.stderr)
        return 1
    except OSError as error:  # the commands refuse bad input with exit 2 before any work: this is the system's
        print(f"bem {args.command}: failed: {_system_failure(error)}", file=sys.stderr)
        return 1
    finally:
        sys.stdout = stdout


if __name__ == "__main__":
    sys.exit(main())
