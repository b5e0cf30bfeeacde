"""Strict reading of user input (issue 14, D6-D8): YAML with bounds, numbers that are numbers.

Used by every layer that reads a problem, a path or a plan, so it sits at the bottom.

* :func:`load_yaml` parses YAML text with ``yaml.SafeLoader`` and refuses, with the line of the
  offending node, what ``yaml.safe_load`` silently accepts or what would exhaust the machine
  later on: a **duplicated mapping key** (``safe_load`` keeps the last value), **nesting deeper
  than** :data:`MAX_DEPTH` (``safe_load`` ends in ``RecursionError``), a document that expands
  (aliases counted as often as they are used, since every later stage walks the expanded tree)
  to more than :data:`MAX_NODES` nodes (the "billion laughs" alias bomb) and recursive aliases.
* :data:`Number`, :data:`Integer`: pydantic field types that refuse booleans (``mass: true``
  is an error, not 1 kg); pydantic's lax mode would convert ``True`` to ``1.0``.

The bounds are far above any real problem (the bundled cases have < 2,000 nodes, depth < 8)
and far below what hurts: 10^6 nodes validate in about a second.
"""

from __future__ import annotations

from typing import Annotated, Any

import yaml
from pydantic import BeforeValidator

from rcdpr.errors import ProblemError

#: Deepest nesting of YAML collections accepted.
MAX_DEPTH = 64
#: Most nodes of a YAML document, aliases expanded (counted once per use).
MAX_NODES = 1_000_000


class _BoundedLoader(yaml.SafeLoader):
    """``SafeLoader`` that bounds nesting while composing and refuses duplicate keys."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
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


def load_yaml(text: str, where: str) -> Any:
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
        too deep nesting, too many nodes or a recursive alias.
    """
    loader = _BoundedLoader(text)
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
    return v


#: Metadata for ``Annotated[float, Field(...), NOT_BOOL]``: refuse booleans before pydantic's
#: own checks (placed last so that pydantic's constraints keep their order and messages).
NOT_BOOL = BeforeValidator(_not_bool)
#: A float field that refuses booleans (ints and floats pass, then pydantic checks the rest).
Number = Annotated[float, NOT_BOOL]
#: An int field that refuses booleans.
Integer = Annotated[int, NOT_BOOL]
