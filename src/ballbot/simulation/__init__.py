"""Simulation: a sampled controller with zero-order hold driving a continuous plant.

``simulate(plant, controller, *, x0, t_final, ...) -> SimResult``; references and disturbances
are small data classes. See :mod:`ballbot.simulation.loop` for the timing conventions.
"""

from ballbot.simulation.disturbances import Disturbance, ForceImpulse, TorquePulse
from ballbot.simulation.references import Hold, Ramp, Reference, Step, Waypoints
from ballbot.simulation.result import (
    REFERENCE_NAMES,
    REFERENCE_UNITS,
    STATUSES,
    SimResult,
    tilt_angle,
)

# ``simulate`` (and with it SciPy's integrators, a third of a second to import) is loaded on
# first use, so that reading or plotting results does not import SciPy.
_LAZY = {"INTEGRATORS", "simulate"}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        module = importlib.import_module("ballbot.simulation.loop")
        for attr in _LAZY:
            globals()[attr] = getattr(module, attr)
        return globals()[name]
    raise AttributeError(f"module 'ballbot.simulation' has no attribute {name!r}")


__all__ = [
    "INTEGRATORS",
    "REFERENCE_NAMES",
    "REFERENCE_UNITS",
    "STATUSES",
    "Disturbance",
    "ForceImpulse",
    "Hold",
    "Ramp",
    "Reference",
    "SimResult",
    "Step",
    "TorquePulse",
    "Waypoints",
    "simulate",
    "tilt_angle",
]
