"""Strict reading of user input: YAML with bounds, numbers that are numbers.

Used by every layer that reads a problem, a path or a plan, so it sits at the bottom.

* :func:`load_yaml` parses YAML text with ``yaml.SafeLoader`` and refuses, with the line of the
  offending node, what ``yaml.safe_load`` silently accepts or what would exhaust the machine
  later on: a **duplicated mapping key** (``safe_load`` keeps the last value), **nesting deeper
  than** :data:`MAX_DEPTH` (``safe_load`` ends in ``RecursionError``), a document that expands
  (aliases counted as often as they are used, since every later stage walks the expanded tree)
  to more than :data:`MAX_NODES` nodes (the "billion laughs" alias bomb) and recursive aliases.
* :data:`Number`, :data:`Integer`: pydantic field types that refuse booleans and texts
  (``mass: true`` and ``mass: '31'`` are errors, not 1 kg and 31 kg); pydantic's lax mode would
  convert ``True`` to ``1.0`` and ``'31'`` to ``31.0``.

* :func:`read_yaml_file` bounds what is read: a regular file only (a FIFO would block), at
  most :data:`MAX_YAML_BYTES`, UTF-8; :func:`load_yaml` refuses control characters (NUL, BEL,
  ...) naming their line, and stops composing after :data:`MAX_NODES` nodes or
  :data:`YAML_SECONDS` seconds.

The bounds are far above any real problem (the bundled cases have < 2,000 nodes, depth < 8;
the largest admitted path, 10,000 via points and 100,000 segments, is ~350,000 nodes in ~3 MB)
and far below what hurts: 10^6 nodes validate in about a second. Before the byte and time
bounds, 50 MB and 100 MB files took 62-71 s and a 4 MB file with a 2-million-element list was
refused after 116 s at 1.5 GB.
"""

from __future__ import annotations

from typing import Annotated, Any

import os
import re
import stat
import time

import yaml
from pydantic import BeforeValidator

from rcdpr.errors import ProblemError

#: Deepest nesting of YAML collections accepted.
MAX_DEPTH = 64
#: Most nodes of a YAML document, aliases expanded (counted once per use); composition stops
#: here too. The largest admitted path (10,000 via points, 100,000 segments) has ~350,000.
MAX_NODES = 1_000_000
#: Largest YAML file (or text) read [bytes].
MAX_YAML_BYTES = 16 * 2 ** 20
#: Most CPU time one YAML document may take to compose [s] (libyaml's parser under PyYAML's
#: composer: the 350,000 nodes of the largest admitted path take ~10 s).
YAML_SECONDS = 30.0

# what YAML 1.1 does not allow in a stream: C0 controls but tab / LF / CR, DEL, C1 controls but
# NEL, surrogates and the non-characters U+FFFE / U+FFFF
_CONTROL = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x84\x86-\x9f\ud800-\udfff"
                      "\ufffe\uffff]")


try:   # libyaml's scanner and parser (C), 5x faster than PyYAML's; the composer stays Python
    from yaml.cyaml import CParser as _Parser
except ImportError:  # PyYAML built without libyaml
    _Parser = None


class _PyLoader(yaml.SafeLoader):
    pass


if _Parser is not None:
    class _FastLoader(yaml.composer.Composer, _Parser, yaml.constructor.SafeConstructor,
                      yaml.resolver.Resolver):
        """PyYAML's Python composer (so that compose_node can bound the document while it is
        built) over libyaml's event stream; SafeLoader's constructor and resolver.
        """

        def __init__(self, stream):
            _Parser.__init__(self, stream)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)
else:                                              # pragma: no cover
    _FastLoader = _PyLoader


class _BoundedLoader(_FastLoader):
    """Strict loader that bounds nesting, nodes and CPU time while composing and refuses
    duplicate keys.
    """

    def __init__(self, stream, seconds: float):
        super().__init__(stream)
        self._depth = 0
        self._nodes = 0
        # CPU time of this thread: a bound on the work, not on how loaded the machine is
        self._end = time.thread_time() + seconds
        self._seconds = seconds

    def compose_node(self, parent, index):
        self._depth += 1
        self._nodes += 1
        try:
            if self._nodes > MAX_NODES:
                raise yaml.YAMLError(_Located(self.peek_event().start_mark,
                                              f"more than {MAX_NODES:,} nodes"))
            if self._nodes % 4096 == 0 and time.thread_time() > self._end:
                raise yaml.YAMLError(_Located(self.peek_event().start_mark, f"the document "
                                              f"took more than {self._seconds:g} s of CPU "
                                              "time to read"))
            if self._depth > MAX_DEPTH:
                raise yaml.YAMLError(_Located(self.peek_event().start_mark,
                                              f"nested deeper than {MAX_DEPTH} levels"))
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        # checked before SafeLoader merges ``<<`` keys (an explicit key may override a merged one)
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:          # unhashable key: SafeLoader reports it
                    continue
                if first is not None:
                    raise yaml.YAMLError(_Located(
                        key_node.start_mark, f"duplicate key {key!r} (first at line {first})"))
                seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


class _Located:
    """A message with the mark (line, column) of the node it is about."""

    def __init__(self, mark, text: str):
        self.mark, self.text = mark, text

    def __str__(self) -> str:
        return self.text


def _expanded_size(root) -> int:
    """Nodes of the tree under ``root`` with every alias expanded (raises on a cycle).

    Iterative post-order walk with one size per distinct node, so that it costs the size of
    the document as written, not as expanded.
    """
    size: dict[int, int] = {}
    on_stack: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        nid = id(node)
        children = _children(node)
        if done:
            on_stack.discard(nid)
            size[nid] = min(1 + sum(size[id(c)] for c in children), MAX_NODES + 1)
            continue
        if nid in size:
            continue
        if nid in on_stack:
            raise yaml.YAMLError(_Located(node.start_mark, "recursive alias (a node contains "
                                                           "itself)"))
        on_stack.add(nid)
        stack.append((node, True))
        for c in children:
            if id(c) in on_stack:
                raise yaml.YAMLError(_Located(c.start_mark, "recursive alias (a node "
                                                            "contains itself)"))
            if id(c) not in size:
                stack.append((c, False))
    return size[id(root)]


def _children(node) -> list:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [x for pair in node.value for x in pair]
    return []


def read_yaml_file(path, where: str | None = None, max_bytes: int | None = None) -> Any:
    """Read and parse a YAML file with every bound of this module (see :func:`load_yaml`).

    The file is opened non-blocking and checked with ``fstat`` before a byte is read: it must be
    a regular file (a FIFO or a device is refused, not waited on) of at most ``max_bytes``
    (default :data:`MAX_YAML_BYTES`); at most that many bytes are read even where the size is
    not known in advance (``/proc`` files report 0).

    Raises
    ------
    ProblemError
        ``where`` (default: the file name) and what is wrong.
    """
    where = os.fspath(path) if where is None else where
    return load_yaml(read_text_file(path, where, max_bytes), where)


def read_text_file(path, where: str, max_bytes: int | None = None) -> str:
    """The UTF-8 text of a regular file of at most ``max_bytes`` (see :func:`read_yaml_file`)."""
    limit = MAX_YAML_BYTES if max_bytes is None else max_bytes
    shown = os.fspath(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise ProblemError(where, f"file {shown!r} does not exist") from None
    except OSError as exc:
        raise ProblemError(where, f"cannot read {shown!r}: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise ProblemError(where, f"{shown!r} is a directory, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise ProblemError(where, f"{shown!r} is not a regular file")
        if st.st_size > limit:
            raise ProblemError(where, f"file {shown!r} has {st.st_size:,} bytes, more than the "
                                      f"limit of {limit:,}")
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb") as fh:
            fd = -1
            raw = fh.read(limit + 1)
    except OSError as exc:
        raise ProblemError(where, f"cannot read {shown!r}: {exc.strerror or exc}") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(raw) > limit:
        raise ProblemError(where, f"file {shown!r} has more than {limit:,} bytes (the limit)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ProblemError(where, f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at line "
                                  f"{line}") from None


def check_text(text: str, where: str) -> None:
    """Refuse text that YAML does not allow (a control character) or that is too long."""
    if len(text) > MAX_YAML_BYTES:
        raise ProblemError(where, f"the text has {len(text):,} characters, more than the limit "
                                  f"of {MAX_YAML_BYTES:,}")
    m = _CONTROL.search(text)
    if m is not None:
        line = text.count("\n", 0, m.start()) + 1
        col = m.start() - (text.rfind("\n", 0, m.start()) + 1) + 1
        raise ProblemError(where, f"control character {m.group()!r} at line {line}, column "
                                  f"{col} (not allowed in YAML; is this a text file?)")


def load_yaml(text: str, where: str, seconds: float | None = None) -> Any:
    """Parse one YAML document strictly (see the module docstring).

    Parameters
    ----------
    text : str
        The YAML text.
    where : str
        What the text is (a file name), used as the error's field.

    Raises
    ------
    ProblemError
        ``<where>: YAML ... at line L, column C: ...`` for a syntax error, a duplicate key,
        too deep nesting, too many nodes, more than ``seconds`` (default :data:`YAML_SECONDS`),
        a recursive alias or a control character.
    """
    if not isinstance(text, str):
        raise ProblemError(where, f"expected YAML text, got {type(text).__name__}")
    check_text(text, where)
    loader = _BoundedLoader(text, YAML_SECONDS if seconds is None else seconds)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        n = _expanded_size(node)
        if n > MAX_NODES:
            raise yaml.YAMLError(_Located(node.start_mark, f"the document expands (aliases "
                                          f"included) to more than {MAX_NODES:,} nodes"))
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise _problem(exc, where) from None
    except RecursionError:
        raise ProblemError(where, f"YAML nested too deeply (more than {MAX_DEPTH} levels)") \
            from None
    finally:
        loader.dispose()


def _problem(exc: yaml.YAMLError, where: str) -> ProblemError:
    inner = exc.args[0] if exc.args and isinstance(exc.args[0], _Located) else None
    if inner is not None:
        mark, what, kind = inner.mark, inner.text, "YAML error"
    else:
        mark = getattr(exc, "problem_mark", None)
        what, kind = getattr(exc, "problem", None) or str(exc), "YAML syntax error"
    at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return ProblemError(where, f"{kind}{at}: {what}")


def _not_bool(v: Any) -> Any:
    if isinstance(v, bool) or type(v).__name__ == "bool_":
        raise ProblemError("", f"must be a number, got {v!r} (a boolean)")
    if isinstance(v, (str, bytes, bytearray)):   # pydantic's lax mode reads '31' as 31.0
        raise ProblemError("", f"must be a number, got {v!r:.40} (a text; write it without "
                               "quotes)")
    return v


#: Metadata for ``Annotated[float, Field(...), NOT_BOOL]``: refuse booleans and texts (strict
#: numbers) before pydantic's
#: own checks (placed last so that pydantic's constraints keep their order and messages).
NOT_BOOL = BeforeValidator(_not_bool)
#: A float field that refuses booleans (ints and floats pass, then pydantic checks the rest).
Number = Annotated[float, NOT_BOOL]
#: An int field that refuses booleans.
Integer = Annotated[int, NOT_BOOL]
