"""A small expression language over named columns: parsed and walked, never run as Python.

Two inputs are conditions written by people: the constraints of a parameter space
(``gains.r_alpha > gains.r0``, :mod:`swarm_jax.space`) and the ``--where`` of
``swarm-replay`` (``escaped == 0 and gains.c2 > 2``). Both may come from a file someone else
wrote (a study's ``manifest.json``), so neither is handed to ``eval`` or to
``DataFrame.query``: the text is parsed by Python's :mod:`ast`, every node of the tree is
checked against the grammar below before anything is evaluated, and the tree is then
evaluated by :func:`Expression.evaluate`, a walk over the nodes with numpy, element-wise over
the columns.

The language (``docs/expressions.md`` has the user's version):

* names: the allowed names only (parameter names for a constraint, the table's columns for
  ``--where``); a dotted name such as ``gains.c2`` is one name, written bare or in backticks
  (`` `scenario.index` ``);
* numbers (``2``, ``0.5``, ``1e-3``; computed in float64), ``True`` / ``False`` and, where
  allowed (``--where``), quoted strings as operands of a comparison;
* ``+ - * / % **`` and unary ``+ -``; comparisons ``== != < <= > >=`` (chained, as in
  ``-1 < gains.c1 < gains.c2``) and ``in`` / ``not in`` a bracketed list of literals;
  ``and``, ``or``, ``not`` (and their pandas spellings ``&``, ``|``, ``~``, with the same
  precedence), element-wise; parentheses;
* the functions of :data:`FUNCTIONS` (``abs``, ``sqrt``, ``log``, ``exp`` of one argument,
  ``min``, ``max`` of two or more), positional arguments only.

Anything else (attributes of anything but a name, subscripts, calls of other functions,
keyword or starred arguments, lambdas, comprehensions, f-strings, ``@`` variables) is refused,
naming the construct and the expression. A condition must give booleans.
"""

from __future__ import annotations

import ast
import functools
import operator
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from swarm_jax.errors import SwarmJaxError

#: The functions an expression may call: ``name -> (function, least, most arguments)``.
FUNCTIONS: dict[str, tuple[Callable, int, int | None]] = {
    "abs": (np.abs, 1, 1), "sqrt": (np.sqrt, 1, 1), "log": (np.log, 1, 1),
    "exp": (np.exp, 1, 1),
    "min": (lambda *a: functools.reduce(np.minimum, a), 2, None),
    "max": (lambda *a: functools.reduce(np.maximum, a), 2, None),
}

#: The longest expression read, in characters, and the deepest tree: bounds on the parser's
#: and the walk's recursion.
MAX_LENGTH = 2000
MAX_DEPTH = 64

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Mod: operator.mod, ast.Pow: operator.pow}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg, ast.Not: np.logical_not}
_COMPARE = {ast.Eq: operator.eq, ast.NotEq: operator.ne, ast.Lt: operator.lt,
            ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge}
#: The pandas spellings of the boolean operators (pandas gives them the same precedence)
_PANDAS_BOOLEAN = {"&": " and ", "|": " or ", "~": " not "}
#: What a refused node is called in the message
_CONSTRUCTS = {
    ast.Attribute: "attribute access", ast.Subscript: "subscript", ast.Lambda: "lambda",
    ast.ListComp: "comprehension", ast.SetComp: "comprehension", ast.DictComp: "comprehension",
    ast.GeneratorExp: "comprehension", ast.JoinedStr: "f-string",
    ast.FormattedValue: "f-string", ast.Starred: "starred argument", ast.IfExp: "if-else",
    ast.NamedExpr: "assignment (:=)", ast.Await: "await", ast.Yield: "yield",
    ast.YieldFrom: "yield", ast.Dict: "dict", ast.Set: "set", ast.List: "list",
    ast.Tuple: "tuple", ast.Slice: "slice", ast.Call: "call",
}


class ExpressionError(SwarmJaxError):
    """An expression outside the language, or one that cannot be evaluated: ``where: 'text'
    reason``, the reason naming the construct refused (``reason`` holds it alone)."""

    def __init__(self, where: str, text: str, reason: str):
        shown = text if len(text) <= 120 else text[:100] + "..."
        super().__init__(f"{where}: {shown!r} {reason}")
        self.where, self.text, self.reason = where, text, reason


@dataclass(frozen=True, eq=False)
class Expression:
    """A checked expression: its text, its tree (every node admitted by the grammar) and the
    names it reads, in order of first use. Built by :func:`parse`."""

    text: str
    where: str
    tree: ast.expr
    names: tuple[str, ...]
    _aliases: tuple[tuple[str, str], ...] = ()

    def evaluate(self, values: Mapping[str, object]) -> np.ndarray:
        """The expression over ``values`` (``name -> array or scalar``, broadcast together),
        element-wise: a numpy array. A failure of the arithmetic itself (a string added to a
        number) is an :class:`ExpressionError`; floating-point warnings are silenced
        (``log(0)`` is ``-inf``, as numpy gives it)."""
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ExpressionError(self.where, self.text, f"reads {missing}, which have no "
                                  "values here")
        aliases = dict(self._aliases)
        try:
            with np.errstate(all="ignore"):
                return np.asarray(_walk(self.tree, values, aliases))
        except (TypeError, ValueError, ArithmeticError) as e:
            raise ExpressionError(self.where, self.text, f"does not evaluate "
                                  f"({type(e).__name__}: {_first_line(e)})") from None

    def holds(self, values: Mapping[str, object], size: int) -> np.ndarray:
        """Where the condition holds, ``(size,)`` bool; refused unless it gives booleans."""
        out = self.evaluate(values)
        if out.dtype != bool:
            raise ExpressionError(self.where, self.text, f"is not a condition: it gives "
                                  f"{out.dtype} values, not true/false (compare with ==, <, "
                                  "...)")
        try:
            return np.broadcast_to(out, (size,))
        except ValueError:
            raise ExpressionError(self.where, self.text, f"gives shape {out.shape}, not one "
                                  f"value per row ({size})") from None


def parse(text: str, names: Iterable[str], where: str, strings: bool = False) -> Expression:
    """Check ``text`` against the language with ``names`` allowed (``strings``: quoted strings
    as operands of comparisons too), before anything is evaluated. Raises
    :class:`ExpressionError` naming ``where``, the expression and what is refused."""
    if not isinstance(text, str):
        raise ExpressionError(where, repr(text), f"is not text ({type(text).__name__}): an "
                              "expression must be a string")
    allowed = frozenset(names)

    def refuse(what: str) -> ExpressionError:
        return ExpressionError(where, text, f"is refused: {what}")

    if len(text) > MAX_LENGTH:
        raise refuse(f"longer than {MAX_LENGTH} characters")
    source, aliases = _prepare(text, refuse)
    try:
        tree = ast.parse(source.strip(), mode="eval").body
    except SyntaxError as e:
        raise ExpressionError(where, text, f"cannot be parsed ({e.msg})") from None
    except (ValueError, RecursionError, MemoryError) as e:  # a NUL character; too deep
        raise ExpressionError(where, text, f"cannot be parsed ({type(e).__name__}: "
                              f"{_first_line(e)})") from None
    read: list[str] = []
    _check(tree, 0, allowed, aliases, strings, refuse, read)
    return Expression(text, where, tree, tuple(dict.fromkeys(read)), tuple(aliases.items()))


def _first_line(e: Exception) -> str:
    return (str(e).strip().splitlines() or [type(e).__name__])[0]


def _prepare(text: str, refuse) -> tuple[str, dict[str, str]]:
    """The text as Python's parser reads it: backticked names replaced by placeholders
    (returned), ``& | ~`` by ``and or not``; ``@`` (pandas' variables of the caller) refused.
    Quoted strings are copied as they are."""
    out, aliases, i, quote = [], {}, 0, None
    while i < len(text):
        ch = text[i]
        if quote:  # inside a string literal: copy, minding escapes
            out.append(ch)
            if ch == "\\" and i + 1 < len(text):
                out.append(text[i + 1])
                i += 1
            elif ch == quote:
                quote = None
        elif ch in "'\"":
            quote = ch
            out.append(ch)
        elif ch == "`":
            end = text.find("`", i + 1)
            if end < 0:
                raise refuse("a backtick without its closing one")
            alias = f"__name{len(aliases)}__"
            aliases[alias] = text[i + 1:end]
            out.append(f" {alias} ")
            i = end
        elif ch == "@":
            raise refuse("'@' (a variable of the caller) is not part of the language")
        else:
            out.append(_PANDAS_BOOLEAN.get(ch, ch))
        i += 1
    return "".join(out), aliases


def _code(node: ast.expr) -> str:
    """A refused node as code, shortened for the message."""
    text = ast.unparse(node)
    return text if len(text) <= 60 else text[:50] + "..."


def _dotted(node: ast.expr) -> str | None:
    """``a.b.c`` for a chain of attributes on a name, else ``None``."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return ".".join([node.id, *reversed(parts)])


def _name(node: ast.expr, aliases: dict[str, str]) -> str | None:
    name = _dotted(node)
    return aliases.get(name, name) if name is not None else None


def _literal(node: ast.expr, strings: bool) -> bool:
    """A number, a boolean, or (where allowed) a string."""
    if not isinstance(node, ast.Constant):
        return False
    v = node.value
    return (isinstance(v, bool | int | float) or (strings and isinstance(v, str)))


def _check(node: ast.expr, depth: int, allowed, aliases, strings: bool, refuse,
           read: list[str]) -> None:
    """Refuse (``refuse(what)``) any node outside the grammar; collect the names read."""
    if depth > MAX_DEPTH:
        raise refuse(f"nested deeper than {MAX_DEPTH}")

    def sub(child):
        _check(child, depth + 1, allowed, aliases, strings, refuse, read)

    if isinstance(node, ast.Name | ast.Attribute):
        name = _name(node, aliases)
        if name is None:
            raise refuse(f"attribute access ({_code(node)})")
        if name not in allowed:
            shown = ", ".join(sorted(allowed)[:12]) + (", ..." if len(allowed) > 12 else "")
            raise refuse(f"unknown name {name!r} (known: {shown})")
        read.append(name)
    elif isinstance(node, ast.Constant):
        if isinstance(node.value, str):
            raise refuse(f"the string {node.value!r}"
                         + (" outside a comparison" if strings else ": no strings here"))
        if not _literal(node, strings):
            raise refuse(f"the literal {_code(node)}")
    elif isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        sub(node.operand)
    elif isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        sub(node.left)
        sub(node.right)
    elif isinstance(node, ast.BoolOp):
        for v in node.values:
            sub(v)
    elif isinstance(node, ast.Compare):
        operands = [node.left, *node.comparators]
        for k, op in enumerate(node.ops):
            right = operands[k + 1]
            if isinstance(op, ast.In | ast.NotIn):
                if not (isinstance(right, ast.List | ast.Tuple)
                        and all(_literal(e, strings) for e in right.elts)):
                    raise refuse("'in' needs a bracketed list of literals on its right")
            elif type(op) not in _COMPARE:
                raise refuse(f"the comparison {type(op).__name__}")
        for k, operand in enumerate(operands):
            is_list = k > 0 and isinstance(node.ops[k - 1], ast.In | ast.NotIn)
            if not is_list and not _literal(operand, strings):
                sub(operand)
    elif isinstance(node, ast.Call):
        fname = node.func.id if isinstance(node.func, ast.Name) else None
        if fname not in FUNCTIONS:
            raise refuse(f"a call of {_code(node.func)} (functions: "
                         f"{', '.join(FUNCTIONS)})")
        if node.keywords:
            raise refuse(f"keyword arguments in the call of {fname}")
        if any(isinstance(a, ast.Starred) for a in node.args):
            raise refuse(f"starred arguments in the call of {fname}")
        _, least, most = FUNCTIONS[fname]
        if len(node.args) < least or (most is not None and len(node.args) > most):
            count = str(least) if most == least else f"{least} or more"
            raise refuse(f"{fname} takes {count} arguments, got {len(node.args)}")
        for a in node.args:
            sub(a)
    else:
        kind = _CONSTRUCTS.get(type(node))
        if kind is None:
            op = getattr(node, "op", None)
            kind = (f"the operator {type(op).__name__}" if op is not None
                    else type(node).__name__)
        raise refuse(f"{kind} is not part of the language")


def _const(value):
    """A literal as the walk computes with it: numbers in float64 (so that ``10 ** 10 ** 10``
    is ``inf``, not a huge integer), booleans as numpy booleans, strings as they are."""
    if isinstance(value, bool):
        return np.bool_(value)
    if isinstance(value, int | float):
        return np.float64(value)
    return value


def _walk(node: ast.expr, values: Mapping[str, object], aliases: dict[str, str]):
    """Evaluate a checked tree (see :func:`_check`) over ``values``."""
    if isinstance(node, ast.Name | ast.Attribute):
        return np.asarray(values[_name(node, aliases)])
    if isinstance(node, ast.Constant):
        return _const(node.value)
    if isinstance(node, ast.UnaryOp):
        return _UNARY[type(node.op)](_walk(node.operand, values, aliases))
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_walk(node.left, values, aliases),
                                      _walk(node.right, values, aliases))
    if isinstance(node, ast.BoolOp):
        combine = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
        return functools.reduce(combine, (_walk(v, values, aliases) for v in node.values))
    if isinstance(node, ast.Compare):
        left = _walk(node.left, values, aliases)
        out = None
        for op, right_node in zip(node.ops, node.comparators, strict=True):
            if isinstance(op, ast.In | ast.NotIn):
                right = [_const(e.value) for e in right_node.elts]
                now = np.isin(left, np.asarray(right, dtype=object if any(
                    isinstance(r, str) for r in right) else None))
                now = ~now if isinstance(op, ast.NotIn) else now
            else:
                right = _walk(right_node, values, aliases)
                now = np.asarray(_COMPARE[type(op)](left, right))
            out = now if out is None else np.logical_and(out, now)
            left = right
        return out
    if isinstance(node, ast.Call):
        fn = FUNCTIONS[node.func.id][0]
        return fn(*(_walk(a, values, aliases) for a in node.args))
    raise AssertionError(f"unchecked node {type(node).__name__}")  # _check admits no other

