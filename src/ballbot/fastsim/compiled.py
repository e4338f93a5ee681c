"""The compiled closed loop of the 3D model (numba): kernel generation and single runs.

Why numba: the generated model code (:mod:`ballbot.models.codegen`) is already pure scalar
``math`` on float arrays, so numba compiles it unchanged, with no C toolchain at install time, and
caches the machine code on disk; cffi-generated C would need a compiler on every user's machine
for no speed-up on this scalar code.

The kernel module
-----------------
:func:`kernel_source` reads the model's generated module (:func:`ballbot.models.threed.
numeric_module`), parses its ``rhs`` and ``external_jacobians`` with :mod:`ast` and prints

* ``rhs_one(x, T, Q, p, dx)``: the model's ``rhs``, writing into ``dx``, its statements printed
  critical path first (:mod:`ballbot.fastsim.schedule`: the same arithmetic, bitwise the same
  values);
* ``rk4_step_one(x, T, Q, p, h, hh, h6, xn)``: one whole RK4 step of one rollout (four
  evaluations and the combinations) as one scheduled straight line, so that the mass matrix and
  factorisation of a stage overlap the stage before; the RK4 loop of a lone rollout without
  active disturbances, wheel angles or sensors uses it (bitwise the four ``rhs_one`` calls);
* ``rhs_lanes(x, T, Q, p, dx, W)``: the same statements for ``LANES`` rollouts at once, lane-minor
  (``x[i * LANES + j]``), split into loops so that the arithmetic vectorises across rollouts
  (AVX) while ``sin``, ``cos`` and ``tanh`` are evaluated per rollout by the same libm calls as in
  ``rhs_one``: a lane computes bit for bit what ``rhs_one`` computes for it;
* ``external_jacobians(x, p)``: the Jacobians of a force and torque on the body
  (disturbances),

and, for Lotfiani's controllers (``kernel_source(options, nominal=...)``: a second kernel
module, ``CONTROLLER = 1``), the internal model's ``mass_matrix``, ``forcing`` and
``drive_jacobian`` as ``nom_*`` from the nominal model's generated module, then appends the
closed-loop template (``_kernel_template.py``: RK4 and RK45 integration, the linear controller
with saturation and anti-windup or Lotfiani's step, disturbances, fall and divergence
detection). The text is cached in the model cache directory under a key of the model's own key,
this generator (with ``schedule.py``) and the template; numba caches the compiled functions next
to it.

Numbers
-------
With ``integrator="rk4"`` the result equals :func:`ballbot.simulation.simulate` with
``integrator="rk4"`` and the same substeps to rounding (the same generated equations, the same
RK4 arithmetic, the same time grid and crossing search; measured differences ~1e-16 in the
states over 10 s, asserted to 1e-12 in ``tests/test_fastsim.py``). With ``integrator="rk45"`` it
runs scipy's RK45 algorithm (same tableau, error norm, step control, initial step and restart at
every sample and disturbance edge); a step decision can differ at the last bit, so the assertion
is the tolerance's (observed: the same steps, 1e-16). Compilation is IEEE-strict (no
``fastmath``): see ``docs/performance.md``.

Numba is optional (``pip install ballbot[fast]``); without it every entry point raises
:class:`FastPathUnavailable` with that instruction.
"""

from __future__ import annotations

import ast
import copy
import functools
import hashlib
import math
from collections.abc import Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.simulation.grid import STATUSES, ceil_count

if TYPE_CHECKING:
    from ballbot.models.threed import ModelOptions
    from ballbot.simulation.result import SimResult

LANES = 16
"""Rollouts per vectorised block (a multiple of the AVX width; 16 vectorises on AVX2/AVX-512)."""

GENERATOR_VERSION = 2
"""Bump when the printed kernel changes for the same inputs."""

STATUS_NAMES: tuple[str, ...] = STATUSES
"""Status codes of the compiled loop, in order: :data:`ballbot.simulation.grid.STATUSES`."""

INSTALL_HINT = ("the compiled fast path needs numba: pip install 'ballbot[fast]' "
                "(or: pip install numba)")

_TEMPLATE = Path(__file__).with_name("_kernel_template.py")
_SCHEDULE = Path(__file__).with_name("schedule.py")  # orders the printed statements: key
_SENSORS = Path(__file__).with_name("sensors.py")  # prints drive_jacobian: part of the key
_LOTFIANI = Path(__file__).with_name("lotfiani.py")  # prints the LF_* layout: part of the key
_BEGIN = "# >>> model"
_END = "# <<< model"
_ARRAYS = ("x", "T", "Q", "p")
_LANE_CALLS = ("sin", "cos")      # arguments must be inputs: evaluated first, per lane
_SCALAR_CALLS = ("tanh", "tan")   # any argument: evaluated per lane between two vector loops
_JIT_LINE = '@njit(cache=True, error_model="numpy", nogil=True)'
_MATH_NAMES = {"sin", "cos", "tan", "tanh", "sqrt"}


class FastPathUnavailable(ImportError):
    """numba is not installed; the message says how to install it."""


def require_numba() -> ModuleType:
    """Import numba, or raise :class:`FastPathUnavailable` with a one-line install hint."""
    try:
        import numba
    except ImportError:  # pragma: no cover - the test extra installs numba
        raise FastPathUnavailable(INSTALL_HINT) from None
    return numba


# --------------------------------------------------------------------------- generation
class _Rhs:
    """The generated ``rhs`` split into its parts (unpacking, statements, outputs).

    Statements that depend on the parameters only are *hoisted*: they are computed once per
    rollout (``prepare_parameters``) and read like further parameters ``p[N_P + m]``, with the
    same arithmetic, so the values are bitwise those of the inline code.
    """

    def __init__(self, fn: ast.FunctionDef, n_p: int) -> None:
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
            if _names(s.value) <= param_only | _MATH_NAMES:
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


def rhs_one_source(rhs: _Rhs) -> str:
    """``rhs_one(x, T, Q, p, dx)``: the generated ``rhs`` writing its outputs into ``dx``.

    The statements are printed critical path first (:func:`ballbot.fastsim.schedule.schedule`,
    the calls lifted into their own statements): the same arithmetic, bitwise the same values.
    """
    from ballbot.fastsim.schedule import lift_calls, schedule

    stmts = schedule(lift_calls(rhs.stmts))
    lines = [_JIT_LINE, "def rhs_one(x, T, Q, p, dx):",
             '    """State derivative of one rollout (the generated rhs, scheduled)."""']
    needed = set().union(*(_names(s.value) for s in stmts),
                         *(_names(e) for e in rhs.outputs))
    lines += _unpack_lines(rhs, needed, 1, "    ")
    lines += ["    " + ast.unparse(s) for s in stmts]
    lines += [f"    dx[{i}] = {ast.unparse(e)}" for i, e in enumerate(rhs.outputs)]
    return "\n".join(lines) + "\n"


def rhs_lanes_source(rhs: _Rhs, lanes: int) -> tuple[str, int]:
    """``rhs_lanes(x, T, Q, p, dx, W)`` for ``lanes`` rollouts, and the scratch rows it needs.

    Loops: (A) per lane, ``sin``/``cos`` of the inputs into W; (B) vectorised, every statement
    that does not depend on a ``tanh``; the ``tanh`` arguments and the values used later into W;
    (T) per lane, the ``tanh``; (C) vectorised, the rest, and the outputs into ``dx``.
    """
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
    row_tr, row_sa, row_sr, row_cr = 0, n_tr, n_tr + n_sc, n_tr + 2 * n_sc
    rows = max(1, n_tr + 2 * n_sc + n_cr)
    L = lanes

    def w(row: int) -> str:
        return f"W[{row * L} + j]"

    ind = "        "
    lines = [_JIT_LINE, "def rhs_lanes(x, T, Q, p, dx, W):",
             f'    """State derivatives of {L} rollouts, lane-minor (W: {rows} x {L} scratch)."""']
    # (A) sin / cos of the inputs, per lane
    if trig:
        lines.append(f"    for j in range({L}):")
        need = set().union(*(_names(ast.parse(a, mode="eval")) for a in trig_args.values()))
        lines += _unpack_lines(rhs, need, L, ind)
        for (fname, arg), k in trig.items():
            lines.append(f"{ind}{w(row_tr + k)} = {fname}({arg})")
    # (B) everything that does not need a scalar call
    lines.append(f"    for j in range({L}):")
    need_b = set().union(*(_names(s.value) for s in pre), *(_names(a) for _, a in scal))
    if not scal:
        need_b |= set().union(*(_names(e) for e in outputs))
    lines += _unpack_lines(rhs, need_b, L, ind)
    for k in range(n_tr):
        if f"tr_{k}" in need_b:
            lines.append(f"{ind}tr_{k} = {w(row_tr + k)}")
    lines += [ind + ast.unparse(s) for s in pre]
    if scal:
        for k, (_, arg) in enumerate(scal):
            lines.append(f"{ind}{w(row_sa + k)} = {ast.unparse(arg)}")
        for m, name in enumerate(cross):
            lines.append(f"{ind}{w(row_cr + m)} = {name}")
        # (T) the scalar calls, per lane
        lines.append(f"    for j in range({L}):")
        for k, (fname, _) in enumerate(scal):
            lines.append(f"{ind}{w(row_sr + k)} = {fname}({w(row_sa + k)})")
        # (C) the rest
        lines.append(f"    for j in range({L}):")
        need_c = set().union(*(_names(s.value) for s in post), *(_names(e) for e in outputs))
        lines += _unpack_lines(rhs, need_c, L, ind)
        for k in range(n_tr):
            if f"tr_{k}" in need_c:
                lines.append(f"{ind}tr_{k} = {w(row_tr + k)}")
        for m, name in enumerate(cross):
            lines.append(f"{ind}{name} = {w(row_cr + m)}")
        for k in range(n_sc):
            lines.append(f"{ind}th_{k} = {w(row_sr + k)}")
        lines += [ind + ast.unparse(s) for s in post]
    for i, e in enumerate(outputs):
        lines.append(f"{ind}dx[{i * L} + j] = {ast.unparse(e)}")
    return "\n".join(lines) + "\n", rows


def _function(module_source: str, name: str) -> ast.FunctionDef:
    for node in ast.parse(module_source).body:
        if isinstance(node, ast.FunctionDef) and node.name == name:
            return node
    raise RuntimeError(f"generated module has no function '{name}'")


def tuple_function_source(module_text: str, name: str, jit_line: str,
                          rename: str | None = None) -> str:
    """numba source of a generated function that returns a tuple of expressions.

    The statements as generated; the returned entries wrapped in ``float()`` so that the tuple
    is homogeneous (the generated code writes constants such as ``-1``), which numba indexes at
    run time. ``rename`` gives the function another name (the nominal model's ``nom_*``).
    """
    fn = _function(module_text, name)
    ret = fn.body[-1]
    if not (isinstance(ret, ast.Return) and isinstance(ret.value, ast.Tuple)):
        raise RuntimeError(f"generated {name} must end with 'return (...)'")
    ret.value.elts = [ast.Call(func=ast.Name(id="float", ctx=ast.Load()), args=[e], keywords=[])
                      for e in ret.value.elts]
    if rename is not None:
        fn.name = rename
    return jit_line + "\n" + ast.unparse(ast.fix_missing_locations(fn)) + "\n"


def _controller_block(nominal: tuple[ModelOptions, tuple[str, str]] | None) -> str:
    """``CONTROLLER`` and, for Lotfiani's controllers, the internal model's functions.

    ``nominal``: the nominal model's options and generated module (file name, text), or None
    for the LTI controller. The nominal model's ``mass_matrix``, ``forcing`` and
    ``drive_jacobian`` are printed as ``nom_*``; they may have another structure (friction) than
    the plant's, but always 5 DOF (the controller's model neglects the ball's spin).
    """
    if nominal is None:
        return "CONTROLLER = 0\n"
    from ballbot.fastsim.lotfiani import kernel_constants
    from ballbot.models.states import IX

    options, (model_file, text) = nominal
    if options.n_q != 5:
        raise BallbotInputError("the Lotfiani controller's internal model must have 5 DOF")
    return (
        f"CONTROLLER = 1\n# Nominal model: friction={options.friction}; generated from "
        f"{model_file}.\n" + kernel_constants()
        + f"I_PHID, I_THETAD = {IX['phi_dot']}, {IX['theta_dot']}\n\n\n"
        + tuple_function_source(text, "mass_matrix", _JIT_LINE, "nom_mass_matrix") + "\n\n"
        + tuple_function_source(text, "forcing", _JIT_LINE, "nom_forcing") + "\n\n"
        + tuple_function_source(text, "drive_jacobian", _JIT_LINE, "nom_drive_jacobian")
    )


def _model_module_text(options: ModelOptions) -> tuple[str, str]:
    """(file name, source) of the model's generated module (derived first if needed)."""
    from ballbot.models import threed

    path = Path(threed.numeric_module(options).__file__)
    return path.name, path.read_text(encoding="utf-8")


def _model_block(options: ModelOptions, key: str, lanes: int, model: tuple[str, str],
                 nominal: tuple[ModelOptions, tuple[str, str]] | None = None) -> str:
    from ballbot.fastsim.schedule import rk4_step_source
    from ballbot.fastsim.sensors import drive_jacobian_source
    from ballbot.models import threed
    from ballbot.models.states import IX

    model_file, text = model
    n_p = len(threed.PARAMETER_NAMES)
    rhs = _Rhs(_function(text, "rhs"), n_p)
    lanes_src, rows = rhs_lanes_source(rhs, lanes)
    step_src = rk4_step_source(rhs.stmts, rhs.outputs, rhs.unpack, options.n_x, _JIT_LINE)
    ext = ast.unparse(_function(text, "external_jacobians"))
    consts = (
        f"KEY = {key!r}\nN_Q = {options.n_q}\nN_X = {options.n_x}\n"
        f"N_P = {n_p}\nN_PX = {n_p + len(rhs.hoisted)}\nN_Y = {len(IX)}\nLANES = {lanes}\n"
        f"W_ROWS = {rows}\n"
        "I_X, I_Y, I_PHI, I_THETA, I_PSI, I_XD, I_YD, I_PSID = "
        + ", ".join(str(IX[n]) for n in ("x", "y", "phi", "theta", "psi", "x_dot", "y_dot",
                                         "psi_dot"))
        + "\n"
    )
    return (
        f"# Model: 3D ballbot, ball_spin={options.ball_spin!r}, friction={options.friction}; "
        f"generated from {model_file}.\n"
        "from math import cos, sin, sqrt, tan, tanh  # noqa: E402, F401\n\n"
        + consts + "\n\n" + rhs.prepare_source() + "\n\n" + rhs_one_source(rhs) + "\n\n"
        + step_src + "\n\n"
        + lanes_src + "\n\n"
        + _JIT_LINE + "\n" + ext + "\n\n\n"
        + drive_jacobian_source(text, _JIT_LINE) + "\n\n"
        + _controller_block(nominal)
    )


@functools.cache
def _generator_digest() -> str:
    h = hashlib.sha256()
    for path in (Path(__file__), _TEMPLATE, _SENSORS, _SCHEDULE, _LOTFIANI):
        h.update(path.read_bytes())
    return h.hexdigest()


@functools.cache
def kernel_key(options: ModelOptions, lanes: int = LANES,
               nominal: ModelOptions | None = None) -> str:
    """Cache key of the kernel module of ``options`` (and of a Lotfiani ``nominal`` model)."""
    from ballbot.models import codegen

    numba = require_numba()
    return codegen.cache_key({
        "model": "fastsim-threed", "generator_version": GENERATOR_VERSION,
        "model_key": options.key(), "lanes": lanes, "numba": numba.__version__,
        "source_sha256": _generator_digest(),
        "controller": "lti" if nominal is None else "lotfiani:" + nominal.key(),
    })


def kernel_source(options: ModelOptions, key: str | None = None, lanes: int = LANES,
                  model: tuple[str, str] | None = None,
                  nominal: ModelOptions | None = None,
                  nominal_model: tuple[str, str] | None = None) -> str:
    """Text of the kernel module: the template with the model's compiled functions in it.

    Parameters
    ----------
    options : ModelOptions
    key : str, optional
        Cache key written into the module (:func:`kernel_key` by default).
    lanes : int
        Rollouts per vectorised block.
    model : (str, str), optional
        File name and text of the model's generated module (read here by default).
    nominal : ModelOptions, optional
        The internal model of a Lotfiani controller: the kernel variant that samples
        ``lotfiani_update`` (``CONTROLLER = 1``) with this model's functions. None: the LTI
        controller (``CONTROLLER = 0``).
    nominal_model : (str, str), optional
        File name and text of the nominal model's generated module (read here by default).
    """
    key = kernel_key(options, lanes, nominal) if key is None else key
    model = _model_module_text(options) if model is None else model
    if nominal is not None and nominal_model is None:
        nominal_model = _model_module_text(nominal)
    nom = None if nominal is None else (nominal, nominal_model)
    template = _TEMPLATE.read_text(encoding="utf-8")
    head, rest = template.split(_BEGIN, 1)
    _, tail = rest.split(_END, 1)
    tail = tail.split("\n", 1)[1]
    title = (f'"""Compiled closed loop of the 3D ballbot (ball_spin={options.ball_spin!r}, '
             f"friction={options.friction}).\n\nGenerated by ballbot.fastsim.compiled from "
             "_kernel_template.py; do not edit. Delete the file to regenerate it.\n\"\"\"\n")
    head = head.split('"""', 2)[2]  # drop the template's docstring
    return title + head + _model_block(options, key, lanes, model, nom) + "\n" + tail


_KERNELS: dict[str, ModuleType] = {}


def _kernel_prefix(options: ModelOptions, lanes: int, nominal: ModelOptions | None) -> str:
    """File name prefix of a kernel module in the model cache."""
    prefix = f"fastsim_{options.ball_spin}_{'fric' if options.friction else 'nofric'}_{lanes}"
    if nominal is not None:
        prefix += f"_lotfiani_{'fric' if nominal.friction else 'nofric'}"
    return prefix


def load_kernel(options: ModelOptions, lanes: int = LANES,
                nominal: ModelOptions | None = None) -> ModuleType:
    """The kernel module of ``options`` (memory, the disk cache, or generated now).

    ``nominal``: the internal model of a Lotfiani controller (its kernel variant), or None.
    """
    from ballbot.models import codegen

    key = kernel_key(options, lanes, nominal)
    mod = _KERNELS.get(key)
    if mod is None:
        prefix = _kernel_prefix(options, lanes, nominal)
        # The model modules are loaded before: codegen's lock is held while generating.
        model = _model_module_text(options)
        nominal_model = None if nominal is None else _model_module_text(nominal)
        mod = codegen.load_or_generate(
            prefix, key, lambda: kernel_source(options, key, lanes, model, nominal,
                                               nominal_model))
        _KERNELS[key] = mod
    return mod


def kernel_compiled(options: ModelOptions, integrator: str, lanes: int = LANES,
                    nominal: ModelOptions | None = None) -> bool:
    """Whether a run with ``integrator`` finds the kernel compiled (in this process or in numba's
    disk cache); False: the next run generates and compiles it first (tens of seconds).

    For a progress message only: numba has no public query of its cache, so this reads its
    index (a private API); when that cannot be read it answers True (no message rather than a
    wrong one).
    """
    from ballbot.models import codegen

    key = kernel_key(options, lanes, nominal)
    if key not in _KERNELS and not codegen.cache_path(_kernel_prefix(options, lanes, nominal),
                                                      key).is_file():
        return False
    entry = "run_block_rk4" if integrator == "rk4" else "run_one_rk45"
    try:
        dispatcher = getattr(load_kernel(options, lanes, nominal), entry)
        if dispatcher.signatures:
            return True
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # another numba: say nothing
        return True


# --------------------------------------------------------------------------- preparation
def check_plant(plant: Any) -> None:
    """Raise :class:`BallbotInputError` unless ``plant`` is a 3D model the kernel can run."""
    from ballbot.models.threed import Ballbot3D

    if not isinstance(plant, Ballbot3D):
        raise BallbotInputError(
            f"the compiled fast path simulates the 3D model (Ballbot3D), not "
            f"{type(plant).__name__} '{getattr(plant, 'name', '?')}': use "
            "ballbot.simulation.simulate"
        )


def rk4_substeps_for(dt: float, step: float | None, rk4_substeps: int | None) -> int:
    """RK4 steps per sample period: ``rk4_substeps`` if given, else ``ceil(dt / step)``."""
    if rk4_substeps is not None:
        if isinstance(rk4_substeps, bool) or int(rk4_substeps) != rk4_substeps or rk4_substeps < 1:
            raise BallbotInputError(f"rk4_substeps must be an integer >= 1, got {rk4_substeps!r}")
        return int(rk4_substeps)
    step = 1e-3 if step is None else float(step)
    if not (math.isfinite(step) and step > 0.0):
        raise BallbotInputError(f"step must be finite and > 0 [s], got {step!r}")
    return ceil_count(dt / step)


def simulate_fast(
    plant: Any,
    controller: Any,
    *,
    x0: np.ndarray | Sequence[float],
    t_final: float,
    reference: Any = None,
    disturbances: Sequence[Any] = (),
    torque_limit: float | np.ndarray | Sequence[float] | None = None,
    fall_tilt: float | None = math.radians(30),
    integrator: str = "rk4",
    step: float = 1e-3,
    rk4_substeps: int | None = None,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    max_step: float | None = None,
    sensors: Any = None,
    delay_steps: int = 0,
    seed: Any = None,
) -> SimResult:
    """Simulate the 3D plant under a linear or a Lotfiani controller in the compiled loop.

    The same call as :func:`ballbot.simulation.simulate` (keyword-only, same meaning and the
    same :class:`~ballbot.simulation.SimResult`, without controller signals), for a
    :class:`~ballbot.models.threed.Ballbot3D` and a controller with a linear form
    (:func:`~ballbot.fastsim.linear_controller.to_linear_controller`) or Lotfiani's CTM or SMC
    (:func:`~ballbot.fastsim.lotfiani.to_lotfiani_form`; torques agree with ``step()`` to
    rounding, not bitwise).

    Parameters
    ----------
    plant : Ballbot3D
    controller : controller, design, LinearController or LotfianiForm
        Converted by :func:`~ballbot.fastsim.batch.fast_controller`.
    x0 : array_like, shape (n_x,)
        Initial state.
    t_final : float
        End time [s].
    reference : Reference, optional
        Sampled at the controller instants (default: hold the origin).
    disturbances : sequence of ForceImpulse or TorquePulse
    torque_limit : float or array_like, optional
        Actuator saturation [N m] applied after the controller's own limit.
    fall_tilt : float or None
        Tilt that stops the run as fallen [rad].
    integrator : {"rk4", "rk45"}
        Fixed-step RK4, or error-controlled Dormand-Prince (scipy's RK45 algorithm).
    step : float
        RK4 step [s] (default 1 ms): ``ceil(dt / step)`` steps per sample period.
    rk4_substeps : int, optional
        RK4 steps per sample period (overrides ``step``; the reference's argument).
    rtol, atol, max_step : float
        RK45 tolerances and largest step [s].
    sensors : SensorModel, optional
        Sensor model (:class:`ballbot.sensors.SensorModel`): the controller receives its
        estimate; the wheel angles are integrated with the plant and the result holds the
        reference's signals (``<state>_meas``, ``wheel_angle_i``, ...).
    delay_steps : int
        Computation delay: samples between computing a command and applying it.
    seed : int or numpy.random.Generator, optional
        Seed of the sensor noise (``None``: fresh entropy), as the reference's.

    Returns
    -------
    SimResult
        Recorded at every controller sample and at the end, as the reference.
    """
    from ballbot.fastsim.batch import simulate_batch

    batch = simulate_batch(
        plant, controller, x0=np.asarray(x0, dtype=float)[None, :], t_final=t_final,
        reference=reference, disturbances=[tuple(disturbances)], torque_limit=torque_limit,
        fall_tilt=fall_tilt, integrator=integrator, step=step, rk4_substeps=rk4_substeps,
        rtol=rtol, atol=atol, max_step=max_step, sensors=sensors, delay_steps=delay_steps,
        seed=seed, record=True, parallel=False,
    )
    return batch.result(0)
