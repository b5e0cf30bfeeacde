"""Persistent store of feasibility maps under their content key (paper §3.6).

A feasibility map of the bundled outer case costs 14,400 x 450 pose evaluations; a repeat
request must not pay it again. :class:`MapStore` is a plain key -> file store: one HDF5 file
per map, named by the map's key (:func:`rcdpr.mapping.key.map_key`, a SHA-256 content hash of
everything the map depends on; the store neither computes keys nor maps).

Files are written atomically (temporary file in the same directory, then ``os.replace``), so
a reader sees either no map or a complete one. Each file records its key, a completeness
flag written last, and a CRC-32 of every dataset (HDF5's Fletcher-32 filter would cost
~0.25 s per 50 MB dataset on load, CRC-32 of the array ~0.02 s);
a file that fails any of these checks -- truncated, bit-flipped, from another problem -- is
reported, removed and recomputed, never served.

A computation in progress writes every finished chunk of configurations to a per-key work
directory (``<root>/<key>.work/c<start>-<stop>.npz``, each atomic). An interrupted or
cancelled run therefore resumes from its finished chunks; the work directory is removed once
the map has been assembled and saved.

Layout of a map file ``<root>/<key>.h5``: one dataset per entry of
:attr:`FeasibilityMap.FIELDS <rcdpr.mapping.fmap.FeasibilityMap.FIELDS>` (``feasible`` bool,
``capacity_margin``, ``tension_norm``, ``position_error`` float64, ``failed`` uint8), all
``(n_configs, n_points)``; attributes ``key``, ``format``, ``complete``, ``crc32_<name>``,
``meta`` (JSON) and ``crc32_meta`` (its CRC-32: an edited ``meta`` is detected like a flipped
bit). A finished chunk that cannot be read for any reason (a flipped byte or a truncation of
the ``.npz`` fails its zip CRC) is discarded and recomputed.

**Out-of-core maps**. A map too large to hold in memory (the 10 cm outer grid:
352,836 x 450 poses, 4.1 GB in the dtypes of ``FIELDS``) is assembled on disk instead
(:class:`DiskAssembly`): one ``.npy`` file per field in ``<root>/<key>.work/assembly/``, each
finished chunk written into its rows with ``os.pwrite`` (no page of the map is mapped into the
process, so its memory stays bounded by the chunks in flight), and its range appended to a
journal ``done`` after its rows are written, so a killed run resumes from the journal. When
every row is written, the CRC-32 of each file's data and a manifest ``map.json`` (``format``
:data:`DISK_FORMAT`, ``key``, ``shape``, ``crc32_<name>``, ``meta``, ``crc32_meta``) are
written and the directory is renamed to ``<root>/<key>.npyd`` (atomic: a reader sees no map
or a complete one). :meth:`MapStore.load` serves it as a map of read-only ``numpy.memmap``
arrays, after checking every CRC by streaming reads; the values are the same as the HDF5
file's (same dtypes, bit for bit).
"""

from __future__ import annotations

import json
import logging
import os
import re
import shutil
import zlib
from pathlib import Path as FsPath
from typing import Optional

import numpy as np

from rcdpr.atomic import atomic_path
from rcdpr.errors import MapStoreError
from rcdpr.mapping.fmap import FeasibilityMap
from rcdpr.mapping.key import jsonable

__all__ = ["MapStore", "DiskAssembly", "default_root", "FORMAT", "DISK_FORMAT"]

log = logging.getLogger(__name__)

#: Version of the file layout; part of every file, checked on load.
FORMAT = "rcdpr-map-h5/2"  # 2: the ``meta`` attribute has its CRC-32 too (``crc32_meta``)

#: Version of the out-of-core directory layout (``<key>.npyd``), checked on load.
DISK_FORMAT = "rcdpr-map-npy/1"

_CHUNK_RE = re.compile(r"^c(\d+)-(\d+)\.npz$")
_BLOCK = 16 << 20  # bytes per streaming read of the CRC checks


def default_root() -> FsPath:
    """Default store directory: ``$RCDPR_CACHE`` or ``~/.cache/rcdpr/maps``."""
    env = os.environ.get("RCDPR_CACHE")
    return FsPath(env).expanduser() if env else FsPath.home() / ".cache" / "rcdpr" / "maps"


def _crc(a: np.ndarray) -> int:
    return zlib.crc32(memoryview(np.ascontiguousarray(a)).cast("B")) & 0xFFFFFFFF


def _file_crc(path, offset: int, n_bytes: int) -> int:
    """CRC-32 of ``n_bytes`` of a file from ``offset``, by blocks (bounded memory)."""
    crc = 0
    buf = bytearray(min(_BLOCK, max(n_bytes, 1)))
    view = memoryview(buf)
    with open(path, "rb", buffering=0) as fh:
        fh.seek(offset)
        left = n_bytes
        while left > 0:
            got = fh.readinto(view[: min(left, len(buf))])
            if not got:
                raise MapStoreError(f"{path} is truncated")
            crc = zlib.crc32(view[:got], crc)
            left -= got
    return crc & 0xFFFFFFFF


def _npy_offset(path) -> int:
    """Byte offset of the data of a ``.npy`` file."""
    return int(np.load(path, mmap_mode="r", allow_pickle=False).offset)


#: Largest manifest ``map.json`` of an out-of-core map read [bytes].
_MAX_MANIFEST = 16 << 20


def _regular_or_absent(path) -> None:
    """Refuse (MapStoreError) anything but a regular file or nothing at ``path`` (lstat: a
    FIFO is not opened, a link is not followed).
    """
    import stat
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISREG(st.st_mode):
        kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                else "a symbolic link" if stat.S_ISLNK(st.st_mode) else "not a regular file")
        raise MapStoreError(f"map store: {path} is {kind}, not a map file; remove it (the store "
                            "only deletes its own files)")


def npz_header(z, name: str) -> tuple[tuple, np.dtype]:
    """(shape, dtype) of the array ``name`` of an open ``.npz`` from its ``.npy`` header only
    (nothing of the data is read or inflated).
    """
    with z.zip.open(name + ".npy") as fh:
        version = np.lib.format.read_magic(fh)
        read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                else np.lib.format.read_array_header_2_0)
        shape, _, dtype = read(fh)
    return tuple(shape), dtype


def _directory_or_absent(path) -> None:
    import stat
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    if not stat.S_ISDIR(st.st_mode):
        raise MapStoreError(f"map store: {path} is not a map directory; remove it")


def _meta_text(meta) -> str:
    return json.dumps(jsonable(meta), sort_keys=True)


class MapStore:
    """Directory of feasibility maps keyed by content hash (see the module docstring).

    Parameters
    ----------
    root : path-like, optional
        Store directory, created on first write. Default :func:`default_root`.
    """

    def __init__(self, root=None):
        self.root = FsPath(root).expanduser() if root is not None else default_root()

    def __repr__(self) -> str:
        return f"MapStore({str(self.root)!r})"

    # ------------------------------------------------------------------ complete maps
    def file_for(self, key: str) -> FsPath:
        """File holding the map of ``key`` (may not exist)."""
        if not re.fullmatch(r"[0-9a-f]{64}", str(key)):
            raise MapStoreError(f"not a map key: {key!r} (expected 64 hex digits)")
        return self.root / f"{key}.h5"

    def contains(self, key: str) -> bool:
        """True if a complete, valid map of ``key`` is stored (validates the file)."""
        return self.load(key, quiet=True) is not None

    def load(self, key: str, *, quiet: bool = False,
             shape: Optional[tuple[int, int]] = None) -> Optional[FeasibilityMap]:
        """Load the map of ``key``; None if absent.

        A file that is unreadable, truncated, incomplete, fails a checksum, carries another
        key, declares datasets of another dtype, of another shape than ``shape`` (n_configs,
        n_points) when given, or of more bytes than the file holds (checked before a byte of
        them is read) is logged, deleted and reported as absent, so that the caller recomputes
        it. Something other than a regular file at the key's path (a FIFO, a directory) is a
        :class:`MapStoreError`: it is not ours to delete, and opening a FIFO would block.
        """
        import h5py

        f = self.file_for(key)
        _regular_or_absent(f)
        if not f.exists():
            d = self.dir_for(key)
            _directory_or_absent(d)
            return self._load_disk(key, quiet, shape) if d.is_dir() else None
        try:
            size = f.stat().st_size
            with h5py.File(f, "r") as h:
                if h.attrs.get("format") != FORMAT:
                    raise MapStoreError(f"unknown format {h.attrs.get('format')!r}")
                if h.attrs.get("key") != key:
                    raise MapStoreError(f"file holds key {h.attrs.get('key')!r}")
                if not bool(h.attrs.get("complete", False)):
                    raise MapStoreError("incomplete (no completeness flag)")
                declared = 0
                for name, dtype in FeasibilityMap.FIELDS.items():
                    ds = h[name]
                    if ds.dtype != np.dtype(dtype) or len(ds.shape) != 2:
                        raise MapStoreError(f"dataset {name} is {ds.dtype} {ds.shape}, not "
                                            f"{np.dtype(dtype)} of 2 dimensions")
                    if shape is not None and tuple(ds.shape) != tuple(shape):
                        raise MapStoreError(f"dataset {name} has shape {ds.shape}, the problem "
                                            f"needs {tuple(shape)}")
                    declared += int(np.prod(ds.shape, dtype=np.float64)) * ds.dtype.itemsize
                if declared > size:   # our datasets are stored uncompressed
                    raise MapStoreError(f"the datasets declare {declared:,} bytes, the file has "
                                        f"{size:,}")
                arrays = {}
                shape = None
                for name, dtype in FeasibilityMap.FIELDS.items():
                    ds = h[name]
                    a = np.empty(ds.shape, dtype=dtype)
                    ds.read_direct(a)
                    if shape is None:
                        shape = a.shape
                    if a.shape != shape:
                        raise MapStoreError(f"dataset {name} has shape {a.shape}, not {shape}")
                    if _crc(a) != int(h.attrs[f"crc32_{name}"]):
                        raise MapStoreError(f"checksum mismatch in dataset {name}")
                    arrays[name] = a
                meta_text = h.attrs["meta"]
                if _crc(np.frombuffer(meta_text.encode(), np.uint8)) != int(h.attrs["crc32_meta"]):
                    raise MapStoreError("checksum mismatch in attribute meta")
                meta = json.loads(meta_text)
        except Exception as exc:  # noqa: BLE001 -- any unreadable file is recomputed
            if not quiet:
                log.warning("feasibility map %s is corrupted (%s); discarding it", f, exc)
            try:
                f.unlink()
            except OSError:
                pass
            return None
        return FeasibilityMap(**arrays, key=key, meta=meta)

    def dir_for(self, key: str) -> FsPath:
        """Directory holding the out-of-core map of ``key`` (may not exist)."""
        return self.file_for(key).with_suffix(".npyd")

    def _load_disk(self, key: str, quiet: bool,
                   expected: Optional[tuple[int, int]] = None) -> Optional[FeasibilityMap]:
        """The out-of-core map of ``key`` as read-only memmaps, every CRC checked; None (and
        the directory removed) when anything is wrong (``expected``: see :meth:`load`).
        """
        d = self.dir_for(key)
        try:
            _regular_or_absent(d / "map.json")
            if (d / "map.json").stat().st_size > _MAX_MANIFEST:
                raise MapStoreError("map.json is too large")
            man = json.loads((d / "map.json").read_text())
            if man.get("format") != DISK_FORMAT:
                raise MapStoreError(f"unknown format {man.get('format')!r}")
            if man.get("key") != key:
                raise MapStoreError(f"directory holds key {man.get('key')!r}")
            shape = tuple(int(x) for x in man["shape"])
            if expected is not None and shape != tuple(expected):
                raise MapStoreError(f"the map has shape {shape}, the problem needs "
                                    f"{tuple(expected)}")
            arrays = {}
            for name, dtype in FeasibilityMap.FIELDS.items():
                p = d / f"{name}.npy"
                _regular_or_absent(p)
                a = np.load(p, mmap_mode="r", allow_pickle=False)
                if a.shape != shape or a.dtype != dtype:
                    raise MapStoreError(f"{name}.npy is {a.dtype} {a.shape}, not {dtype} {shape}")
                if _file_crc(p, int(a.offset), a.nbytes) != int(man[f"crc32_{name}"]):
                    raise MapStoreError(f"checksum mismatch in {name}.npy")
                arrays[name] = a
            meta_text = man["meta"]
            if _crc(np.frombuffer(meta_text.encode(), np.uint8)) != int(man["crc32_meta"]):
                raise MapStoreError("checksum mismatch in meta")
            meta = json.loads(meta_text)
        except Exception as exc:  # noqa: BLE001 -- any unreadable map is recomputed
            if not quiet:
                log.warning("feasibility map %s is corrupted (%s); discarding it", d, exc)
            shutil.rmtree(d, ignore_errors=True)
            return None
        return FeasibilityMap(**arrays, key=key, meta=meta)

    def open_assembly(self, key: str, n_configs: int, n_points: int) -> "DiskAssembly":
        """A :class:`DiskAssembly` of the map of ``key`` (resumes one of the same shape)."""
        return DiskAssembly(self, key, n_configs, n_points)

    def save(self, fmap: FeasibilityMap, key: str) -> FsPath:
        """Write ``fmap`` under ``key`` atomically; returns the file."""
        import h5py

        f = self.file_for(key)
        _regular_or_absent(f)
        self.root.mkdir(parents=True, exist_ok=True)
        with atomic_path(f, ".h5") as tmp:  # 0o666 & ~umask: a cache is shared like any file
            n_c, n_p = fmap.feasible.shape
            rows = int(max(1, min(n_c, (1 << 20) // max(1, n_p))))  # ~1 M cells per chunk
            with h5py.File(tmp, "w") as h:
                h.attrs["format"] = FORMAT
                h.attrs["key"] = key
                h.attrs["complete"] = False
                for name, dtype in FeasibilityMap.FIELDS.items():
                    a = np.ascontiguousarray(getattr(fmap, name), dtype=dtype)
                    h.create_dataset(name, data=a, chunks=(rows, n_p))
                    h.attrs[f"crc32_{name}"] = _crc(a)
                meta = _meta_text(fmap.meta)
                h.attrs["meta"] = meta
                h.attrs["crc32_meta"] = _crc(np.frombuffer(meta.encode(), np.uint8))
                h.attrs["complete"] = True  # last: a file without it is incomplete
        return f

    def delete(self, key: str) -> None:
        """Remove the map and work directory of ``key`` (if any)."""
        f = self.file_for(key)
        if f.exists():
            f.unlink()
        shutil.rmtree(self.dir_for(key), ignore_errors=True)
        self.clear_work(key)

    def keys(self) -> list[str]:
        """Keys of the map files present (not validated)."""
        if not self.root.is_dir():
            return []
        return sorted({p.stem for p in (*self.root.glob("*.h5"), *self.root.glob("*.npyd"))
                       if re.fullmatch(r"[0-9a-f]{64}", p.stem)})

    # ------------------------------------------------------------------ finished chunks
    def work_dir(self, key: str) -> FsPath:
        """Directory of the finished chunks of an unfinished computation of ``key``."""
        self.file_for(key)  # validates the key
        return self.root / f"{key}.work"

    def finished_chunks(self, key: str) -> list[tuple[int, int]]:
        """Configuration ranges ``[start, stop)`` whose chunk file is present, sorted."""
        d = self.work_dir(key)
        if not d.is_dir():
            return []
        out = []
        for p in d.iterdir():
            m = _CHUNK_RE.match(p.name)
            if m:
                out.append((int(m.group(1)), int(m.group(2))))
        return sorted(out)

    def save_chunk(self, key: str, start: int, stop: int, arrays: dict) -> None:
        """Record the finished chunk of configurations ``[start, stop)`` (atomic)."""
        d = self.work_dir(key)
        d.mkdir(parents=True, exist_ok=True)
        with atomic_path(d / f"c{start}-{stop}.npz", ".npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **{n: np.asarray(arrays[n], dtype=t) for n, t in FeasibilityMap.FIELDS.items()})

    def load_chunk(self, key: str, start: int, stop: int, n_points: int) -> Optional[dict]:
        """Arrays of a finished chunk, or None (and the file removed) if it is unreadable."""
        p = self.work_dir(key) / f"c{start}-{stop}.npz"
        try:
            _regular_or_absent(p)
            with np.load(p, allow_pickle=False) as z:
                for n, t in FeasibilityMap.FIELDS.items():   # headers first: sizes bounded
                    shape, dtype = npz_header(z, n)
                    if shape != (stop - start, n_points) or dtype != np.dtype(t):
                        raise ValueError(f"{n} is {dtype} {shape}")
                arrays = {n: np.asarray(z[n], dtype=t) for n, t in FeasibilityMap.FIELDS.items()}
            for n, a in arrays.items():
                if a.shape != (stop - start, n_points):
                    raise ValueError(f"{n} has shape {a.shape}")
        except Exception as exc:  # noqa: BLE001 -- any unreadable chunk is recomputed
            # (zipfile.BadZipFile for a flipped byte or a truncation, ValueError, OSError, ...)
            log.warning("discarding unreadable chunk %s (%s: %s)", p, type(exc).__name__, exc)
            try:
                p.unlink()
            except OSError:
                pass
            return None
        return arrays

    def clear_work(self, key: str) -> None:
        """Remove the work directory of ``key``."""
        d = self.work_dir(key)
        if d.exists():
            shutil.rmtree(d, ignore_errors=True)


class DiskAssembly:
    """A feasibility map assembled on disk by rows of configurations (module docstring).

    Parameters
    ----------
    store : MapStore
    key : str
        The map's content key.
    n_configs, n_points : int
        Shape of every field.

    Attributes
    ----------
    path : pathlib.Path
        ``<root>/<key>.work/assembly``.
    """

    def __init__(self, store: MapStore, key: str, n_configs: int, n_points: int):
        self.store, self.key = store, key
        self.shape = (int(n_configs), int(n_points))
        self.path = store.work_dir(key) / "assembly"
        self._offsets = {}
        self._fds = {}
        fresh = not self._matches()
        if fresh:
            shutil.rmtree(self.path, ignore_errors=True)
            self.path.mkdir(parents=True, exist_ok=True)
        for name, dtype in FeasibilityMap.FIELDS.items():
            p = self.path / f"{name}.npy"
            if fresh:
                with open(p, "wb") as fh:
                    np.lib.format.write_array_header_1_0(fh, {
                        "descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False,
                        "shape": self.shape})
                    off = fh.tell()
                    fh.truncate(off + self.shape[0] * self.shape[1] * dtype.itemsize)  # sparse
            self._offsets[name] = _npy_offset(p)
            self._fds[name] = os.open(p, os.O_RDWR)
        # a fresh journal, or the parsed one rewritten (drops a torn last line of a killed run)
        with atomic_path(self.path / "done") as tmp:
            FsPath(tmp).write_text("" if fresh else
                                   "".join(f"{a} {b}\n" for a, b in self.done_ranges()))

    def _matches(self) -> bool:
        """True when an assembly of this shape is present (a resumable run)."""
        try:
            for name, dtype in FeasibilityMap.FIELDS.items():
                a = np.load(self.path / f"{name}.npy", mmap_mode="r", allow_pickle=False)
                if a.shape != self.shape or a.dtype != dtype:
                    return False
            return (self.path / "done").is_file()
        except Exception:  # noqa: BLE001 -- anything unreadable starts afresh
            return False

    def done_ranges(self) -> list[tuple[int, int]]:
        """Configuration ranges ``[start, stop)`` written by an earlier run (journal), sorted,
        non-overlapping; a torn last line (a run killed while appending) is ignored.
        """
        out = []
        for line in (self.path / "done").read_text().splitlines():
            m = re.fullmatch(r"(\d+) (\d+)", line.strip())
            if m:
                a, b = int(m.group(1)), int(m.group(2))
                if 0 <= a < b <= self.shape[0] and not any(a < y and x < b for x, y in out):
                    out.append((a, b))
        return sorted(out)

    def write(self, start: int, stop: int, arrays: dict) -> None:
        """Write rows ``start:stop`` of every field, then journal the range."""
        n_p = self.shape[1]
        for name, dtype in FeasibilityMap.FIELDS.items():
            buf = memoryview(np.ascontiguousarray(arrays[name], dtype=dtype)).cast("B")
            if len(buf) != (stop - start) * n_p * dtype.itemsize:
                raise MapStoreError(f"chunk {start}-{stop}: {name} has {len(buf)} bytes")
            pos = self._offsets[name] + start * n_p * dtype.itemsize
            while len(buf):
                k = os.pwrite(self._fds[name], buf, pos)
                buf, pos = buf[k:], pos + k
        with open(self.path / "done", "a") as fh:
            fh.write(f"{start} {stop}\n")

    def close(self) -> None:
        for fd in self._fds.values():
            os.close(fd)
        self._fds = {}

    def finish(self, meta: dict) -> FeasibilityMap:
        """Checksum the files, write the manifest, move the directory to ``<key>.npyd`` and
        return the map (read-only memmaps). Every row must have been written.
        """
        done = self.done_ranges()
        if sum(b - a for a, b in done) != self.shape[0]:
            raise MapStoreError(f"assembly of {self.key} is missing rows")
        self.close()
        meta = dict(meta, out_of_core=True)
        man = {"format": DISK_FORMAT, "key": self.key, "shape": list(self.shape)}
        n = self.shape[0] * self.shape[1]
        for name, dtype in FeasibilityMap.FIELDS.items():
            man[f"crc32_{name}"] = _file_crc(self.path / f"{name}.npy", self._offsets[name],
                                             n * dtype.itemsize)
        man["meta"] = _meta_text(meta)
        man["crc32_meta"] = _crc(np.frombuffer(man["meta"].encode(), np.uint8))
        with atomic_path(self.path / "map.json", ".json") as tmp:
            FsPath(tmp).write_text(json.dumps(man))
        final = self.store.dir_for(self.key)
        shutil.rmtree(final, ignore_errors=True)          # a stale (already invalid) copy
        os.replace(self.path, final)
        arrays = {name: np.load(final / f"{name}.npy", mmap_mode="r", allow_pickle=False)
                  for name in FeasibilityMap.FIELDS}
        return FeasibilityMap(**arrays, key=self.key, meta=json.loads(man["meta"]))
