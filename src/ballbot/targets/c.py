"""The C target: a law's definition printed as a self-contained C99 library.

:func:`c_library` translates the law's functions (:mod:`ballbot.law.subset`) to C and writes
their parameter record as ``const`` data, into two files and a README:

* ``<prefix>.h``: the sizes and the sample period as macros, the measurement, reference, command
  and signal structs (one member per signal, its unit in a comment), and the four calls
  ``<prefix>_init()``, ``<prefix>_reset()``, ``<prefix>_step(const measurement *, const
  reference *, command *)`` and ``<prefix>_signals()``;
* ``<prefix>.c``: the parameter record as one ``static const`` struct (every gain and matrix by
  name, with its unit), the one mutable struct (the law's state, its scratch and its signals),
  and the translated functions. No dynamic memory, nothing from the C library but ``math.h``.

The translation is direct: each law function becomes one ``static`` C function, each statement
one statement, in the same order, so the C build computes what the Python target computes, in the
same floating-point operations (``-ffp-contract=off``: no fused multiply-adds, which C99 allows
a compiler to form). Python's semantics are kept where C's differ: ``%`` of reals is Python's
(the sign of the divisor), ``min`` and ``max`` return their first argument on ties and with nan
as Python's do, ``/`` is always real division.

``real`` is ``double`` by default; ``real="float"`` prints a single-precision build (constants
with ``f``, ``sinf`` and so on).
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.law.definition import LawDefinition
from ballbot.law.layout import Field, Layout
from ballbot.law.subset import MATH_FUNCTIONS, LawFunction, LawSource, LawSyntaxError
from ballbot.law.types import ARRAY_TYPES, RECORD_TYPES, SCALAR_TYPES, VECTOR_ROLES

REALS = ("double", "float")
C_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-ffp-contract=off")
"""The flags the library compiles clean under (tested)."""

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_CMPOPS = {ast.Eq: "==", ast.NotEq: "!=", ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">",
           ast.GtE: ">="}
_INT = "long"


# --------------------------------------------------------------------------- types
@dataclass(frozen=True)
class _Type:
    """The type of a C expression: a scalar (``real``/``int``), an array, a record, a tuple."""

    kind: str  # "real", "int", "array", "record", "tuple", "none"
    dtype: str = "real"  # element type of an array
    dims: tuple[int | None, ...] = ()  # array dimensions (None: unknown, a Vector argument)
    role: str = ""  # record role, or the vector role of y/r/u
    size: int = 0  # tuple length

    @property
    def scalar(self) -> bool:
        return self.kind in ("real", "int")


REAL = _Type("real")
INT = _Type("int")
NONE = _Type("none")


def _join(a: _Type, b: _Type) -> _Type:
    if a == b:
        return a
    if a.scalar and b.scalar:
        return REAL
    raise TypeError(f"cannot join {a.kind} and {b.kind}")


# --------------------------------------------------------------------------- printer
class _Printer:
    """Prints the reachable functions of one law, with the record types of its definition."""

    def __init__(self, definition: LawDefinition, real: str, prefix: str) -> None:
        if real not in REALS:
            raise ValueError(f"real must be one of {REALS}, got {real!r}")
        self.d = definition
        self.src: LawSource = definition.source
        self.real = real
        self.prefix = prefix
        self.f = "f" if real == "float" else ""
        self.used_support: set[str] = set()
        self.layouts = definition.layouts()
        self.order = self.src.reachable([definition.reset_name, definition.step_name])
        self.signatures = {name: self._signature(self.src.functions[name])
                           for name in self.order}

    # -- names -----------------------------------------------------------------------------
    def cname(self, fn: str) -> str:
        return f"{self.prefix}_law_{fn}"

    def struct(self, role: str) -> str:
        return {"params": f"{self.prefix}_params", "state": f"{self.prefix}_law_state",
                "work": f"{self.prefix}_work", "signals": f"{self.prefix}_signals"}[role]

    # -- signatures ------------------------------------------------------------------------
    def _signature(self, fn: LawFunction) -> tuple[list[tuple[str, _Type]], _Type]:
        args: list[tuple[str, _Type]] = []
        n_tuple = fn.returns_tuple()
        for name in fn.arg_names:
            ann = fn.annotation(name)
            if ann is None and n_tuple:  # generated model code: every argument a vector
                args.append((name, _Type("array", "real", (None,))))
            elif ann in SCALAR_TYPES:
                args.append((name, _Type(SCALAR_TYPES[ann])))
            elif ann in ARRAY_TYPES:
                args.append((name, _Type("array", ARRAY_TYPES[ann], (None,))))
            elif ann in RECORD_TYPES:
                args.append((name, _Type("record", role=RECORD_TYPES[ann])))
            elif ann in VECTOR_ROLES:
                role = VECTOR_ROLES[ann]
                n = {"y": self.d.n_y, "r": self.d.n_r, "u": self.d.n_u}[role]
                args.append((name, _Type("array", "real", (n,), role=role)))
            else:
                raise LawSyntaxError(f"{fn.filename}:{fn.node.lineno}: argument '{name}' of "
                                     f"{fn.name} has annotation {ann!r}; the C printer needs "
                                     "float, int, bool, Vector, IntVector or a record role")
        if n_tuple:
            ret = _Type("tuple", size=n_tuple)
        else:
            ra = fn.return_annotation
            ret = NONE if ra in (None, "None") else _Type(SCALAR_TYPES.get(ra, "real"))
        return args, ret

    # -- literals --------------------------------------------------------------------------
    def real_literal(self, v: float) -> str:
        if math.isinf(v):
            return "INFINITY" if v > 0 else "(-INFINITY)"
        if math.isnan(v):
            return "NAN"
        text = repr(float(v))
        if "e" not in text and "." not in text and "inf" not in text:
            text += ".0"
        return text + self.f

    def math(self, name: str) -> str:
        if name in ("isfinite", "isnan", "isinf"):
            return name
        if name == "fabs":
            return "fabs" + self.f
        return name + self.f

    # -- functions -------------------------------------------------------------------------
    def function(self, name: str) -> str:
        fn = self.src.functions[name]
        return _FunctionPrinter(self, fn).text()

    def prototype(self, name: str) -> str:
        args, ret = self.signatures[name]
        fn = self.src.functions[name]
        params = []
        for arg, t in args:
            params.append(self.c_param(arg, t, writes=_writes(fn.node, arg)))
        if ret.kind == "tuple":
            params.append(f"{self.real} *out_")
        rtype = {"real": self.real, "int": _INT, "none": "void", "tuple": "void"}[ret.kind]
        return f"static {rtype} {self.cname(name)}({', '.join(params) or 'void'})"

    def c_param(self, name: str, t: _Type, writes: bool) -> str:
        if t.kind == "real":
            return f"{self.real} {name}"
        if t.kind == "int":
            return f"{_INT} {name}"
        if t.kind == "record":
            const = "const " if t.role == "params" else ""
            return f"{const}{self.struct(t.role)} *{name}"
        elem = self.real if t.dtype == "real" else _INT
        const = "" if writes else "const "
        return f"{const}{elem} *{name}"


def _writes(fn: ast.FunctionDef, name: str) -> bool:
    """Whether a function writes entries of its argument ``name`` (directly or by a call)."""
    for node in ast.walk(fn):
        if isinstance(node, ast.Subscript) and isinstance(node.ctx, ast.Store):
            base = node.value
            if isinstance(base, ast.Name) and base.id == name:
                return True
        if isinstance(node, ast.Call):
            # passed on to another function: count as written (a const-correct prototype
            # would need the callee's; writing is the safe side)
            for a in node.args:
                if isinstance(a, ast.Name) and a.id == name:
                    return True
    return False


class _FunctionPrinter:
    def __init__(self, printer: _Printer, fn: LawFunction) -> None:
        self.p = printer
        self.fn = fn
        self.args, self.ret = printer.signatures[fn.name]
        self.argtypes = dict(self.args)
        self.locals: dict[str, _Type] = {}
        self.loop_vars: set[str] = set()
        self._tmp = 0
        self._infer()

    def fail(self, node: ast.AST, what: str) -> LawSyntaxError:
        line = getattr(node, "lineno", self.fn.node.lineno)
        return LawSyntaxError(f"{self.fn.filename}:{line}: in law function {self.fn.name}: {what}")

    # -- type inference --------------------------------------------------------------------
    def _infer(self) -> None:
        body = self.p.src.normalized(self.fn.name).body
        self.body = body
        for node in ast.walk(ast.Module(body=body, type_ignores=[])):
            if isinstance(node, ast.For):
                self.loop_vars.add(node.target.id)
                self.locals[node.target.id] = INT
        for _ in range(4):  # a fixpoint: a name's type is the join of what is assigned to it
            changed = False
            for node in ast.walk(ast.Module(body=body, type_ignores=[])):
                pairs: list[tuple[ast.AST, ast.AST | None, _Type | None]] = []
                if isinstance(node, ast.Assign):
                    tgt = node.targets[0]
                    if isinstance(tgt, ast.Tuple):
                        if isinstance(node.value, ast.Tuple):
                            pairs += [(t, v, None) for t, v in zip(tgt.elts, node.value.elts,
                                                                    strict=True)]
                        else:
                            pairs += [(t, None, REAL) for t in tgt.elts]
                    else:
                        pairs.append((tgt, node.value, None))
                elif isinstance(node, ast.AugAssign):
                    pairs.append((node.target, node, None))
                for tgt, value, given in pairs:
                    if not isinstance(tgt, ast.Name):
                        continue
                    if tgt.id in self.argtypes:
                        raise self.fail(tgt, f"assigns to its argument '{tgt.id}'")
                    if tgt.id in self.loop_vars and isinstance(node, ast.Assign | ast.AugAssign):
                        raise self.fail(tgt, f"assigns to the loop variable '{tgt.id}'")
                    if isinstance(value, ast.AugAssign):
                        t = self._aug_type(value)
                    else:
                        t = given or self.etype(value, lenient=True)
                    if t is None:
                        continue
                    old = self.locals.get(tgt.id)
                    new = t if old is None else self._join(tgt, old, t)
                    if new != old:
                        self.locals[tgt.id] = new
                        changed = True
            if not changed:
                break

    def _join(self, node: ast.AST, a: _Type, b: _Type) -> _Type:
        try:
            return _join(a, b)
        except TypeError as exc:
            raise self.fail(node, str(exc)) from None

    def _aug_type(self, node: ast.AugAssign) -> _Type | None:
        target = self.etype(node.target, lenient=True)
        value = self.etype(node.value, lenient=True)
        if target is None or value is None:
            return None
        return self._binop_type(node.op, target, value)

    def _binop_type(self, op: ast.operator, a: _Type, b: _Type) -> _Type:
        if isinstance(op, ast.Div | ast.Pow):
            return REAL
        return INT if a.kind == b.kind == "int" else REAL

    def etype(self, node: ast.AST | None, lenient: bool = False) -> _Type | None:
        """The type of an expression (None while a name's type is not known yet)."""
        if node is None:
            return NONE
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool | int):
                return INT
            return REAL
        if isinstance(node, ast.Name):
            if node.id in self.argtypes:
                return self.argtypes[node.id]
            if node.id in self.locals:
                return self.locals[node.id]
            if lenient:
                return None
            raise self.fail(node, f"'{node.id}' is used before it is assigned")
        if isinstance(node, ast.Attribute):
            return self._attr_type(node)
        if isinstance(node, ast.Subscript):
            if isinstance(node.value, ast.Attribute) and node.value.attr == "shape":
                return INT
            base = self.etype(node.value, lenient)
            if base is None:
                return None
            if base.kind == "tuple":
                return REAL
            if base.kind != "array":
                raise self.fail(node, "indexes something that is not an array")
            n_idx = len(node.slice.elts) if isinstance(node.slice, ast.Tuple) else 1
            if n_idx != len(base.dims):
                raise self.fail(node, f"{n_idx} indices for an array of {len(base.dims)} "
                                "dimensions")
            return REAL if base.dtype == "real" else INT
        if isinstance(node, ast.BinOp):
            a = self.etype(node.left, lenient)
            b = self.etype(node.right, lenient)
            if a is None or b is None:
                return None
            return self._binop_type(node.op, a, b)
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.Not):
                return INT
            return self.etype(node.operand, lenient)
        if isinstance(node, ast.BoolOp | ast.Compare):
            return INT
        if isinstance(node, ast.IfExp):
            a = self.etype(node.body, lenient)
            b = self.etype(node.orelse, lenient)
            if a is None or b is None:
                return a or b
            return self._join(node, a, b)
        if isinstance(node, ast.Call):
            return self._call_type(node, lenient)
        if isinstance(node, ast.Tuple):
            return _Type("tuple", size=len(node.elts))
        raise self.fail(node, f"{type(node).__name__} has no C type")

    def _attr_type(self, node: ast.Attribute) -> _Type:
        base = node.value
        if isinstance(base, ast.Attribute) and node.attr == "shape":
            raise self.fail(node, "use rec.field.shape[k] with a constant k")
        if isinstance(base, ast.Name) and base.id in self.argtypes \
                and self.argtypes[base.id].kind == "record":
            layout = self.p.layouts[self.argtypes[base.id].role]
            try:
                f = layout.field(node.attr)
            except KeyError as exc:
                raise self.fail(node, str(exc)) from None
            if f.shape == ():
                return REAL if f.dtype == "real" else INT
            return _Type("array", f.dtype, f.shape)
        raise self.fail(node, f"attribute {ast.unparse(node)}: only record.field")

    def _call_type(self, node: ast.Call, lenient: bool) -> _Type | None:
        f = node.func
        if isinstance(f, ast.Attribute):  # math.<f>
            return INT if f.attr in ("isfinite", "isnan", "isinf") else REAL
        name = f.id  # type: ignore[union-attr]
        if name in ("len", "int"):
            return INT
        if name == "float":
            return REAL
        if name == "abs":
            return self.etype(node.args[0], lenient)
        if name in ("min", "max"):
            types = [self.etype(a, lenient) for a in node.args]
            if any(t is None for t in types):
                return None
            out = types[0]
            for t in types[1:]:
                out = self._join(node, out, t)
            return out
        if name == "range":
            raise self.fail(node, "range() only as a for loop's iterable")
        return self.p.signatures[name][1]

    # -- expressions -----------------------------------------------------------------------
    def expr(self, node: ast.AST) -> str:
        p = self.p
        if isinstance(node, ast.Constant):
            v = node.value
            if isinstance(v, bool):
                return "1" if v else "0"
            if isinstance(v, int):
                return f"{v}L" if abs(v) > 2**31 - 1 else str(v)
            return p.real_literal(v)
        if isinstance(node, ast.Name):
            return node.id
        if isinstance(node, ast.Attribute):
            return f"{node.value.id}->{node.attr}"  # type: ignore[attr-defined]
        if isinstance(node, ast.Subscript):
            shape = self._shape_constant(node)
            if shape is not None:
                return str(shape)
            base = self.expr(node.value)
            idx = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
            for i in idx:
                if isinstance(i, ast.UnaryOp) and isinstance(i.op, ast.USub):
                    raise self.fail(node, "negative indices are not in the subset")
                t = self.etype(i)
                if t is None or t.kind != "int":
                    raise self.fail(node, f"index {ast.unparse(i)} is not an integer")
            return base + "".join(f"[{self.expr(i)}]" for i in idx)
        if isinstance(node, ast.BinOp):
            return self._binop(node)
        if isinstance(node, ast.UnaryOp):
            operand = self.expr(node.operand)
            if isinstance(node.op, ast.Not):
                return f"(!{operand})"
            if isinstance(node.op, ast.USub):
                return f"(-{operand})"
            return operand
        if isinstance(node, ast.BoolOp):
            op = " && " if isinstance(node.op, ast.And) else " || "
            return "(" + op.join(self.expr(v) for v in node.values) + ")"
        if isinstance(node, ast.Compare):
            parts = []
            left = node.left
            for op, right in zip(node.ops, node.comparators, strict=True):
                parts.append(f"({self.expr(left)} {_CMPOPS[type(op)]} {self.expr(right)})")
                left = right
            return parts[0] if len(parts) == 1 else "(" + " && ".join(parts) + ")"
        if isinstance(node, ast.IfExp):
            return f"({self.expr(node.test)} ? {self.expr(node.body)} : {self.expr(node.orelse)})"
        if isinstance(node, ast.Call):
            return self._call(node)
        raise self.fail(node, f"{type(node).__name__} cannot be printed as a C expression")

    def _shape_constant(self, node: ast.Subscript) -> int | None:
        """``x.shape[k]``: the dimension, a constant of the definition."""
        v = node.value
        if not (isinstance(v, ast.Attribute) and v.attr == "shape"):
            return None
        if not (isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, int)):
            raise self.fail(node, "shape[k] needs a constant k")
        dims = self._dims(v.value)
        return dims[node.slice.value]

    def _dims(self, node: ast.AST) -> tuple[int, ...]:
        t = self.etype(node)
        if t is None or t.kind != "array" or any(d is None for d in t.dims):
            raise self.fail(node, f"the size of {ast.unparse(node)} is not known to the "
                            "printer: only record fields, the measurement, the reference and "
                            "the command have one (pass sizes to helper functions)")
        return t.dims  # type: ignore[return-value]

    def _binop(self, node: ast.BinOp) -> str:
        a, b = self.expr(node.left), self.expr(node.right)
        ta, tb = self.etype(node.left), self.etype(node.right)
        both_int = ta is not None and tb is not None and ta.kind == tb.kind == "int"
        if isinstance(node.op, ast.Div):
            if both_int:
                return f"(({self.p.real}){a} / ({self.p.real}){b})"
            return f"({a} / {b})"
        if isinstance(node.op, ast.Pow):
            return f"{self.p.math('pow')}({a}, {b})"
        if isinstance(node.op, ast.Mod):
            helper = "bb_imod" if both_int else "bb_fmod"
            self.p.used_support.add(helper)
            return f"{helper}({a}, {b})"
        if isinstance(node.op, ast.FloorDiv):
            if both_int:
                self.p.used_support.add("bb_ifloordiv")
                return f"bb_ifloordiv({a}, {b})"
            return f"{self.p.math('floor')}({a} / {b})"
        return f"({a} {_BINOPS[type(node.op)]} {b})"

    def _call(self, node: ast.Call) -> str:
        f = node.func
        args = [self.expr(a) for a in node.args]
        if isinstance(f, ast.Attribute):
            if f.attr not in MATH_FUNCTIONS:
                raise self.fail(node, f"math.{f.attr} is not in the subset")
            return f"{self.p.math(f.attr)}({', '.join(args)})"
        name = f.id  # type: ignore[union-attr]
        if name == "len":
            return str(self._dims(node.args[0])[0])
        if name == "float":
            return f"(({self.p.real}){args[0]})"
        if name == "int":
            return f"(({_INT}){args[0]})"
        if name == "abs":
            t = self.etype(node.args[0])
            if t == INT:
                self.p.used_support.add("bb_iabs")
                return f"bb_iabs({args[0]})"
            return f"{self.p.math('fabs')}({args[0]})"
        if name in ("min", "max"):
            t = self.etype(node)
            helper = f"bb_{'i' if t == INT else 'f'}{name}"
            self.p.used_support.add(helper)
            out = args[0]
            for a in args[1:]:
                out = f"{helper}({out}, {a})"
            return out
        sig_args, ret = self.p.signatures[name]
        if len(sig_args) != len(args):
            raise self.fail(node, f"{name} takes {len(sig_args)} arguments, {len(args)} given")
        for (pname, pt), a in zip(sig_args, node.args, strict=True):
            at = self.etype(a)
            if pt.kind == "array" and (at is None or at.kind != "array" or len(at.dims) != 1):
                raise self.fail(node, f"argument '{pname}' of {name} must be a one-dimensional "
                                "array")
        if ret.kind == "tuple":
            raise self.fail(node, f"{name} returns a tuple: assign it to a name on its own")
        return f"{self.p.cname(name)}({', '.join(args)})"

    # -- statements ------------------------------------------------------------------------
    def text(self) -> str:
        lines = [self.p.prototype(self.fn.name) + " {"]
        used = {n.id for n in ast.walk(ast.Module(body=self.body, type_ignores=[]))
                if isinstance(n, ast.Name)}
        for name, _t in self.args:
            if name not in used:
                lines.append(f"    (void){name};")
        for name, t in self.locals.items():
            if t.kind == "tuple":
                lines.append(f"    {self.p.real} {name}[{t.size}] = {{0}};")
            elif t.kind == "int":
                lines.append(f"    {_INT} {name} = 0;")
            elif t.kind == "real":
                lines.append(f"    {self.p.real} {name} = {self.p.real_literal(0.0)};")
            else:
                raise self.fail(self.fn.node, f"local '{name}' of kind {t.kind}")
        # A local that is only assigned (an entry of a returned tuple the law does not need)
        # is cast to void, as C compilers warn of a variable set but not used.
        loaded = {n.id for n in ast.walk(ast.Module(body=self.body, type_ignores=[]))
                  if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
        for name in self.locals:
            if name not in loaded:
                lines.append(f"    (void){name};")
        for stmt in self.body:
            lines += self.stmt(stmt, "    ")
        lines.append("}")
        return "\n".join(lines)

    def tmp(self) -> str:
        self._tmp += 1
        return f"tmp_{self._tmp}"

    def stmt(self, node: ast.stmt, ind: str) -> list[str]:
        if isinstance(node, ast.Assign):
            return self._assign(node, ind)
        if isinstance(node, ast.AugAssign):
            target = self.expr(node.target)
            if isinstance(node.op, ast.Add | ast.Sub | ast.Mult | ast.Div) and not (
                    isinstance(node.op, ast.Div) and self.etype(node.target) == INT):
                return [f"{ind}{target} {_BINOPS[type(node.op)]}= {self.expr(node.value)};"]
            fake = ast.BinOp(node.target, node.op, node.value)
            ast.copy_location(fake, node)
            return [f"{ind}{target} = {self._binop(fake)};"]
        if isinstance(node, ast.For):
            return self._for(node, ind)
        if isinstance(node, ast.While):
            out = [f"{ind}while ({self.expr(node.test)}) {{"]
            for s in node.body:
                out += self.stmt(s, ind + "    ")
            return out + [f"{ind}}}"]
        if isinstance(node, ast.If):
            out = [f"{ind}if ({self.expr(node.test)}) {{"]
            for s in node.body:
                out += self.stmt(s, ind + "    ")
            if node.orelse:
                out.append(f"{ind}}} else {{")
                for s in node.orelse:
                    out += self.stmt(s, ind + "    ")
            return out + [f"{ind}}}"]
        if isinstance(node, ast.Break):
            return [f"{ind}break;"]
        if isinstance(node, ast.Continue):
            return [f"{ind}continue;"]
        if isinstance(node, ast.Pass):
            return []
        if isinstance(node, ast.Return):
            return self._return(node, ind)
        if isinstance(node, ast.Expr):
            if isinstance(node.value, ast.Call):
                return [f"{ind}{self.expr(node.value)};"]
            raise self.fail(node, "an expression statement must be a call")
        raise self.fail(node, f"{type(node).__name__} cannot be printed as a C statement")

    def _assign(self, node: ast.Assign, ind: str) -> list[str]:
        tgt = node.targets[0]
        value = node.value
        if isinstance(value, ast.Call) and isinstance(value.func, ast.Name) \
                and value.func.id in self.p.signatures \
                and self.p.signatures[value.func.id][1].kind == "tuple":
            return self._tuple_call(tgt, value, ind)
        if isinstance(tgt, ast.Tuple):
            if not isinstance(value, ast.Tuple) or len(value.elts) != len(tgt.elts):
                raise self.fail(node, "a tuple is assigned only from a tuple of the same length")
            temps = []
            out = [f"{ind}{{"]
            for v in value.elts:
                t = self.tmp()
                ctype = _INT if self.etype(v) == INT else self.p.real
                out.append(f"{ind}    {ctype} {t} = {self.expr(v)};")
                temps.append(t)
            for name, t in zip(tgt.elts, temps, strict=True):
                out.append(f"{ind}    {self.expr(name)} = {t};")
            return out + [f"{ind}}}"]
        return [f"{ind}{self.expr(tgt)} = {self.expr(value)};"]

    def _tuple_call(self, tgt: ast.AST, call: ast.Call, ind: str) -> list[str]:
        name = call.func.id  # type: ignore[attr-defined]
        size = self.p.signatures[name][1].size
        args = [self.expr(a) for a in call.args]
        if isinstance(tgt, ast.Name):
            self.locals[tgt.id] = _Type("tuple", size=size)
            return [f"{ind}{self.p.cname(name)}({', '.join(args + [tgt.id])});"]
        if isinstance(tgt, ast.Tuple) and len(tgt.elts) == size:
            t = self.tmp()
            out = [f"{ind}{{", f"{ind}    {self.p.real} {t}[{size}];",
                   f"{ind}    {self.p.cname(name)}({', '.join(args + [t])});"]
            out += [f"{ind}    {self.expr(e)} = {t}[{k}];" for k, e in enumerate(tgt.elts)]
            return out + [f"{ind}}}"]
        raise self.fail(call, f"the {size} values of {name} go to one name or {size} names")

    def _for(self, node: ast.For, ind: str) -> list[str]:
        var = node.target.id  # type: ignore[attr-defined]
        rargs = node.iter.args  # type: ignore[attr-defined]
        if len(rargs) == 1:
            start, stop, step = "0", self.expr(rargs[0]), 1
        else:
            start, stop = self.expr(rargs[0]), self.expr(rargs[1])
            step = 1
            if len(rargs) == 3:
                s = rargs[2]
                neg = isinstance(s, ast.UnaryOp) and isinstance(s.op, ast.USub)
                c = s.operand if neg else s
                if not (isinstance(c, ast.Constant) and isinstance(c.value, int) and c.value):
                    raise self.fail(node, "range's step must be a nonzero integer constant")
                step = -c.value if neg else c.value
        for a in rargs:
            t = self.etype(a)
            if t is None or t.kind != "int":
                raise self.fail(node, f"range({ast.unparse(a)}): integers only")
        stop_var = self.tmp()
        cmp = "<" if step > 0 else ">"
        inc = f"++{var}" if step == 1 else f"{var} += {step}"
        out = [f"{ind}{{", f"{ind}    const {_INT} {stop_var} = {stop};",
               f"{ind}    for ({var} = {start}; {var} {cmp} {stop_var}; {inc}) {{"]
        for s in node.body:
            out += self.stmt(s, ind + "        ")
        return out + [f"{ind}    }}", f"{ind}}}"]

    def _return(self, node: ast.Return, ind: str) -> list[str]:
        if node.value is None:
            return [f"{ind}return;"]
        if isinstance(node.value, ast.Tuple):
            if self.ret.kind != "tuple":
                raise self.fail(node, "returns a tuple from a function that returns a scalar")
            out = [f"{ind}out_[{k}] = {self.expr(e)};" for k, e in enumerate(node.value.elts)]
            return out + [f"{ind}return;"]
        if self.ret.kind == "none":
            raise self.fail(node, "returns a value: annotate the function's return type")
        return [f"{ind}return {self.expr(node.value)};"]


# --------------------------------------------------------------------------- support code
def _support(real: str, f: str, used: set[str]) -> list[str]:
    code = {
        "bb_fmod": [
            "/* Python's % of reals: the result has the sign of the divisor. */",
            f"static {real} bb_fmod({real} a, {real} b) {{",
            f"    {real} m = fmod{f}(a, b);",
            "    if (m != 0) {",
            "        if ((b < 0) != (m < 0)) {",
            "            m += b;",
            "        }",
            "    } else {",
            f"        m = copysign{f}(0, b);",
            "    }",
            "    return m;",
            "}",
        ],
        "bb_imod": [
            f"static {_INT} bb_imod({_INT} a, {_INT} b) {{",
            f"    {_INT} m = a % b;",
            "    return (m != 0 && ((m < 0) != (b < 0))) ? m + b : m;",
            "}",
        ],
        "bb_ifloordiv": [
            f"static {_INT} bb_ifloordiv({_INT} a, {_INT} b) {{",
            f"    {_INT} q = a / b;",
            "    return (a % b != 0 && ((a < 0) != (b < 0))) ? q - 1 : q;",
            "}",
        ],
        "bb_iabs": [f"static {_INT} bb_iabs({_INT} a) {{ return a < 0 ? -a : a; }}"],
        "bb_fmin": ["/* Python's min(a, b): b only if b < a (so a when either is nan). */",
                    f"static {real} bb_fmin({real} a, {real} b) {{ return b < a ? b : a; }}"],
        "bb_fmax": [f"static {real} bb_fmax({real} a, {real} b) {{ return b > a ? b : a; }}"],
        "bb_imin": [f"static {_INT} bb_imin({_INT} a, {_INT} b) {{ return b < a ? b : a; }}"],
        "bb_imax": [f"static {_INT} bb_imax({_INT} a, {_INT} b) {{ return b > a ? b : a; }}"],
    }
    out: list[str] = []
    for key in sorted(used):
        out += code[key] + [""]
    return out


# --------------------------------------------------------------------------- records
def _c_dims(f: Field) -> str:
    # C99 has no arrays of length zero: an empty dimension is declared 1 and never read (the
    # law's loops take their bounds from the true shape).
    return "".join(f"[{max(n, 1)}]" for n in f.shape)


def _struct(name: str, fields: Sequence[Field], real: str, extra: Sequence[str] = ()) -> str:
    lines = ["typedef struct {"]
    for f in fields:
        ctype = real if f.dtype == "real" else _INT
        comment = f"{f.doc} [{f.unit}]" if f.unit else f.doc
        lines.append(f"    {ctype} {f.name}{_c_dims(f)};  /* {_comment(comment)} */")
    lines += list(extra)
    if not fields and not extra:
        lines.append(f"    {real} unused;  /* this law keeps nothing here */")
    lines.append(f"}} {name};")
    return "\n".join(lines)


def _comment(text: str) -> str:
    return text.replace("*/", "* /")


def _initializer(value: Any, f: Field, printer: _Printer) -> str:
    arr = np.asarray(value, dtype=float if f.dtype == "real" else np.int64)

    def fmt(x: Any) -> str:
        return printer.real_literal(float(x)) if f.dtype == "real" else str(int(x))

    def rec(a: np.ndarray) -> str:
        if a.ndim == 0:
            return fmt(a)
        if a.shape[0] == 0:
            inner = fmt(0) if a.ndim == 1 else rec(np.zeros(a.shape[1:]))
            return "{" + inner + "}"
        return "{" + ", ".join(rec(x) for x in a) + "}"

    return rec(arr)


# --------------------------------------------------------------------------- the library
@dataclass(frozen=True)
class CLibrary:
    """The printed files of one law with its parameters.

    Attributes
    ----------
    prefix : str
        The file stem and identifier prefix (``ballbot_controller``).
    files : dict of str to str
        File name -> text: ``<prefix>.h``, ``<prefix>.c``, ``README.md``.
    real : str
        ``double`` or ``float``.
    definition : LawDefinition
    """

    prefix: str
    files: dict[str, str]
    real: str
    definition: LawDefinition

    @property
    def header(self) -> str:
        return self.files[f"{self.prefix}.h"]

    @property
    def source(self) -> str:
        return self.files[f"{self.prefix}.c"]


def c_library(definition: LawDefinition, params: Any, *, real: str = "double",
              prefix: str = "ballbot_controller", title: str = "",
              details: Mapping[str, str] | None = None) -> CLibrary:
    """Print a law with its parameter record as a C99 library.

    Parameters
    ----------
    definition : LawDefinition
    params : named tuple
        The filled parameter record (printed as ``const`` data).
    real : str
        ``"double"`` (default) or ``"float"``.
    prefix : str
        File stem and identifier prefix; an identifier.
    title : str
        One line naming what was exported (the controller kind, the robot), for the headers.
    details : mapping, optional
        Further lines for the README (key: value).

    Returns
    -------
    CLibrary
    """
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", prefix):
        raise ValueError(f"prefix {prefix!r} must be a C identifier")
    pr = _Printer(definition, real, prefix)
    d = definition
    up = prefix.upper()
    functions = [pr.function(name) for name in pr.order]  # fills pr.used_support
    header = _header(d, pr, up, title)
    params_struct = _struct(pr.struct("params"), d.params.fields, real)
    work_struct = _struct(pr.struct("work"), d.work.fields, real)
    state_struct = _struct(pr.struct("state"), d.state.fields, real)
    init_lines = []
    for f in d.params.fields:
        comment = f"{f.doc} [{f.unit}]" if f.unit else f.doc
        init_lines.append(f"    /* {f.name}: {_comment(comment)} */")
        init_lines.append(f"    {_initializer(getattr(params, f.name), f, pr)},")
    if not d.params.fields:  # the struct's placeholder member (C99 has no empty initialiser)
        init_lines.append(f"    {pr.real_literal(0.0)},")
    zero_lines = []
    for role, layout in (("state", d.state), ("work", d.work), ("signals", d.signals)):
        member = {"state": "law", "work": "work", "signals": "signals"}[role]
        zero_lines += _zero(layout, f"{prefix}_instance.{member}", pr)
    y_copy = [f"    y[{k}] = measurement->{port.name};" for k, port in enumerate(d.measurement)]
    r_copy = [f"    r[{k}] = reference->{port.name};" for k, port in enumerate(d.reference)]
    u_copy = [f"    command->{port.name} = u[{k}];" for k, port in enumerate(d.command)]
    law_state, work, signals = (f"{prefix}_instance.law", f"{prefix}_instance.work",
                                f"{prefix}_instance.signals")
    src = [
        f"/* {prefix}.c: {_comment(title or d.name)}.",
        " * Generated by ballbot from the law's one definition; do not edit.",
        f" * {_comment(d.doc)} */",
        "",
        "#include <math.h>",
        "",
        f'#include "{prefix}.h"',
        "",
        f"/* The law's records ({d.name}): parameters, state, scratch. */",
        params_struct, "", state_struct, "", work_struct, "",
        "/* The parameters: every gain and matrix of the design, read only. */",
        f"static const {pr.struct('params')} {prefix}_parameters = {{",
        *init_lines,
        "};",
        "",
        "/* The one mutable struct: the law's state, its scratch and its last signals. */",
        "static struct {",
        f"    {pr.struct('state')} law;",
        f"    {pr.struct('work')} work;",
        f"    {pr.struct('signals')} signals;",
        f"}} {prefix}_instance;",
        "",
        *_support(real, pr.f, pr.used_support),
        *(fn + "\n" for fn in functions),
        f"void {prefix}_init(void) {{",
        *zero_lines,
        f"    {pr.cname(d.reset_name)}(&{prefix}_parameters, &{law_state});",
        "}",
        "",
        f"void {prefix}_reset(void) {{",
        f"    {pr.cname(d.reset_name)}(&{prefix}_parameters, &{law_state});",
        "}",
        "",
        f"void {prefix}_step(const {prefix}_measurement *measurement,",
        f"        const {prefix}_reference *reference, {prefix}_command *command) {{",
        f"    {real} y[{up}_N_MEASUREMENT];",
        f"    {real} r[{up}_N_REFERENCE];",
        f"    {real} u[{up}_N_COMMAND];",
        *y_copy, *r_copy,
        f"    {pr.cname(d.step_name)}(&{prefix}_parameters, &{law_state}, &{work}, y, r, u, "
        f"&{signals});",
        *u_copy,
        "}",
        "",
        f"const {prefix}_signals *{prefix}_last_signals(void) {{",
        f"    return &{signals};",
        "}",
        "",
    ]
    files = {f"{prefix}.h": header, f"{prefix}.c": "\n".join(src),
             "README.md": _readme(d, prefix, real, title, details or {})}
    return CLibrary(prefix=prefix, files=files, real=real, definition=d)


def _zero(layout: Layout, base: str, pr: _Printer) -> list[str]:
    lines = []
    zero = pr.real_literal(0.0)
    for f in layout.fields:
        z = zero if f.dtype == "real" else "0"
        idx = ""
        loops = []
        for k, n in enumerate(f.shape):
            loops.append(f"{'    ' * (k + 1)}{{ {_INT} i{k}; for (i{k} = 0; i{k} < {max(n, 1)}; "
                         f"++i{k}) {{")
            idx += f"[i{k}]"
        lines += loops
        lines.append(f"{'    ' * (len(f.shape) + 1)}{base}.{f.name}{idx} = {z};")
        lines += [f"{'    ' * (k + 1)}}} }}" for k in reversed(range(len(f.shape)))]
    return lines


def _header(d: LawDefinition, pr: _Printer, up: str, title: str) -> str:
    prefix = pr.prefix
    real = pr.real

    def port_struct(name: str, ports: Sequence[Any]) -> str:
        lines = ["typedef struct {"]
        for p in ports:
            lines.append(f"    {real} {p.name};  /* {_comment(p.doc)} [{p.unit}] */")
        return "\n".join(lines + [f"}} {prefix}_{name};"])

    sig_struct = _struct(f"{prefix}_signals", d.signals.fields, real)
    return "\n".join([
        f"/* {prefix}.h: {_comment(title or d.name)}.",
        " * Generated by ballbot from the law's one definition; do not edit.",
        " * Call sequence: init() once, then step() once every sample period (reset() to",
        " * start over, e.g. when the robot is put down again). Units are SI. */",
        f"#ifndef {up}_H",
        f"#define {up}_H",
        "",
        f"#define {up}_SAMPLE_TIME {pr.real_literal(d.dt)}  /* s: call step() at this period */",
        f"#define {up}_N_MEASUREMENT {d.n_y}",
        f"#define {up}_N_REFERENCE {d.n_r}",
        f"#define {up}_N_COMMAND {d.n_u}",
        "",
        f"typedef {real} {prefix}_real;",
        "",
        "/* What the robot measures (or estimates) at the sample instant. */",
        port_struct("measurement", d.measurement), "",
        "/* What the robot should do at the sample instant. */",
        port_struct("reference", d.reference), "",
        "/* What to apply until the next sample (zero-order hold). */",
        port_struct("command", d.command), "",
        "/* What the law reports besides the command (read after step()). */",
        sig_struct, "",
        "/* Clear the state and scratch and reset the law: call once before the first step. */",
        f"void {prefix}_init(void);",
        "/* Put the law's state where a run starts (integrators, bumpless start). */",
        f"void {prefix}_reset(void);",
        "/* One sample: read the measurement and reference, write the command. */",
        f"void {prefix}_step(const {prefix}_measurement *measurement,",
        f"        const {prefix}_reference *reference, {prefix}_command *command);",
        "/* The signals of the last step. */",
        f"const {prefix}_signals *{prefix}_last_signals(void);",
        "",
        f"#endif /* {up}_H */",
        "",
    ])


def _readme(d: LawDefinition, prefix: str, real: str, title: str,
            details: Mapping[str, str]) -> str:
    def table(ports: Sequence[Any]) -> list[str]:
        rows = ["| # | member | unit | meaning |", "|---|---|---|---|"]
        rows += [f"| {k} | `{p.name}` | {p.unit} | {p.doc} |" for k, p in enumerate(ports)]
        return rows

    lines = [
        f"# {prefix}: {title or d.name}", "",
        "Generated by `ballbot export-c` from the law's one definition; do not edit. The "
        "simulation's Python controller, its compiled loop and this library are all printed "
        "from the same definition.", "",
        f"- law: `{d.name}` ({d.doc})",
        f"- sample period: {d.dt:g} s (`{prefix.upper()}_SAMPLE_TIME`)",
        f"- arithmetic: `{real}`",
        *(f"- {k}: {v}" for k, v in details.items()),
        "",
        "## Call sequence", "",
        "```c",
        f'#include "{prefix}.h"',
        "",
        f"{prefix}_measurement m;  /* fill from the sensors / estimator */",
        f"{prefix}_reference r;    /* fill from the planner */",
        f"{prefix}_command c;",
        "",
        f"{prefix}_init();        /* once, at start-up */",
        "/* every sample period, e.g. from a timer interrupt: */",
        f"{prefix}_step(&m, &r, &c); /* then send c to the motor drivers */",
        "```", "",
        "`step` reads nothing but its arguments and the library's one state struct; it "
        "allocates nothing, calls only `math.h`, and takes a bounded time (no loops that "
        "depend on the data). Build with any C99 compiler, e.g. "
        f"`cc {' '.join(C_FLAGS)} -O2 -c {prefix}.c`, and link with `-lm`.", "",
        "## Measurement", "", *table(d.measurement), "",
        "## Reference", "", *table(d.reference), "",
        "## Command", "", *table(d.command), "",
        "## Signals", "",
        "| member | unit | meaning |", "|---|---|---|",
        *(f"| `{f.name}` | {f.unit} | {f.doc} |" for f in d.signals.fields), "",
    ]
    return "\n".join(lines)
