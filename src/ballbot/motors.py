"""DC motor model: voltage to wheel torque and back (Pham et al. 2018, eq. 21-26).

Per motor, with the wheel speed psi_dot relative to the body [rad/s], gear ratio N (motor speed /
wheel speed), motor speed omega_m = N psi_dot, current i, applied voltage V:

    L di/dt = V - R i - k_e omega_m                         (eq. 21)
    tau_m   = k_t i - k_f omega_m        (motor shaft; rotor inertia neglected, eq. 22)
    tau     = N tau_m                    (torque at the wheel axle, ideal gearbox)

With L = 0 (no electrical time constant) i = (V - k_e omega_m) / R and

    tau = N [ (k_t / R) V - (k_f + k_t k_e / R) omega_m ].

Pham's eq. (23) prints the speed coefficient as (k_f - k_t k_e / R); viscous friction opposes
motion, so the sign of k_f there is a printing error (docs/errata.md D21); eq. (21)-(26) also
omit the gear ratio (D22).
"""

from __future__ import annotations

import numpy as np

from ballbot.params import Motor


class MotorModel:
    """Voltage, current and torque of the drive motors.

    Parameters
    ----------
    motor : Motor
        Motor constants and limits; the same motor drives every wheel.
    """

    def __init__(self, motor: Motor) -> None:
        self.motor = motor

    @property
    def has_inductance(self) -> bool:
        """Whether the electrical time constant L / R is modelled (L > 0)."""
        return self.motor.inductance > 0.0

    def _motor_speed(self, wheel_speed: np.ndarray) -> np.ndarray:
        return self.motor.gear_ratio * np.asarray(wheel_speed, dtype=float)

    def torque_from_current(self, current: np.ndarray, wheel_speed: np.ndarray) -> np.ndarray:
        """Wheel-axle torque [N m] from armature current [A] and wheel speed [rad/s]."""
        m = self.motor
        return m.gear_ratio * (m.torque_constant * np.asarray(current, dtype=float)
                               - m.viscous_friction * self._motor_speed(wheel_speed))

    def steady_current(self, voltage: np.ndarray, wheel_speed: np.ndarray) -> np.ndarray:
        """Armature current [A] with L = 0, clipped to the current limit."""
        m = self.motor
        i = (np.asarray(voltage, dtype=float) - m.back_emf_constant
             * self._motor_speed(wheel_speed)) / m.resistance
        return np.clip(i, -m.current_limit, m.current_limit)

    def current_derivative(
        self, current: np.ndarray, voltage: np.ndarray, wheel_speed: np.ndarray
    ) -> np.ndarray:
        """di/dt [A/s] of eq. (21); requires L > 0."""
        m = self.motor
        if not self.has_inductance:
            raise ValueError("motor inductance is 0: the current has no dynamics")
        return (np.asarray(voltage, dtype=float) - m.resistance * np.asarray(current, dtype=float)
                - m.back_emf_constant * self._motor_speed(wheel_speed)) / m.inductance

    def torque_from_voltage(self, voltage: np.ndarray, wheel_speed: np.ndarray) -> np.ndarray:
        """Wheel-axle torque [N m] from voltage [V] with L = 0, all limits applied.

        The voltage is clipped to the voltage limit, the current to the current limit and the
        torque to the torque limit.
        """
        v = self.saturate_voltage(voltage)
        tau = self.torque_from_current(self.steady_current(v, wheel_speed), wheel_speed)
        return self.saturate_torque(tau)

    def voltage_from_torque(self, torque: np.ndarray, wheel_speed: np.ndarray) -> np.ndarray:
        """Voltage [V] that produces a wheel-axle torque [N m] at a wheel speed, with L = 0.

        The inverse of :meth:`torque_from_voltage` before saturation; the result is not clipped
        (compare it with ``motor.voltage_limit`` to see whether the demand is feasible).
        """
        m = self.motor
        omega_m = self._motor_speed(wheel_speed)
        current = (np.asarray(torque, dtype=float) / m.gear_ratio
                   + m.viscous_friction * omega_m) / m.torque_constant
        return m.resistance * current + m.back_emf_constant * omega_m

    def saturate_voltage(self, voltage: np.ndarray) -> np.ndarray:
        """Voltage clipped to +-voltage_limit [V]."""
        lim = self.motor.voltage_limit
        return np.clip(np.asarray(voltage, dtype=float), -lim, lim)

    def saturate_torque(self, torque: np.ndarray) -> np.ndarray:
        """Wheel torque clipped to +-torque_limit [N m]."""
        lim = self.motor.torque_limit
        return np.clip(np.asarray(torque, dtype=float), -lim, lim)

    def stall_torque(self, voltage: float | None = None) -> float:
        """Wheel torque at zero speed [N m] for a voltage (default: the voltage limit)."""
        v = self.motor.voltage_limit if voltage is None else voltage
        return float(self.torque_from_current(self.steady_current(v, 0.0), 0.0))

    def no_load_wheel_speed(self, voltage: float | None = None) -> float:
        """Wheel speed at zero torque [rad/s] for a voltage (default: the voltage limit)."""
        m = self.motor
        v = m.voltage_limit if voltage is None else voltage
        omega_m = m.torque_constant * v / (m.torque_constant * m.back_emf_constant
                                           + m.viscous_friction * m.resistance)
        return omega_m / m.gear_ratio
