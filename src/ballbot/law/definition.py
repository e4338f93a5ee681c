"""A law's one definition: its functions, the records they use, and the signals at its edge.

A discrete-time law (a controller; later an estimator) is two functions written once in the law
subset (:mod:`ballbot.law.subset`) in a module of its own::

    def reset(p: Params, s: State) -> None: ...
    def step(p: Params, s: State, w: Work, y: Measurement, r: Reference, u: Command,
             o: Signals) -> None: ...

``reset`` puts the state where a run starts; ``step`` reads the parameters ``p``, the state
``s``, the measurement ``y`` and the reference ``r`` of one sample, writes the command ``u`` and
the signals ``o``, and updates ``s`` (``w`` is scratch). A :class:`LawDefinition` names those
functions, the modules they live in, and the layouts (:mod:`ballbot.law.layout`) of the records
for one size of the law (a design fixes the sizes: number of motors, of controller states).

Every target is produced from it: :meth:`LawDefinition.instance` runs the functions themselves
(the Python target, :class:`LawInstance`), :mod:`ballbot.targets.numba_source` prints their
source into the compiled loop, :mod:`ballbot.targets.c` translates it to C99.
"""

from __future__ import annotations

import functools
import inspect
import types
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from ballbot.law.externals import Extern, External
from ballbot.law.layout import Layout
from ballbot.law.subset import LawSource, SourceModule


@dataclass(frozen=True)
class Port:
    """One entry of the measurement, reference or command vector.

    Attributes
    ----------
    name : str
        Identifier (also the C struct member).
    unit : str
    doc : str
    """

    name: str
    unit: str
    doc: str = ""


@dataclass(frozen=True, eq=False)
class LawDefinition:
    """The single definition of a law, at one size.

    Parameters
    ----------
    name : str
        The law's name (``"lti"``, ``"lotfiani"``), used for printed identifiers.
    modules : sequence of module
        The module holding ``reset`` and ``step`` first, then the modules of the law functions
        it imports (each in the subset).
    params, state, work, signals : Layout
        The records, sized.
    measurement, reference, command : sequence of Port
        The entries of ``y``, ``r`` and ``u``, in order.
    dt : float
        Sample period [s].
    doc : str
        One paragraph on what the law is, for printed headers and READMEs.
    externals : sequence of External
        The functions that stand for the law's declared ones (:mod:`ballbot.law.externals`).

    Raises
    ------
    LawSyntaxError
        If a function the law reaches is outside the subset (checked here, before any target).
    """

    name: str
    modules: tuple[ModuleType, ...]
    params: Layout
    state: Layout
    work: Layout
    signals: Layout
    measurement: tuple[Port, ...]
    reference: tuple[Port, ...]
    command: tuple[Port, ...]
    dt: float
    doc: str = ""
    step_name: str = "step"
    reset_name: str = "reset"
    externals: tuple[External, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "modules", tuple(self.modules))
        object.__setattr__(self, "externals", tuple(self.externals))
        for attr in ("measurement", "reference", "command"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        if not self.name.isidentifier():
            raise ValueError(f"law name {self.name!r} must be an identifier")
        self.source.reachable([self.reset_name, self.step_name])

    @property
    def n_y(self) -> int:
        """Length of the measurement."""
        return len(self.measurement)

    @property
    def n_r(self) -> int:
        """Length of the reference."""
        return len(self.reference)

    @property
    def n_u(self) -> int:
        """Length of the command."""
        return len(self.command)

    @property
    def source(self) -> LawSource:
        """The parsed functions of :attr:`modules` and :attr:`externals` (once per process)."""
        return law_source(self.modules, self.externals)

    def entry(self, which: str) -> Any:
        """The Python function ``step`` or ``reset`` (the Python target)."""
        name = {"step": self.step_name, "reset": self.reset_name}[which]
        return _bound(self.modules, self.externals)[name]

    def function(self, name: str) -> Any:
        """The Python function of any law function the entries reach, bound to the externals.

        For analysis that evaluates a piece of a law (the terms of a linearisation, a planner
        on a grid) with the law's own code rather than a copy of it.
        """
        if name not in self.source.reachable([self.reset_name, self.step_name]):
            raise KeyError(f"{self.name}: no law function {name!r} is reached from "
                           f"{self.reset_name} or {self.step_name}")
        return _bound(self.modules, self.externals)[name]

    def layouts(self) -> dict[str, Layout]:
        """The four records by role."""
        return {"params": self.params, "state": self.state, "work": self.work,
                "signals": self.signals}

    def instance(self, params: Any) -> LawInstance:
        """The Python target: a stateful runner of this law with the given parameter record."""
        return LawInstance(self, params)


def _module_text(m: ModuleType) -> tuple[str, str]:
    path = inspect.getsourcefile(m)
    if path is None:  # pragma: no cover - a module without a file cannot be printed
        raise ValueError(f"module {m.__name__} has no source file")
    with open(path, encoding="utf-8") as fh:
        return fh.read(), path


@functools.lru_cache(maxsize=64)
def law_source(modules: tuple[ModuleType, ...],
               externals: tuple[External, ...] = ()) -> LawSource:
    """The law functions of some modules and externals (cached per argument tuple)."""
    parts = []
    for m in modules:
        text, path = _module_text(m)
        parts.append(SourceModule(text, path, vars(m)))
    by_module: dict[str, tuple[ModuleType, dict[str, str]]] = {}
    for e in externals:
        by_module.setdefault(e.module.__name__, (e.module, {}))[1][e.function] = e.name
    for m, select in by_module.values():
        text, path = _module_text(m)
        parts.append(SourceModule(text, path, vars(m), select))
    return LawSource(parts)


@functools.lru_cache(maxsize=64)
def _bound(modules: tuple[ModuleType, ...],
           externals: tuple[External, ...]) -> dict[str, Any]:
    """The law modules' functions with their declared functions bound to the externals.

    Without externals these are the modules' own functions. With them, the functions of the
    modules that declare an extern are rebuilt over a copy of their module's namespace in which
    the declared names are the external functions (the modules themselves are not changed).
    """
    supplied = {e.name: getattr(e.module, e.function) for e in externals}
    out: dict[str, Any] = {}
    for m in reversed(modules):  # the law module last: its names win
        ns = vars(m)
        declared = {k for k, v in ns.items() if isinstance(v, Extern)}
        missing = declared - set(supplied)
        if missing:
            raise ValueError(f"{m.__name__} declares {sorted(missing)}: the definition supplies "
                             f"no external for them")
        if not declared:
            out.update({k: v for k, v in ns.items() if isinstance(v, types.FunctionType)})
            continue
        g = dict(ns)
        g.update(supplied)
        for k, v in ns.items():
            if isinstance(v, types.FunctionType) and v.__module__ == m.__name__:
                g[k] = types.FunctionType(v.__code__, g, v.__name__, v.__defaults__,
                                          v.__closure__)
        out.update({k: v for k, v in g.items() if isinstance(v, types.FunctionType)})
    return out


class LawInstance:
    """Runs a law's Python functions sample by sample on its own records.

    Parameters
    ----------
    definition : LawDefinition
    params : named tuple
        The parameter record (``definition.params.make(...)``).

    Attributes
    ----------
    state, work, signals : named tuple
        The records ``step`` updates (read them after a step; do not replace them).
    """

    def __init__(self, definition: LawDefinition, params: Any) -> None:
        if not isinstance(params, definition.params.tuple_type):
            raise TypeError(f"params must be a {definition.params.name} record, got "
                            f"{type(params).__name__}")
        self.definition = definition
        self.params = params
        self.state = definition.state.make()
        self.work = definition.work.make()
        self.signals = definition.signals.make()
        self._step = definition.entry("step")
        self._reset = definition.entry("reset")
        # The functions run on memoryviews of the records' arrays: an entry read from one is a
        # Python float (from a NumPy array, a NumPy scalar, whose arithmetic costs about twice
        # as much); the arrays themselves stay the records' (a write through either is seen
        # by both).
        self._views = tuple(_views(rec) for rec in (params, self.state, self.work,
                                                   self.signals))
        self.reset()

    def reset(self) -> None:
        """Put the state where a run starts."""
        self._reset(self._views[0], self._views[1])

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One sample: the command, shape (n_u,), for measurement ``y`` and reference ``r``."""
        d = self.definition
        y = np.ascontiguousarray(y, dtype=float)
        r = np.ascontiguousarray(r, dtype=float)
        if y.shape != (d.n_y,) or r.shape != (d.n_r,):
            raise ValueError(f"{d.name}: y must have shape ({d.n_y},) and r ({d.n_r},), got "
                             f"{y.shape} and {r.shape}")
        u = np.zeros(d.n_u)
        p, st, w, o = self._views
        self._step(p, st, w, memoryview(y), memoryview(r), memoryview(u), o)
        return u

    def signal_values(self) -> dict[str, float]:
        """The signals of the last step, one float per entry (``name`` or ``name_i``)."""
        return record_values(self.definition.signals, self.signals)


def _views(record: Any) -> Any:
    """The record with each array field as a memoryview of the same memory."""
    return type(record)(*(memoryview(v) if isinstance(v, np.ndarray) else v for v in record))


def record_values(layout: Layout, record: Any) -> dict[str, float]:
    """A record's entries as floats by name (:meth:`Field.entry_names`)."""
    out: dict[str, float] = {}
    for f in layout.fields:
        v = np.asarray(getattr(record, f.name), dtype=float).ravel()
        for name, x in zip(f.entry_names(), v, strict=True):
            out[name] = float(x)
    return out


def ports_from(names: Sequence[str], units: Sequence[str],
               docs: Mapping[str, str] | None = None) -> tuple[Port, ...]:
    """Ports from parallel name and unit lists."""
    docs = docs or {}
    return tuple(Port(n, u, docs.get(n, "")) for n, u in zip(names, units, strict=True))
