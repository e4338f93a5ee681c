"""The model block of the kernel module: the model's generated code printed for numba.

:mod:`ballbot.fastsim.compiled` assembles the kernel module; this module prints its model part
from the model's generated module (:func:`ballbot.models.threed.numeric_module`), parsed with
:mod:`ast`:

* ``rhs_one(x, T, Q, p, dx)``: the model's ``rhs``, writing into ``dx``, its statements printed
  critical path first (:mod:`ballbot.fastsim.schedule`: the same arithmetic, bitwise the same
  values);
* ``rk4_step_one(x, T, Q, p, h, hh, h6, xn)``: one whole RK4 step of one rollout (four
  evaluations and the combinations) as one scheduled straight line, so that the mass matrix and
  factorisation of a stage overlap the stage before; the RK4 loop of a lone rollout without
  active disturbances, wheel angles or sensors uses it (bitwise the four ``rhs_one`` calls);
  in exact mode both are printed for :mod:`ballbot.fastsim.irprint`, which lowers them to
  LLVM IR by numba's own lowering of each operation (bitwise the njit-compiled Python, and
  numba types one call instead of the statements);
* ``rhs_lanes(x, T, Q, p, dx, W)``: the same statements for ``LANES`` rollouts at once,
  lane-minor (``x[i * LANES + j]``), split into loops so that the arithmetic vectorises across
  rollouts (AVX) while ``sin``, ``cos`` and ``tanh`` are evaluated per rollout by the same libm
  calls as in ``rhs_one``: a lane computes bit for bit what ``rhs_one`` computes for it;
* ``prepare_parameters``: the statements that depend on parameters only, computed once per
  rollout and read like parameters;
* ``external_jacobians(x, p)``: the Jacobians of a force and torque on the body
  (disturbances), and ``drive_jacobian(x, p)`` (the wheel speeds ``W A(q) q_dot``);
* ``drive_lanes(x, p, dx, W)``: ``drive_jacobian`` for ``LANES`` rollouts, printed by the
  printer of ``rhs_lanes`` (lane-minor, bitwise ``drive_jacobian`` per lane), so that a block's
  RK4 stages compute the wheel speeds of all lanes at once; called after ``rhs_lanes`` on the
  same state and scratch, it reads the sines and cosines ``rhs_lanes`` left there (either mode).

Math modes (``math_mode``): ``"exact"`` prints libm's ``sin``, ``cos`` and ``tanh``, as the
generated code calls them (the reference simulator's arithmetic); ``"fast"`` prints the
arithmetic versions of :mod:`ballbot.fastsim.vecmath` instead (bounded error against libm), so
that ``rhs_lanes`` computes them for all lanes in vector instructions: the trigonometric loop
calls ``sincos_small`` where a block's angles are all below ``SMALL_MAX`` (no reduction),
``sincos_reduced`` for the others (and a second loop hands the rare ``|x| >= REDUCE_MAX`` to
libm), the ``tanh`` loop ``tanh_fast``; ``rhs_one`` and ``rk4_step_one`` call ``sincos_fast``
(for the sine and cosine of one angle), ``sin_fast``, ``cos_fast`` and ``tanh_fast``, the same
values, so a block and its single runs agree bitwise in either mode. Only the plant's equations
change, with the wheel speeds (``drive_jacobian``, ``drive_lanes``: the encoders integrate them
with the plant); the parameter-only statements, the disturbances' Jacobians and the
controller's law keep libm.
"""

from __future__ import annotations

import ast
import copy
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ballbot.models.threed import ModelOptions

_ARRAYS = ("x", "T", "Q", "p")
_LANE_CALLS = ("sin", "cos")      # arguments must be inputs: evaluated first, per lane
_SCALAR_CALLS = ("tanh", "tan")   # any argument: evaluated per lane between two vector loops
JIT_LINE = '@njit(cache=True, error_model="numpy", nogil=True, no_cfunc_wrapper=True)'
"""The decorator line of the printed model functions."""
_JIT_LINE = JIT_LINE
_MATH_NAMES = {"sin", "cos", "tan", "tanh", "sqrt"}
MATH_MODES = ("exact", "fast")
"""The math modes of the printed model (module docstring); ``"exact"`` is the default."""
# fast mode: the function printed for a libm call, in scalar code and in the lane loops
_FAST_CALLS = {"sin": "sin_fast", "cos": "cos_fast", "tanh": "tanh_fast"}
# (the lanes' sines and cosines: _fast_trig_lines, by the size of a block's angles)
_FAST_LANE_CALLS = {"sin": "sincos_reduced", "cos": "sincos_reduced", "tanh": "tanh_fast"}
FAST_IMPORT = ("from ballbot.fastsim.vecmath import REDUCE_MAX, SMALL_MAX, cos_fast, "
               "sin_fast, sincos_fast, sincos_reduced, sincos_small, tanh_fast")
"""The kernel module's import of the fast mode's functions."""


def call_names(math_mode: str, lanes: bool = False) -> dict[str, str]:
    """The printed name of each libm call of the generated code in ``math_mode`` (``lanes``:
    in the vectorised loops of ``rhs_lanes``)."""
    if math_mode == "exact":
        return {}
    if math_mode == "fast":
        return dict(_FAST_LANE_CALLS if lanes else _FAST_CALLS)
    raise ValueError(f"unknown math mode {math_mode!r} (one of {', '.join(MATH_MODES)})")


class _Rhs:
    """The generated ``rhs`` split into its parts (unpacking, statements, outputs).

    Statements that depend on the parameters only are *hoisted*: they are computed once per
    rollout (``prepare_parameters``) and read like further parameters ``p[N_P + m]``, with the
    same arithmetic, so the values are bitwise those of the inline code.
    """

    def __init__(self, fn: ast.FunctionDef, n_p: int, hoist: bool = True) -> None:
        body = [s for s in fn.body
                if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))]
        ret = body[-1]
        if not (isinstance(ret, ast.Return) and isinstance(ret.value, ast.Tuple)):
            raise RuntimeError("generated rhs must end with 'return (...)'")
        self.unpack: dict[str, tuple[str, int]] = {}
        self.stmts: list[ast.Assign] = []
        for s in body[:-1]:
            if not (isinstance(s, ast.Assign) and len(s.targets) == 1
                    and isinstance(s.targets[0], ast.Name)):
                raise RuntimeError(f"unexpected statement in generated rhs: {ast.unparse(s)}")
            v = s.value
            if (isinstance(v, ast.Subscript) and isinstance(v.value, ast.Name)
                    and v.value.id in _ARRAYS and isinstance(v.slice, ast.Constant)):
                self.unpack[s.targets[0].id] = (v.value.id, int(v.slice.value))
            else:
                self.stmts.append(s)
        self.outputs = list(ret.value.elts)
        param_only = {n for n, (arr, _) in self.unpack.items() if arr == "p"}
        self.hoisted: list[ast.Assign] = []
        kept = []
        for s in self.stmts:
            if hoist and _names(s.value) <= param_only | _MATH_NAMES:
                param_only.add(s.targets[0].id)
                self.unpack[s.targets[0].id] = ("p", n_p + len(self.hoisted))
                self.hoisted.append(s)
            else:
                kept.append(s)
        self.stmts = kept
        self.n_p = n_p

    def prepare_source(self) -> str:
        """``prepare_parameters(p, px)``: px = [p, the hoisted values]."""
        lines = [_JIT_LINE, "def prepare_parameters(p, px):",
                 '    """px = [p, the parameter-only subexpressions of rhs]."""',
                 f"    for i in range({self.n_p}):", "        px[i] = p[i]"]
        need = set().union(*(_names(s.value) for s in self.hoisted))
        for name, (arr, i) in self.unpack.items():
            if arr == "p" and i < self.n_p and name in need:
                lines.append(f"    {name} = p[{i}]")
        for k, st in enumerate(self.hoisted):
            lines.append("    " + ast.unparse(st))
            lines.append(f"    px[{self.n_p + k}] = {st.targets[0].id}")
        return "\n".join(lines) + "\n"


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def _unpack_lines(rhs: _Rhs, needed: set[str], lanes: int, indent: str) -> list[str]:
    out = []
    for name, (arr, i) in rhs.unpack.items():
        if name in needed:
            idx = f"{i * lanes} + j" if lanes > 1 else f"{i}"
            out.append(f"{indent}{name} = {arr}[{idx}]")
    return out


def rhs_one_source(rhs: _Rhs, math_mode: str = "exact") -> str:
    """``rhs_one(x, T, Q, p, dx)``: the generated ``rhs`` writing its outputs into ``dx``.

    The statements are printed critical path first (:func:`ballbot.fastsim.schedule.schedule`,
    the calls lifted into their own statements): the same arithmetic, bitwise the same values.
    """
    from ballbot.fastsim.irprint import kernel_text
    from ballbot.fastsim.schedule import (
        RenameCalls,
        fuse_pairs,
        lift_calls,
        rename_calls,
        schedule,
    )

    calls = call_names(math_mode)
    stmts = rename_calls(schedule(lift_calls(rhs.stmts)), calls)
    if "sin" in calls and "cos" in calls:  # of one angle: one reduction, both kernels
        stmts = fuse_pairs(stmts, calls["sin"], calls["cos"], "sincos_fast")
    lines = ["def rhs_one(x, T, Q, p, dx):",
             '    """State derivative of one rollout (the generated rhs, scheduled)."""']
    needed = set().union(*(_names(s.value) for s in stmts),
                         *(_names(e) for e in rhs.outputs))
    lines += _unpack_lines(rhs, needed, 1, "    ")
    lines += ["    " + ast.unparse(s) for s in stmts]
    ren = RenameCalls(calls)
    lines += [f"    dx[{i}] = {ast.unparse(ren.visit(copy.deepcopy(e)))}"
              for i, e in enumerate(rhs.outputs)]
    return kernel_text("\n".join(lines) + "\n", ("x", "T", "Q", "p", "dx"), _JIT_LINE)


def rhs_lanes_source(rhs: _Rhs, lanes: int, math_mode: str = "exact",
                     header: str = "rhs_lanes(x, T, Q, p, dx, W)",
                     trig_rows: dict[tuple[str, str], int] | None = None,
                     shared: dict[tuple[str, str], int] | None = None,
                     row0: int = 0) -> tuple[str, int]:
    """``rhs_lanes(x, T, Q, p, dx, W)`` for ``lanes`` rollouts, and the scratch rows it needs.

    ``header``: the printed function's name and arguments (``drive_lanes`` prints
    ``drive_jacobian``'s statements through here, its outputs into ``dx``). ``trig_rows``, if
    given, is filled with the W row of each ``sin``/``cos`` of an input (key: the function and
    the input, ``(name, "x[2]")``); ``shared`` is such a map of a function called before on the
    same inputs and W: those values are read from it instead of computed again, and this
    function's own rows start at ``row0``.

    Loops: (A) per lane, ``sin``/``cos`` of the inputs into W; (B) vectorised, every statement
    that does not depend on a ``tanh``; the ``tanh`` arguments and the values used later into W;
    (T) per lane, the ``tanh``; (C) vectorised, the rest, and the outputs into ``dx``. In fast
    mode (A) and (T) are vectorised too (:func:`call_names`); (A) is then
    :func:`_fast_trig_lines` (no reduction where a block's angles are small, and libm for the
    lanes whose argument is beyond ``REDUCE_MAX``).
    """
    lane_calls = call_names(math_mode, lanes=True)
    scalar_calls = call_names(math_mode)
    trig: dict[tuple[str, str], int] = {}
    trig_args: dict[int, str] = {}
    scal: list[tuple[str, ast.expr]] = []

    class Lift(ast.NodeTransformer):
        def visit_Call(self, node: ast.Call) -> ast.AST:
            self.generic_visit(node)
            fname = node.func.id if isinstance(node.func, ast.Name) else ""
            if fname in _LANE_CALLS:
                arg = node.args[0]
                if not _names(arg) <= set(rhs.unpack):
                    scal.append((fname, arg))
                    return ast.Name(id=f"th_{len(scal) - 1}", ctx=ast.Load())
                key = (fname, ast.unparse(arg))
                if key not in trig:
                    trig[key] = len(trig)
                    trig_args[trig[key]] = key[1]
                return ast.Name(id=f"tr_{trig[key]}", ctx=ast.Load())
            if fname in _SCALAR_CALLS:
                scal.append((fname, node.args[0]))
                return ast.Name(id=f"th_{len(scal) - 1}", ctx=ast.Load())
            return node

    lift = Lift()
    stmts = [lift.visit(copy.deepcopy(s)) for s in rhs.stmts]
    outputs = [lift.visit(copy.deepcopy(e)) for e in rhs.outputs]

    def input_key(fname: str, arg: str) -> tuple[str, str]:
        arr, i = rhs.unpack.get(arg, (arg, -1))
        return fname, f"{arr}[{i}]"

    # W row of each sin/cos of an input: read from `shared` or computed here (loop A)
    own = {k: v for k, v in trig.items() if input_key(*k) not in (shared or {})}
    tr_row = {v: (shared[input_key(*k)] if k not in own else row0 + sorted(own.values())
                  .index(v)) for k, v in trig.items()}
    if trig_rows is not None:
        trig_rows.update({input_key(*k): tr_row[v] for k, v in trig.items()})
    scal_names = {f"th_{k}" for k in range(len(scal))}
    dependent = set(scal_names)
    pre: list[ast.Assign] = []
    post: list[ast.Assign] = []
    for s in stmts:
        target = s.targets[0].id
        if _names(s.value) & dependent:
            dependent.add(target)
            post.append(s)
        else:
            pre.append(s)
    defined_pre = {s.targets[0].id for s in pre}
    later = set().union(*(_names(s.value) for s in post), *(_names(e) for e in outputs))
    cross = sorted(defined_pre & later, key=lambda n: [s.targets[0].id for s in pre].index(n))
    n_tr, n_sc, n_cr = len(trig), len(scal), len(cross)
    n_own = len(own)
    row_sa, row_sr, row_cr = row0 + n_own, row0 + n_own + n_sc, row0 + n_own + 2 * n_sc
    rows = max(1, row0 + n_own + 2 * n_sc + n_cr)
    L = lanes

    def w(row: int) -> str:
        return f"W[{row * L} + j]"

    ind = "        "
    lines = [_JIT_LINE, f"def {header}:",
             f'    """Outputs of {L} rollouts into dx, lane-minor (W: {rows} x {L} scratch)."""']
    # (A) sin / cos of the inputs, per lane
    if own and lane_calls:
        lines += _fast_trig_lines(rhs, own, tr_row, L)
    elif own:  # exact mode: libm per lane
        lines.append(f"    for j in range({L}):")
        need = set().union(*(_names(ast.parse(trig_args[k], mode="eval")) for k in own.values()))
        lines += _unpack_lines(rhs, need, L, ind)
        for (fname, arg), k in own.items():
            lines.append(f"{ind}{w(tr_row[k])} = {fname}({arg})")
    # (B) everything that does not need a scalar call
    lines.append(f"    for j in range({L}):")
    need_b = set().union(*(_names(s.value) for s in pre), *(_names(a) for _, a in scal))
    if not scal:
        need_b |= set().union(*(_names(e) for e in outputs))
    lines += _unpack_lines(rhs, need_b, L, ind)
    for k in range(n_tr):
        if f"tr_{k}" in need_b:
            lines.append(f"{ind}tr_{k} = {w(tr_row[k])}")
    lines += [ind + ast.unparse(s) for s in pre]
    if scal:
        for k, (_, arg) in enumerate(scal):
            lines.append(f"{ind}{w(row_sa + k)} = {ast.unparse(arg)}")
        for m, name in enumerate(cross):
            lines.append(f"{ind}{w(row_cr + m)} = {name}")
        # (T) the scalar calls, per lane
        lines.append(f"    for j in range({L}):")
        for k, (fname, _) in enumerate(scal):
            # tanh_fast vectorises; sin/cos of a computed argument keep the branch to libm
            name = lane_calls.get(fname, fname) if fname == "tanh" else scalar_calls.get(
                fname, fname)
            lines.append(f"{ind}{w(row_sr + k)} = {name}({w(row_sa + k)})")
        # (C) the rest
        lines.append(f"    for j in range({L}):")
        need_c = set().union(*(_names(s.value) for s in post), *(_names(e) for e in outputs))
        lines += _unpack_lines(rhs, need_c, L, ind)
        for k in range(n_tr):
            if f"tr_{k}" in need_c:
                lines.append(f"{ind}tr_{k} = {w(tr_row[k])}")
        for m, name in enumerate(cross):
            lines.append(f"{ind}{name} = {w(row_cr + m)}")
        for k in range(n_sc):
            lines.append(f"{ind}th_{k} = {w(row_sr + k)}")
        lines += [ind + ast.unparse(s) for s in post]
    for i, e in enumerate(outputs):
        lines.append(f"{ind}dx[{i * L} + j] = {ast.unparse(e)}")
    return "\n".join(lines) + "\n", rows


def _fast_trig_lines(rhs: _Rhs, own: dict[tuple[str, str], int], tr_row: dict[int, int],
                     lanes: int) -> list[str]:
    """Fast mode's loop (A): the sines and cosines of the angles of all lanes into W, vectorised.

    A first loop counts per angle the lanes with ``|a| >= SMALL_MAX`` (integer sums: it
    vectorises). Where none has one (the tilts, and a yaw near 0), one loop of ``sincos_small``
    (no reduction); where only the yaw has, the same with ``sincos_reduced`` for the yaw (a
    turning robot); else ``sincos_reduced`` for every angle (one reduction for both functions).
    Then a loop hands the reduced angles' ``|a| >= REDUCE_MAX`` (and NaN) to libm. Per value
    this gives ``sincos_fast``'s bits (``sincos_small`` and ``sincos_reduced`` agree where both
    apply). The angles share their loops: per angle, the loops were small enough for LLVM to
    unroll them fully, and the unrolled code stayed scalar; with a trip count unknown to LLVM
    they vectorised but ran slower (measured).
    """
    from ballbot.models.states import IX

    taken = set(rhs.unpack) | {s.targets[0].id for s in rhs.stmts}
    if any(n.startswith(("vn_", "vs_", "vc_")) for n in taken):
        raise RuntimeError("generated names must not start with vn_, vs_ or vc_")
    ind = "        "
    args = sorted({a for _, a in own})
    yaw = [a for a in args if rhs.unpack.get(a) == ("x", IX["psi"])]
    tilts = [a for a in args if a not in yaw]
    need = set().union(*(_names(ast.parse(a, mode="eval")) for a in args))
    unpack = ["    " + u for u in _unpack_lines(rhs, need, lanes, ind)]

    def stores(indent: str, arg: str, s: str, c: str) -> list[str]:
        return [f"{indent}W[{tr_row[k] * lanes} + j] = {s if f == 'sin' else c}"
                for (f, a), k in own.items() if a == arg]

    def loops(reduced: list[str]) -> list[str]:
        out = [f"        for j in range({lanes}):", *unpack]
        for m, arg in enumerate(args):
            fn = "sincos_reduced" if arg in reduced else "sincos_small"
            out.append(f"{ind}    vs_{m}, vc_{m} = {fn}({arg})")
            out += stores(ind + "    ", arg, f"vs_{m}", f"vc_{m}")
        out += [f"        for j in range({lanes}):", *unpack]  # the rare huge argument: libm
        for arg in reduced:
            out.append(f"{ind}    if not abs({arg}) < REDUCE_MAX:")
            out += stores(ind + "        ", arg, f"sin({arg})", f"cos({arg})")
        return out

    lines = ["    vn_0 = 0", "    vn_1 = 0", f"    for j in range({lanes}):",
             *[u[4:] for u in unpack]]
    lines += [f"{ind}vn_0 += 0 if abs({a}) < SMALL_MAX else 1" for a in tilts]
    lines += [f"{ind}vn_1 += 0 if abs({a}) < SMALL_MAX else 1" for a in yaw]
    lines += ["    if vn_0 + vn_1 == 0:", *loops([])[:-len(unpack) - 1]]
    if yaw:
        lines += ["    elif vn_0 == 0:", *loops(yaw)]
    lines += ["    else:", *loops(args)]
    return lines


def _function(module_source: str, name: str) -> ast.FunctionDef:
    for node in ast.parse(module_source).body:
        if isinstance(node, ast.FunctionDef) and node.name == name:
            return node
    raise RuntimeError(f"generated module has no function '{name}'")


def tuple_function_source(module_text: str, name: str, jit_line: str,
                          rename: str | None = None, calls: dict[str, str] | None = None) -> str:
    """numba source of a generated function that returns a tuple of expressions.

    The statements as generated; the returned entries wrapped in ``float()`` so that the tuple
    is homogeneous (the generated code writes constants such as ``-1``), which numba indexes at
    run time. ``rename`` gives the function another name (the nominal model's ``nom_*``);
    ``calls`` prints each libm call by another name (:func:`call_names`).
    """
    fn = _function(module_text, name)
    if calls:
        from ballbot.fastsim.schedule import RenameCalls

        fn = RenameCalls(calls).visit(fn)
    ret = fn.body[-1]
    if not (isinstance(ret, ast.Return) and isinstance(ret.value, ast.Tuple)):
        raise RuntimeError(f"generated {name} must end with 'return (...)'")
    ret.value.elts = [ast.Call(func=ast.Name(id="float", ctx=ast.Load()), args=[e], keywords=[])
                      for e in ret.value.elts]
    if rename is not None:
        fn.name = rename
    return jit_line + "\n" + ast.unparse(ast.fix_missing_locations(fn)) + "\n"


def model_module_text(options: ModelOptions) -> tuple[str, str]:
    """(file name, source) of the model's generated module (derived first if needed)."""
    from pathlib import Path

    from ballbot.models import threed

    path = Path(threed.numeric_module(options).__file__)
    return path.name, path.read_text(encoding="utf-8")


def model_block(options: ModelOptions, lanes: int, model: tuple[str, str],
                math_mode: str = "exact") -> str:
    """The model part of the kernel module: sizes, state indices and the printed functions.

    Parameters
    ----------
    options : ModelOptions
    lanes : int
        Rollouts of a vectorised block.
    model : (str, str)
        File name and text of the model's generated module (:func:`model_module_text`).
    math_mode : {"exact", "fast"}
        libm's functions, or :mod:`ballbot.fastsim.vecmath`'s (module docstring).
    """
    from ballbot.fastsim.schedule import rk4_step_source
    from ballbot.models import threed
    from ballbot.models.states import IX

    model_file, text = model
    n_p = len(threed.PARAMETER_NAMES)
    rhs = _Rhs(_function(text, "rhs"), n_p)
    trig_rows: dict[tuple[str, str], int] = {}
    lanes_src, rows = rhs_lanes_source(rhs, lanes, math_mode, trig_rows=trig_rows)
    # The wheel speeds (the drive's kinematics: the encoders integrate them with the plant) in
    # the plant's math mode, drive_jacobian for a lone rollout and drive_lanes for a block:
    # bitwise the same. drive_lanes is called after rhs_lanes on the same stage state and W, so
    # it reads the sines and cosines rhs_lanes left in W (the same values in either mode) and
    # calls none itself. p[2] stays a parameter (not hoisted: the hoisted rows are rhs's).
    drive = _Rhs(_function(text, "drive_jacobian"), n_p, hoist=False)
    n_shared = max(trig_rows.values(), default=-1) + 1
    drive_src, drive_rows = rhs_lanes_source(
        drive, lanes, math_mode, "drive_lanes(x, p, dx, W)", shared=trig_rows, row0=n_shared)
    rows = max(rows, drive_rows)
    step_src = rk4_step_source(rhs.stmts, rhs.outputs, rhs.unpack, options.n_x, _JIT_LINE,
                               call_names(math_mode))
    ext = ast.unparse(_function(text, "external_jacobians"))
    consts = (
        f"N_Q = {options.n_q}\nN_X = {options.n_x}\n"
        f"N_P = {n_p}\nN_PX = {n_p + len(rhs.hoisted)}\nN_Y = {len(IX)}\nLANES = {lanes}\n"
        f"W_ROWS = {rows}\n"
        "I_X, I_Y, I_PHI, I_THETA, I_PSI, I_XD, I_YD, I_PSID = "
        + ", ".join(str(IX[n]) for n in ("x", "y", "phi", "theta", "psi", "x_dot", "y_dot",
                                         "psi_dot"))
        + "\n"
    )
    return (
        f"# Model: 3D ballbot, ball_spin={options.ball_spin!r}, friction={options.friction}; "
        f"generated from {model_file}; math mode {math_mode!r}.\n"
        + consts + "\n\n" + rhs.prepare_source() + "\n\n"
        + rhs_one_source(rhs, math_mode) + "\n\n"
        + step_src + "\n\n"
        + lanes_src + "\n\n"
        + _JIT_LINE + "\n" + ext + "\n\n\n"
        + tuple_function_source(text, "drive_jacobian", _JIT_LINE,
                                calls=call_names(math_mode)) + "\n\n"
        + drive_src
    )
