"""The straight-line model functions lowered to LLVM IR directly, without numba's typing.

``rhs_one`` and ``rk4_step_one`` (:mod:`ballbot.fastsim.model_source`,
:mod:`ballbot.fastsim.schedule`) are straight lines of scalar float arithmetic: about 200 and
2600 assignments. numba types and lowers each statement through its generic machinery (about
1 ms a statement: ~5 s of the first compile of a kernel for ``rk4_step_one`` alone, and LLVM
then optimises the allocas and loads of every variable it made). Here the same printed
function is turned into IR by a second printer: :func:`straight_line` makes a numba
``@intrinsic`` from the function's printed source, and its code generation emits each
operation by **numba's own lowering** of that operation (``context.get_function`` of the
operator or ``math`` function at ``float64``: the same ``fadd``/``fsub``/``fmul``/``fdiv``,
the same negation as ``-0.0 - v``, the same ``llvm.sin.f64``/``llvm.cos.f64`` intrinsics and
libm ``tanh``), array entries read and written through numba's item pointer. The operations
are the same on the same operands, so the values are bitwise those of the numba-compiled
Python function (``tests/test_fastsim_irprint.py``); numba then types one call.

The kernel module prints, for such a function, its source as a string, the intrinsic made from
it and an ``@njit`` function of the same name and arguments that calls the intrinsic (so it is
cached with the kernel module and callable from Python like the other printed functions).

Only a subset is accepted (:func:`check`): assignments of a name from an array entry at a
constant index, from float arithmetic (``+ - * /``, unary ``-`` and ``+``, float and int
constants) and from calls of the ``math`` functions in :data:`MATH`; stores of a name or an
expression into an array entry at a constant index. The printer falls back to the plain njit
function for any other text (:func:`supported`).
"""

from __future__ import annotations

import ast
import math
import operator
from typing import Any

MATH = {"sin": math.sin, "cos": math.cos, "tan": math.tan, "tanh": math.tanh,
        "sqrt": math.sqrt}
"""The calls a straight line may contain (the kernel module imports them from ``math``)."""

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv}
_UNARY = {ast.USub: operator.neg, ast.UAdd: operator.pos}


class Unsupported(ValueError):
    """The function uses a construct this printer does not lower."""


def _function_def(source: str) -> ast.FunctionDef:
    tree = ast.parse(source)
    fns = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
    if len(fns) != 1:
        raise Unsupported("expected one function definition")
    return fns[0]


def _body(fn: ast.FunctionDef) -> list[ast.stmt]:
    body = list(fn.body)
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        body = body[1:]  # the docstring
    return body


def _entry(node: ast.expr, arrays: set[str]) -> tuple[str, int] | None:
    """``(array, index)`` of ``a[k]`` with ``a`` an argument and ``k`` a non-negative int."""
    if (isinstance(node, ast.Subscript) and isinstance(node.value, ast.Name)
            and node.value.id in arrays and isinstance(node.slice, ast.Constant)
            and type(node.slice.value) is int and node.slice.value >= 0):
        return node.value.id, node.slice.value
    return None


def check(source: str, arrays: set[str]) -> None:
    """Raise :class:`Unsupported` unless the function in ``source`` is in the subset (module
    docstring); ``arrays`` names its array arguments, the others are float scalars."""
    fn = _function_def(source)
    args = [a.arg for a in fn.args.args]
    defined = set(args) - arrays

    def expr(node: ast.expr) -> str:
        """The kind of the value: "f" (float) or "i" (an int constant)."""
        if isinstance(node, ast.Constant):
            if type(node.value) is float:
                return "f"
            if type(node.value) is int and abs(node.value) < 2 ** 53:
                return "i"
            raise Unsupported(f"constant {node.value!r}")
        if isinstance(node, ast.Name):
            if node.id not in defined:
                raise Unsupported(f"name {node.id!r} read before it is assigned")
            return "f"
        if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
            kinds = {expr(node.left), expr(node.right)}
            if kinds == {"i"}:
                raise Unsupported(f"integer arithmetic: {ast.unparse(node)}")
            return "f"
        if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
            return expr(node.operand)
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in MATH and len(node.args) == 1 and not node.keywords):
            if expr(node.args[0]) != "f":
                raise Unsupported(f"call of an integer: {ast.unparse(node)}")
            return "f"
        raise Unsupported(f"expression {ast.unparse(node)}")

    for s in _body(fn):
        if not (isinstance(s, ast.Assign) and len(s.targets) == 1):
            raise Unsupported(f"statement {ast.unparse(s)}")
        target = s.targets[0]
        if isinstance(target, ast.Name):
            if target.id in arrays or target.id in MATH:
                raise Unsupported(f"assignment to {target.id!r}")
            if _entry(s.value, arrays) is None and expr(s.value) != "f":
                raise Unsupported(f"integer value: {ast.unparse(s)}")
            defined.add(target.id)
        elif _entry(target, arrays) is not None:
            if expr(s.value) != "f":
                raise Unsupported(f"integer stored: {ast.unparse(s)}")
        else:
            raise Unsupported(f"target {ast.unparse(target)}")


def supported(source: str, arrays: set[str]) -> bool:
    """Whether :func:`check` accepts ``source``."""
    try:
        check(source, arrays)
    except Unsupported:
        return False
    return True


def straight_line(source: str, arrays: tuple[str, ...]) -> Any:
    """A numba ``@intrinsic`` that runs the printed function ``source`` (module docstring).

    ``arrays``: the names of its array arguments (float64, one dimension); the other arguments
    are float scalars. The intrinsic returns None; its code is generated from ``source`` when a
    caller is compiled (nothing is parsed when the kernel loads from numba's cache).
    """
    from numba import types
    from numba.core import cgutils
    from numba.core.typing import signature
    from numba.extending import intrinsic

    fn = _function_def(source)
    names = [a.arg for a in fn.args.args]
    array_set = set(arrays)
    check(source, array_set)
    f64 = types.float64

    def typer(typingctx: Any, *argtys: Any) -> Any:
        if len(argtys) != len(names):
            return None
        for name, ty in zip(names, argtys, strict=True):
            if name in array_set:
                if not (isinstance(ty, types.Array) and ty.ndim == 1 and ty.dtype == f64):
                    return None
            elif not isinstance(ty, types.Float | types.Integer):
                return None
        return signature(types.none, *argtys), codegen

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        ops: dict[Any, Any] = {}

        def impl(key: Any, n: int) -> Any:
            if (key, n) not in ops:
                ops[key, n] = context.get_function(key, signature(f64, *([f64] * n)))
            return ops[key, n]

        arrays_in = {}
        env: dict[str, Any] = {}
        for name, ty, val in zip(names, sig.args, args, strict=True):
            if name in array_set:
                arrays_in[name] = (ty, context.make_array(ty)(context, builder, val))
            else:
                env[name] = context.cast(builder, val, ty, f64)

        def pointer(arr: str, k: int) -> Any:
            ty, ary = arrays_in[arr]
            index = context.get_constant(types.intp, k)
            return cgutils.get_item_pointer(context, builder, ty, ary, [index],
                                            wraparound=False)

        def const(value: float | int) -> Any:
            if type(value) is int:  # as numba does: the int64 constant converted to float64
                return context.cast(builder, context.get_constant(types.int64, value),
                                    types.int64, f64)
            return context.get_constant(f64, value)

        def value(node: ast.expr) -> Any:
            if isinstance(node, ast.Constant):
                return const(node.value)
            if isinstance(node, ast.Name):
                return env[node.id]
            if isinstance(node, ast.BinOp):
                left, right = value(node.left), value(node.right)
                return impl(_BINARY[type(node.op)], 2)(builder, (left, right))
            if isinstance(node, ast.UnaryOp):
                if isinstance(node.operand, ast.Constant):  # an int constant: negated as int
                    v = node.operand.value
                    return const(-v if isinstance(node.op, ast.USub) else v)
                return impl(_UNARY[type(node.op)], 1)(builder, (value(node.operand),))
            assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
            return impl(MATH[node.func.id], 1)(builder, (value(node.args[0]),))

        for s in _body(fn):
            assert isinstance(s, ast.Assign)
            target = s.targets[0]
            if isinstance(target, ast.Name):
                entry = _entry(s.value, array_set)
                env[target.id] = (builder.load(pointer(*entry)) if entry is not None
                                  else value(s.value))
            else:
                entry = _entry(target, array_set)
                assert entry is not None
                builder.store(value(s.value), pointer(*entry))
        return context.get_dummy_value()

    # numba's intrinsic takes no *args: a typer of the function's own arity, calling `typer`
    arglist = ", ".join(names)
    scope: dict[str, Any] = {"typer": typer}
    exec(f"def _{fn.name}_ir(typingctx, {arglist}):\n"
         f"    return typer(typingctx, {arglist})\n", scope)
    return intrinsic(scope[f"_{fn.name}_ir"])


def kernel_text(source: str, arrays: tuple[str, ...], jit_line: str) -> str:
    """What the kernel module prints for the printed function ``source`` (no decorator).

    If :func:`check` accepts it: the source as a string constant, the intrinsic of
    :func:`straight_line` made from it and an njit function (``jit_line``) of the same name and
    arguments that calls the intrinsic; else the function itself under ``jit_line``.
    """
    if not supported(source, set(arrays)):
        return f"{jit_line}\n{source}"
    fn = _function_def(source)
    args = ", ".join(a.arg for a in fn.args.args)
    doc = ast.get_docstring(fn) or ""
    const = f"_{fn.name.upper()}_SOURCE"
    # readable in the kernel file: the function line by line, unless that could end the string
    quote = "'" * 3
    text = (quote + source + quote if quote not in source and "\\" not in source
            else repr(source))
    return (f"{const} = {text}\n"
            f"_{fn.name}_ir = straight_line({const}, {tuple(arrays)!r})\n\n\n"
            f"{jit_line}\ndef {fn.name}({args}):\n"
            f"    {doc!r}  # lowered by ballbot.fastsim.irprint from {const}\n"
            f"    _{fn.name}_ir({args})\n")
