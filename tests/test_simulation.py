"""Tests of the simulation engine against small toy plants with known answers.

The toy plants implement the :class:`ballbot.models.base.Plant` protocol over the package's
10-state layout, so these tests do not depend on the real ballbot models.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from ballbot.controllers.base import ReferenceSample
from ballbot.controllers.lti import ZeroController
from ballbot.errors import BallbotInputError
from ballbot.models.planar import PlanarPlant
from ballbot.models.states import STATE, STATE_NAMES, actuator_signals
from ballbot.simulation import (
    ForceImpulse,
    Hold,
    Ramp,
    SimResult,
    Step,
    TorquePulse,
    Waypoints,
    simulate,
    tilt_angle,
)

# --------------------------------------------------------------------------- toy plants


class LinearToy:
    """Uncoupled mass-spring-dampers: m_i qdd_i = -k_i q_i - c_i qd_i + (B u)_i + q_ext_i.

    With zero stiffness and damping this is a free mass (a frictionless ball): the momentum
    change equals the impulse of the applied forces.
    """

    name = "toy-linear"
    state = STATE
    inputs = actuator_signals(3, direct=True)
    robot = SimpleNamespace(name="toy")

    def __init__(self, mass=(2.0, 3.0, 0.5, 0.7, 0.4), stiffness=(0.0,) * 5,
                 damping=(0.0,) * 5) -> None:
        self.m = np.array(mass, dtype=float)
        self.k = np.array(stiffness, dtype=float)
        self.c = np.array(damping, dtype=float)
        # u -> generalised force: T_x drives x and phi, T_y drives y and theta, T_z drives psi.
        self.b = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.5, 0.0, 0.0],
                           [0.0, -0.5, 0.0], [0.0, 0.0, 1.0]])

    def dynamics(self, t, x, u, q_ext=None):
        q, qd = x[:5], x[5:]
        f = self.b @ u - self.k * q - self.c * qd
        if q_ext is not None:
            f = f + q_ext
        return np.concatenate([qd, f / self.m])

    def external_generalized_force(self, x, force, height, torque):
        return np.array([force[0], force[1], -height * force[1] + torque[0],
                         height * force[0] + torque[1], torque[2]])

    def energy(self, x):
        q, qd = x[:5], x[5:]
        return float(0.5 * np.sum(self.m * qd**2 + self.k * q**2))

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time (A, B) of x_dot = A x + B u."""
        a = np.zeros((10, 10))
        a[:5, 5:] = np.eye(5)
        a[5:, :5] = np.diag(-self.k / self.m)
        a[5:, 5:] = np.diag(-self.c / self.m)
        b = np.zeros((10, 3))
        b[5:] = self.b / self.m[:, None]
        return a, b


class PendulumToy:
    """Two pendulums in phi and theta (inverted for sign=+1), with a cart-like x, y coupling."""

    name = "toy-pendulum"
    state = STATE
    inputs = actuator_signals(3, direct=True)
    robot = SimpleNamespace(name="toy")

    def __init__(self, sign: float = 1.0, g_over_l: float = 9.81 / 0.5) -> None:
        self.sign = sign
        self.g_l = g_over_l

    def dynamics(self, t, x, u, q_ext=None):
        q, qd = x[:5], x[5:]
        f = np.array([0.0, 0.0, u[0], u[1], u[2]])
        if q_ext is not None:
            f = f + q_ext
        phidd = self.sign * self.g_l * np.sin(q[2]) - 0.1 * qd[2] + f[2]
        thdd = self.sign * self.g_l * np.sin(q[3]) - 0.1 * qd[3] + f[3]
        xdd = 0.5 * (thdd * np.cos(q[3]) - qd[3] ** 2 * np.sin(q[3])) + f[0]
        ydd = -0.5 * (phidd * np.cos(q[2]) - qd[2] ** 2 * np.sin(q[2])) + f[1]
        return np.concatenate([qd, [xdd, ydd, phidd, thdd, f[4] - 0.2 * qd[4]]])

    def external_generalized_force(self, x, force, height, torque):
        return np.array([force[0], force[1], -height * force[1] + torque[0],
                         height * force[0] + torque[1], torque[2]])

    def energy(self, x):
        return 0.0


class BlowUpToy(LinearToy):
    """x_dot = x**3: finite-time blow-up at t = 1 / (2 x0**2)."""

    name = "toy-blowup"

    def dynamics(self, t, x, u, q_ext=None):
        dx = np.zeros(10)
        dx[0] = x[0] ** 3
        return dx


class NaNToy(LinearToy):
    """A free mass whose model returns NaN from ``t_bad`` on."""

    name = "toy-nan"
    t_bad = 0.0234

    def dynamics(self, t, x, u, q_ext=None):
        dx = super().dynamics(t, x, u, q_ext)
        return dx * np.nan if t >= self.t_bad else dx


class LinearFeedback:
    """u = v - K x at every sample, logging what it was given."""

    name = "linear-feedback"
    n_outputs = 3

    def __init__(self, k: np.ndarray, dt: float, v=(0.0, 0.0, 0.0)) -> None:
        self.k = np.asarray(k, dtype=float)
        self.v = np.asarray(v, dtype=float)
        self.dt = dt
        self.log: list[tuple[float, np.ndarray, ReferenceSample]] = []
        self.resets = 0
        self._last = np.zeros(3)

    def reset(self) -> None:
        self.resets += 1
        self.log.clear()

    def step(self, t, measurement, reference):
        self.log.append((t, measurement.copy(), reference))
        self._last = self.v - self.k @ measurement
        measurement[:] = 1e6  # must not reach the plant
        return self._last

    def signals(self):
        return {"u_norm": float(np.linalg.norm(self._last)), "x": 1.0}

    def signal_units(self):
        return {"u_norm": "N m", "x": "m"}


def _x0(**values: float) -> np.ndarray:
    x = np.zeros(10)
    for name, v in values.items():
        x[STATE_NAMES.index(name)] = v
    return x


def _zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation by the augmented matrix exponential."""
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    e = expm(big * h)
    return e[:n, :n], e[:n, n:]


# --------------------------------------------------------------------------- ZOH and timing


@pytest.mark.parametrize(
    ("integrator", "kwargs", "tol"),
    [
        ("rk45", {"rtol": 1e-11, "atol": 1e-13}, 1e-8),
        ("dop853", {"rtol": 1e-12, "atol": 1e-14}, 1e-9),
        ("lsoda", {"rtol": 1e-11, "atol": 1e-13}, 1e-7),
        ("rk4", {"rk4_substeps": 20}, 1e-8),
    ],
)
def test_zoh_matches_exact_discretisation(integrator, kwargs, tol):
    """State feedback under ZOH equals x_{k+1} = Ad x_k + Bd u_k of the exact discretisation.

    t_final is not a multiple of dt, so the shorter last interval is checked too.
    """
    plant = LinearToy(stiffness=(1.0, 2.0, 3.0, 1.5, 0.0), damping=(0.1, 0.0, 0.2, 0.3, 0.5))
    dt, t_final = 0.02, 0.53
    k = np.zeros((3, 10))
    k[0, 0], k[0, 5], k[1, 1], k[1, 6], k[2, 4], k[2, 9] = 2.0, 0.5, 1.0, 0.3, 0.8, 0.2
    ctrl = LinearFeedback(k, dt, v=(0.3, -0.2, 0.1))
    x0 = _x0(x=0.1, y=-0.2, phi=0.05, theta=-0.03, psi=0.2, x_dot=0.1)
    res = simulate(plant, ctrl, x0=x0, t_final=t_final, integrator=integrator,
                   fall_tilt=None, **kwargs)
    assert res.status == "ok"
    a, b = plant.matrices()
    ad, bd = _zoh(a, b, dt)
    expected = [x0]
    x = x0
    n_full = len(res.time) - 2  # rows: samples 0 .. n_full, then t_final
    for _ in range(n_full):
        u = ctrl.v - k @ x
        x = ad @ x + bd @ u
        expected.append(x)
    u = ctrl.v - k @ x
    ad_last, bd_last = _zoh(a, b, t_final - n_full * dt)
    expected.append(ad_last @ x + bd_last @ u)
    np.testing.assert_allclose(res.states, np.array(expected), rtol=0, atol=tol)
    np.testing.assert_allclose(res.inputs[:-1], [ctrl.v - k @ s for s in res.states[:-1]],
                               atol=1e-12)


def test_recording_grid_and_controller_calls():
    plant = LinearToy()
    ctrl = LinearFeedback(np.zeros((3, 10)), 0.01, v=(1.0, 0.0, 0.0))
    res = simulate(plant, ctrl, x0=np.zeros(10), t_final=0.105, reference=Ramp((1.0, 0.0), 2.0))
    expected_t = [k * 0.01 for k in range(11)] + [0.105]
    assert res.time.tolist() == expected_t
    assert ctrl.resets == 1
    assert [t for t, _, _ in ctrl.log] == expected_t[:-1]  # not called at t_final
    # the controller saw the true state at each sample (its scribbling did not leak back)
    np.testing.assert_array_equal(np.array([m for _, m, _ in ctrl.log]), res.states[:-1])
    np.testing.assert_array_equal(res.inputs[-1], res.inputs[-2])  # held to the end
    np.testing.assert_allclose(res.reference("x_ref"), np.minimum(2.0 * res.time, 1.0))
    np.testing.assert_allclose(res.reference("vx_ref")[:-1], 2.0)
    assert res.t_end == 0.105 and res.status == "ok" and res.ok
    res2 = simulate(plant, ctrl, x0=np.zeros(10), t_final=0.1)
    assert res2.time[-1] == 0.1 and len(res2.time) == 11


def test_controller_signals_recorded_with_units_and_clashes_renamed():
    res = simulate(LinearToy(), LinearFeedback(np.zeros((3, 10)), 0.01, v=(3.0, 4.0, 0.0)),
                   x0=np.zeros(10), t_final=0.05)
    np.testing.assert_allclose(res.signal("u_norm"), 5.0)
    assert res.signal_units["u_norm"] == "N m"
    assert "ctrl_x" in res.signals and res.unit("ctrl_x") == "m"  # 'x' is a state
    np.testing.assert_array_equal(res.signal("x"), res.states[:, 0])


def test_signal_lookup():
    res = simulate(PendulumToy(sign=-1.0), ZeroController(3, 0.01, np.array([0.5, 0.0, 0.0])),
                   x0=_x0(theta=0.1), t_final=0.1, reference=Hold((1.0, 2.0), yaw=0.3,
                                                                   yaw_rate=0.5))
    np.testing.assert_array_equal(res.signal("theta"), res.states[:, 3])
    np.testing.assert_array_equal(res.state("theta"), res.states[:, 3])
    np.testing.assert_array_equal(res.signal("T_x"), res.inputs[:, 0])
    np.testing.assert_array_equal(res.signal("T_x_cmd"), res.commanded_inputs[:, 0])
    np.testing.assert_allclose(res.signal("psi_ref"), 0.3 + 0.5 * res.time)
    np.testing.assert_allclose(res.signal("psi_rate_ref"), 0.5)
    np.testing.assert_allclose(res.signal("y_ref"), 2.0)
    np.testing.assert_allclose(res.signal("tilt"), tilt_angle(res.states[:, 2], res.states[:, 3]))
    assert res.unit("theta_dot") == "rad/s" and res.unit("t") == "s"
    assert res.names()[:3] == ["t", "x", "y"]
    with pytest.raises(KeyError, match="unknown signal 'nope'.*theta"):
        res.signal("nope")
    with pytest.raises(KeyError, match="unknown state"):
        res.state("T_x")
    cols = res.columns()
    assert [c[0] for c in cols] == res.names()
    assert all(v.shape == res.time.shape for _, _, v in cols)


def test_to_pandas():
    pytest.importorskip("pandas")
    res = simulate(LinearToy(), ZeroController(3, 0.01), x0=np.zeros(10), t_final=0.03)
    df = res.to_pandas()
    assert "theta [rad]" in df.columns and df.index.name == "t [s]"
    np.testing.assert_array_equal(df["x [m]"].to_numpy(), res.state("x"))


def test_result_is_read_only():
    res = simulate(LinearToy(), ZeroController(3, 0.01), x0=np.zeros(10), t_final=0.03)
    with pytest.raises(ValueError):
        res.states[0, 0] = 1.0


# --------------------------------------------------------------------------- disturbances


@pytest.mark.parametrize("integrator", ["rk45", "rk4"])
@pytest.mark.parametrize("dt", [0.01, 0.015])
def test_force_impulse_gives_its_momentum(integrator, dt):
    """Free mass: m * delta v = F * duration exactly, for a pulse off the sample grid."""
    plant = LinearToy()
    pulse = ForceImpulse(start=0.0123, duration=0.0371, force=(3.0, -2.0, 0.5), height=0.4)
    res = simulate(plant, ZeroController(3, dt), x0=np.zeros(10), t_final=0.2,
                   disturbances=[pulse], integrator=integrator)
    v_end = res.final_state[5:]
    impulse = pulse.impulse
    expected_q = np.array([impulse[0], impulse[1], -0.4 * impulse[1], 0.4 * impulse[0], 0.0])
    np.testing.assert_allclose(plant.m * v_end, expected_q, rtol=1e-12, atol=1e-14)
    # position: v(t) = (F/m) clip(t - start, 0, duration), integrated analytically
    t_f, s, d = 0.2, pulse.start, pulse.duration
    travel = 0.5 * d**2 + d * (t_f - s - d)
    np.testing.assert_allclose(res.final_state[0], 3.0 / plant.m[0] * travel, rtol=1e-11)


def test_torque_pulse_gives_its_angular_momentum():
    plant = LinearToy()
    pulse = TorquePulse(start=0.05, duration=0.01, torque=(0.0, 0.0, 5.5))
    res = simulate(plant, ZeroController(3, 0.015), x0=np.zeros(10), t_final=0.1,
                   disturbances=[pulse])
    assert plant.m[4] * res.state("psi_dot")[-1] == pytest.approx(5.5 * 0.01, rel=1e-12)
    # before the pulse nothing moves, after it the rate is constant
    before = res.time < 0.05
    assert np.all(res.state("psi_dot")[before] == 0.0)
    assert res.disturbances[0]["kind"] == "torque"


def test_disturbance_active_interval_is_half_open():
    p = ForceImpulse(1.0, 0.5, (1.0, 0.0, 0.0))
    assert p.active(1.0) and p.active(1.4999) and not p.active(1.5) and not p.active(0.999)
    assert p.end == 1.5


@pytest.mark.parametrize(
    "kwargs",
    [
        {"start": -1.0, "duration": 0.1, "force": (1, 0, 0)},
        {"start": 0.0, "duration": 0.0, "force": (1, 0, 0)},
        {"start": 0.0, "duration": math.inf, "force": (1, 0, 0)},
        {"start": 0.0, "duration": 0.1, "force": (1, 0)},
        {"start": 0.0, "duration": 0.1, "force": (1, math.nan, 0)},
        {"start": 0.0, "duration": 0.1, "force": (1, 0, 0), "height": math.nan},
        {"start": "soon", "duration": 0.1, "force": (1, 0, 0)},
    ],
)
def test_force_impulse_validation(kwargs):
    with pytest.raises(ValueError):
        ForceImpulse(**kwargs)


def test_torque_pulse_validation():
    with pytest.raises(ValueError, match="torque"):
        TorquePulse(0.0, 0.1, torque=(1.0, 2.0))
    with pytest.raises(ValueError, match="duration"):
        TorquePulse(0.0, -0.1, torque=(1.0, 2.0, 3.0))


# --------------------------------------------------------------------------- stopping


def _fall_time_reference(x0: np.ndarray, fall_tilt: float) -> float:
    plant = PendulumToy()

    def event(t, x):
        return np.cos(x[2]) * np.cos(x[3]) - np.cos(fall_tilt)

    event.terminal = True
    sol = solve_ivp(lambda t, x: plant.dynamics(t, x, np.zeros(3)), (0.0, 5.0), x0,
                    method="DOP853", rtol=1e-12, atol=1e-14, events=event)
    return float(sol.t_events[0][0])


@pytest.mark.parametrize("integrator", ["rk45", "dop853", "lsoda", "rk4"])
def test_fall_detected_at_the_right_time(integrator):
    x0 = _x0(theta=math.radians(2.0))
    res = simulate(PendulumToy(), ZeroController(3, 0.015), x0=x0, t_final=3.0,
                   integrator=integrator)
    assert res.status == "fell"
    assert "fall limit" in res.reason
    assert res.t_end == res.time[-1]
    assert res.tilt()[-1] == pytest.approx(math.radians(30.0), abs=1e-9)
    assert np.all(res.tilt()[:-1] < math.radians(30.0))
    assert res.t_end == pytest.approx(_fall_time_reference(x0, math.radians(30.0)), abs=1e-5)


def test_fall_uses_combined_tilt():
    x0 = _x0(phi=math.radians(2.0), theta=math.radians(2.0))
    res = simulate(PendulumToy(), ZeroController(3, 0.01), x0=x0, t_final=3.0,
                   fall_tilt=math.radians(20.0))
    assert res.status == "fell"
    phi, theta = res.state("phi")[-1], res.state("theta")[-1]
    assert math.acos(math.cos(phi) * math.cos(theta)) == pytest.approx(math.radians(20.0),
                                                                        abs=1e-9)
    assert max(abs(phi), abs(theta)) < math.radians(20.0)  # neither angle alone is at 20 deg
    assert res.t_end == pytest.approx(_fall_time_reference(x0, math.radians(20.0)), abs=1e-5)


def test_initial_state_beyond_fall_limit():
    res = simulate(PendulumToy(), ZeroController(3, 0.01), x0=_x0(theta=0.6), t_final=1.0)
    assert res.status == "fell" and res.t_end == 0.0 and res.n_samples == 1
    assert "initial state" in res.reason


def test_fall_detection_can_be_disabled():
    res = simulate(PendulumToy(), ZeroController(3, 0.01), x0=_x0(theta=0.05), t_final=1.5,
                   fall_tilt=None)
    assert res.status == "ok"
    assert np.max(res.tilt()) > math.radians(90.0)


@pytest.mark.parametrize("integrator", ["rk45", "rk4"])
def test_nan_derivative_is_diverged(integrator):
    res = simulate(NaNToy(), ZeroController(3, 0.01, np.array([1.0, 0.0, 0.0])),
                   x0=np.zeros(10), t_final=0.1, integrator=integrator)
    assert res.status == "diverged"
    assert "non-finite" in res.reason
    assert res.t_end <= NaNToy.t_bad and res.t_end == res.time[-1]
    assert np.all(np.isfinite(res.states))


def test_overflow_is_diverged_without_warnings():
    """x' = x^3 blows up at t = 0.005; big RK4 steps overflow to inf: 'diverged', no warning."""
    res = simulate(BlowUpToy(), ZeroController(3, 0.01), x0=_x0(x=10.0), t_final=0.1,
                   integrator="rk4", rk4_substeps=5, fall_tilt=None)
    assert res.status == "diverged"
    assert np.all(np.isfinite(res.states))


def test_integrator_failure_is_failed():
    """RK45 cannot step past the blow-up: 'failed', data up to just before t = 0.005 s."""
    res = simulate(BlowUpToy(), ZeroController(3, 0.01), x0=_x0(x=10.0), t_final=0.1,
                   fall_tilt=None)
    assert res.status == "failed"
    assert "rk45" in res.reason
    assert res.t_end == pytest.approx(0.005, abs=1e-6) and res.t_end <= 0.005 + 1e-8
    # the recorded data are correct up to the stop: x = x0 / sqrt(1 - 2 x0^2 t)
    t = res.time[:-1]
    np.testing.assert_allclose(res.state("x")[:-1], 10.0 / np.sqrt(1.0 - 200.0 * t), rtol=1e-6)


def test_non_finite_controller_output_is_failed():
    class Bad(ZeroController):
        def step(self, t, measurement, reference):
            return np.array([0.0, np.nan, 0.0]) if t > 0.025 else np.zeros(3)

    res = simulate(LinearToy(), Bad(3, 0.01), x0=np.zeros(10), t_final=0.1)
    assert res.status == "failed" and "controller" in res.reason
    assert res.t_end == pytest.approx(0.03)
    assert np.all(np.isfinite(res.inputs))


# --------------------------------------------------------------------------- saturation


def test_saturation_clips_and_the_plant_sees_the_clipped_torque():
    plant = LinearToy()
    ctrl = ZeroController(3, 0.01, np.array([5.0, -5.0, 1.0]))
    res = simulate(plant, ctrl, x0=np.zeros(10), t_final=0.1, torque_limit=2.0)
    np.testing.assert_array_equal(res.inputs, np.tile([2.0, -2.0, 1.0], (res.n_samples, 1)))
    np.testing.assert_array_equal(res.commanded_inputs[0], [5.0, -5.0, 1.0])
    expected_v = plant.b @ np.array([2.0, -2.0, 1.0]) * 0.1 / plant.m
    np.testing.assert_allclose(res.final_state[5:], expected_v, rtol=1e-12)
    per_actuator = simulate(plant, ctrl, x0=np.zeros(10), t_final=0.05,
                            torque_limit=[1.0, 3.0, 0.5])
    np.testing.assert_array_equal(per_actuator.inputs[0], [1.0, -3.0, 0.5])
    assert per_actuator.settings["torque_limit_Nm"] == [1.0, 3.0, 0.5]


@pytest.mark.parametrize("limit", [-1.0, [1.0, 2.0], [1.0, math.nan, 1.0], "big"])
def test_bad_torque_limit(limit):
    with pytest.raises(BallbotInputError, match="torque_limit"):
        simulate(LinearToy(), ZeroController(3, 0.01), x0=np.zeros(10), t_final=0.1,
                 torque_limit=limit)


# --------------------------------------------------------------------------- integrators


class _PD:
    name = "pd"
    n_outputs = 3

    def __init__(self, dt: float) -> None:
        self.dt = dt

    def reset(self) -> None:
        pass

    def step(self, t, x, reference):
        return np.array([-30 * x[2] - 5 * x[7], -30 * x[3] - 5 * x[8], 1.0 - 2 * x[9]])

    def signals(self):
        return {}

    def signal_units(self):
        return {}


def test_rk4_converges_with_fourth_order():
    """Halving the RK4 step divides the error against DOP853 at 1e-13 by ~16."""
    plant = PendulumToy()
    x0 = _x0(phi=0.3, theta=-0.4, theta_dot=1.0)
    common = {"x0": x0, "t_final": 1.0, "fall_tilt": None}
    ref = simulate(plant, _PD(0.05), integrator="dop853", rtol=1e-13, atol=1e-14, **common)
    errors = []
    for n in (2, 4, 8):
        res = simulate(plant, _PD(0.05), integrator="rk4", rk4_substeps=n, **common)
        errors.append(np.max(np.abs(res.states - ref.states)))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 13.0) & (ratios < 20.0)), ratios
    assert errors[-1] < 1e-8


def test_integrators_agree():
    plant = PendulumToy()
    x0 = _x0(phi=0.2, theta=0.1)
    results = {
        m: simulate(plant, _PD(0.02), x0=x0, t_final=1.0, integrator=m, rtol=1e-10, atol=1e-12)
        for m in ("rk45", "dop853", "lsoda")
    }
    results["rk4"] = simulate(plant, _PD(0.02), x0=x0, t_final=1.0, integrator="rk4")
    for m, res in results.items():
        np.testing.assert_allclose(res.states, results["dop853"].states, atol=1e-7, err_msg=m)


def test_determinism():
    def run() -> SimResult:
        return simulate(PendulumToy(sign=-1.0), _PD(0.015), x0=_x0(theta=0.1), t_final=1.0,
                        reference=Waypoints([(0, 0), (1, 0), (1, 1)], 0.5),
                        disturbances=[ForceImpulse(0.3, 0.05, (10.0, 2.0, 0.0), 0.5)])

    a, b = run(), run()
    for name in ("time", "states", "inputs", "commanded_inputs", "references"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert (a.status, a.t_end, a.reason) == (b.status, b.t_end, b.reason)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"x0": np.zeros(9)}, "x0"),
        ({"x0": np.full(10, np.nan)}, "x0"),
        ({"t_final": 0.0}, "t_final"),
        ({"t_final": math.inf}, "t_final"),
        ({"integrator": "euler"}, "integrator"),
        ({"integrator": "rk4", "rk4_substeps": 0}, "rk4_substeps"),
        ({"rtol": -1.0}, "rtol"),
        ({"fall_tilt": 0.0}, "fall_tilt"),
    ],
)
def test_bad_arguments(kwargs, match):
    args = {"x0": np.zeros(10), "t_final": 1.0} | kwargs
    with pytest.raises(BallbotInputError, match=match):
        simulate(LinearToy(), ZeroController(3, 0.01), **args)


def test_controller_output_count_must_match_plant():
    with pytest.raises(BallbotInputError, match="3 inputs"):
        simulate(LinearToy(), ZeroController(2, 0.01), x0=np.zeros(10), t_final=1.0)


def test_integrator_names_are_case_insensitive():
    res = simulate(LinearToy(), ZeroController(3, 0.01), x0=np.zeros(10), t_final=0.02,
                   integrator="DOP853")
    assert res.settings["integrator"] == "dop853"


# --------------------------------------------------------------------------- references


def test_hold_and_step():
    h = Hold((1.0, -2.0), yaw=0.5)
    s = h.sample(3.0)
    np.testing.assert_array_equal(s.position, [1.0, -2.0])
    np.testing.assert_array_equal(s.velocity, [0.0, 0.0])
    assert s.yaw == 0.5 and s.yaw_rate == 0.0
    st_ = Step((2.0, 1.0), time=1.0, start=(0.5, 0.5))
    np.testing.assert_array_equal(st_.sample(0.999).position, [0.5, 0.5])
    np.testing.assert_array_equal(st_.sample(1.0).position, [2.0, 1.0])
    assert Step((1.0, 1.0)).sample(0.0).position.tolist() == [1.0, 1.0]


def test_ramp():
    r = Ramp((3.0, 4.0), speed=0.5, start=(0.0, 0.0), t0=2.0)
    assert r.duration == pytest.approx(10.0) and r.t_arrival == pytest.approx(12.0)
    np.testing.assert_array_equal(r.sample(1.0).position, [0.0, 0.0])
    np.testing.assert_allclose(r.sample(7.0).position, [1.5, 2.0])
    np.testing.assert_allclose(r.sample(7.0).velocity, [0.3, 0.4])
    np.testing.assert_array_equal(r.sample(20.0).position, [3.0, 4.0])
    np.testing.assert_array_equal(r.sample(20.0).velocity, [0.0, 0.0])


def test_waypoints():
    w = Waypoints([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (1.0, 2.0)], speed=0.5)
    assert w.length == pytest.approx(3.0) and w.t_arrival == pytest.approx(6.0)
    np.testing.assert_allclose(w.sample(1.0).position, [0.5, 0.0])
    np.testing.assert_allclose(w.sample(1.0).velocity, [0.5, 0.0])
    np.testing.assert_allclose(w.sample(2.0).position, [1.0, 0.0])
    np.testing.assert_allclose(w.sample(4.0).position, [1.0, 1.0])
    np.testing.assert_allclose(w.sample(4.0).velocity, [0.0, 0.5])
    np.testing.assert_allclose(w.sample(9.0).position, [1.0, 2.0])
    np.testing.assert_allclose(Waypoints([(2.0, 3.0)], 1.0).sample(5.0).position, [2.0, 3.0])


_coord = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    start=st.tuples(_coord, _coord),
    target=st.tuples(_coord, _coord),
    speed=st.floats(0.01, 5.0),
    t=st.floats(-1.0, 100.0),
)
def test_ramp_moves_at_constant_speed_along_the_line(start, target, speed, t):
    r = Ramp(target, speed, start=start)
    p = r.sample(t).position
    length = math.dist(start, target)
    travelled = min(max(t, 0.0) * speed, length)
    assert math.dist(start, p) == pytest.approx(travelled, abs=1e-9)
    assert math.dist(p, target) == pytest.approx(length - travelled, abs=1e-9)
    v = np.linalg.norm(r.sample(t).velocity)
    assert v == pytest.approx(speed) or v == 0.0


@settings(max_examples=40, deadline=None)
@given(
    points=st.lists(st.tuples(_coord, _coord), min_size=1, max_size=6),
    speed=st.floats(0.05, 5.0),
    t=st.floats(0.0, 50.0),
    dt=st.floats(1e-3, 1.0),
)
def test_waypoints_speed_is_bounded(points, speed, t, dt):
    w = Waypoints(points, speed)
    step = np.linalg.norm(w.sample(t + dt).position - w.sample(t).position)
    assert step <= speed * dt * (1 + 1e-9) + 1e-9
    np.testing.assert_allclose(w.sample(w.t_arrival + 1.0).position, points[-1])


@pytest.mark.parametrize(
    "make",
    [
        lambda: Ramp((1.0, 0.0), speed=0.0),
        lambda: Ramp((1.0, 0.0), speed=-1.0),
        lambda: Ramp((1.0,), speed=1.0),
        lambda: Hold((math.nan, 0.0)),
        lambda: Step((1.0, 0.0), time=math.inf),
        lambda: Waypoints([], 1.0),
        lambda: Waypoints([(0.0, 0.0, 0.0)], 1.0),
        lambda: Hold(yaw_rate=math.inf),
    ],
)
def test_reference_validation(make):
    with pytest.raises(BallbotInputError):
        make()


# --------------------------------------------------------------------------- real plant

def test_planar_plant_falls_without_control():
    from ballbot.robotfile import load_robot

    plant = PlanarPlant(load_robot("pham-ball-segway"))
    n_u = len(plant.inputs)
    res = simulate(plant, ZeroController(n_u, 0.015), x0=_x0(theta=math.radians(2.0)),
                   t_final=10.0)
    assert res.status == "fell", res.reason
    assert res.tilt()[-1] == pytest.approx(math.radians(30.0), abs=1e-6)
    assert np.all(np.isfinite(res.states))

