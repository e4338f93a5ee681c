"""The compiled-loop target: a law's functions printed as numba source for the kernel.

The compiled loop (:mod:`ballbot.fastsim`) is one generated module; a law enters it as text, printed
here from the law's one definition. Two things change on the way, both mechanical:

* names: every law function gets the law's prefix (``lti_step``), so that several laws and the
  kernel's own functions share one module; module constants are inlined
  (:meth:`ballbot.law.subset.LawSource.normalized`);
* rows: the kernel keeps the records of all its runs in one named tuple of stacked arrays (the
  row ``k`` of each field is run ``k``'s), so the printed entry functions take the row as a last
  argument ``k`` and read ``p.D[k, i, j]`` where the law reads ``p.D[i, j]``; a record field
  handed to a helper becomes its row ``p.f[k]``, a whole record handed to a helper goes with
  the row (the helper takes ``k`` too), and ``rec.f.shape[d]`` becomes ``rec.f.shape[d + 1]``.

The measurement, reference and command stay one-dimensional arrays (the kernel passes its
per-run buffers). A returned tuple's entries are wrapped in ``float()`` (a tuple is an array of
reals, as in C, which numba indexes at run time only when its entries have one type). Nothing
else is rewritten, so the compiled law does what the Python law does, operation for operation.
"""

from __future__ import annotations

import ast
from collections.abc import Sequence

from ballbot.law.definition import LawDefinition
from ballbot.law.types import RECORD_TYPES

ROW = "row__"
"""Name of the row argument of the printed entry functions (law names have no ``__``)."""


def printed_name(prefix: str, name: str) -> str:
    """The kernel name of law function ``name``."""
    return f"{prefix}_{name}"


def law_numba_source(definition: LawDefinition, prefix: str, *, jit_line: str,
                     entry_jit_line: str | None = None) -> str:
    """Source of the law's functions for a generated kernel module.

    Parameters
    ----------
    definition : LawDefinition
    prefix : str
        Prefix of the printed function names (an identifier).
    jit_line : str
        The decorator line of each function (e.g. ``@njit(**_JIT_NO_RC)``).
    entry_jit_line : str, optional
        The decorator line of ``reset`` and ``step`` (default: ``jit_line``).

    Returns
    -------
    str
        Function definitions, helpers first: ``<prefix>_reset(p, s, row__)`` and
        ``<prefix>_step(p, s, w, y, r, u, o, row__)`` among them.
    """
    src = definition.source
    entries = (definition.reset_name, definition.step_name)
    order = src.reachable(entries)
    rename = {name: printed_name(prefix, name) for name in order}
    records = {name: {a for a in src.functions[name].arg_names
                      if src.functions[name].annotation(a) in RECORD_TYPES} for name in order}
    with_rows = {rename[name] for name in order if records[name]}
    out = []
    for name in order:
        node = src.normalized(name, rename)
        if src.functions[name].returns_tuple():
            node = _real_tuples(node)
        if records[name]:
            node = _rows(node, records[name], with_rows)
        line = entry_jit_line if (entry_jit_line and name in entries) else jit_line
        out.append(line + "\n" + ast.unparse(node) + "\n")
    return "\n\n".join(out)


def _real_tuples(node: ast.FunctionDef) -> ast.FunctionDef:
    """Wrap the entries of every returned tuple in ``float()``.

    A returned tuple is an array of reals to the C target; numba indexes a tuple at run time
    only when its entries have one type (generated model code returns constants such as ``-1``
    among reals).
    """
    for n in ast.walk(node):
        if isinstance(n, ast.Return) and isinstance(n.value, ast.Tuple):
            n.value.elts = [ast.Call(ast.Name("float", ast.Load()), [e], []) for e in n.value.elts]
    return ast.fix_missing_locations(node)


def _rows(node: ast.FunctionDef, records: set[str], with_rows: set[str]) -> ast.FunctionDef:
    """Index every record field by the row :data:`ROW` and add it to the arguments.

    A call of a law function that takes a record itself (one of ``with_rows``, printed names)
    passes the row on.
    """

    def is_field(n: ast.AST) -> bool:
        return (isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name)
                and n.value.id in records)

    def row() -> ast.Name:
        return ast.Name(ROW, ast.Load())

    class Rows(ast.NodeTransformer):
        def visit_Subscript(self, n: ast.Subscript) -> ast.AST:
            # rec.f.shape[d] -> rec.f.shape[d + 1]
            v = n.value
            if isinstance(v, ast.Attribute) and v.attr == "shape" and is_field(v.value):
                d = n.slice
                assert isinstance(d, ast.Constant)
                return ast.copy_location(ast.Subscript(v, ast.Constant(d.value + 1),
                                                       n.ctx), n)
            if is_field(v):
                idx: Sequence[ast.expr] = (n.slice.elts if isinstance(n.slice, ast.Tuple)
                                           else [n.slice])
                idx = [self.visit(i) for i in idx]
                return ast.copy_location(
                    ast.Subscript(v, ast.Tuple([row(), *idx], ast.Load()), n.ctx), n)
            self.generic_visit(n)
            return n

        def visit_Call(self, n: ast.Call) -> ast.AST:
            self.generic_visit(n)
            if isinstance(n.func, ast.Name) and n.func.id in with_rows:
                n.args.append(row())
            return n

        def visit_Attribute(self, n: ast.Attribute) -> ast.AST:
            # a bare field (a scalar parameter, or an array handed to a helper): its row
            if is_field(n):
                return ast.copy_location(ast.Subscript(n, row(), ast.Load()), n)
            self.generic_visit(n)
            return n

    node = Rows().visit(node)
    node.args.args.append(ast.arg(ROW))
    return ast.fix_missing_locations(node)
