"""Mesh files read by their content: STL (binary or ASCII), OBJ and PLY, nothing else.

The format is recognised from the bytes, never from the file name: trimesh picks its loader
from the suffix and would inflate a ``.zip`` / ``.bz2`` / ``.7z`` "mesh" (a 1 MB zip of zeros
inflates to 1 GB, a 400-byte bz2 to 512 MB), so compressed and archive files are refused outright
(their magic bytes), and every supported format has its triangle count bounded by
:data:`MAX_TRIANGLES` **before** the parser allocates anything in proportion to it:

=============== ========================================== ==========================================
format          recognised by                              triangles counted before parsing
=============== ========================================== ==========================================
binary STL      ``84 + 50 n`` bytes, ``n`` the header's    ``n`` (the header)
                count (as trimesh decides it)
PLY             the magic line ``ply``                     the header's ``element face`` count (each
                                                           face at least one triangle); after the
                                                           parse, the triangles again
ASCII STL       text starting with ``solid``               the ``endfacet`` keywords
OBJ             text with ``v`` and ``f`` lines            per ``f`` line, its vertices minus 2 (the
                                                           fan trimesh triangulates a polygon into)
=============== ========================================== ==========================================

The file-size bound (:data:`rcdpr.admission.MAX_MESH_BYTES`) is applied by the caller before
the bytes are read. :func:`check_triangles` is the one triangle-count check, also for meshes
that do not come from a file: :func:`mesh_from_arrays` (a ``shape_msgs/Mesh`` in a ROS request)
checks its arrays as :func:`load_mesh` checks a file, and :func:`obj_sha256` names them by
the digest of the OBJ file they are written as (:func:`obj_text_chunks`).
"""

from __future__ import annotations

import hashlib
import io
import itertools
import re

import numpy as np

from rcdpr import admission
from rcdpr.errors import ProblemError

__all__ = ["MAX_TRIANGLES", "FORMATS", "check_triangles", "sniff_format", "count_triangles",
           "load_mesh", "mesh_from_arrays", "obj_text_chunks", "obj_sha256"]

#: Triangles of one mesh (after triangulating polygons); a mesh of this size maps within
#: ~3 GB peak (docs/collision.md, bench/bench_mesh.py).
MAX_TRIANGLES = admission.MAX_MESH_TRIANGLES

#: What :func:`load_mesh` reads, for messages and docs.
FORMATS = "STL (binary or ASCII), OBJ, PLY"

# Magic bytes of compressed / archive containers (none of them is a mesh we read).
_COMPRESSED = (
    (b"PK\x03\x04", "zip"), (b"PK\x05\x06", "zip"), (b"PK\x07\x08", "zip"),
    (b"\x1f\x8b", "gzip"), (b"BZh", "bzip2"), (b"\xfd7zXZ\x00", "xz"),
    (b"7z\xbc\xaf\x27\x1c", "7z"), (b"\x28\xb5\x2f\xfd", "zstd"), (b"Rar!\x1a\x07", "rar"),
    (b"\x04\x22\x4d\x18", "lz4"), (b"\x5d\x00\x00", "lzma"), (b"glTF", "glb"),
)
_STL_HEADER = 84
_STL_RECORD = 50
_STL_DTYPE = np.dtype([("normals", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attributes", "<u2")])
_PLY_HEADER_MAX = 65536


def check_triangles(field: str, n: int) -> None:
    """Refuse a mesh of ``n`` triangles above :data:`MAX_TRIANGLES` (naming ``field``)."""
    admission.check_count(field, n, MAX_TRIANGLES, "triangles")


def _stl_binary_count(data: bytes):
    """The header's triangle count if ``data`` is exactly a binary STL of that many, else None."""
    if len(data) < _STL_HEADER:
        return None
    n = int.from_bytes(data[80:84], "little")
    return n if len(data) == _STL_HEADER + _STL_RECORD * n else None


def sniff_format(data: bytes, shown: str, field: str = "file") -> str:
    """The trimesh file type of mesh bytes (``"stl"``, ``"ply"`` or ``"obj"``), from content.

    Raises
    ------
    ProblemError
        (naming ``field``) for a compressed or archive file, and for anything that is none of
        :data:`FORMATS`.
    """
    for magic, kind in _COMPRESSED:
        if data.startswith(magic):
            raise ProblemError(field, f"{shown!r} is a {kind} file: compressed and archive "
                                       f"files are not read (decompress it; meshes are read as "
                                       f"{FORMATS})")
    if _stl_binary_count(data) is not None:
        return "stl"
    if re.match(rb"ply\r?\n", data):
        return "ply"
    head = data[:4096]
    text = b"\0" not in data
    if text and head.lstrip().startswith(b"solid"):
        return "stl"
    if text and re.search(rb"(?m)^[ \t]*v[ \t]", data) and re.search(rb"(?m)^[ \t]*f[ \t]", data):
        return "obj"
    raise ProblemError(field, f"cannot read mesh {shown!r}: not a mesh file of a known format "
                              f"({FORMATS})")


def _ply_faces(data: bytes, shown: str, field: str) -> int:
    end = data.find(b"end_header", 0, _PLY_HEADER_MAX)
    if end < 0:
        raise ProblemError(field, f"cannot read mesh {shown!r}: PLY header without end_header "
                                   f"in its first {_PLY_HEADER_MAX:,} bytes")
    m = re.search(rb"(?m)^element[ \t]+face[ \t]+(\d+)", data[:end])
    return int(m.group(1)) if m else 0


def _obj_triangles(data: bytes) -> int:
    """Triangles of an OBJ file: per ``f`` line (at the start of a line), vertices - 2."""
    from rcdpr.model._mesh_scan import obj_triangles

    return int(obj_triangles(np.frombuffer(data, dtype=np.uint8)))


def count_triangles(data: bytes, file_type: str, shown: str, field: str = "file") -> int:
    """The triangle count of mesh bytes of a type from :func:`sniff_format`, without parsing
    (for PLY the header's face count, a lower bound of the triangles).
    """
    if file_type == "ply":
        return _ply_faces(data, shown, field)
    if file_type == "obj":
        return _obj_triangles(data)
    n = _stl_binary_count(data)
    return n if n is not None else data.count(b"endfacet")


def _stl_binary_mesh(data: bytes, n: int):
    """The ``trimesh.Trimesh`` of a binary STL of ``n`` triangles, as ``trimesh.load`` makes it.

    trimesh's loader gives every triangle its own three vertices and merges them in the mesh
    constructor (rounded to 1e-8, first occurrence kept, in order of first occurrence): ~15
    float64 / int64 temporaries of the 3 n vertices, ~3.5 GB peak at 5 M triangles. Here the
    exact duplicates (equal float32 bytes, the vertices an STL shares) are merged first, in
    order of first occurrence, then the constructor merges the rest as trimesh does: the same
    vertices and faces (tests/test_mesh_files.py), from a sixth of the vertices.
    """
    import trimesh

    rec = np.frombuffer(data, dtype=_STL_DTYPE, count=n, offset=_STL_HEADER)
    v32 = np.ascontiguousarray(rec["vertices"]).reshape(-1, 3)
    if not np.all(np.isfinite(v32)):
        return None
    _, first, inverse = np.unique(v32.view(np.dtype((np.void, 12))).ravel(), return_index=True,
                                  return_inverse=True)
    order = np.argsort(first, kind="stable")         # unique vertices by first occurrence
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    faces = rank[inverse.reshape(-1)].reshape(-1, 3)
    del inverse, rank
    vertices = v32[first[order]].astype(np.float64)
    return trimesh.Trimesh(vertices=vertices, faces=faces, process=True)


def load_mesh(data: bytes, shown: str, field: str = "file"):
    """A ``trimesh.Trimesh`` from mesh bytes, by content and bounded (module docstring).

    Parameters
    ----------
    data : bytes
        The file's content (already bounded by :data:`rcdpr.admission.MAX_MESH_BYTES`).
    shown : str
        The file name for messages.
    field : str
        Field named by the errors.

    Raises
    ------
    ProblemError
        Unsupported, compressed, unreadable, empty, too large (triangles) or non-finite.
    """
    import trimesh

    file_type = sniff_format(data, shown, field)
    check_triangles(field, count_triangles(data, file_type, shown, field))
    try:
        n = _stl_binary_count(data)
        if file_type == "stl" and n:
            mesh = _stl_binary_mesh(data, n)
            if mesh is None:
                raise ProblemError(field, f"{shown!r} has non-finite vertices")
        else:
            mesh = trimesh.load(io.BytesIO(data), file_type=file_type, force="mesh")
    except ProblemError:
        raise
    except ImportError:
        # trimesh reads what is not a binary mesh as text and wants an optional decoder
        # module for what is not UTF-8: the file is no mesh in a format we read
        raise ProblemError(field, f"cannot read mesh {shown!r}: not a mesh file of a known "
                                  f"format ({FORMATS})") from None
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise ProblemError(field, f"cannot read mesh {shown!r}: {exc}") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ProblemError(field, f"{shown!r} contains no triangles")
    check_triangles(field, len(mesh.faces))
    if not np.all(np.isfinite(mesh.vertices)):
        raise ProblemError(field, f"{shown!r} has non-finite vertices")
    return mesh


def mesh_from_arrays(vertices, triangles, field: str = "mesh"):
    """``(mesh, sha256)``: the ``trimesh.Trimesh`` of vertex and triangle arrays, checked as
    :func:`load_mesh` checks a file, and their digest (:func:`obj_sha256`).

    The triangles are counted first (:func:`check_triangles`, before any conversion), then the
    arrays are converted (:func:`rcdpr.model.fields.rows`) and the indices checked. The mesh is
    processed as trimesh processes an OBJ file of these arrays (vertices merged; the same
    vertices and faces, ``tests/test_requests.py``), so a mesh sent as arrays and as that file
    are one mesh.

    Parameters
    ----------
    vertices : array_like, shape (n, 3)
        Vertex positions [m], finite.
    triangles : array_like of int, shape (k, 3)
        0-based vertex indices, ``1 <= k <= MAX_TRIANGLES``.
    field : str
        The object's field: errors name ``{field}.vertices`` / ``{field}.triangles``.

    Raises
    ------
    ProblemError
    """
    import trimesh

    from rcdpr.model.fields import rows

    check_triangles(f"{field}.triangles", len(triangles))
    v = rows(vertices, 3, f"{field}.vertices")
    t = rows(triangles, 3, f"{field}.triangles", dtype=int)
    if len(t) == 0 or len(v) < 3:
        raise ProblemError(f"{field}.triangles", "a mesh needs at least one triangle")
    bad = np.argwhere((t < 0) | (t >= len(v)))
    if len(bad):
        i, c = (int(x) for x in bad[0])
        raise ProblemError(f"{field}.triangles[{i}]", f"vertex index {int(t[i, c])} out of "
                                                      f"range [0, {len(v)})")
    return trimesh.Trimesh(vertices=v, faces=t, process=True), obj_sha256(v, t)


#: Rows per block of :func:`obj_text_chunks` (bounds the text held at once to a few MB).
_OBJ_BLOCK = 65536


def obj_text_chunks(vertices: np.ndarray, triangles: np.ndarray):
    """The bytes of the OBJ file of ``vertices`` (n, 3) and 0-based ``triangles`` (k, 3), in
    blocks: a comment line, one ``v x y z`` line per vertex (``repr`` of each float, which
    round-trips exactly: equal meshes give equal bytes) and one 1-based ``f a b c`` line per
    triangle.
    """
    yield b"# rcdpr request mesh\n"
    for a, line in ((np.asarray(vertices, float), "v %r %r %r\n"),
                    (np.asarray(triangles, np.int64) + 1, "f %d %d %d\n")):
        for i in range(0, len(a), _OBJ_BLOCK):
            block = a[i:i + _OBJ_BLOCK].tolist()
            yield ((line * len(block)) % tuple(itertools.chain.from_iterable(block))).encode()


def obj_sha256(vertices: np.ndarray, triangles: np.ndarray) -> str:
    """SHA-256 of :func:`obj_text_chunks`: the digest of a mesh given as arrays, equal to that of
    the OBJ file they are written as (the map key names a mesh by the digest of its bytes).
    """
    h = hashlib.sha256()
    for chunk in obj_text_chunks(vertices, triangles):
        h.update(chunk)
    return h.hexdigest()
