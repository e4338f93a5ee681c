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

MATH_CONSTANTS = {"pi": math.pi, "e": math.e, "inf": math.inf, "tau": math.tau,
                  "nan": math.nan}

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
        Its name in the law (a function taken from a generated module may be renamed).
    node : ast.FunctionDef
        As written (annotations and docstring kept).
    filename : str
        Where it was written, for error messages.
    constants : dict
        The numeric constants of its module (inlined by the printers).
    math_aliases : dict
        Names of its module bound to ``math`` functions (``from math import cos``) -> the
        function's name in ``math``.
    """

    name: str
    node: ast.FunctionDef
    filename: str
    constants: Mapping[str, int | float]
    math_aliases: Mapping[str, str]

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


@dataclass(frozen=True)
class SourceModule:
    """A module whose functions a law may call.

    Attributes
    ----------
    text : str
        Its source.
    filename : str
        For messages.
    namespace : mapping
        What its names are bound to (the module's ``__dict__``).
    select : mapping or None
        Only these functions, renamed (module name -> law name); None: every function under its
        own name. Generated model modules are taken this way (``mass_matrix`` ->
        ``nom_mass_matrix``).
    """

    text: str
    filename: str
    namespace: Mapping[str, Any]
    select: Mapping[str, str] | None = None


def _module_constants(namespace: Mapping[str, Any]) -> tuple[dict[str, int | float],
                                                              dict[str, str]]:
    constants: dict[str, int | float] = {}
    aliases: dict[str, str] = {}
    for key, value in namespace.items():
        if key.startswith("__"):
            continue
        if isinstance(value, bool):
            constants[key] = int(value)
        elif isinstance(value, int | float):
            constants[key] = value
        elif callable(value) and getattr(math, getattr(value, "__name__", ""), None) is value \
                and value.__name__ in MATH_FUNCTIONS:
            aliases[key] = value.__name__
    return constants, aliases


class LawSource:
    """The functions of one or more modules that laws are written in.

    Parameters
    ----------
    modules : iterable of SourceModule

    Notes
    -----
    A function is checked against the subset when a law reaches it (:meth:`reachable`), so a
    generated module may hold functions a law never calls.
    """

    def __init__(self, modules: Iterable[SourceModule]) -> None:
        self.functions: dict[str, LawFunction] = {}
        self._checked: set[str] = set()
        for m in modules:
            constants, aliases = _module_constants(m.namespace)
            tree = ast.parse(m.text, m.filename)
            for node in tree.body:
                if not isinstance(node, ast.FunctionDef):
                    continue
                if m.select is not None:
                    if node.name not in m.select:
                        continue
                    node.name = m.select[node.name]
                if node.name in self.functions:
                    raise LawSyntaxError(f"{m.filename}:{node.lineno}: function {node.name} "
                                         "is defined twice")
                self.functions[node.name] = LawFunction(node.name, node, m.filename,
                                                        constants, aliases)
            if m.select is not None:
                missing = set(m.select.values()) - set(self.functions)
                if missing:
                    names = sorted(k for k, v in m.select.items() if v in missing)
                    raise LawSyntaxError(f"{m.filename}: has no functions {names}")

    # -- checks ----------------------------------------------------------------------------
    def _fail(self, fn: LawFunction, node: ast.AST, what: str) -> LawSyntaxError:
        line = getattr(node, "lineno", fn.node.lineno)
        return LawSyntaxError(f"{fn.filename}:{line}: in law function {fn.name}: {what}")

    def check(self, name: str) -> None:
        """Check one function against the subset (once)."""
        if name not in self._checked:
            self._check(self.functions[name])
            self._checked.add(name)

    def _check(self, fn: LawFunction) -> None:
        args = set(fn.arg_names)
        for a in args:
            if "__" in a:
                raise self._fail(fn, fn.node, f"argument '{a}': names with '__' are kept for "
                                 "the printers")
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
                            and name not in fn.constants and name not in fn.math_aliases
                            and name not in BUILTINS and name != "math"):
                        raise self._fail(fn, node, f"name '{name}' is not an argument, a local, "
                                         "a law function, a numeric constant or math")
                if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store) \
                        and (node.id in fn.constants or node.id in self.functions):
                    raise self._fail(fn, node, f"assigns to '{node.id}', a module constant or a "
                                     "law function")
                if isinstance(node, ast.Name | ast.arg):
                    ident = node.id if isinstance(node, ast.Name) else node.arg
                    if "__" in ident:
                        raise self._fail(fn, node, f"name '{ident}': names with '__' are kept "
                                         "for the printers")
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
        if isinstance(f, ast.Name) and f.id in fn.math_aliases and f.id not in fn.arg_names:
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
            self.check(name)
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
        constants = fn.constants
        aliases = fn.math_aliases

        class Inline(ast.NodeTransformer):
            def visit_Name(self, n: ast.Name) -> ast.AST:
                if isinstance(n.ctx, ast.Load) and n.id not in local:
                    if n.id in rename:
                        return ast.copy_location(ast.Name(rename[n.id], ast.Load()), n)
                    if n.id in constants:
                        return ast.copy_location(_constant(constants[n.id]), n)
                    if n.id in aliases:
                        return ast.copy_location(
                            ast.Attribute(ast.Name("math", ast.Load()), aliases[n.id],
                                          ast.Load()), n)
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
    if isinstance(value, float) and math.isnan(value):
        # nan has no literal either: ast.unparse prints (1e309-1e309), the C printer NAN
        return ast.Constant(math.nan)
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
