"""Checks of command-line options, run before any work: one-line errors naming the option as given.

Every ``--out``, ``--plot``, ``-o`` and ``--cache`` of the ``bem`` commands
is checked here up front (folder exists and is writable, not a directory,
the extension exactly as the command writes it), so a run never computes
for minutes and then fails to write, and never names a temporary file.
"""
from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path


class OptionError(ValueError):
    """A command-line option that cannot work; the message is one line naming it."""


def _writable_folder(option: str, given: str, folder: Path) -> None:
    if not folder.is_dir():
        raise OptionError(f"{option} {given}: folder '{folder}' does not exist: create it or choose another path")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OptionError(f"{option} {given}: folder '{folder}' is not writable: choose another path")


def output_file(option: str, given: str | None, suffixes: Sequence[str]) -> None:
    """An output file path: ends in one of ``suffixes`` exactly, is not a folder, its folder is writable."""
    if given is None:
        return
    path = Path(given)
    if path.is_dir():
        raise OptionError(f"{option} {given}: is a folder: give a file name ending in {' or '.join(suffixes)}")
    suffix = path.suffix
    if suffix not in suffixes:
        same = [s for s in suffixes if s.lower() == suffix.lower()]
        fix = f"write it as {path.with_suffix(same[0]).name}" if same else f"end it in {' or '.join(suffixes)}"
        raise OptionError(f"{option} {given}: unsupported extension '{suffix}': {fix}")
    _writable_folder(option, given, path.parent)
    if path.exists() and not os.access(path, os.W_OK):
        raise OptionError(f"{option} {given}: the file exists and is read-only: choose another path")


def output_folder(option: str, given: str | None) -> None:
    """A folder the command creates or fills: not a file; it, or the folder it goes in, is writable."""
    if given is None:
        return
    path = Path(given)
    if path.exists() and not path.is_dir():
        raise OptionError(f"{option} {given}: is a file, not a folder: choose a folder path")
    _writable_folder(option, given, path if path.is_dir() else path.parent)


def cache_folder(option: str, given: str | None) -> None:
    """A cache folder: as :func:`output_folder`, except that an existing folder that can be read but
    not written is accepted (its entries are read, and what is not in it is computed, not stored)."""
    if given is not None and Path(given).is_dir() and os.access(given, os.R_OK | os.X_OK):
        return
    output_folder(option, given)


def plot_suffixes() -> tuple[str, ...]:
    """The extensions matplotlib writes (``.png``, ``.pdf``, ``.svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase
    return tuple(f".{ext}" for ext in FigureCanvasBase.get_supported_filetypes())


def finite_point(option: str, values: Sequence[float] | None, largest: float = 1e12) -> None:
    """Three finite coordinates no larger than ``largest`` in magnitude (past it, double precision
    cannot resolve a body of unit size: 1e12 x 1e-16 = 1e-4)."""
    if values is None:
        return
    if not all(math.isfinite(v) for v in values):
        raise OptionError(f"{option} {' '.join(f'{v:g}' for v in values)}: coordinates must be finite numbers")
    if max(abs(v) for v in values) > largest:
        raise OptionError(f"{option} {' '.join(f'{v:g}' for v in values)}: coordinates beyond {largest:g} "
                          "cannot be resolved in double precision: give a point near the body")


def positive(option: str, value: float | None) -> None:
    """A finite number > 0."""
    if value is not None and not (math.isfinite(value) and value > 0):
        raise OptionError(f"{option} {value:g}: must be a positive finite number")
