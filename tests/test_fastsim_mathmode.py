"""The compiled loop's math modes: ``exact`` (libm, the default) and ``fast`` (vecmath).

The error bounds of the fast functions against libm (ballbot.fastsim.vecmath: TANH_ULPS,
TRIG_ULPS, in ulp of the larger result) are asserted over the whole range the model can give
them: tanh takes a slip speed over the smoothing velocity (any double: a fall or a divergence
drives the speeds anywhere), sin and cos take the roll, pitch and yaw angles (the yaw is not
wrapped and grows without bound when the robot spins, so the whole double range again, with the
argument reduction to check up to REDUCE_MAX and libm beyond it). Whole rollouts in fast mode:
their difference from exact mode is asserted against a bound ten times the one observed
(docs/performance.md gives the measured differences).
"""

from __future__ import annotations

import dataclasses
import inspect
import math

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from ballbot.errors import BallbotInputError  # noqa: E402
from ballbot.fastsim import simulate_batch, simulate_fast, vecmath  # noqa: E402
from ballbot.fastsim.batch import sweep_backend  # noqa: E402

_TANH, _SIN, _COS, _SIN_R, _COS_R, _LIBM_TANH, _LIBM_SIN, _LIBM_COS = range(8)


def _ulps(fast, libm):
    """|fast - libm| in ulp of the larger of the two (0 where both are equal, NaN included)."""
    same = (fast == libm) | (np.isnan(fast) & np.isnan(libm))
    ulp = np.spacing(np.maximum(np.abs(fast), np.abs(libm)))
    with np.errstate(invalid="ignore"):
        return np.where(same, 0.0, np.abs(fast - libm) / ulp)


def _both(kind, libm_kind, x):
    x = np.ascontiguousarray(x, dtype=float)
    fast, ref = np.empty_like(x), np.empty_like(x)
    vecmath.apply(kind, x, fast)
    vecmath.apply(libm_kind, x, ref)
    return fast, ref


def test_tanh_fast_is_within_its_bound_of_libm_everywhere():
    rng = np.random.default_rng(0)
    tiny = np.nextafter(0.0, 1.0)
    k_edges = (np.arange(66) + 0.5) * math.log(2.0) / 2.0  # where k = round(2|x| / ln 2) steps
    special = np.array([0.0, tiny, 1e-300, 2.2e-308, 1e-16, 0.5, 1.0, 22.0,
                        np.nextafter(22.0, 0.0), np.nextafter(22.0, 30.0), 19.0, 1e300,
                        np.finfo(float).max, np.inf])
    x = np.concatenate([
        np.linspace(-25.0, 25.0, 1_000_001),          # dense over the whole curve
        rng.standard_normal(500_000) * 3.0,           # where the friction law lives
        np.exp(rng.uniform(-745.0, 709.0, 300_000)),  # every magnitude, subnormals included
        k_edges, np.nextafter(k_edges, 0.0), np.nextafter(k_edges, 30.0), special,
    ])
    x = np.concatenate([x, -x])
    fast, libm = _both(_TANH, _LIBM_TANH, x)
    worst = _ulps(fast, libm)
    assert worst.max() <= vecmath.TANH_ULPS, x[np.argmax(worst)]
    assert np.array_equal(np.signbit(fast), np.signbit(libm))  # -0.0 stays -0.0
    nan_fast, nan_libm = _both(_TANH, _LIBM_TANH, [np.nan])
    assert np.isnan(nan_fast[0]) and np.isnan(nan_libm[0])


@pytest.mark.parametrize("kind, libm_kind", [(_SIN, _LIBM_SIN), (_COS, _LIBM_COS)])
def test_sin_cos_fast_are_within_their_bound_of_libm_everywhere(kind, libm_kind):
    rng = np.random.default_rng(1)
    big = vecmath.REDUCE_MAX
    n = np.arange(-int(big / (math.pi / 2)), int(big / (math.pi / 2)) + 1, 97)
    near = np.longdouble(n) * (np.arctan(np.longdouble(1.0)) * 2)  # next to n pi/2 (to 1e-19)
    near = near.astype(float)
    x = np.concatenate([
        np.linspace(-20.0, 20.0, 1_000_001),                  # tilt and a few turns of yaw
        rng.uniform(-big, big, 500_000),                      # the yaw of a long spin
        near, np.nextafter(near, np.inf), np.nextafter(near, -np.inf),
        np.exp(rng.uniform(-745.0, 709.0, 100_000)),          # every magnitude (libm beyond)
        [0.0, np.nextafter(0.0, 1.0), np.pi / 4, np.nextafter(big, 0.0), big, 1e300,
         np.finfo(float).max, np.inf],
    ])
    x = np.concatenate([x, -x])
    fast, libm = _both(kind, libm_kind, x)
    worst = _ulps(fast, libm)
    assert worst.max() <= vecmath.TRIG_ULPS, x[np.argmax(worst)]
    # the vectorising form (no branch to libm) is the same function below REDUCE_MAX, and
    # sincos_fast (the lone rollout's pairs) gives sin_fast's and cos_fast's bits
    inside = np.abs(x) < big
    reduced, _ = _both(kind + 2, libm_kind, x[inside])
    assert np.array_equal(reduced, fast[inside])
    pair, _ = _both(8 if kind == _SIN else 9, libm_kind, x)
    assert np.array_equal(pair, fast, equal_nan=True)
    # below SMALL_MAX the reduction is the identity: sincos_small (the lanes' loop when no
    # angle of a block is larger, no reduction) gives the bits of the reduced form, -0.0 too
    edge = np.nextafter(vecmath.SMALL_MAX, 0.0)
    small = np.concatenate([x[np.abs(x) < vecmath.SMALL_MAX], np.linspace(-edge, edge, 500_001),
                            [edge, -edge, 0.0, -0.0]])
    assert vecmath.SMALL_MAX < math.pi / 4 and small.size > 600_000
    unreduced, _ = _both(10 if kind == _SIN else 11, libm_kind, small)
    reduced, _ = _both(kind + 2, libm_kind, small)
    assert np.array_equal(unreduced, reduced)
    assert np.array_equal(np.signbit(unreduced), np.signbit(reduced))
    nan_fast, _ = _both(kind, libm_kind, [np.nan])
    assert np.isnan(nan_fast[0])


def test_exact_is_the_default_math_mode_everywhere():
    """simulate_fast, simulate_batch and the sweep backend default to exact mode, and the exact
    kernel module calls libm only (none of vecmath's functions)."""
    for fn in (simulate_fast, simulate_batch, sweep_backend):
        assert inspect.signature(fn).parameters["math_mode"].default == "exact"
    from ballbot.fastsim.batch import controller_law, fast_controller
    from ballbot.fastsim.compiled import kernel_source
    from ballbot.models.threed import Ballbot3D
    from ballbot.robotfile import load_robot

    robot = load_robot("pham-ball-segway")
    plant = Ballbot3D(robot)
    from ballbot.controllers.registry import make_controller

    law = controller_law(fast_controller(make_controller(robot, "lqr", dt=0.01), robot))[0]
    exact = kernel_source(plant.options, law, key="k")
    assert exact == kernel_source(plant.options, law, key="k", math_mode="exact")
    fast = kernel_source(plant.options, law, key="k", math_mode="fast")
    for name in ("sin_fast", "cos_fast", "tanh_fast", "sincos_small", "sincos_reduced",
                 "SMALL_MAX", "vecmath"):
        assert name not in exact
        assert name in fast
    # in fast mode the model functions call libm only in the lanes' fix-up for huge angles:
    # every libm call stands right under an `if not abs(...) < REDUCE_MAX:`
    model = fast[fast.index("def rhs_one"):fast.index("def external_jacobians")]
    guard = None
    calls = 0
    for line in model.splitlines():
        depth = len(line) - len(line.lstrip())
        if guard is not None and depth <= guard:
            guard = None
        if line.strip().startswith("if not abs(") and "< REDUCE_MAX:" in line:
            guard = depth
        elif any(f" {f}(" in line for f in ("sin", "cos", "tanh")):
            assert guard is not None, line
            calls += 1
    assert calls == 8  # the 3 angles reduced, and the yaw alone (the tilts small)


def test_unknown_math_mode_is_one_line_error():
    from ballbot.models.threed import Ballbot3D
    from ballbot.robotfile import load_robot

    robot = load_robot("pham-ball-segway")
    with pytest.raises(BallbotInputError, match="math_mode 'vector' is not known"):
        simulate_batch(Ballbot3D(robot), None, x0=np.zeros(10), t_final=1.0, math_mode="vector")


def test_sweeps_can_choose_the_fast_math_mode():
    from ballbot.sweep import backend_names, resolve_backend

    assert "fast-vecmath" in backend_names()
    assert resolve_backend("fast-vecmath") == "fast-vecmath"
    assert resolve_backend("auto") == "fast"  # the default stays exact


@pytest.mark.slow  # compiles the fast-mode kernel (about a minute)
def test_fast_mode_rollouts_stay_next_to_exact_and_blocks_equal_single_runs():
    """Fast mode: a block of lanes and the single runs agree bitwise (the same functions in
    vector and scalar code), and the trajectories stay within 3e-14 of exact mode over 5 s of
    Pham's robot with friction from random tilts and yaws beyond +-pi (observed 3.0e-15)."""
    from ballbot.controllers.registry import make_controller
    from ballbot.models.threed import Ballbot3D
    from ballbot.params import Friction
    from ballbot.robotfile import load_robot

    pham = load_robot("pham-ball-segway")
    rough = dataclasses.replace(pham, friction=Friction(
        ball_ground_viscous=0.5, ball_ground_coulomb=1.0, ball_body_viscous=0.1,
        ball_body_coulomb=0.05, smoothing_velocity=0.01))
    plant = Ballbot3D(rough)
    ctrl = make_controller(rough, "pham-double-loop", dt=0.015)
    rng = np.random.default_rng(4)
    n = 18  # a block of 16 and two lone runs
    x0 = np.zeros((n, 10))
    x0[:, 2:4] = rng.uniform(-0.1, 0.1, (n, 2))
    x0[:, 4] = rng.uniform(-20.0, 20.0, n)
    kw = dict(x0=x0, t_final=5.0, record=True)
    fast = simulate_batch(plant, ctrl, math_mode="fast", **kw)
    exact = simulate_batch(plant, ctrl, **kw)
    assert fast.settings["math_mode"] == "fast" and exact.settings["math_mode"] == "exact"
    assert list(fast.status_names) == list(exact.status_names)
    assert np.max(np.abs(fast.states - exact.states)) < 3e-14
    assert not np.array_equal(fast.states, exact.states)  # the mode changes the bits
    for i in (0, 15, 17):
        single = simulate_fast(plant, ctrl, x0=x0[i], t_final=5.0, math_mode="fast")
        np.testing.assert_array_equal(fast.result(i).states, single.states)


@pytest.mark.slow  # compiles the fast-mode kernel with the sensor path (about a minute)
def test_fast_mode_blocks_with_sensors_equal_single_runs():
    """Fast mode with encoders and noise: the block's wheel speeds (drive_lanes, on the sines and
    cosines rhs_lanes left in its scratch) and the lone runs' (drive_jacobian, vecmath's scalar
    functions) agree bitwise."""
    from ballbot.controllers.registry import make_controller
    from ballbot.models.threed import Ballbot3D
    from ballbot.robotfile import load_robot
    from ballbot.sensors import SensorModel

    pham = load_robot("pham-ball-segway")
    plant = Ballbot3D(pham)
    ctrl = make_controller(pham, "pham-double-loop", dt=0.015)
    sensors = SensorModel(imu_angle_noise=math.radians(0.05), imu_rate_noise=math.radians(0.2),
                          encoder_counts_per_rev=4000, wheel_speed="difference")
    rng = np.random.default_rng(5)
    n = 17
    x0 = np.zeros((n, 10))
    x0[:, 2:4] = rng.uniform(-0.05, 0.05, (n, 2))
    x0[:, 4] = rng.uniform(-4.0, 4.0, n)
    kw = dict(t_final=2.0, sensors=sensors, delay_steps=1, math_mode="fast")
    batch = simulate_batch(plant, ctrl, x0=x0, seed=list(range(n)), record=True, **kw)
    assert set(batch.status_names) == {"ok"}
    for i in (0, 9, 16):
        single = simulate_fast(plant, ctrl, x0=x0[i], seed=i, **kw)
        np.testing.assert_array_equal(batch.result(i).states, single.states)
        np.testing.assert_array_equal(batch.result(i).signals["x_meas"],
                                      single.signals["x_meas"])


@pytest.mark.slow  # compiles the fast model block's rhs_lanes and rhs_one (about 15 s)
def test_fast_lanes_equal_rhs_one_on_every_path_of_the_angles(module_from_text):
    """Fast mode's rhs_lanes picks per block how it computes the angles' sines and cosines (no
    reduction when all are below SMALL_MAX, the yaw alone reduced, all reduced, libm beyond
    REDUCE_MAX and for NaN); rhs_one picks per value. Every path gives each lane rhs_one's bits."""
    from ballbot.fastsim import model_source as ms
    from ballbot.fastsim.compiled import LANES
    from ballbot.models.threed import Ballbot3D
    from ballbot.params import Friction
    from ballbot.robotfile import load_robot

    rough = dataclasses.replace(load_robot("pham-ball-segway"), friction=Friction(
        ball_ground_viscous=0.5, ball_ground_coulomb=1.0, ball_body_viscous=0.1,
        ball_body_coulomb=0.05, smoothing_velocity=0.01))
    plant = Ballbot3D(rough)
    opts = plant.options
    src = ms.model_block(opts, LANES, ms.model_module_text(opts), "fast")
    k = module_from_text("fast_block", "from math import cos, sin, sqrt, tan, tanh\n"
                         "from numba import njit\n" + ms.FAST_IMPORT + "\n" + src)
    px = np.empty(k.N_PX)
    k.prepare_parameters(np.ascontiguousarray(plant.parameters, dtype=float), px)
    pl = np.repeat(px, LANES)
    rng = np.random.default_rng(6)
    n_x = opts.n_x
    cases = {"all small": (0.05, 0.3), "yaw reduced": (0.05, 20.0), "all reduced": (2.0, 20.0)}
    for name, (tilt, yaw) in cases.items():
        for huge in (False, True):
            x = np.zeros((LANES, n_x))
            x[:, 2:4] = rng.uniform(-tilt, tilt, (LANES, 2))
            x[:, 4] = rng.uniform(-yaw, yaw, LANES)
            x[:, 5:] = rng.normal(size=(LANES, n_x - 5)) * 0.05
            if name == "all reduced":
                x[0, 2] = 1.5  # at least one tilt beyond SMALL_MAX
            if huge:  # the libm fix-up: beyond REDUCE_MAX, and NaN
                x[1, 4], x[2, 3] = 3.0e7, np.nan
            dx = np.empty(n_x * LANES)
            k.rhs_lanes(np.ascontiguousarray(x.T.ravel()), np.zeros(3 * LANES),
                        np.zeros(opts.n_q * LANES), pl, dx, np.zeros(k.W_ROWS * LANES))
            for j in range(LANES):
                one = np.empty(n_x)
                k.rhs_one(np.ascontiguousarray(x[j]), np.zeros(3), np.zeros(opts.n_q), px, one)
                np.testing.assert_array_equal(dx.reshape(n_x, LANES)[:, j], one,
                                              err_msg=f"{name}, huge={huge}, lane {j}")
