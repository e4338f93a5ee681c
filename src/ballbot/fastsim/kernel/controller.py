"""The controller sample: the law printed from its one definition, on the kernel's records.

The generator prints the controller's law into the kernel module (:mod:`ballbot.targets.
numba_source`) and binds ``_law_reset``, ``_law_step`` and ``_law_signals_out`` to it; which law a
kernel module runs is the generator's choice (one kernel variant per law), never a branch here.
The law's four records (parameters, state, work, signals) hold one row per lane of every task of
a batch (:func:`ballbot.fastsim.compiled.law_records`); a lane works on its own row, so lanes
that repeat a run (a padded block) keep their own controller state.
"""

import math

import numpy as np
from numba import njit

from ballbot.fastsim.kernel.common import _JIT_NO_RC
from ballbot.fastsim.kernel.generated import _law_reset, _law_signals_out, _law_step


@njit(**_JIT_NO_RC)
def _controller_reset(law, row):
    """Put row ``row`` of the law's state where a run starts (the law's ``reset``)."""
    _law_reset(law.params, law.state, row)


@njit(**_JIT_NO_RC)
def _controller_sample(law, row, y, r, u):
    """One sample of the law on row ``row`` (the law's ``step``): u = its command for
    measurement y and reference r. Returns False if an entry of u is not finite (the run then
    ends as 'failed', as in the reference loop)."""
    _law_step(law.params, law.state, law.work, y, r, u, law.signals, row)
    ok = True
    for i in range(u.shape[0]):
        if not math.isfinite(u[i]):
            ok = False
    return ok


@njit(**_JIT_NO_RC)
def _record(rec, r, row_i, t, x1, u1, uc1, law, row):
    """Recorded row ``row_i`` of run r: time, state, applied and commanded torques, and the
    law's signals of its last sample (row ``row`` of its signal record)."""
    q = rec.offset[r]
    if q < 0 or row_i >= rec.t.shape[1]:
        return
    _record_state(rec, r, row_i, t, x1)
    for i in range(rec.u.shape[2]):
        rec.u[q, row_i, i] = u1[i]
        rec.u_cmd[q, row_i, i] = uc1[i]
    _law_signals_out(law.signals, row, rec.law[q, row_i])


@njit(**_JIT_NO_RC)
def _record_state(rec, r, row_i, t, x1):
    """Time and state of recorded row ``row_i`` of run r."""
    q = rec.offset[r]
    if q < 0 or row_i >= rec.t.shape[1]:
        return
    rec.t[q, row_i] = t
    for i in range(rec.x.shape[2]):
        rec.x[q, row_i, i] = x1[i]


@njit(**_JIT_NO_RC)
def _unrecord(rec, r, row_i):
    """Recorded row ``row_i`` of run r back to not recorded (NaN in every array of rows)."""
    q = rec.offset[r]
    if q < 0:
        return
    if row_i < rec.t.shape[1]:
        rec.t[q, row_i] = np.nan
    for a in (rec.x, rec.u, rec.u_cmd, rec.hw, rec.law, rec.raw):
        if q < a.shape[0] and row_i < a.shape[1]:
            for i in range(a.shape[2]):
                a[q, row_i, i] = np.nan
