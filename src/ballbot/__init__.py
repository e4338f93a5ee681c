"""Model, simulate and control ball-balancing robots (ballbots).

The front door, after python-control's ``import control as ct``::

    import numpy as np
    import ballbot as bb

    robot = bb.load_robot("pham-ball-segway")          # or a path to your robot file
    plant = bb.make_plant(robot, "planar")              # or "3d"
    controller = bb.make_controller(robot, "pham-double-loop")
    result = bb.simulate(plant, controller, x0=np.zeros(10), t_final=10.0,
                         reference=bb.Step(target=(0.5, 0.0), time=1.0))
    bb.summary_metrics(result)

The verbs: :func:`load_robot`, :func:`load_scenario`, :func:`make_plant`, :func:`linearize`,
:func:`design`, :func:`make_controller`, :func:`simulate`, :func:`run_scenario`,
:func:`summary_metrics`, :func:`plot_result`, :func:`export_c` (a controller as a C99
library); the references and disturbances :func:`simulate` takes (:class:`Hold`, :class:`Step`,
:class:`Ramp`, :class:`Waypoints`, :class:`ForceImpulse`, :class:`TorquePulse`);
and :class:`BallbotInputError`, the one error a user's mistake raises. Everything else lives in
the submodules (``ballbot.models``, ``ballbot.controllers``, ``ballbot.simulation``, ...).

The names are loaded on first use, so that ``import ballbot`` (and with it the command line's
start-up) imports neither SciPy nor SymPy. No module inside the package imports from here.
"""

# The one place the version is written: pyproject.toml reads it from here
# ([tool.setuptools.dynamic]), and the installed metadata is built from that.
__version__ = "0.1.0"

# Each public name and the module that defines it (the front door only re-exports).
_SOURCES: dict[str, str] = {
    "load_robot": "ballbot.robotfile",
    "load_scenario": "ballbot.scenarios",
    "make_plant": "ballbot.models.factory",
    "linearize": "ballbot.analysis.linearize",
    "design": "ballbot.controllers.registry",
    "make_controller": "ballbot.controllers.registry",
    "simulate": "ballbot.simulation.loop",
    "run_scenario": "ballbot.scenarios",
    "summary_metrics": "ballbot.metrics",
    "plot_result": "ballbot.plotting",
    "export_c": "ballbot.targets.sil",
    "Hold": "ballbot.simulation.references",
    "Step": "ballbot.simulation.references",
    "Ramp": "ballbot.simulation.references",
    "Waypoints": "ballbot.simulation.references",
    "ForceImpulse": "ballbot.simulation.disturbances",
    "TorquePulse": "ballbot.simulation.disturbances",
    "BallbotInputError": "ballbot.errors",
}

__all__ = list(_SOURCES)


def __getattr__(name: str) -> object:
    # Imported here, not at the top, so that the namespace holds only the public names.
    import importlib

    try:
        module = _SOURCES[name]
    except KeyError:
        raise AttributeError(f"module 'ballbot' has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
