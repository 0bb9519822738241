"""The ``bem`` command: one subcommand per job (bem/DESIGN.md section 6).

Every subcommand prints a human table by default and one JSON object with
``--json``; bad input ends with a one-line ``bem <command>: error: ...`` on
stderr and exit code 2, and leaves no partial output file.
"""
from __future__ import annotations

import argparse
import sys

from cli import flow, frames, interrupts, mesh, resistance, sweep, swim, validate


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("stokes-bem")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "(not installed)"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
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


def main(argv: list[str] | None = None) -> int:
    """Run one subcommand; Ctrl-C and SIGTERM stop it within about a second with exit code 130 and a
    line on how to resume (:mod:`cli.interrupts`)."""
    args = build_parser().parse_args(argv)
    # as the program (no argv), an interrupted run ends the process itself; a caller gets 130
    return interrupts.run(lambda: args.handler(args), _interrupted_line(args), exit_process=argv is None)


if __name__ == "__main__":
    sys.exit(main())
