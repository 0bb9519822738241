"""Write a file whole or not at all.

:func:`atomic_path` gives a writer a temporary file in the target's folder
and moves it over the target with :func:`os.replace` only once the writer
has finished, so a reader never sees a partial file, an interrupted or
failed write leaves no trace, and an existing file is either kept or
replaced whole.  The standard library has the pieces
(:func:`tempfile.mkstemp`, :func:`os.replace`) but no helper that joins them
with the permissions an ordinary ``open(path, "w")`` would give.

A process that must end at once (the command line's second chance on
Ctrl-C in ``cli/interrupts.py``, ends it with ``os._exit``, which runs no
``finally``) calls :func:`remove_unfinished` first: every temporary of
:func:`atomic_path`, and every path a writer marks with :func:`unfinished`,
is removed.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


_UNFINISHED: set[Path] = set()
"""Files and folders being written now (:func:`unfinished`)."""


@contextlib.contextmanager
def unfinished(path: str | os.PathLike) -> Iterator[Path]:
    """Mark ``path`` (a temporary file or folder being written) as unfinished for the ``with`` block:
    :func:`remove_unfinished` removes it if the process has to end inside the block."""
    path = Path(path)
    _UNFINISHED.add(path)
    try:
        yield path
    finally:
        _UNFINISHED.discard(path)


def remove_unfinished() -> None:
    """Remove every file and folder marked :func:`unfinished` now (before ``os._exit``)."""
    for path in list(_UNFINISHED):
        if path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)


def current_umask() -> int:
    """The process umask (read by setting and restoring it: there is no getter)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success move it to ``path``.

    The temporary file ``.<name>.<random><suffix>`` is created (empty) in
    the folder of ``path`` and keeps its extension, so writers that choose
    a format from the extension work unchanged.  When the ``with`` block
    ends normally the file gets the permissions ``0o666 & ~umask`` (those of
    a newly created file) and replaces ``path`` atomically (same file
    system).  On any exception, including ``KeyboardInterrupt``, the
    temporary file is removed and the exception propagates; ``path`` is
    untouched.

    Raises
    ------
    FileNotFoundError
        If the folder of ``path`` does not exist (before anything is written).
    OSError
        If the folder is not writable, or the writer fails (e.g. a full device); its
        ``filename`` is then ``path`` unless the writer named another file.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write '{path}': folder '{path.parent}' does not exist")
    descriptor, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=path.suffix)
    os.close(descriptor)
    try:
        with unfinished(temporary):
            yield Path(temporary)
            os.chmod(temporary, 0o666 & ~current_umask())
            os.replace(temporary, path)
    except BaseException as error:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temporary)
        if isinstance(error, OSError) and error.errno is not None and error.filename in (None, temporary):
            error.filename = os.fspath(path)  # a full device's ENOSPC names no file: name the target
        raise


def writable(folder: str | os.PathLike) -> bool:
    """Whether files can be created in ``folder``: it exists and may be written and entered, or it
    does not exist yet and its nearest existing parent may (so that it can be made)."""
    path = Path(folder).absolute()
    while not path.exists():
        path = path.parent
    return path.is_dir() and os.access(path, os.W_OK | os.X_OK)
