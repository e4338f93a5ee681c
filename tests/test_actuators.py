"""Motor drivers (ballbot.actuators): voltage commands, electrical dynamics, limits, backlash."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ballbot import metrics
from ballbot.actuators import ActuatorModel
from ballbot.controllers.registry import make_controller
from ballbot.errors import BallbotInputError
from ballbot.models.planar import PlanarPlant
from ballbot.motors import MotorModel
from ballbot.params import Motor
from ballbot.robotfile import load_robot
from ballbot.simulation import simulate

PHAM = load_robot("pham-ball-segway")
MOTOR = Motor(torque_constant=0.1, back_emf_constant=0.1, resistance=0.4, gear_ratio=20.0,
              viscous_friction=1e-4, voltage_limit=48.0, current_limit=30.0)


@pytest.fixture(scope="module")
def plant():
    return PlanarPlant(PHAM)


def _run(plant, actuators, *, t_final=2.0, tilt_deg=3.0, **kw):
    x0 = np.zeros(10)
    x0[2] = x0[3] = math.radians(tilt_deg)
    ctrl = make_controller(PHAM, "pham-double-loop", model="planar", dt=0.015)
    return simulate(plant, ctrl, x0=x0, t_final=t_final, actuators=actuators, **kw)


# --------------------------------------------------------------------------- static laws
def test_voltage_command_gives_the_torque_at_that_speed():
    act = ActuatorModel(MOTOR)
    tau = np.array([5.0, -12.0, 0.3])
    speed = np.array([1.5, -3.0, 0.0])
    demand, applied = act.voltage(tau, speed)
    np.testing.assert_array_equal(demand, applied)  # within the 48 V limit
    np.testing.assert_allclose(demand, MotorModel(MOTOR).voltage_from_torque(tau, speed))
    torque, current, deriv, limited = act.evaluate(applied, speed, act.initial_state(speed))
    np.testing.assert_allclose(torque, tau, rtol=1e-12)
    assert deriv.size == 0 and not limited
    np.testing.assert_allclose(current, (applied - 0.1 * 20 * speed) / 0.4)


def test_voltage_saturation_clips():
    act = ActuatorModel(replace(MOTOR, voltage_limit=12.0))
    demand, applied = act.voltage(np.array([80.0, -80.0, 1.0]), np.zeros(3))
    assert demand[0] > 12.0 and demand[1] < -12.0
    np.testing.assert_array_equal(applied, [12.0, -12.0, demand[2]])


def test_current_and_torque_limits():
    act = ActuatorModel(replace(MOTOR, torque_limit=50.0))
    torque, current, _, limited = act.evaluate(np.array([48.0, -48.0, 0.0]), np.zeros(3),
                                               np.zeros(0))
    np.testing.assert_array_equal(current, [30.0, -30.0, 0.0])
    # 30 A -> 20 * 0.1 * 30 = 60 N m, clipped to the 50 N m torque limit
    np.testing.assert_allclose(torque, [50.0, -50.0, 0.0])
    assert limited


def test_back_emf_opposes_the_wheel_speed():
    act = ActuatorModel(MOTOR)
    t0 = act.evaluate(np.full(3, 10.0), np.zeros(3), np.zeros(0))[0]
    t1 = act.evaluate(np.full(3, 10.0), np.full(3, 2.0), np.zeros(0))[0]
    # damping at the wheel: N^2 (k_f + k_t k_e / R) = 400 * (1e-4 + 0.025)
    np.testing.assert_allclose(t0 - t1, 2.0 * 400 * (1e-4 + 0.1 * 0.1 / 0.4))


# --------------------------------------------------------------------------- electrical dynamics
def test_electrical_dynamics_settle_to_the_L0_torque():
    L = 4e-3
    act = ActuatorModel(replace(MOTOR, inductance=L))
    tau_e = act.electrical_time_constant
    assert tau_e == pytest.approx(L / 0.4)
    v, speed = np.array([6.0, -3.0, 1.0]), np.array([0.5, 1.0, -2.0])

    def rhs(t, i):
        return act.evaluate(v, speed, i)[2]

    sol = solve_ivp(rhs, (0.0, 20 * tau_e), np.zeros(3), rtol=1e-10, atol=1e-12,
                    dense_output=True)
    steady = ActuatorModel(MOTOR).evaluate(v, speed, np.zeros(0))
    i_ss = steady[1]
    # first order: i(t) = i_ss (1 - exp(-t / tau_e)) from i(0) = 0
    np.testing.assert_allclose(sol.sol(tau_e), i_ss * (1 - math.exp(-1.0)), rtol=1e-7)
    torque_end = act.evaluate(v, speed, sol.y[:, -1])[0]
    np.testing.assert_allclose(torque_end, steady[0], rtol=1e-7)


def test_current_limit_holds_the_current_state():
    act = ActuatorModel(replace(MOTOR, inductance=1e-3))
    deriv = act.evaluate(np.full(3, 48.0), np.zeros(3), np.array([30.0, 29.0, -30.0]))[2]
    assert deriv[0] == 0.0 and deriv[1] > 0.0 and deriv[2] > 0.0


def test_simulation_with_inductance_approaches_L0(plant):
    ref = _run(plant, ActuatorModel(MOTOR), t_final=1.5)
    ind = _run(plant, ActuatorModel(replace(MOTOR, inductance=2e-4)), t_final=1.5)
    off = _run(plant, ActuatorModel(replace(MOTOR, inductance=2e-4), electrical_dynamics=False),
               t_final=1.5)
    assert ref.ok and ind.ok
    np.testing.assert_array_equal(off.states, ref.states)  # L ignored
    # tau_e = 0.5 ms << dt = 15 ms: the states differ little from the L = 0 run
    assert np.max(np.abs(ind.states - ref.states)[:, 2:4]) < math.radians(0.05)
    # the current starts at zero and lags the voltage
    assert ind.signal("current_1")[0] == 0.0


# --------------------------------------------------------------------------- in the loop
def test_results_record_voltages_and_currents(plant):
    res = _run(plant, ActuatorModel(MOTOR))
    for i in (1, 2, 3):
        assert res.unit(f"voltage_{i}") == "V" and res.unit(f"current_{i}") == "A"
        assert res.unit(f"wheel_speed_{i}") == "rad/s"
    assert res.settings["actuators"]["motor"]["voltage_limit"] == 48.0
    m = metrics.summary_metrics(res)
    assert m["max_motor_voltage_V"][0] == pytest.approx(
        max(np.abs(res.signal(f"voltage_{i}")).max() for i in (1, 2, 3)))
    assert m["voltage_saturation_fraction"][0] == 0.0
    assert m["saturation_fraction"][0] == 0.0  # torque differs from the command, no limit hit
    # the applied torque at a sample is the commanded one (L = 0, exact speed, no limit)
    np.testing.assert_allclose(res.inputs[:-1], res.commanded_inputs[:-1], rtol=1e-9,
                               atol=1e-9)


def test_low_voltage_limit_saturates_in_the_loop(plant):
    res = _run(plant, ActuatorModel(replace(MOTOR, voltage_limit=3.0)), t_final=3.0)
    v = np.column_stack([res.signal(f"voltage_{i}") for i in (1, 2, 3)])
    cmd = np.column_stack([res.signal(f"voltage_cmd_{i}") for i in (1, 2, 3)])
    assert np.abs(v).max() == pytest.approx(3.0)
    assert np.abs(cmd).max() > 3.0
    assert metrics.voltage_saturation_fraction(res) > 0.0
    assert metrics.saturation_fraction(res) >= metrics.voltage_saturation_fraction(res)


def test_electrical_energy_covers_the_mechanical_work(plant):
    res = _run(plant, ActuatorModel(MOTOR), t_final=3.0)
    e_el, e_mech = metrics.electrical_energy(res), metrics.control_energy(res)
    assert e_el > 0.0 and e_mech > 0.0
    # copper losses i^2 R come on top of the (net) mechanical work
    assert e_el > 0.5 * e_mech


# --------------------------------------------------------------------------- backlash
def test_backlash_dead_zone():
    b = math.radians(1.0)
    act = ActuatorModel(MOTOR, backlash=b, rotor_inertia=0.05, gear_stiffness=1e4,
                        gear_damping=10.0)
    assert act.n_states(3) == 6
    speeds = np.zeros(3)
    gap = np.array([0.4 * b, 0.6 * b, -0.6 * b])
    omega_m = np.array([0.0, 0.1, 0.0])
    tau, _, deriv, _ = act.evaluate(np.zeros(3), speeds, np.concatenate([gap, omega_m]))
    assert tau[0] == 0.0  # inside the gap
    assert tau[1] == pytest.approx(1e4 * 0.1 * b + 10.0 * 0.1)
    assert tau[2] == pytest.approx(-1e4 * 0.1 * b)
    np.testing.assert_allclose(deriv[:3], omega_m - speeds)
    # in contact, pulling apart fast: the contact cannot pull
    tau = act.evaluate(np.zeros(3), np.zeros(3),
                       np.array([0.51 * b, 0, 0, -10.0, 0, 0]))[0]
    assert tau[0] == 0.0


def test_backlash_runs_and_needs_a_rotor_inertia(plant):
    with pytest.raises(BallbotInputError, match="rotor_inertia"):
        ActuatorModel(MOTOR, backlash=0.01)
    act = ActuatorModel(MOTOR, backlash=math.radians(0.5), rotor_inertia=0.05)
    res = _run(plant, act, t_final=0.6)
    assert res.ok
    assert "gear_gap_1" in res.signals and res.unit("motor_speed_1") == "rad/s"


@pytest.mark.parametrize("kwargs", [
    {"backlash": -1.0}, {"gear_stiffness": math.inf}, {"rotor_inertia": "heavy"},
])
def test_bad_actuator_model(kwargs):
    with pytest.raises(BallbotInputError):
        ActuatorModel(MOTOR, **kwargs)
    with pytest.raises(BallbotInputError):
        ActuatorModel("motor")  # type: ignore[arg-type]


# --------------------------------------------------------------------------- scenario files
def _scenario(tmp_path, extra: str):
    from ballbot.scenarios import load_scenario

    path = tmp_path / "s.yaml"
    path.write_text("name: s\nrobot: pham-ball-segway\ncontroller:\n  kind: none\n"
                    "duration: 0.1\n" + extra)
    return load_scenario(str(path))


def test_scenario_actuators_section(tmp_path):
    sc = _scenario(tmp_path, "actuators:\n  motor:\n    torque_constant: 0.1\n"
                             "    back_emf_constant: 0.1\n    resistance: 0.4\n"
                             "    voltage_limit: 24\n  backlash_deg: 0.5\n"
                             "  rotor_inertia: 0.05\n")
    act = sc.actuators
    assert act.motor.voltage_limit == 24.0 and act.motor.current_limit == math.inf
    assert act.backlash == pytest.approx(math.radians(0.5))
    assert _scenario(tmp_path, "").actuators is None


@pytest.mark.parametrize("extra, match", [
    ("actuators: {}\n", "has no motor"),
    ("actuators:\n  motor:\n    torque_constant: 0.1\n", "back_emf_constant"),
    ("actuators:\n  motor: {torque_constant: 0.1, back_emf_constant: 0.1, resistance: 1}\n"
     "  electrical_dynamics: 1\n", "true or false"),
    ("actuators:\n  motor: {torque_constant: 0.1, back_emf_constant: 0.1, resistance: 1}\n"
     "  backlash_deg: 1.0\n", "rotor_inertia"),
])
def test_scenario_actuators_errors(tmp_path, extra, match):
    with pytest.raises(BallbotInputError, match=match):
        _scenario(tmp_path, extra)
