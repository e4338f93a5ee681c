"""The compiled closed loop of the 3D model (numba): the kernel module, generated and loaded.

Why numba: the generated model code (:mod:`ballbot.models.codegen`) is already pure scalar
``math`` on float arrays, so numba compiles it unchanged, with no C toolchain at install time, and
caches the machine code on disk; cffi-generated C would need a compiler on every user's machine
for no speed-up on this scalar code.

The kernel module
-----------------
:func:`kernel_source` writes one module of numba functions for one model structure and one
controller law, in this order:

* a header: the imports, the cache key, the status codes (one per
  :data:`ballbot.simulation.grid.STATUSES`), then the first template part (``kernel/common.py``:
  compile options and small pieces);
* the model block (:mod:`ballbot.fastsim.model_source`): the model's generated equations printed
  for one rollout, for a block of lanes, and as a whole scheduled RK4 step;
* the law block (:func:`kernel_law`): the controller's law printed from its one definition by
  :mod:`ballbot.targets.numba_source` (the linear controllers: the LTI law of
  :mod:`ballbot.controllers.laws.lti`), its records' fields, and the names the loops
  call (``_law_reset``, ``_law_step``, ``_law_signals_out``; Python calls ``law_reset`` and
  ``law_step``). Which controller a kernel runs is
  which law the generator puts here: one kernel module per law, no branch in the loops;
* the raw path's block (:func:`raw_laws`): with raw sensors, the estimator's law and the raw
  reading's, printed the same way (``_est_*``, ``_imu_*``; one kernel module per controller law
  and estimator kind), else stubs of those names that no loop compiles;
* the sensor model's block (:func:`sensor_law`): the law of :mod:`ballbot.sensors`, printed
  the same way (``_sens_*``) into every module (the hardware part calls it);
* the other parts of :mod:`ballbot.fastsim.kernel` (integrators, crossing search, hardware, the
  controller sample, the loops), as they are written.

The text is cached in the model cache directory under a key of the model's own key, the laws'
printed text, this generator and the template files (:func:`kernel_key`); numba caches the
compiled functions next to it. The loops' arguments are the named layouts of
:mod:`ballbot.fastsim.layouts`.

Numbers
-------
With ``integrator="rk4"`` the result equals :func:`ballbot.simulation.simulate` with
``integrator="rk4"`` and the same substeps to rounding (the same generated equations, the same
law, the same RK4 arithmetic, the same time grid and crossing search; measured differences
~1e-16 in the states over 10 s, asserted to 1e-12 in ``tests/test_fastsim.py``). With
``integrator="rk45"`` it runs scipy's RK45 algorithm (same tableau, error norm, step control,
initial step and restart at every sample and disturbance edge); a step decision can differ at
the last bit, so the assertion is the tolerance's (observed: the same steps, 1e-16).
Compilation is IEEE-strict (no ``fastmath``): see ``docs/performance.md``.

Math modes: ``math_mode="exact"`` (the default) is what is said above: libm's ``sin``, ``cos``
and ``tanh``. ``math_mode="fast"`` prints the plant's equations with the arithmetic functions of
:mod:`ballbot.fastsim.vecmath` (error bounds against libm stated and tested there), which
vectorise across a block's lanes; the mode is part of the kernel key (one module per mode).

Numba is optional (``pip install ballbot[fast]``); without it every entry point raises
:class:`FastPathUnavailable` with that instruction.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

from ballbot.errors import BallbotInputError
from ballbot.simulation.grid import STATUSES, ceil_count

if TYPE_CHECKING:
    from ballbot.law.definition import LawDefinition
    from ballbot.law.layout import Layout
    from ballbot.models.threed import ModelOptions

LANES = 16
"""Rollouts per vectorised block (a multiple of the AVX width; 16 vectorises on AVX2/AVX-512)."""

GENERATOR_VERSION = 3
"""Bump when the printed kernel changes for the same inputs."""

STATUS_NAMES: tuple[str, ...] = STATUSES
"""Status codes of the compiled loop, in order: :data:`ballbot.simulation.grid.STATUSES`."""

INSTALL_HINT = ("the compiled fast path needs numba: pip install 'ballbot[fast]' "
                "(or: pip install numba)")

_HERE = Path(__file__).parent
_KERNEL_DIR = _HERE / "kernel"
# What the printed text depends on besides the model and the law: part of the kernel key.
_SOURCES = ("compiled.py", "model_source.py", "schedule.py", "layouts.py", "vecmath.py",
            "irprint.py")
# The law's functions allocate nothing (the law subset): no reference counting; and no cfunc
# wrapper (numba makes one per function for first-class function values, which nothing here
# uses: ~1 s of a first compile, with the template's and the model's functions).
_LAW_JIT = 'cache=True, error_model="numpy", nogil=True, _nrt=False, no_cfunc_wrapper=True'
# The law's functions are called by the kernel's own: no CPython wrapper (see kernel_law); the
# Python entries that call them keep theirs.
_LAW_JIT_LINE = f"@njit({_LAW_JIT}, no_cpython_wrapper=True)"
_LAW_PYTHON_JIT_LINE = f"@njit({_LAW_JIT})"
# The helpers, and the entries of a law that only the kernel's functions call (the sensor
# model), are inlined into their callers (numba's own inlining, before typing). A call passes a
# record as all its arrays, hundreds of words: Lotfiani's printed law was 10 % slower in the
# loop than its hand-written predecessor, the loop with sensors ~8 % slower than with the
# hand-written measurement before (inlined: as fast, measured). And numba compiles a called
# function once for each literal argument: the heading rotation, called with the index pairs
# (0, 1), (5, 6), ..., was compiled five times.
_LAW_INLINE_JIT_LINE = f'@njit({_LAW_JIT}, no_cpython_wrapper=True, inline="always")'
_KERNEL_PACKAGE = "ballbot.fastsim.kernel"


class FastPathUnavailable(ImportError):
    """numba is not installed; the message says how to install it."""


def require_numba() -> ModuleType:
    """Import numba, or raise :class:`FastPathUnavailable` with a one-line install hint."""
    try:
        import numba
    except ImportError:  # pragma: no cover - the test extra installs numba
        raise FastPathUnavailable(INSTALL_HINT) from None
    return numba


# --------------------------------------------------------------------------- the law block
@dataclass(frozen=True, eq=False)
class KernelLaw:
    """The controller law a kernel module runs: its printed block and its records.

    Attributes
    ----------
    name : str
        The law's name (``lti``); names the kernel module's file.
    digest : str
        What identifies the printed block (part of the kernel key).
    source : callable
        Returns the block's text (functions, the records' fields, the ``law_*`` names).
    params, state, work, signals : Layout
        The records (passed to the kernel as their :func:`ballbot.fastsim.layouts.record_class`).
    """

    name: str
    digest: str
    source: Callable[[], str]
    params: Layout
    state: Layout
    work: Layout
    signals: Layout

    @property
    def layouts(self) -> tuple[Layout, Layout, Layout, Layout]:
        """The four records, in the order of :class:`ballbot.fastsim.layouts.Law`."""
        return (self.params, self.state, self.work, self.signals)

    def shapes(self) -> tuple[Any, ...]:
        """Every field's name and shape: runs of one batch must agree on them."""
        return tuple((lay.name, tuple((f.name, f.shape) for f in lay.fields))
                     for lay in self.layouts)

    @property
    def n_signals(self) -> int:
        """Entries of the signal record (columns of the recorded law signals)."""
        return sum(f.size for f in self.signals.fields)


def _record_fields(layouts: Sequence[Layout]) -> str:
    """Comment lines naming the fields of each record (the classes are
    :func:`ballbot.fastsim.layouts.record_class`)."""
    return "".join(f"# {lay.name}: {', '.join(f.name for f in lay.fields) or '(no fields)'}\n"
                   for lay in layouts)


def _signals_out_source(layout: Layout, role: str = "law") -> str:
    """``_<role>_signals_out(signals, row, out)``: the row's entries, field by field, each in C
    order (the order of :func:`ballbot.law.definition.record_values`)."""
    lines = [_LAW_JIT_LINE, f"def _{role}_signals_out(signals, row, out):",
             '    """out = row ``row`` of the signal record, field by field (printed from its '
             'layout)."""',
             "    k = 0"]
    for f in layout.fields:
        indent = "    "
        index = ["row"]
        for d in range(len(f.shape)):
            lines.append(f"{indent}for i{d} in range(signals.{f.name}.shape[{d + 1}]):")
            indent += "    "
            index.append(f"i{d}")
        lines.append(f"{indent}out[k] = signals.{f.name}[{', '.join(index)}]")
        lines.append(f"{indent}k += 1")
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=64)
def kernel_law(definition: LawDefinition, role: str = "law", internal: bool = False) -> KernelLaw:
    """The kernel's law block of a law definition: its functions printed for the compiled loop.

    The printed text does not depend on the sizes of the records (the loops read them from the
    arrays), so one kernel module serves every controller of the law. ``role`` names what the
    loops call: ``_<role>_reset``, ``_<role>_step``, ``_<role>_signals_out`` (``law``: the
    controller; ``est`` and ``imu``: the estimator and the raw reading, :func:`raw_laws`;
    ``sens``: the sensor model, :func:`sensor_law`). The law's functions are the template's
    kind (``kernel/common.py``): printed with a leading underscore, compiled without a CPython
    wrapper (which would unbox every array of the four records at each compile),
    the helpers inlined into their callers. For Python (:mod:`ballbot.crosscheck`, the tests)
    the block ends with ``<role>_reset`` and ``<role>_step``, which call the law's and keep
    their wrapper: numba compiles them only when Python first calls one. ``internal``: the law
    is called from the kernel's own functions only (the sensor model): its entries are inlined
    into their one caller too, and it has no Python entries.
    """
    from ballbot.targets.numba_source import law_numba_source, printed_name

    prefix = "_" + definition.name
    alias = "_" + role
    layouts = (definition.params, definition.state, definition.work, definition.signals)
    origin = ", ".join(m.__name__ for m in definition.modules)
    functions = law_numba_source(
        definition, prefix, jit_line=_LAW_INLINE_JIT_LINE,
        entry_jit_line=_LAW_INLINE_JIT_LINE if internal else _LAW_JIT_LINE)
    python = "" if internal else "\n\n" + _python_entries(role)
    text = (
        f"# The {_ROLES[role]}: law {definition.name!r} ({definition.doc}), printed from its "
        f"definition\n# ({origin}) by ballbot.targets.numba_source. Its records:\n"
        + _record_fields(layouts) + "\n\n"
        + functions + "\n\n"
        + f"{alias}_reset = {printed_name(prefix, definition.reset_name)}\n"
        + f"{alias}_step = {printed_name(prefix, definition.step_name)}\n\n\n"
        + _signals_out_source(definition.signals, role)
        + python
    )
    digest = hashlib.sha256(text.encode()).hexdigest()
    return KernelLaw(definition.name, digest, lambda: text, *layouts)


def _python_entries(role: str) -> str:
    """``<role>_reset`` and ``<role>_step``: the law's entries as Python calls them."""
    return (
        f"{_LAW_PYTHON_JIT_LINE}\ndef {role}_reset(p, s, row):\n"
        f'    """The law\'s reset, for Python (the loops call _{role}_reset)."""\n'
        f"    _{role}_reset(p, s, row)\n\n\n"
        f"{_LAW_PYTHON_JIT_LINE}\ndef {role}_step(p, s, w, y, r, u, o, row):\n"
        f'    """The law\'s step, for Python (the loops call _{role}_step)."""\n'
        f"    _{role}_step(p, s, w, y, r, u, o, row)\n")


_ROLES = {"law": "controller", "est": "estimator", "imu": "raw reading", "sens": "sensor model"}


@functools.lru_cache(maxsize=16)
def sensor_law(n_wheels: int = 3, ring_rows: int = 1) -> KernelLaw:
    """The sensor model's block (``_sens_reset``, ``_sens_step``): the law of
    :func:`ballbot.sensors.sensing_definition`, printed into every kernel module (the hardware
    part calls it). The text is the same for every size; the records of a batch are those of
    its wheels and longest measurement delay (``ring_rows`` = delay + 1). Only the hardware
    part calls it: an internal law (:func:`kernel_law`, ``_sensors_*``)."""
    from ballbot.sensors import sensing_definition

    return kernel_law(sensing_definition(int(n_wheels), int(ring_rows)), "sens", internal=True)


@dataclass(frozen=True, eq=False)
class RawLaws:
    """The raw-sensor path's two laws in a kernel module: the estimator (``est_*``) and the raw
    reading (``imu_*``), each printed from its one definition (:func:`kernel_law`)."""

    estimator: KernelLaw
    reading: KernelLaw

    @property
    def name(self) -> str:
        """Names the kernel module's file (with the controller's law)."""
        return self.estimator.name

    @property
    def digest(self) -> str:
        """What identifies the two printed blocks."""
        return hashlib.sha256((self.estimator.digest + self.reading.digest).encode()).hexdigest()

    def source(self) -> str:
        """The two blocks' text."""
        return self.estimator.source() + "\n\n" + self.reading.source()


def raw_laws(estimator: LawDefinition, reading: LawDefinition) -> RawLaws:
    """The raw path's block of an estimator's and the raw reading's definitions."""
    return RawLaws(kernel_law(estimator, "est"), kernel_law(reading, "imu"))


# Without a raw path the loops' raw code is pruned (``raw is None``) and never typed; these
# names only have to exist.
_NO_RAW = "\n\n".join(
    f"{_LAW_JIT_LINE}\ndef {name}({args}):\n    return None\n" for name, args in (
        ("_est_reset", "params, state, row"), ("_est_step", "p, s, w, y, r, u, o, row"),
        ("_est_signals_out", "signals, row, out"), ("_imu_reset", "params, state, row"),
        ("_imu_step", "p, s, w, y, r, u, o, row")))


def law_records(kernel: ModuleType, law: KernelLaw, params: Sequence[Any]) -> Any:
    """The law's records for the kernel: ``params[k]`` is row k's parameter record.

    Returns a :class:`ballbot.fastsim.layouts.Law` of the records as their
    :func:`~ballbot.fastsim.layouts.record_class`: the parameters stacked
    (:meth:`~ballbot.law.layout.Layout.stack`), state, work and signals zeroed rows
    (:meth:`~ballbot.law.layout.Layout.rows`). ``kernel`` is the module the records are for.
    """
    from ballbot.fastsim.layouts import Law, record_class

    n = len(params)

    def as_kernel(layout: Layout, record: Any) -> Any:
        return record_class(layout)(*record)

    return Law(as_kernel(law.params, law.params.stack(list(params))),
               as_kernel(law.state, law.state.rows(n)), as_kernel(law.work, law.work.rows(n)),
               as_kernel(law.signals, law.signals.rows(n)))


# --------------------------------------------------------------------------- the module
def _part(path: Path) -> tuple[str, list[ast.stmt]]:
    """A template file's code without its docstring and imports, and its other imports.

    Imports from :mod:`ballbot.fastsim.kernel` only say which part a name comes from; the
    others (``math``, ``numpy``, ...) are returned to be printed once in the header.
    """
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text)
    drop: set[int] = set()
    imports: list[ast.stmt] = []
    for i, node in enumerate(tree.body):
        docstring = (i == 0 and isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)
                     and isinstance(node.value.value, str))
        if isinstance(node, ast.Import | ast.ImportFrom) or docstring:
            drop.update(range(node.lineno, (node.end_lineno or node.lineno) + 1))
            own = isinstance(node, ast.ImportFrom) and (node.module or "").startswith(
                _KERNEL_PACKAGE)
            if not docstring and not own:
                imports.append(node)
    kept = [line for n, line in enumerate(text.splitlines(), start=1) if n not in drop]
    return "\n".join(kept).strip("\n") + "\n", imports


def _import_lines(imports: Sequence[ast.stmt]) -> str:
    """The imports, each module once (``from`` imports of one module merged)."""
    plain: set[str] = set()
    names: dict[str, set[str]] = {}
    for node in imports:
        if isinstance(node, ast.Import):
            plain.update(ast.unparse(ast.Import([a])) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            names.setdefault(node.module or "", set()).update(
                ast.unparse(ast.alias(a.name, a.asname)) for a in node.names)
    lines = sorted(plain) + [f"from {m} import {', '.join(sorted(n))}"
                             for m, n in sorted(names.items())]
    return "\n".join(lines) + "\n"


def _parts() -> tuple[list[str], list[ast.stmt]]:
    """The template files' code in order, and their imports."""
    from ballbot.fastsim.kernel import PARTS

    bodies, imports = [], []
    for name in PARTS:
        path = _KERNEL_DIR / f"{name}.py"
        body, imp = _part(path)
        first = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8"))) or ""
        bodies.append(f"# {'=' * 74} kernel/{name}.py\n# {first.splitlines()[0]}\n\n" + body)
        imports += imp
    return bodies, imports


@functools.cache
def _generator_digest() -> str:
    h = hashlib.sha256()
    for path in [*(_HERE / n for n in _SOURCES), *sorted(_KERNEL_DIR.glob("*.py"))]:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def check_math_mode(math_mode: Any) -> str:
    """``math_mode`` if it is one of :data:`MATH_MODES`, else a one-line BallbotInputError."""
    from ballbot.fastsim.model_source import MATH_MODES

    if not isinstance(math_mode, str) or math_mode not in MATH_MODES:
        raise BallbotInputError(f"math_mode {math_mode!r} is not known to the compiled loop "
                                f"(use one of: {', '.join(MATH_MODES)})")
    return math_mode


def kernel_key(options: ModelOptions, law: KernelLaw, lanes: int = LANES,
               raw: RawLaws | None = None, math_mode: str = "exact") -> str:
    """Cache key of the kernel module of ``options``, ``law`` (and the raw path's ``raw``)
    and ``math_mode``; the sensor model's block (:func:`sensor_law`) is part of every one."""
    sens = sensor_law().digest
    if raw is None:
        return _kernel_key(options, law.name, law.digest + sens, lanes, math_mode)
    return _kernel_key(options, f"{law.name}+{raw.name}", law.digest + raw.digest + sens,
                       lanes, math_mode)


@functools.lru_cache(maxsize=64)  # once per process: the key reads package metadata (slow)
def _kernel_key(options: ModelOptions, name: str, digest: str, lanes: int,
                math_mode: str) -> str:
    from ballbot.models import codegen

    numba = require_numba()
    return codegen.cache_key({
        "model": "fastsim-threed", "generator_version": GENERATOR_VERSION,
        "model_key": options.key(), "lanes": lanes, "numba": numba.__version__,
        "source_sha256": _generator_digest(), "law": name, "law_sha256": digest,
        "math_mode": math_mode,
    })


def kernel_source(options: ModelOptions, law: KernelLaw, key: str | None = None,
                  lanes: int = LANES, model: tuple[str, str] | None = None,
                  raw: RawLaws | None = None, math_mode: str = "exact") -> str:
    """Text of the kernel module (module docstring): model block, law block, template parts.

    Parameters
    ----------
    options : ModelOptions
    law : KernelLaw
        The controller law (:func:`kernel_law`).
    key : str, optional
        Cache key written into the module (:func:`kernel_key` by default).
    lanes : int
        Rollouts per vectorised block.
    model : (str, str), optional
        File name and text of the model's generated module (read here by default).
    raw : RawLaws, optional
        The raw path's estimator and reading laws (:func:`raw_laws`), printed after the
        controller's (default: stubs of their names, which no loop then compiles).
    math_mode : {"exact", "fast"}
        libm's ``sin``, ``cos``, ``tanh`` in the plant's equations, or
        :mod:`ballbot.fastsim.vecmath`'s (:mod:`ballbot.fastsim.model_source`).
    """
    from ballbot.fastsim.model_source import FAST_IMPORT, model_block, model_module_text

    key = kernel_key(options, law, lanes, raw, math_mode) if key is None else key
    model = model_module_text(options) if model is None else model
    parts, imports = _parts()
    codes = ", ".join(s.upper() for s in STATUSES)
    header = (
        f'"""Compiled closed loop of the 3D ballbot (ball_spin={options.ball_spin!r}, '
        f"friction={options.friction}) under the law {law.name!r}.\n\nGenerated by "
        "ballbot.fastsim.compiled from the model's generated module, the law's definition and "
        "the\ntemplate files in ballbot/fastsim/kernel; do not edit. Delete the file to "
        'regenerate it.\n"""\n\n'
        + _import_lines([*ast.parse("from math import cos, sin, sqrt, tan, tanh\n"
                                    "from ballbot.fastsim.irprint import straight_line").body,
                         *(ast.parse(FAST_IMPORT).body if math_mode == "fast" else []),
                         *imports]) + "\n"
        + f"KEY = {key!r}\n"
        + f"{codes} = range({len(STATUSES)})  # ballbot.simulation.grid.STATUSES\n"
    )
    # the first part (compile options, small pieces) before the printed blocks, which use it
    return "\n\n".join([header, parts[0], model_block(options, lanes, model, math_mode),
                        law.source(), _NO_RAW if raw is None else raw.source(),
                        sensor_law().source(), *parts[1:]])


_KERNELS: dict[str, ModuleType] = {}


def _kernel_prefix(options: ModelOptions, law: KernelLaw, lanes: int,
                   raw: RawLaws | None = None, math_mode: str = "exact") -> str:
    """File name prefix of a kernel module in the model cache."""
    return (f"fastsim_{options.ball_spin}_{'fric' if options.friction else 'nofric'}_{lanes}_"
            f"{law.name}" + ("" if raw is None else f"_{raw.name}")
            + ("" if math_mode == "exact" else f"_{math_mode}"))


def _sensor_record_classes() -> None:
    """Make the sensor law's record classes before a kernel module is loaded: every module's
    numba cache index may name them (the variants with sensors), and reading the index of a
    run without sensors needs them to exist (:func:`ballbot.fastsim.layouts.record_class`)."""
    from ballbot.fastsim.layouts import record_class

    for layout in sensor_law().layouts:
        record_class(layout)


def load_kernel(options: ModelOptions, law: KernelLaw, lanes: int = LANES,
                raw: RawLaws | None = None, math_mode: str = "exact") -> ModuleType:
    """The kernel module of ``options`` and ``law`` (and the raw path's ``raw``) in
    ``math_mode``: from memory, the disk cache, or generated now."""
    from ballbot.fastsim.model_source import model_module_text
    from ballbot.models import codegen

    key = kernel_key(options, law, lanes, raw, math_mode)
    mod = _KERNELS.get(key)
    if mod is None:
        _sensor_record_classes()
        # The model modules are loaded before (the law's too: law.source() is read once and
        # kept): codegen's lock is held while generating.
        model = model_module_text(options)
        law.source()
        if raw is not None:
            raw.source()
        mod = codegen.load_or_generate(
            _kernel_prefix(options, law, lanes, raw, math_mode), key,
            lambda: kernel_source(options, law, key, lanes, model, raw, math_mode))
        _KERNELS[key] = mod
    return mod


def kernel_compiled(options: ModelOptions, law: KernelLaw, integrator: str,
                    lanes: int = LANES, raw: RawLaws | None = None,
                    math_mode: str = "exact") -> bool:
    """Whether a run with ``integrator`` finds the kernel compiled (in this process or in numba's
    disk cache); False: the next run generates and compiles it first (seconds).

    For a progress message only: numba has no public query of its cache, so this reads its
    index (a private API); when that cannot be read it answers True (no message rather than a
    wrong one).
    """
    from ballbot.models import codegen

    key = kernel_key(options, law, lanes, raw, math_mode)
    prefix = _kernel_prefix(options, law, lanes, raw, math_mode)
    if key not in _KERNELS and not codegen.cache_path(prefix, key).is_file():
        return False
    entry = "run_block_rk4" if integrator == "rk4" else "run_one_rk45"
    try:
        dispatcher = getattr(load_kernel(options, law, lanes, raw, math_mode), entry)
        if dispatcher.signatures:
            return True
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # another numba: say nothing
        return True


# --------------------------------------------------------------------------- checks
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
