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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from ballbot.law.layout import Layout
from ballbot.law.subset import LawSource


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

    def __post_init__(self) -> None:
        object.__setattr__(self, "modules", tuple(self.modules))
        for attr in ("measurement", "reference", "command"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        if not self.name.isidentifier():
            raise ValueError(f"law name {self.name!r} must be an identifier")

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
        """The parsed, checked functions of :attr:`modules` (parsed once per process)."""
        return law_source(self.modules)

    def entry(self, which: str) -> Any:
        """The Python function ``step`` or ``reset`` (the Python target)."""
        name = {"step": self.step_name, "reset": self.reset_name}[which]
        return getattr(self.modules[0], name)

    def layouts(self) -> dict[str, Layout]:
        """The four records by role."""
        return {"params": self.params, "state": self.state, "work": self.work,
                "signals": self.signals}

    def instance(self, params: Any) -> LawInstance:
        """The Python target: a stateful runner of this law with the given parameter record."""
        return LawInstance(self, params)


@functools.lru_cache(maxsize=64)
def _parsed(modules: tuple[ModuleType, ...]) -> LawSource:
    return LawSource((inspect.getsource(m), inspect.getsourcefile(m) or m.__name__,
                      vars(m)) for m in modules)


def law_source(modules: Sequence[ModuleType]) -> LawSource:
    """The checked law functions of some modules (cached per module tuple)."""
    return _parsed(tuple(modules))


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
        self._u = np.zeros(definition.n_u)
        self.reset()

    def reset(self) -> None:
        """Put the state where a run starts."""
        self._reset(self.params, self.state)

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One sample: the command, shape (n_u,), for measurement ``y`` and reference ``r``."""
        d = self.definition
        y = np.ascontiguousarray(y, dtype=float)
        r = np.ascontiguousarray(r, dtype=float)
        if y.shape != (d.n_y,) or r.shape != (d.n_r,):
            raise ValueError(f"{d.name}: y must have shape ({d.n_y},) and r ({d.n_r},), got "
                             f"{y.shape} and {r.shape}")
        u = np.zeros(d.n_u)
        self._step(self.params, self.state, self.work, y, r, u, self.signals)
        return u

    def signal_values(self) -> dict[str, float]:
        """The signals of the last step, one float per entry (``name`` or ``name_i``)."""
        return record_values(self.definition.signals, self.signals)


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
