"""A controller that runs a law's definition: what every built-in controller is.

A :class:`LawController` holds a law's definition (:class:`ballbot.law.definition.
LawDefinition`) and its parameter record, and runs it through a *runner*: the Python target
(:class:`ballbot.law.definition.LawInstance`, the default) or the C build
(:class:`ballbot.targets.sil.CLaw`, software in the loop). The compiled loop and the C export
read the same definition and record from it (:attr:`definition`, :attr:`params`), so a
controller's every target comes from one place.
"""

from __future__ import annotations

import copy
from typing import Any, Protocol

import numpy as np

from ballbot.controllers.base import ReferenceSample, reference_vector
from ballbot.law.definition import LawDefinition


class LawRunner(Protocol):
    """What runs a law sample by sample (the Python target or a C build)."""

    def reset(self) -> None: ...

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray: ...

    def signal_values(self) -> dict[str, float]: ...


class LawController:
    """A controller defined by a law (implements ``Controller``).

    Parameters
    ----------
    definition : LawDefinition
    params : named tuple
        The law's parameter record.
    name : str
        The controller kind (``pham-double-loop``).
    design : object, optional
        The design it came from (gains, ``to_dict()``).
    runner : LawRunner, optional
        What runs the law (default: the Python target, ``definition.instance(params)``).

    Attributes
    ----------
    dt : float
        Sample period [s].
    n_outputs : int
        Length of the command.
    """

    def __init__(self, definition: LawDefinition, params: Any, *, name: str,
                 design: Any = None, runner: LawRunner | None = None) -> None:
        self.definition = definition
        self.params = params
        self.name = name
        self.design = design
        self.dt = definition.dt
        self.n_outputs = definition.n_u
        self.runner: LawRunner = definition.instance(params) if runner is None else runner
        self._units = {name: unit for f in definition.signals.fields
                       for name, unit in zip(f.entry_names(), f.entry_units(), strict=True)}

    def with_runner(self, runner: LawRunner) -> LawController:
        """The same controller run by another runner (e.g. its C build)."""
        out = copy.copy(self)
        out.runner = runner
        return out

    def reset(self) -> None:
        """Put the law's state where a run starts."""
        self.runner.reset()

    def step(self, t: float, measurement: np.ndarray, reference: ReferenceSample) -> np.ndarray:
        """The command [N m], shape (n_outputs,), to hold for ``dt``.

        Parameters
        ----------
        t : float
            Sample time [s] (the laws are time-invariant; kept for the ``Controller`` protocol).
        measurement : ndarray, shape (n_y,)
            Measured state in the order of the law's measurement ports.
        reference : ReferenceSample
        """
        y = np.asarray(measurement, dtype=float)
        if y.shape != (self.definition.n_y,):
            raise ValueError(f"measurement must have shape ({self.definition.n_y},), got "
                             f"{y.shape}")
        return self.runner.step(y, reference_vector(reference))

    def signals(self) -> dict[str, float]:
        """The law's signals of the last step (one float per entry)."""
        return self.runner.signal_values()

    def signal_units(self) -> dict[str, str]:
        """Unit of each key of :meth:`signals`."""
        return dict(self._units)
