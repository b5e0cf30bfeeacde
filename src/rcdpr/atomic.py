"""Atomic file output shared by every writer of the core (plans, maps, plots, the map store).

A file is written to a temporary file in the target's directory and moved onto the target with
``os.replace`` only once it is complete, so a reader never sees a half-written file and a failed
write leaves nothing behind.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def atomic_path(path, suffix: str = "", *, make_parents: bool = False) -> Iterator[str]:
    """Name of a temporary file that becomes ``path`` when the ``with`` block succeeds.

    The temporary file (``.tmp-<name>.*<suffix>`` in ``path``'s directory, so the final
    ``os.replace`` never crosses file systems) exists and is empty when the block starts; it
    gets the mode a plain ``open`` would give (``0o666 & ~umask``, not ``mkstemp``'s 0600). On
    any exception it is removed and the exception propagates; ``path`` is then untouched.

    Parameters
    ----------
    path : path-like
        Final file.
    suffix : str
        Suffix of the temporary name (some writers, e.g. ``np.savez`` on a name, append their
        extension when it is missing).
    make_parents : bool
        Create ``path``'s directory first.

    Yields
    ------
    str
        Temporary file name to write to.
    """
    path = Path(os.path.abspath(os.fspath(path)))
    if make_parents:
        path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".tmp-{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically (see :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)


def atomic_savefig(fig, path, **savefig_kwargs) -> None:
    """``fig.savefig`` to ``path`` (PNG) atomically (see :func:`atomic_path`)."""
    with atomic_path(path, ".png") as tmp:
        fig.savefig(tmp, format="png", **savefig_kwargs)
