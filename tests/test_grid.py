"""The time grid both loops share (ballbot.simulation.grid).

Expected values are worked by hand from the rules in the module docstring: intervals
``t_k = k dt``, ``n = max(1, ceil(t_final / dt - 1e-9))``, cuts at breakpoints strictly inside
(merged within 1e-12), ``max(1, ceil(substeps * s / dt - 1e-9))`` RK4 steps per segment.
"""

from __future__ import annotations

import numpy as np
import pytest

from ballbot.simulation import grid
from ballbot.simulation.grid import STATUSES, interval_count, rk4_steps, split, time_grid


def test_counts_that_are_whole_up_to_rounding_gain_nothing():
    # 0.45 / 0.015 = 30.000000000000004 and 15 * (0.07 - 0.05) / 0.1 = 3.0000000000000004: the
    # slack keeps them 30 and 3 (a bare ceil gives 31 and 4)
    assert interval_count(0.45, 0.015) == 30
    g = time_grid(0.015, 0.45, [], rk4_substeps=15)
    assert g.n_intervals == 30
    np.testing.assert_array_equal(g.it0, np.arange(30) * 0.015)
    assert g.it1[-1] == 0.45 and np.array_equal(g.it1[:-1], g.it0[1:])
    np.testing.assert_array_equal(g.sn, 15)
    assert interval_count(0.1 * 7 + 1e-12, 0.1) == 7  # 1e-11 intervals over a whole number
    assert interval_count(0.1 * 7 + 1e-6, 0.1) == 8
    # a short last interval: t_final = 0.25
    g = time_grid(0.1, 0.25, [], rk4_substeps=15)
    assert g.n_intervals == 3 and g.it1[-1] == 0.25
    assert int(g.sn[-1]) == 8  # ceil(15 * 0.05 / 0.1) = ceil(7.5)


def test_intervals_are_cut_at_breakpoints_inside_them():
    g = time_grid(0.1, 0.2, [0.05, 0.07], rk4_substeps=15)
    # 15 * 0.05 / 0.1 = 7.5 -> 8; 15 * 0.02 / 0.1 = 3.0000000000000004 -> 3; 4.5 -> 5
    assert list(g.segments(0)) == [(0.0, 0.05, 8), (0.05, 0.07, 3), (0.07, 0.1, 5)]
    assert list(g.segments(1)) == [(0.1, 0.2, 15)]
    # a breakpoint on an interval end, or within 1e-12 of it, makes no segment of its own
    assert split(0.1, 0.2, [0.1, 0.2 - 1e-13, 0.2]) == [(0.1, 0.2)]
    assert split(0.0, 0.1, [0.05, 0.05 + 1e-13]) == [(0.0, 0.05), (0.05, 0.1)]
    np.testing.assert_array_equal(rk4_steps(4, np.array([1e-12, 0.1]), 0.1), [1, 4])


def test_statuses_are_the_compiled_loops_codes():
    from ballbot.simulation.result import STATUSES as result_statuses

    assert result_statuses is STATUSES
    assert STATUSES == ("ok", "fell", "diverged", "failed")
    pytest.importorskip("numba")
    from ballbot.fastsim.compiled import STATUS_NAMES

    assert STATUS_NAMES is STATUSES


def test_the_reference_loop_runs_on_the_grid(monkeypatch):
    """simulate samples at the grid's instants and integrates its segments: the spy sees the
    grid's cuts being made for simulate's run (a copy of the rule in the loop would not)."""
    from ballbot.controllers.registry import make_controller
    from ballbot.models.factory import make_plant
    from ballbot.robotfile import load_robot
    from ballbot.simulation import ForceImpulse, simulate

    calls = []
    real_split = grid.split

    def spy(t0, t1, bps):
        out = real_split(t0, t1, bps)
        calls.append(out)
        return out

    monkeypatch.setattr(grid, "split", spy)
    robot = load_robot("pham-ball-segway")
    plant = make_plant(robot, "planar")
    ctrl = make_controller(robot, "pham-double-loop", model="planar")
    kick = ForceImpulse(start=0.02, duration=0.01, force=(5.0, 0.0, 0.0))
    res = simulate(plant, ctrl, x0=np.zeros(10), t_final=0.06, disturbances=[kick],
                   integrator="rk4", rk4_substeps=3)
    expected = time_grid(ctrl.dt, 0.06, [0.02, 0.03], 3)
    np.testing.assert_array_equal(res.time[:-1], expected.it0)
    assert len(calls) == 2 * expected.n_intervals  # once for simulate's grid, once here
    assert [(0.015, 0.02), (0.02, 0.03)] in calls
