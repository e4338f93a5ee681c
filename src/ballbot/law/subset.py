"""The language laws are written in: a small subset of Python, checked and normalised here.

A law is written once, as plain scalar Python in a module of its own (``ballbot/controllers/
laws/``). That module's functions are the Python target as they are; the numba and C targets are
printed from their source (:mod:`ballbot.targets`). So that every printer can print every law,
the functions keep to this subset:

* statements: assignment to a name, to an array entry (``a[i]``, ``rec.f[i, j]``) or of a tuple
  to names of the same length; augmented assignment; ``for i in range(...)``; ``while``; ``if`` /
  ``elif`` / ``else``; ``break``, ``continue``, ``pass``; ``return`` of a value, of a tuple (a
  function returning several values) or of nothing; a call as a statement; docstrings;
* expressions: numbers, names, ``+ - * / // % **``, comparisons (chained too), ``and`` /
  ``or`` / ``not``, ``x if c else y``, indexing with integers, ``rec.field``, ``a.shape[k]`` of a
  record field or of the measurement / reference / command, ``len`` of the same, calls of the
  law's own functions and of ``math.<f>`` (:data:`MATH_FUNCTIONS`), ``abs``, ``min``, ``max``,
  ``float``, ``int``; ``math.pi``, ``math.e``, ``math.inf``;
* module-level numeric constants (``N_Y = 10``) are read from the module and inlined.

No lists, dicts, strings, comprehensions, lambdas, closures, globals written, or allocation:
scratch space is the law's work record. What is outside the subset is refused with the law's
file and line, so a law that runs in Python but could not be printed never gets that far.
"""

from __future__ import annotations

import ast
import copy
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

MATH_FUNCTIONS = frozenset({
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "exp",
    "log", "log10", "sqrt", "floor", "ceil", "fabs", "copysign", "hypot", "fmod", "pow",
    "isfinite", "isnan", "isinf",
})
"""``math`` functions a law may call (each has a C99 ``math.h`` counterpart)."""

MATH_CONSTANTS = {"pi": math.pi, "e": math.e, "inf": math.inf, "tau": math.tau}

BUILTINS = frozenset({"abs", "min", "max", "float", "int", "range", "len"})

_ALLOWED = (
    ast.FunctionDef, ast.arguments, ast.arg, ast.Assign, ast.AugAssign, ast.For, ast.While,
    ast.If, ast.Break, ast.Continue, ast.Pass, ast.Return, ast.Expr, ast.Name, ast.Constant,
    ast.BinOp, ast.UnaryOp, ast.BoolOp, ast.Compare, ast.IfExp, ast.Call, ast.Attribute,
    ast.Subscript, ast.Tuple, ast.Load, ast.Store, ast.Add, ast.Sub, ast.Mult, ast.Div,
    ast.FloorDiv, ast.Mod, ast.Pow, ast.USub, ast.UAdd, ast.Not, ast.And, ast.Or, ast.Eq,
    ast.NotEq, ast.Lt, ast.LtE, ast.Gt, ast.GtE,
)


class LawSyntaxError(ValueError):
    """A law function steps outside the subset (names the file, the line and what)."""


@dataclass(frozen=True)
class LawFunction:
    """One function of a law, parsed.

    Attributes
    ----------
    name : str
    node : ast.FunctionDef
        As written (annotations and docstring kept).
    filename : str
        Where it was written, for error messages.
    """

    name: str
    node: ast.FunctionDef
    filename: str

    @property
    def arg_names(self) -> tuple[str, ...]:
        """The positional argument names, in order."""
        return tuple(a.arg for a in self.node.args.args)

    def annotation(self, arg: str) -> str | None:
        """The annotation of an argument as written (a name), or None."""
        for a in self.node.args.args:
            if a.arg == arg:
                return None if a.annotation is None else ast.unparse(a.annotation)
        raise KeyError(arg)

    @property
    def return_annotation(self) -> str | None:
        """The return annotation as written, or None."""
        r = self.node.returns
        return None if r is None else ast.unparse(r)

    def returns_tuple(self) -> int:
        """Length of the tuple the function returns (0: it returns a scalar or nothing)."""
        sizes = {len(n.value.elts) for n in ast.walk(self.node)
                 if isinstance(n, ast.Return) and isinstance(n.value, ast.Tuple)}
        if len(sizes) > 1:
            raise LawSyntaxError(f"{self.filename}:{self.node.lineno}: {self.name} returns "
                                 f"tuples of different lengths {sorted(sizes)}")
        return sizes.pop() if sizes else 0


class LawSource:
    """The functions and constants of one or more law source texts.

    Parameters
    ----------
    sources : iterable of (text, filename, namespace)
        Each a module's source text, its file name (for messages) and the mapping its names
        resolve in (the module's ``__dict__``: numeric constants are read from it).

    Raises
    ------
    LawSyntaxError
        If a function uses what the subset does not have, or names something unknown.
    """

    def __init__(self, sources: Iterable[tuple[str, str, Mapping[str, Any]]]) -> None:
        self.functions: dict[str, LawFunction] = {}
        self.constants: dict[str, int | float] = {}
        for text, filename, namespace in sources:
            tree = ast.parse(text, filename)
            for node in tree.body:
                if isinstance(node, ast.FunctionDef):
                    if node.name in self.functions:
                        raise LawSyntaxError(f"{filename}:{node.lineno}: function {node.name} "
                                             "is defined twice")
                    self.functions[node.name] = LawFunction(node.name, node, filename)
            for key, value in namespace.items():
                if isinstance(value, bool):
                    self.constants[key] = int(value)
                elif isinstance(value, int | float) and not key.startswith("__"):
                    self.constants[key] = value
        for fn in self.functions.values():
            self._check(fn)

    # -- checks ----------------------------------------------------------------------------
    def _fail(self, fn: LawFunction, node: ast.AST, what: str) -> LawSyntaxError:
        line = getattr(node, "lineno", fn.node.lineno)
        return LawSyntaxError(f"{fn.filename}:{line}: in law function {fn.name}: {what}")

    def _check(self, fn: LawFunction) -> None:
        args = set(fn.arg_names)
        if fn.node.args.vararg or fn.node.args.kwarg or fn.node.args.kwonlyargs \
                or fn.node.args.defaults or fn.node.decorator_list:
            raise self._fail(fn, fn.node, "only plain positional arguments, no defaults or "
                             "decorators")
        stored = {n.id for n in ast.walk(fn.node)
                  if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        for stmt in fn.node.body:
            for node in ast.walk(stmt):
                if not isinstance(node, _ALLOWED):
                    raise self._fail(fn, node, f"{type(node).__name__} is not in the law "
                                     "subset (see ballbot.law.subset)")
                if isinstance(node, ast.FunctionDef):
                    raise self._fail(fn, node, "nested functions are not in the subset")
                if isinstance(node, ast.Constant) and not isinstance(
                        node.value, int | float | bool) and not _is_docstring(fn, node):
                    raise self._fail(fn, node, f"constant {node.value!r}: only numbers")
                if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load):
                    name = node.id
                    if (name not in args and name not in stored and name not in self.functions
                            and name not in self.constants and name not in BUILTINS
                            and name != "math"):
                        raise self._fail(fn, node, f"name '{name}' is not an argument, a local, "
                                         "a law function, a numeric constant or math")
                if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store) \
                        and node.id in self.constants:
                    raise self._fail(fn, node, f"assigns to the module constant '{node.id}'")
                if isinstance(node, ast.Call):
                    self._check_call(fn, node)
                if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                        and node.value.id == "math":
                    if node.attr not in MATH_FUNCTIONS and node.attr not in MATH_CONSTANTS:
                        raise self._fail(fn, node, f"math.{node.attr} is not in the subset")
                if isinstance(node, ast.Assign) and len(node.targets) != 1:
                    raise self._fail(fn, node, "one target per assignment")
                if isinstance(node, ast.For):
                    if not (isinstance(node.iter, ast.Call) and isinstance(node.iter.func, ast.Name)
                            and node.iter.func.id == "range" and isinstance(node.target, ast.Name)
                            and not node.orelse):
                        raise self._fail(fn, node, "only 'for NAME in range(...)' loops, no else")
                if isinstance(node, ast.While) and node.orelse:
                    raise self._fail(fn, node, "no while ... else")
                if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Slice):
                    raise self._fail(fn, node, "slices are not in the subset: index entries")

    def _check_call(self, fn: LawFunction, node: ast.Call) -> None:
        if node.keywords:
            raise self._fail(fn, node, "keyword arguments are not in the subset")
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name) and f.value.id == "math":
            if f.attr not in MATH_FUNCTIONS:
                raise self._fail(fn, node, f"math.{f.attr} is not in the subset")
            return
        if isinstance(f, ast.Name) and (f.id in self.functions or f.id in BUILTINS):
            if f.id in ("min", "max") and len(node.args) < 2:
                raise self._fail(fn, node, f"{f.id} of two or more numbers only")
            return
        raise self._fail(fn, node, f"call of {ast.unparse(f)}: only law functions, math.<f>, "
                         "abs, min, max, float, int, len and range")

    # -- queries ---------------------------------------------------------------------------
    def reachable(self, entries: Iterable[str]) -> list[str]:
        """Law functions called from ``entries``, callees before callers (entries last)."""
        order: list[str] = []
        seen: set[str] = set()

        def visit(name: str, path: tuple[str, ...]) -> None:
            if name in path:
                raise LawSyntaxError(f"{self.functions[name].filename}: recursion "
                                     f"{' -> '.join(path + (name,))} is not in the subset")
            if name in seen:
                return
            for callee in self.callees(name):
                visit(callee, path + (name,))
            seen.add(name)
            order.append(name)

        for e in entries:
            if e not in self.functions:
                raise KeyError(f"law function {e!r} not found")
            visit(e, ())
        return order

    def callees(self, name: str) -> list[str]:
        """Law functions that ``name`` calls, in order of first call."""
        out: list[str] = []
        for node in ast.walk(self.functions[name].node):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                    and node.func.id in self.functions and node.func.id not in out:
                out.append(node.func.id)
        return out

    def normalized(self, name: str, rename: Mapping[str, str] | None = None) -> ast.FunctionDef:
        """A copy of a function with constants inlined, annotations and docstring dropped.

        Parameters
        ----------
        name : str
        rename : mapping, optional
            New names of law functions (the function itself and the calls in it).
        """
        rename = dict(rename or {})
        fn = self.functions[name]
        node = copy.deepcopy(fn.node)
        local = set(fn.arg_names) | {n.id for n in ast.walk(node)
                                     if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        constants = self.constants

        class Inline(ast.NodeTransformer):
            def visit_Name(self, n: ast.Name) -> ast.AST:
                if isinstance(n.ctx, ast.Load) and n.id not in local:
                    if n.id in rename:
                        return ast.copy_location(ast.Name(rename[n.id], ast.Load()), n)
                    if n.id in constants:
                        return ast.copy_location(_constant(constants[n.id]), n)
                return n

            def visit_Attribute(self, n: ast.Attribute) -> ast.AST:
                if isinstance(n.value, ast.Name) and n.value.id == "math" \
                        and n.attr in MATH_CONSTANTS:
                    return ast.copy_location(_constant(MATH_CONSTANTS[n.attr]), n)
                self.generic_visit(n)
                return n

        node = Inline().visit(node)
        node.name = rename.get(name, name)
        for a in node.args.args:
            a.annotation = None
        node.returns = None
        if _docstring_node(node) is not None:
            node.body = node.body[1:] or [ast.Pass()]
        return ast.fix_missing_locations(node)


def _constant(value: int | float) -> ast.AST:
    if isinstance(value, float) and not math.isfinite(value):
        # inf has no literal: 1e999 overflows to it in Python, and the C printer prints INFINITY
        return ast.UnaryOp(ast.USub(), ast.Constant(1e999)) if value < 0 else ast.Constant(1e999)
    if value < 0:
        return ast.UnaryOp(ast.USub(), ast.Constant(-value))
    return ast.Constant(value)


def _docstring_node(node: ast.FunctionDef) -> ast.Expr | None:
    first = node.body[0] if node.body else None
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
            and isinstance(first.value.value, str):
        return first
    return None


def _is_docstring(fn: LawFunction, node: ast.Constant) -> bool:
    doc = _docstring_node(fn.node)
    return doc is not None and doc.value is node
