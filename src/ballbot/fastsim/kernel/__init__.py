"""The compiled loop's source, split by concern: text that ballbot.fastsim.compiled assembles.

These files are templates, never imported by the package: the generator reads them as text and
joins them, in the order of :data:`PARTS`, with the blocks it prints itself after the first
(:mod:`ballbot.fastsim.kernel.generated` documents those: the model's functions and sizes, the
status codes, the controller's law). It drops each file's docstring and imports: the imports
from this package only say what a file takes from the others (so that linters and readers can
follow the names), the others are printed once at the top of the kernel module. The result is
one module in the model cache, compiled by numba (``cache=True``).

=================  ==========================================================================
``common.py``      imports, compile options, small pieces (tilt, disturbances as forces)
``rk4.py``         one classical RK4 step of one rollout
``dopri.py``       the Dormand-Prince 5(4) tableau and its dense output
``crossing.py``    the fall crossing inside a step (Brent's method, as scipy's brentq)
``rk45.py``        scipy's RK45 step control over one segment
``hardware.py``    wheel angles and speeds, the sensor model, the computation delay
``raw.py``         the raw IMU sample and the estimator (the printed laws ``imu_*``, ``est_*``)
``controller.py``  the controller sample: the law's printed functions on the kernel's records
``loops.py``       the entry points: RK4 blocks of lanes, one RK45 rollout, the recorded rows
``stepper.py``     learning environments: one control period of many, the caller's torques
=================  ==========================================================================

To change the compiled loop, change these files (and ``fastsim/layouts.py`` for what the Python
side hands in); the kernel key covers their text, so the next run regenerates and recompiles.
"""

PARTS: tuple[str, ...] = ("common", "rk4", "dopri", "crossing", "rk45", "hardware", "raw",
                          "controller", "loops", "stepper")
"""The template files in the order they are joined."""
