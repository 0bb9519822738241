"""How long `bem --help` and each `bem COMMAND --help` take, against a bare interpreter start.

    python benchmarks/cli_help.py [--repeat 5]

Each command runs in a fresh interpreter (as a user's shell would start it);
the best of ``--repeat`` runs is printed, with the interpreter's own start-up
(``python -c pass``) measured in the same run for comparison.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

COMMANDS = ([], ["swim"], ["resistance"], ["validate"], ["mesh"], ["frames"], ["flow"], ["sweep"])


def best_of(argv: list[str], repeat: int) -> float:
    """Fewest wall seconds of ``repeat`` runs of the command ``argv`` (its output discarded)."""
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    """Time ``bem --help`` and each command's ``--help`` against a bare ``python -c pass``; print the table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    bare = best_of([sys.executable, "-c", "pass"], args.repeat)
    print(f"load average {os.getloadavg()[0]:.2f}; python -c pass: {bare:.3f} s")
    for command in COMMANDS:
        seconds = best_of([sys.executable, "-m", "cli.main", *command, "--help"], args.repeat)
        print(f"bem {' '.join(command + ['--help']):20s} {seconds:6.3f} s  ({seconds / bare:5.1f} x start-up)")


if __name__ == "__main__":
    main()
