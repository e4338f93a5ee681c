"""Which simulator runs one scenario: the compiled loop where it applies, else the Python loop.

``ballbot simulate --backend auto|fast|reference`` (default ``auto``) is
:func:`simulate_scenario`. Whether the compiled loop applies to a scenario is the decision the
sweep's ``fast`` backend makes too: :func:`ballbot.fastsim.batch.fast_plan` (3D model,
``rk4``/``rk45``, no actuator model, a controller with a compiled form); numba must import
(``pip install 'ballbot[fast]'``). Both simulators give the same results to their stated
tolerance (``docs/performance.md``).

This module sits above :mod:`ballbot.fastsim` and :mod:`ballbot.scenarios`; nothing below
imports it (:mod:`ballbot.runner` takes the result it returns), so it closes no import cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ballbot.errors import BallbotInputError

AUTO, FAST, REFERENCE = "auto", "fast", "reference"
BACKENDS = (AUTO, FAST, REFERENCE)
"""The names ``--backend`` takes."""

COMPILING = "compiling the fast loop (first use, cached afterwards)..."
"""Said (on stderr, by the CLI) before a run that compiles the compiled loop first."""


@dataclass(frozen=True)
class BackendChoice:
    """The simulator chosen for a scenario.

    Attributes
    ----------
    name : str
        ``"fast"`` (the compiled loop) or ``"reference"`` (the Python loop).
    note : str
        Why, in words (e.g. why ``auto`` chose the Python loop).
    plan : FastPlan or None
        The compiled loop's plan (``fast`` only).
    """

    name: str
    note: str
    plan: Any = None


def choose_backend(scenario: Any, backend: str = AUTO, *, design: Any = None) -> BackendChoice:
    """The simulator for a scenario.

    Parameters
    ----------
    scenario : Scenario
    backend : {"auto", "fast", "reference"}
        ``auto``: the compiled loop where it applies and numba imports, else the Python loop.
    design : Scenario, optional
        The scenario whose robot the controller is designed for (default: ``scenario``).

    Raises
    ------
    BallbotInputError
        For an unknown backend, or ``fast`` where the compiled loop cannot run (no numba, or
        the scenario is not one it runs: the message says why).
    """
    if backend not in BACKENDS:
        raise BallbotInputError(f"unknown simulation backend '{backend}' (allowed: "
                                f"{', '.join(BACKENDS)})")
    if backend == REFERENCE:
        return BackendChoice(REFERENCE, "the Python loop, as asked")
    from ballbot.fastsim.batch import NotCompiled, fast_plan
    from ballbot.fastsim.compiled import FastPathUnavailable, require_numba

    try:
        plan = fast_plan(scenario, design)  # first: a planar scenario never imports numba
        require_numba()
    except (FastPathUnavailable, NotCompiled) as exc:
        if backend == FAST:
            raise BallbotInputError(f"simulation backend 'fast' cannot run scenario "
                                    f"'{scenario.name}': {exc}") from None
        return BackendChoice(REFERENCE, f"the Python loop: {exc}")
    return BackendChoice(FAST, "the compiled loop (numba)", plan)


def simulate_scenario(scenario: Any, *, backend: str = AUTO, design_robot: Any = None,
                      notify: Callable[[str], None] | None = None,
                      controller_c: Any = None) -> tuple[Any, BackendChoice]:
    """Simulate a scenario with the chosen simulator.

    Parameters
    ----------
    scenario : Scenario
    backend : {"auto", "fast", "reference"}
        See :func:`choose_backend`.
    design_robot : RobotParams, optional
        The robot the controller is designed for (default: the scenario's; see
        :func:`ballbot.scenarios.run_scenario`).
    notify : callable, optional
        Called with :data:`COMPILING` before a run that compiles the compiled loop first.
    controller_c : str or Path, optional
        A folder written by ``ballbot export-c``: its C build runs in place of the Python
        controller (software in the loop), in the Python loop.

    Returns
    -------
    result : SimResult
    choice : BackendChoice
        The simulator that ran and why.
    """
    from dataclasses import replace

    from ballbot.scenarios import run_scenario

    design = None if design_robot is None else replace(scenario, robot=design_robot)
    if controller_c is not None:
        if backend == FAST:
            raise BallbotInputError("--controller-c runs the C build in the Python loop: leave "
                                    "out '--backend fast'")
        choice = BackendChoice(REFERENCE, f"the Python loop, with the C build in {controller_c} "
                                          "as the controller (software in the loop)")
        return run_scenario(scenario, design_robot=design_robot,
                            controller_c=controller_c), choice
    choice = choose_backend(scenario, backend, design=design)
    if choice.name == REFERENCE:
        return run_scenario(scenario, design_robot=design_robot), choice
    from ballbot.fastsim.batch import simulate_scenario_fast

    if notify is not None and not choice.plan.kernel_ready():
        notify(COMPILING)
    return simulate_scenario_fast(scenario, design, plan=choice.plan), choice
