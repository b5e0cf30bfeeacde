"""Reading the files a problem names, confined to data directories without a check-then-open race.

A request's problem YAML, its path file and its meshes must lie inside the node's
``data_dirs``. Checking ``os.path.realpath(name)`` and then opening ``name``
leaves a window in which a symbolic link can be swapped to point outside. :func:`read_confined`
closes it: it resolves the name once, checks the resolved path, opens **that** path with
``O_NOFOLLOW`` (a last component replaced by a link since the check is refused), and checks
the file actually opened -- ``/proc/self/fd/N`` on Linux, which the kernel resolves for the
open descriptor, so a parent directory swapped for a link is caught too; elsewhere the
descriptor's device and inode against the resolved path's -- before reading a byte of it.
"""

from __future__ import annotations

import errno
import os
import pathlib
import stat
from typing import Optional, Sequence

from rcdpr.errors import ProblemError


class FileNotAllowedError(ProblemError):
    """A file named in a request lies outside the configured data directories."""


def real_path(p) -> pathlib.Path:
    """``p`` with ``~`` expanded and every symbolic link resolved (opens nothing)."""
    return pathlib.Path(os.path.realpath(os.path.expanduser(os.fspath(p))))


def inside(path: pathlib.Path, roots: Sequence[pathlib.Path]) -> bool:
    """Whether the resolved ``path`` is one of ``roots`` or lies below one."""
    return any(path == r or r in path.parents for r in roots)


def _before_open(path: pathlib.Path) -> None:
    """Called between the check and the open (a seam for the race tests); does nothing."""


def _opened_path(fd: int) -> Optional[pathlib.Path]:
    try:
        return pathlib.Path(os.readlink(f"/proc/self/fd/{fd}"))
    except OSError:
        return None


def read_confined(name, roots: Sequence[pathlib.Path], field: str,
                  max_bytes: Optional[int] = None) -> bytes:
    """The bytes of file ``name``, which must lie inside ``roots`` (resolved directories).

    Parameters
    ----------
    name : path-like
        The file (absolute, or relative to the current directory).
    roots : sequence of pathlib.Path
        Allowed directories, already resolved (:func:`real_path`).
    field : str
        Field named in the errors.
    max_bytes : int, optional
        Refuse larger files before reading them.

    Raises
    ------
    FileNotAllowedError
        The file lies outside ``roots``, at the check or at the open (a link swapped in
        between); the message says nothing about the file but its name.
    ProblemError
        Missing, not a regular file, too large, unreadable.
    """
    shown = os.fspath(name)
    not_allowed = FileNotAllowedError(field, f"{shown!r} is not allowed: it lies outside the "
                                             "data directories")
    real = real_path(name)
    if not inside(real, roots):
        raise not_allowed
    _before_open(real)
    try:
        fd = os.open(real, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | os.O_NONBLOCK)
    except FileNotFoundError:
        raise ProblemError(field, f"file {shown!r} does not exist") from None
    except OSError as exc:
        if getattr(os, "O_NOFOLLOW", 0) and exc.errno == errno.ELOOP:   # became a link
            raise not_allowed from None
        raise ProblemError(field, f"cannot read {shown!r}: {exc.strerror}") from None
    try:
        st = os.fstat(fd)
        opened = _opened_path(fd)
        if opened is not None:
            ok = inside(opened, roots)
        else:
            try:
                now = os.stat(real, follow_symlinks=False)
                ok = (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)
            except OSError:
                ok = False
        if not ok:
            raise not_allowed
        if stat.S_ISDIR(st.st_mode):
            raise ProblemError(field, f"{shown!r} is a directory, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise ProblemError(field, f"{shown!r} is not a regular file")
        if max_bytes is not None and st.st_size > max_bytes:
            raise ProblemError(field, f"file {shown!r} has {st.st_size:,} bytes, more than the "
                                      f"limit of {max_bytes:,}")
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb") as fh:
            fd = -1
            return fh.read()
    finally:
        if fd >= 0:
            os.close(fd)


# --------------------------------------------------------------------------------------------
# names of the files we write
# --------------------------------------------------------------------------------------------

#: Longest file stem derived from a user-given name (case name, task id) [characters]; file
#: systems allow 255 bytes per component, and suffixes and time stamps are appended.
MAX_STEM = 100


def check_name(name: str, field: str = "name") -> str:
    r"""A user-given name that output files are named after (a case name): refuse what cannot be
    one path component -- empty, longer than :data:`MAX_STEM`, ``.`` / ``..``, a ``/`` or ``\``,
    or a control character (NUL, BEL, newline, ...) -- with ``field`` named.
    """
    if not isinstance(name, str) or not name.strip():
        raise ProblemError(field, "must be a non-empty text")
    bad = next((c for c in name if ord(c) < 32 or ord(c) == 127), None)
    if bad is not None:
        raise ProblemError(field, f"contains the control character {bad!r} (position "
                                  f"{name.index(bad)})")
    if len(name) > MAX_STEM:
        raise ProblemError(field, f"has {len(name):,} characters, more than {MAX_STEM} (it "
                                  "names the output files)")
    if "/" in name or "\\" in name or name in (".", "..") or name.startswith("."):
        raise ProblemError(field, f"{name!r} cannot name output files: no '/' or '\\', and it "
                                  "must not start with '.' (files are written as "
                                  "<out>/<name>.<suffix>)")
    return name


def file_stem(text: str, default: str = "task") -> str:
    """A safe file stem from any text (a task id from a request): characters other than
    letters, digits, ``-``, ``_`` and ``.`` become ``_``, a leading ``.`` too, and a stem longer
    than :data:`MAX_STEM` is cut and ends with 8 hex digits of its SHA-256 (distinct texts stay
    distinct). Never empty, never a path.
    """
    import hashlib
    s = "".join(c if (c.isascii() and c.isalnum()) or c in "-_." else "_" for c in str(text))
    if s.startswith("."):
        s = "_" + s[1:]
    if len(s) > MAX_STEM:
        digest = hashlib.sha256(str(text).encode("utf-8", "surrogatepass")).hexdigest()[:8]
        s = s[:MAX_STEM - 9] + "-" + digest
    return s or default


def output_file(out_dir, name: str, field: str = "name") -> pathlib.Path:
    """``<out_dir>/<name>``, refused (naming ``field``) unless it is one file directly inside
    ``out_dir``: the one check every writer of an output file named after user input makes.
    """
    if (not isinstance(name, str) or not name or "/" in name or "\\" in name or "\0" in name
            or name in (".", "..")):
        raise ProblemError(field, f"{name!r} is not a file name inside the output directory")
    out = pathlib.Path(out_dir)
    path = out / name
    if path.parent != out or len(name.encode("utf-8", "surrogatepass")) > 255:
        raise ProblemError(field, f"{name[:80]!r} is not a file name inside the output directory")
    return path
