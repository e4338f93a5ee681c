"""The named layouts of the compiled loop: what the Python side hands the kernel, by name.

The kernel's entry points (``run_block_rk4``, ``run_one_rk45``, :mod:`ballbot.fastsim.kernel`)
take a few of these named tuples instead of long positional argument lists; numba compiles a
named tuple as a static structure (its fields read by name, no cost at run time). Arrays are
C-contiguous; "per run" arrays have the run as their first axis, ``N`` runs in all.

The classes live in this importable module (and not in the generated kernel module) so that
numba's on-disk cache can name them: a compiled signature refers to its argument types by
module and name.
"""

from __future__ import annotations

import sys
from collections import namedtuple
from typing import Any

Grid = namedtuple("Grid", ["it0", "it1", "iseg0", "iseg1", "st0", "st1", "sn", "ssample",
                           "refs"])
"""The time grids of a batch (:class:`ballbot.simulation.grid.TimeGrid` of each group of runs,
concatenated): interval bounds ``it0``, ``it1`` [s], each interval's segments
``iseg0[k]:iseg1[k]``, segment bounds ``st0``, ``st1`` [s], RK4 steps ``sn`` and whether the
raw sensors sample at the segment's start ``ssample``, and the reference sampled at every
interval start, ``refs`` (n_intervals, 6)."""

Runs = namedtuple("Runs", ["x0", "params", "wheels", "limit", "cos_fall"])
"""Per run: initial state ``x0`` (N, n_x), the model's parameter vector ``params`` (N, N_P),
the drive's ``W^T`` ``wheels`` (N, 3, n_u) (body angular velocity -> wheel speeds, transposed),
the actuator torque ``limit`` [N m] (N, n_u) (``inf``: none) and ``cos_fall`` (N,), the cosine
of the fall tilt (-2: no fall check)."""

Disturbances = namedtuple("Disturbances", ["n", "start", "end", "force", "height", "torque"])
"""Per run: the number ``n`` (N,) of its force and torque pulses, their ``start`` and ``end``
times [s] (N, D), ``force`` [N] (N, D, 3) at ``height`` [m] (N, D) on the body axis, and
``torque`` [N m] (N, D, 3). Passed as None when no run has any (the variant without them)."""

Outcome = namedtuple("Outcome", ["status", "t_end", "x_end", "cos_min", "torque_max", "n_steps",
                                 "n_rows"])
"""What the kernel writes per run: ``status`` (an index of
:data:`ballbot.simulation.grid.STATUSES`), the end time ``t_end`` [s] and state ``x_end``, the
least ``cos(tilt)`` over the steps, the largest applied torque [N m], the integration steps and
the recorded rows."""

Record = namedtuple("Record", ["on", "offset", "t", "x", "u", "u_cmd", "hw", "law", "raw",
                               "imu"])
"""The recorded rows (``on``: record at all). Run ``r``'s rows are ``[offset[r], row]`` of the
arrays (``offset[r] < 0``: not recorded): time ``t`` [s], state ``x``, applied torques ``u`` and
the controller's ``u_cmd`` [N m], the hardware's signals ``hw`` (see
:mod:`ballbot.fastsim.sensors`) and the law's signals ``law`` (its signal record's entries in
order, :func:`ballbot.law.definition.record_values`); with the raw path, per row ``raw``: the
latest raw reading (6 + n_u), estimate (10) and estimator signals, and per IMU sample ``imu``:
its time, reading, the torque demand held from it on (n_u) and the true state (10)
(:mod:`ballbot.fastsim.rawpath`)."""

Hardware = namedtuple("Hardware", ["flags", "noise", "sens", "n_samples"])
"""The sensor models and delays of the runs (:mod:`ballbot.fastsim.sensors`): integer
``flags`` (N, 3) (wheel angles, a sensor model, the computation delay), the standard normal
draws of every sample ``noise`` (N, S, 6) ((N, 1, 6) of zeros when no run's IMU is noisy), the
sensor law's records ``sens`` (a Law, one row per lane as the controller's) and the samples each
run took, ``n_samples`` (N,) (written). Passed as None when no run has any (the kernel variant
without them)."""

Raw = namedtuple("Raw", ["est", "imu", "noise", "n_imu"])
"""The raw sensors and estimators of the runs (:mod:`ballbot.fastsim.rawpath`): the estimator's
and the raw reading's records ``est`` and ``imu`` (each a Law, one row per lane as the
controller's), the 12 standard normal draws of every IMU sample ``noise`` (N, K, 12) ((N, 1, 12)
of zeros when no run's IMU is stochastic), and the IMU samples each run took ``n_imu`` (N,)
(written). Passed as None when no run has raw sensors (the kernel variant without them)."""

Rk45 = namedtuple("Rk45", ["rtol", "atol", "max_step"])
"""The error-controlled integrator's tolerances and largest step [s]."""

Law = namedtuple("Law", ["params", "state", "work", "signals"])
"""The controller's four records (:mod:`ballbot.law.layout`), one row per lane of every task,
each as its :func:`record_class` (:func:`ballbot.fastsim.compiled.law_records`)."""

Active = namedtuple("Active", ["any", "n", "on", "force", "height", "torque"])
"""Built in the kernel: one run's disturbances over a segment (``any`` acts; ``on``: which), for
the derivative and the crossing search (None where no run of the batch has disturbances)."""

LaneMemory = namedtuple("LaneMemory", [
    "zw", "zwn", "wk", "encoder", "speeds", "true_speeds", "sens_y", "meas", "cmd_ring",
    "clip_ring", "limited", "samples"])
"""Per lane of the hardware's loops, made by :func:`lane_memory`: the wheel angles now and
after the step ``zw``, ``zwn``, the wheel speeds at the four RK4 stages ``wk``, the last
sample's encoder readings and wheel-speed estimates (``encoder``, ``speeds``: the sensor law's
signals, kept for the recorded rows), the true wheel speeds at the last sample, the sensor
law's measurement input ``sens_y`` (scratch), what the controller received ``meas``, the last
commands ``cmd_ring`` and their clip flags ``clip_ring``, the clip flag of the command held
(``limited``) and the samples taken."""


def lane_memory(lanes: int, n_u: int, n_x: int, n_y: int, delay: int) -> Any:
    """A :data:`LaneMemory` of zeros for ``lanes`` lanes whose command ring holds ``delay``
    samples of computation delay (the longest of the lanes' runs)."""
    import numpy as np

    n = lanes
    return LaneMemory(
        zw=np.zeros((n, n_u)), zwn=np.zeros((n, n_u)), wk=np.zeros((4, n, n_u)),
        encoder=np.zeros((n, n_u)), speeds=np.zeros((n, n_u)), true_speeds=np.zeros((n, n_u)),
        sens_y=np.zeros((n, n_x + 2 * n_u)), meas=np.zeros((n, n_y)),
        cmd_ring=np.zeros((n, delay + 1, n_u)),
        clip_ring=np.zeros((n, delay + 1), dtype=np.bool_),
        limited=np.zeros(n, dtype=np.bool_), samples=np.zeros(n, dtype=np.int64))


RawWork = namedtuple("RawWork", ["reading", "est", "yin", "xdot", "x1", "nimu"])
"""Per lane of the raw path's loops, made by :func:`raw_work`: the latest raw reading
``reading`` (lanes, 6 + n_u) and estimate ``est`` (lanes, n_x), the estimator's input ``yin``
(2 n_x + n_u) and the state derivative ``xdot`` (n_x) (scratch), one rollout's state ``x1``
(n_x) and the IMU samples taken ``nimu`` (lanes,)."""


def raw_work(lanes: int, n_u: int, n_x: int) -> Any:
    """A :data:`RawWork` of zeros for ``lanes`` lanes."""
    import numpy as np

    return RawWork(reading=np.zeros((lanes, 6 + n_u)), est=np.zeros((lanes, n_x)),
                   yin=np.zeros(2 * n_x + n_u), xdot=np.zeros(n_x), x1=np.zeros(n_x),
                   nimu=np.zeros(lanes, dtype=np.int64))


StepContext = namedtuple("StepContext", ["x", "T", "p", "q", "active", "cos_fall", "scratch"])
"""Built in the kernel: the integrator step a fall crossing is searched in. ``x`` the state at the
step's start (RK4), ``T`` the drive torque on the ball, ``p`` the prepared parameters, ``q``
scratch for the disturbance forces, ``active`` the run's Active disturbances (or None),
``cos_fall`` the cosine of its fall tilt and ``scratch`` (6, n) work rows."""

Rk45Work = namedtuple("Rk45Work", ["ks", "ynew", "tmp", "rk", "scratch"])
"""Built in the kernel: the RK45 rollout's work arrays: the stages ``ks`` (8, n) (row 7: the
derivative at the step's start), the new state, scratch, the step for the dense output ``rk``
(``2 + 8 n``) and the crossing search's ``scratch`` (6, n)."""

BlockWork = namedtuple("BlockWork", [
    "x", "xn", "xt", "ks", "p", "T", "Q", "xs", "u_ctl", "u_app", "alive", "status", "t_end",
    "cmin", "tbound", "pxl", "umax", "nsteps", "nrows", "last_t", "act", "lane_dist", "x1",
    "q1", "t1", "scratch", "jac", "aug", "mem", "raw"])
"""The RK4 block's work arrays (``run_block_rk4``), made by :func:`block_work` on the Python
side: allocated in compiled code, NumPy's allocation overloads took about 1.2 s of the first
compile. Lane-minor block vectors (``L`` lanes): the state now, after the step and at a stage
``x``, ``xn``, ``xt`` (n_x L), the stages ``ks`` (4, n_x L), the prepared parameters ``p``
(N_PX L), the torques ``T`` (3 L) and disturbance forces ``Q`` (N_Q L); per lane: its own state
``xs`` (L, n_x), the commands ``u_ctl`` and ``u_app`` (L, n_u), ``alive`` (bool), ``status``,
``t_end``, the least cosine ``cmin`` and tilt bound ``tbound``, the prepared parameters ``pxl``
(L, N_PX), the largest torque ``umax``, the steps ``nsteps`` and rows ``nrows`` (int64), the
last recorded time ``last_t``, the active disturbances ``act`` (L, D) and
``lane_dist`` (bool), whether it integrates wheel angles ``aug`` (bool); one rollout's
scratch ``x1`` (n_x), ``q1`` (N_Q), ``t1`` (3), the crossing search's ``scratch`` (6, n_x;
``finish_falls`` only) and
the block's drive Jacobians ``jac`` (3 N_Q L); the hardware's ``mem`` (a :data:`LaneMemory`,
or None: no run has hardware) and the raw path's ``raw`` (a :data:`RawWork`, or None). All
zeros at the start: the loop allocates nothing, so it is compiled without reference counting."""


def block_work(lanes: int, n_x: int, n_u: int, n_px: int, n_q: int, n_dist: int,
               mem: Any = None, raw: Any = None, crossing: bool = False) -> Any:
    """A :data:`BlockWork` of zeros for ``lanes`` lanes (``n_dist``: disturbances per run, 0:
    none; ``mem``, ``raw``: its :func:`lane_memory` and :func:`raw_work`, or None).

    The arrays that the block's variant never touches are None, so that numba neither unboxes
    nor types them (each array argument is about 30 instructions of the entry's CPython
    wrapper): ``act`` and ``lane_dist`` without disturbances, ``jac`` and ``aug`` without
    hardware, one rollout's ``x1``, ``q1``, ``t1`` unless disturbances, hardware, the raw
    path or the fall ``crossing`` search (:func:`finish_falls`) use them, and the search's
    ``scratch`` without it.
    """
    import numpy as np

    L = lanes
    hw = mem is not None
    one = crossing or hw or raw is not None or n_dist > 0

    def f(*shape: int) -> Any:
        return np.zeros(shape)

    def b(*shape: int) -> Any:
        return np.zeros(shape, dtype=np.bool_)

    def i(*shape: int) -> Any:
        return np.zeros(shape, dtype=np.int64)

    return BlockWork(
        x=f(n_x * L), xn=f(n_x * L), xt=f(n_x * L), ks=f(4, n_x * L), p=f(n_px * L),
        T=f(3 * L), Q=f(n_q * L), xs=f(L, n_x), u_ctl=f(L, n_u), u_app=f(L, n_u), alive=b(L),
        status=i(L), t_end=f(L), cmin=f(L), tbound=f(L), pxl=f(L, n_px), umax=f(L),
        nsteps=i(L), nrows=i(L), last_t=f(L),
        act=b(L, n_dist) if n_dist else None, lane_dist=b(L) if n_dist else None,
        x1=f(n_x) if one else None, q1=f(n_q) if one else None, t1=f(3) if one else None,
        scratch=f(6, n_x) if crossing else None, jac=f(3 * n_q * L) if hw else None,
        aug=b(L) if hw else None, mem=mem, raw=raw)


Rk45Arrays = namedtuple("Rk45Arrays", ["y2", "uc2", "T1", "qbuf", "act", "px", "cm", "ks",
                                       "ynew", "tmp", "rk", "scratch", "mem", "raw"])
"""The RK45 rollout's work arrays (``run_one_rk45``), made by :func:`rk45_arrays` on the Python
side (as :data:`BlockWork`): the state ``y2`` (1, n_z) (n_z = n_x, plus n_u wheel angles with
them), the commands ``uc2`` (2, n_u), the torques ``T1`` (3), the disturbance forces ``qbuf``
(N_Q), the active disturbances ``act`` (max(D, 1), bool), the prepared parameters ``px``
(N_PX, plus 3 n_u with wheel angles), the least cosine ``cm`` (1) and the arrays of an
:data:`Rk45Work`; the hardware's ``mem`` and the raw path's ``raw`` of one lane (or None, as
in :data:`BlockWork`). All zeros at the start."""


def rk45_arrays(n_z: int, n_u: int, n_px: int, n_q: int, n_dist: int, mem: Any = None,
                raw: Any = None) -> Any:
    """A :data:`Rk45Arrays` of zeros (``n_px``: the prepared parameters' entries; ``mem``,
    ``raw``: as for :func:`block_work`, of one lane)."""
    import numpy as np

    return Rk45Arrays(
        y2=np.zeros((1, n_z)), uc2=np.zeros((2, n_u)), T1=np.zeros(3), qbuf=np.zeros(n_q),
        act=np.zeros(max(n_dist, 1), dtype=np.bool_), px=np.zeros(n_px), cm=np.zeros(1),
        ks=np.zeros((8, n_z)), ynew=np.zeros(n_z), tmp=np.zeros(n_z), rk=np.zeros(2 + 8 * n_z),
        scratch=np.zeros((6, n_z)), mem=mem, raw=raw)


Falls = namedtuple("Falls", ["pending", "t", "h", "last_t", "cmin", "x", "T", "lane_dist",
                             "act", "zw"])
"""Per run, the RK4 step in which it fell (``run_block_rk4`` writes, ``finish_falls`` reads),
made by :func:`falls`: whether it fell in a step (``pending``, bool), the step's start ``t``
[s] and length ``h`` [s], the time of the run's last controller sample ``last_t`` [s], the
least ``cos(tilt)`` before the step ``cmin``, the state ``x`` (N, n_x), the drive torque on the
ball ``T`` (N, 3), the disturbances active over the step (``lane_dist``: any, bool; ``act``
(N, D): which) and the wheel angles ``zw`` (N, n_u) at the step's start."""


def falls(n: int, n_x: int, n_u: int, n_dist: int, hw: bool) -> Any:
    """A :data:`Falls` of zeros for ``n`` runs (``n_dist``: disturbances per run, 0: none;
    ``hw``: some run has hardware). As in :func:`block_work`, what the loop's variant never
    touches is None: ``lane_dist`` and ``act`` without disturbances, ``zw`` without hardware."""
    import numpy as np

    return Falls(pending=np.zeros(n, dtype=np.bool_), t=np.zeros(n), h=np.zeros(n),
                 last_t=np.zeros(n), cmin=np.zeros(n), x=np.zeros((n, n_x)),
                 T=np.zeros((n, 3)),
                 lane_dist=np.zeros(n, dtype=np.bool_) if n_dist else None,
                 act=np.zeros((n, n_dist), dtype=np.bool_) if n_dist else None,
                 zw=np.zeros((n, n_u)) if hw else None)


_RECORDS: dict[tuple[str, tuple[str, ...]], type] = {}


def record_class(layout: Any) -> type:
    """The named tuple class the kernels take a law's record as (one per name and fields).

    A law's :class:`~ballbot.law.layout.Layout` makes its own class, which numba's disk cache
    cannot name; this one is an attribute of this module, so the cache can. Every kernel module
    of a law takes the same classes: numba types an argument by a fingerprint of its structure
    that does not tell two classes of the same fields apart, and a second class would send every
    call of the other module through its slow search for a compatible signature (1 ms a call).
    """
    fields = tuple(f.name for f in layout.fields) or ("unused",)
    key = (layout.name, fields)
    cls = _RECORDS.get(key)
    if cls is None:
        name = layout.name
        module = sys.modules[__name__]
        k = 1
        while hasattr(module, name):  # the same name with other fields: another class
            k += 1
            name = f"{layout.name}_{k}"
        cls = namedtuple(name, fields)  # type: ignore[misc]
        cls.__module__ = __name__
        setattr(module, name, cls)
        _RECORDS[key] = cls
    return cls


EnvBatch = namedtuple("EnvBatch", [
    "x", "status", "t", "params", "px", "wheels", "limit", "cos_fall", "x0", "ref", "action",
    "residual", "base", "applied"])
"""The learning environments stepped one control period at a time (``kernel/stepper.py``,
:mod:`ballbot.fastsim.stepper`); per environment (first axis, N in all): the state ``x``
(N, n_x), its ``status`` (N,) (an index of :data:`ballbot.simulation.grid.STATUSES`; stepped
only while ``ok``) and episode time ``t`` [s], the model's parameter vector ``params`` (N, N_P)
and its prepared form ``px`` (N, N_PX), the drive's ``W^T`` ``wheels`` (N, 3, n_u), the actuator
torque ``limit`` [N m] (N, n_u), ``cos_fall`` (N,), the episode's initial state ``x0`` (the
odometry's start), the base controller's reference ``ref`` (N, 6), the caller's torques
``action`` (N, n_u) [N m], ``residual`` (N,) (nonzero: ``action`` is added to the base
controller's command), and written: the base command ``base`` and the torques ``applied`` over
the period (N, n_u)."""
