"""A tiny, safe arithmetic-expression evaluator for layout parametrizations (paper §3.2).

Exit points of a layout are written as 3-vectors whose entries are numbers or expressions over
design-parameter and constant names, e.g. ``[v1, -ls/2, v4]`` (eqs. 33-36). This module parses
such an expression with :mod:`ast` and accepts only

* numbers (``int`` / ``float`` literals, not ``bool``),
* names,
* the binary operators ``+ - * / **`` and unary ``+`` / ``-``.

Anything else (calls, attributes, subscripts, comparisons, ...) is rejected before evaluation,
so evaluating a problem file can never run arbitrary code. Evaluation is vectorized: names may
be bound to numpy arrays and the result broadcasts like numpy arithmetic.
"""

from __future__ import annotations

import ast
import operator
from typing import Callable, Mapping

import numpy as np

__all__ = ["Expression", "ExpressionError", "parse", "MAX_LENGTH", "MAX_DEPTH"]

#: Longest expression text accepted [characters] (Python's parser itself runs out of memory or
#: recursion on ~10^5 characters of ``-`` or ``1+1+...``; an exit-point entry is a few dozen).
MAX_LENGTH = 1000
#: Deepest expression tree accepted (operators nested in operators), checked before compiling.
MAX_DEPTH = 100

_BINARY = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}
_SYMBOL = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}


class ExpressionError(ValueError):
    """An expression that is not valid arithmetic or names an unknown variable."""


class Expression:
    """A parsed arithmetic expression.

    Parameters
    ----------
    text : str
        The source, e.g. ``"-ls/2"``.

    Attributes
    ----------
    text : str
        The source text.
    names : frozenset of str
        The variable names the expression uses.
    """

    def __init__(self, text: str):
        if not isinstance(text, str):
            raise ExpressionError(f"expected a string expression, got {type(text).__name__}")
        self.text = text
        if len(text) > MAX_LENGTH:
            raise ExpressionError(f"expression of {len(text)} characters is too long (at most "
                                  f"{MAX_LENGTH}): {text[:40]!r}...")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ExpressionError(f"invalid expression {text!r}: {exc.msg}") from None
        except (RecursionError, MemoryError):
            raise ExpressionError(f"expression nested too deeply (at most {MAX_DEPTH} levels): "
                                  f"{text[:40]!r}...") from None
        if _depth(tree.body) > MAX_DEPTH:
            raise ExpressionError(f"expression nested too deeply (at most {MAX_DEPTH} levels): "
                                  f"{text[:40]!r}...")
        names: set[str] = set()
        self._fn = _compile(tree.body, text, names)
        self.names = frozenset(names)

    def __call__(self, variables: Mapping[str, object]):
        """Evaluate with ``variables`` (numbers or numpy arrays, broadcast together).

        Raises
        ------
        ExpressionError
            If a name of the expression is not in ``variables``.
        """
        missing = sorted(self.names - set(variables))
        if missing:
            raise ExpressionError(
                f"unknown name {missing[0]!r} in expression {self.text!r}; "
                f"known names: {', '.join(sorted(variables)) or '(none)'}")
        env = {n: np.asarray(variables[n], dtype=float) for n in self.names}
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            return self._fn(env)

    def __repr__(self) -> str:
        return f"Expression({self.text!r})"


def parse(text: str) -> Expression:
    """Parse ``text`` into an :class:`Expression` (raises :class:`ExpressionError`)."""
    return Expression(text)


def _depth(root: ast.AST) -> int:
    """Height of the tree under ``root`` (iterative: a deep tree cannot overflow the stack)."""
    deepest, stack = 0, [(root, 1)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        stack.extend((c, d + 1) for c in ast.iter_child_nodes(node))
    return deepest


def _compile(node: ast.AST, text: str, names: set[str]) -> Callable[[Mapping[str, object]], object]:
    """Turn a whitelisted AST into a closure; reject every other node type."""
    if isinstance(node, ast.Constant):
        value = node.value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ExpressionError(f"only numbers are allowed as literals in {text!r}, got {value!r}")
        try:
            value = np.float64(value)  # numpy scalars: 1/0 gives inf (then rejected), never raises
        except OverflowError:          # an integer literal beyond the float range (1e308)
            raise ExpressionError(f"the number {str(node.value)[:20]}... ({len(str(node.value))} "
                                  f"digits) in {text[:60]!r} is beyond the float range") from None
        if not np.isfinite(value):
            raise ExpressionError(f"the number {str(node.value)[:20]!r} in {text[:60]!r} is "
                                  "beyond the float range")
        return lambda env: value
    if isinstance(node, ast.Name):
        name = node.id
        names.add(name)
        return lambda env: env[name]
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        op = _UNARY[type(node.op)]
        inner = _compile(node.operand, text, names)
        return lambda env: op(inner(env))
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        op = _BINARY[type(node.op)]
        left = _compile(node.left, text, names)
        right = _compile(node.right, text, names)
        if op is operator.pow:
            # float power so that e.g. 2 ** -1 is 0.5, never an integer-power error
            return lambda env: np.power(np.asarray(left(env), dtype=float), right(env))
        return lambda env: op(left(env), right(env))
    what = type(node).__name__
    if isinstance(node, (ast.BinOp, ast.UnaryOp)):
        what = f"operator {type(node.op).__name__}"
    raise ExpressionError(
        f"{what} is not allowed in expression {text!r}; use numbers, names, + - * / ** and "
        "unary minus only")
