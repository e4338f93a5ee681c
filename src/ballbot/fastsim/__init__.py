"""The compiled fast path: the 3D closed loop in numba, single runs and batches.

``simulate_fast(plant, controller, *, x0, t_final, ...) -> SimResult`` is the compiled
counterpart of :func:`ballbot.simulation.simulate` for the 3D model (wheel inertia and friction
included) under a linear controller (:func:`to_linear_controller`: ``pham-double-loop``,
``lqr``, ``zhou-multiloop``, ``none``) or one of Lotfiani's nonlinear controllers
(``lotfiani-ctm``, ``lotfiani-smc``: :mod:`ballbot.fastsim.lotfiani`, a kernel variant of their
own); ``simulate_batch(plant, controller, *, x0, ...) -> BatchResult`` runs N rollouts with
their own initial states, robots, controllers and disturbances across all cores.
Other controllers without a linear form run in the Python loop of
:func:`ballbot.simulation.simulate`.

numba is optional (``pip install 'ballbot[fast]'``). Importing this package works without it;
running raises :class:`FastPathUnavailable` with the install command. See ``docs/performance.md``
for what the fast path computes, how it is checked against the reference and how fast it is.
"""

from __future__ import annotations

from ballbot.fastsim.batch import (
    INTEGRATORS,
    BatchResult,
    simulate_batch,
    simulate_fast,
    sweep_backend,
)
from ballbot.fastsim.compiled import (
    LANES,
    STATUS_NAMES,
    FastPathUnavailable,
    kernel_law,
    kernel_source,
    load_kernel,
    require_numba,
)
from ballbot.fastsim.linear_controller import (
    LinearController,
    NotLinearError,
    to_linear_controller,
)
from ballbot.fastsim.lotfiani import LotfianiForm, to_lotfiani_form

__all__ = [
    "INTEGRATORS",
    "LANES",
    "STATUS_NAMES",
    "BatchResult",
    "FastPathUnavailable",
    "LinearController",
    "LotfianiForm",
    "NotLinearError",
    "kernel_law",
    "kernel_source",
    "load_kernel",
    "require_numba",
    "simulate_batch",
    "simulate_fast",
    "sweep_backend",
    "to_linear_controller",
    "to_lotfiani_form",
]

