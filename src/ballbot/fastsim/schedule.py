"""Order of the printed model statements, and the fused RK4 step of one rollout.

The generated ``rhs`` is a straight line of about 215 assignments in the order its CSE produced:
angles -> ``sin``/``cos`` -> mass matrix -> L D L^T factorisation (5 sequential divisions) ->
accelerations, with the friction terms (``tanh``) and forces in between. One evaluation is bound
by the **latency** of that chain, not by arithmetic throughput (``docs/performance.md``). numba
hands the statements to LLVM in the printed order and LLVM largely keeps it (the x86 back end
emits in source order and the libm calls are scheduling barriers); the out-of-order core then
sees only a window of about 200 instructions. So the printed order matters:

* :func:`schedule` prints the statements critical path first (list scheduling on estimated
  latencies), so that the long chain starts as early as possible and the independent work
  (forces, ``tanh``) fills its gaps: ``rhs_one``, 1.10 x in the closed loop.
* :func:`rk4_step_source` prints one whole RK4 step (the four evaluations and the
  combinations) as one scheduled straight line, ``rk4_step_one``. The stages overlap: the
  angles of stage 2 are ``q + h/2 * v`` (known before stage 1 is evaluated), so its mass matrix
  and factorisation run alongside stage 1, and those of stages 3 and 4 alongside the forces and
  substitutions of the stage before: 1.22-1.25 x more than the order above in the closed loop.

Only the **order** of independent assignments changes. Every value is computed by the same
expression from the same operands as in the generated code (a call lifted into its own
assignment is the same call on the same argument; the stage states and the combination are the
template's ``x[i] + hh * k1[i]`` and ``x[i] + h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])``),
and compilation is IEEE-strict, so the results are bitwise those of the unscheduled code, of
the reference simulator's arithmetic and of the 16-lane kernel.
"""

from __future__ import annotations

import ast
import copy
import re
from collections.abc import Iterable, Sequence

CALLS = ("sin", "cos", "tan", "tanh")
"""The transcendental calls of the generated code (libm), lifted into their own statements."""

# Estimated latencies [cycles] (a Skylake-class core; they only rank the statements, so rough
# values do: the order measured the same within noise for calls of 20-80 and divisions of
# 14-20 cycles).
_LATENCY = {ast.Add: 4, ast.Sub: 4, ast.Mult: 4, ast.Div: 14}
_UNARY = 1
_CALL = 40


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def _target(s: ast.Assign) -> str:
    return s.targets[0].id  # type: ignore[attr-defined]


def _assign(name: str, value: ast.expr) -> ast.Assign:
    return ast.Assign(targets=[ast.Name(id=name, ctx=ast.Store())], value=value, lineno=0)


def lift_calls(stmts: Sequence[ast.Assign], prefix: str = "call_") -> list[ast.Assign]:
    """Each call of :data:`CALLS` as its own assignment ``call_k = f(arg)``, just before its use.

    The arithmetic is unchanged (the same call on the same argument; the value it returns is
    then read by name), so the scheduler can move the calls independently.
    """
    if any(_target(s).startswith(prefix) for s in stmts):
        raise RuntimeError(f"generated names must not start with {prefix!r}")
    lift = _Lift(prefix)
    out: list[ast.Assign] = []
    for s in stmts:
        value = lift.visit(copy.deepcopy(s.value))
        out += lift.lifted
        lift.lifted = []
        out.append(_assign(_target(s), value))
    return out


class _Lift(ast.NodeTransformer):
    """Replaces the calls of CALLS by names; ``lifted`` collects their assignments."""

    def __init__(self, prefix: str) -> None:
        self.prefix = prefix
        self.count = 0
        self.lifted: list[ast.Assign] = []

    def visit_Call(self, node: ast.Call) -> ast.AST:
        self.generic_visit(node)
        if isinstance(node.func, ast.Name) and node.func.id in CALLS:
            name = f"{self.prefix}{self.count}"
            self.count += 1
            self.lifted.append(_assign(name, node))
            return ast.Name(id=name, ctx=ast.Load())
        return node


def _latency(node: ast.AST) -> int:
    """Longest chain of operations in one expression (its own contribution to a path)."""
    if isinstance(node, ast.BinOp):
        return _LATENCY.get(type(node.op), 4) + max(_latency(node.left), _latency(node.right))
    if isinstance(node, ast.UnaryOp):
        return _UNARY + _latency(node.operand)
    if isinstance(node, ast.Call):
        return _CALL + max((_latency(a) for a in node.args), default=0)
    return 0


def schedule(stmts: Sequence[ast.Assign]) -> list[ast.Assign]:
    """The statements in a dependency-respecting order, critical path first.

    Top-down list scheduling: the priority of a statement is the estimated latency of the longest
    chain from it to the end (its own expression included); of the statements whose operands are
    defined, the one with the highest priority comes next (ties: the generated order).
    """
    n = len(stmts)
    index = {_target(s): i for i, s in enumerate(stmts)}
    if len(index) != n:
        raise RuntimeError("the statements must assign each name once")
    deps = [{index[m] for m in _names(s.value) if m in index} for s in stmts]
    users: list[list[int]] = [[] for _ in range(n)]
    for i, d in enumerate(deps):
        for j in d:
            users[j].append(i)
    prio = [0] * n
    for i in reversed(range(n)):  # the generated order is topological
        prio[i] = _latency(stmts[i].value) + max((prio[u] for u in users[i]), default=0)
    waiting = [len(d) for d in deps]
    ready = [i for i in range(n) if waiting[i] == 0]
    order: list[int] = []
    while ready:
        ready.sort(key=lambda i: (prio[i], -i))
        i = ready.pop()
        order.append(i)
        for u in users[i]:
            waiting[u] -= 1
            if waiting[u] == 0:
                ready.append(u)
    if len(order) != n:
        raise RuntimeError("the statements are not in a topological order")
    return [stmts[i] for i in order]


class RenameCalls(ast.NodeTransformer):
    """Calls of the functions in ``mapping`` call the mapped name instead (same argument)."""

    def __init__(self, mapping: dict[str, str]) -> None:
        self.mapping = mapping

    def visit_Call(self, node: ast.Call) -> ast.AST:
        self.generic_visit(node)
        if isinstance(node.func, ast.Name) and node.func.id in self.mapping:
            node.func = ast.Name(id=self.mapping[node.func.id], ctx=ast.Load())
        return node


def rename_calls(stmts: list[ast.Assign], mapping: dict[str, str]) -> list[ast.Assign]:
    """``stmts`` with the calls renamed by ``mapping`` (copies; the same list if it is empty)."""
    if not mapping:
        return stmts
    ren = RenameCalls(mapping)
    return [ren.visit(copy.deepcopy(s)) for s in stmts]


def fuse_pairs(stmts: list[ast.Assign], sin: str, cos: str, both: str) -> list[ast.Assign]:
    """Each ``a = sin(v)`` and ``b = cos(v)`` of one argument as ``a, b = both(v)``, where the
    first of the two stood (the argument is defined there; the second's users come after it)."""
    def call(s: ast.Assign) -> tuple[str, str] | None:
        v = s.value
        if (isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and v.func.id in (sin, cos)
                and len(v.args) == 1):
            return v.func.id, ast.unparse(v.args[0])
        return None

    by_arg: dict[str, dict[str, int]] = {}
    for i, s in enumerate(stmts):
        c = call(s)
        if c is not None:
            by_arg.setdefault(c[1], {})[c[0]] = i
    out: list[ast.Assign] = []
    drop: set[int] = set()
    fused: dict[int, ast.Assign] = {}
    for pair in by_arg.values():
        if sin in pair and cos in pair:
            i, j = pair[sin], pair[cos]
            value = ast.Call(func=ast.Name(id=both, ctx=ast.Load()),
                             args=[copy.deepcopy(stmts[i].value.args[0])],  # type: ignore
                             keywords=[])
            target = ast.Tuple(elts=[ast.Name(id=_target(stmts[i]), ctx=ast.Store()),
                                     ast.Name(id=_target(stmts[j]), ctx=ast.Store())],
                               ctx=ast.Store())
            fused[min(i, j)] = ast.Assign(targets=[target], value=value, lineno=0)
            drop.add(max(i, j))
    for i, s in enumerate(stmts):
        if i in drop:
            continue
        out.append(fused.get(i, s))
    return out


class _Rename(ast.NodeTransformer):
    def __init__(self, mapping: dict[str, str]) -> None:
        self.mapping = mapping

    def visit_Name(self, node: ast.Name) -> ast.AST:
        new = self.mapping.get(node.id)
        return node if new is None else ast.copy_location(ast.Name(id=new, ctx=node.ctx), node)


def rk4_step_source(stmts: Sequence[ast.Assign], outputs: Sequence[ast.expr],
                    unpack: dict[str, tuple[str, int]], n_x: int, jit_line: str,
                    calls: dict[str, str] | None = None) -> str:
    """``rk4_step_one(x, T, Q, p, h, hh, h6, xn)``: one RK4 step of one rollout, scheduled.

    The four evaluations of ``rhs`` (``stmts`` and ``outputs``; ``unpack`` maps the input names
    to ``(array, index)``) at the stage states of ``run_block_rk4``'s RK4 step, and ``xn``, as one
    straight line in the order of :func:`schedule`. ``T`` and ``Q`` are the same for the four
    stages (no active disturbance); ``hh = 0.5 * h`` and ``h6 = h / 6.0`` as the template computes
    them. ``calls`` renames the lifted calls after scheduling (the math mode's functions,
    :func:`ballbot.fastsim.model_source.call_names`).
    """
    if len(outputs) != n_x:
        raise RuntimeError(f"rhs has {len(outputs)} outputs, the state {n_x} entries")
    body = lift_calls(stmts)
    local = {_target(s) for s in body}
    if any(re.match(r"(s[1-4]|xn)_", name) for name in local | set(unpack)):
        raise RuntimeError("generated names must not start with s1_ .. s4_ or xn_")
    xin = {name: i for name, (arr, i) in unpack.items() if arr == "x"}
    seq: list[ast.Assign] = []

    def add(src: str) -> None:
        seq.append(ast.parse(src).body[0])  # type: ignore[arg-type]

    for i in range(n_x):
        add(f"s1_x_{i} = x[{i}]")
    k_names: list[list[str]] = []
    for k in (1, 2, 3, 4):
        if k > 1:  # the stage state: xt[i] = x[i] + hh * k_prev[i] (h for the last stage)
            coef = "h" if k == 4 else "hh"
            for i in range(n_x):
                add(f"s{k}_x_{i} = s1_x_{i} + {coef} * {k_names[-1][i]}")
        mapping = {name: f"s{k}_{name}" for name in local}
        mapping.update({name: f"s{k}_x_{i}" for name, i in xin.items()})
        rename = _Rename(mapping)
        seq += [rename.visit(copy.deepcopy(s)) for s in body]
        names = []
        for i, e in enumerate(outputs):
            e2 = rename.visit(copy.deepcopy(e))
            if isinstance(e2, ast.Name):
                names.append(e2.id)
            else:
                seq.append(_assign(f"s{k}_dx_{i}", e2))
                names.append(f"s{k}_dx_{i}")
        k_names.append(names)
    k1, k2, k3, k4 = k_names
    for i in range(n_x):
        add(f"xn_{i} = s1_x_{i} + h6 * ({k1[i]} + 2.0 * {k2[i]} + 2.0 * {k3[i]} + {k4[i]})")
    seq = schedule(seq)
    if calls:
        seq = rename_calls(seq, calls)
        if "sin" in calls and "cos" in calls:
            seq = fuse_pairs(seq, calls["sin"], calls["cos"], calls["sin"].replace("sin", "sincos"))
    from ballbot.fastsim.irprint import kernel_text

    lines = ["def rk4_step_one(x, T, Q, p, h, hh, h6, xn):",
             '    """One RK4 step of one rollout, T and Q constant (the 4 stages scheduled)."""']
    needed: Iterable[str] = set().union(*(_names(s.value) for s in seq))
    for name, (arr, i) in unpack.items():
        if arr != "x" and name in needed:
            lines.append(f"    {name} = {arr}[{i}]")
    lines += ["    " + ast.unparse(s) for s in seq]
    lines += [f"    xn[{i}] = xn_{i}" for i in range(n_x)]
    return kernel_text("\n".join(lines) + "\n", ("x", "T", "Q", "p", "xn"), jit_line)
