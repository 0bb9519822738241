"""The one check every benchmark that reports a parallel speed-up makes of it.

``n`` processes on ``n`` cores can at best run ``n`` times faster than one: a
larger figure means the one-process baseline was slowed by something else (a
threaded BLAS stalled by another process on the cores, a busy machine) and
the figure says nothing about the parallel code.  Such a figure is refused.

    from speedup import check_speedup   # a script in benchmarks/ (its folder is on sys.path)
    check_speedup("benchmarks/sweep.py", [1.8, 5.9], workers=2)
"""
from __future__ import annotations

import sys
from collections.abc import Sequence


def ceiling(workers: int | None = None) -> int:
    """The largest possible speed-up: the cores this process may use (its CPU affinity, else
    ``os.cpu_count()``; :func:`bem.batch.free_cores`), and at most ``workers`` when given."""
    from bem.batch import free_cores
    cores = free_cores()
    return cores if workers is None else max(1, min(cores, workers))


def check_speedup(script: str, speedups: Sequence[float], workers: int | None = None) -> None:
    """Exit with a one-line reason (status 1) if any of ``speedups`` exceeds :func:`ceiling`."""
    limit = ceiling(workers)
    impossible = [s for s in speedups if not s <= limit]
    if impossible:
        sys.exit(f"{script}: speed-up {', '.join(f'{s:.2f}x' for s in impossible)} above the {limit} "
                 f"core(s) it ran on is impossible: the one-process baseline was stalled (another process on "
                 "the cores, or a threaded BLAS beside it); figure refused, run it again on a quieter machine")
