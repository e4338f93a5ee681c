"""The result of one simulation, in the spirit of python-control's ``TimeResponseData``.

Rows are the recording instants: every controller sample ``t_k = k * dt`` that the run reached,
plus the final time ``t_end`` (the end time, or the instant the run stopped). Row ``i`` holds the
state at ``time[i]``, the torques applied on ``[time[i], time[i + 1])`` (the last row repeats the
torques held up to ``t_end``), the reference sampled at ``time[i]`` and the controller's internal
signals of the sample that produced those torques.

All values are SI (m, rad, s, N m); plots convert angles to degrees, files keep SI.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ballbot.models.states import STATE_NAMES, STATE_UNITS, state_index
from ballbot.simulation.grid import STATUSES  # defined with the grid: shared by both loops

REFERENCE_NAMES: tuple[str, ...] = ("x_ref", "y_ref", "vx_ref", "vy_ref", "psi_ref",
                                    "psi_rate_ref")
REFERENCE_UNITS: tuple[str, ...] = ("m", "m", "m/s", "m/s", "rad", "rad/s")

COMMAND_SUFFIX = "_cmd"
"""Suffix of the columns holding the controller's torques before saturation."""


def tilt_angle(phi: np.ndarray | float, theta: np.ndarray | float) -> np.ndarray:
    """Angle between the body axis and the vertical, ``arccos(cos(phi) cos(theta))`` [rad].

    With R = Rz(psi) Ry(theta) Rx(phi) the body z axis in world axes is
    ``[cos(phi) sin(theta), -sin(phi), cos(phi) cos(theta)]``, whose z component is the cosine of
    the tilt; yaw does not change it.
    """
    c = np.cos(phi) * np.cos(theta)
    return np.arccos(np.clip(c, -1.0, 1.0))


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)  # a copy
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class SimResult:
    """Time series and outcome of one simulation.

    Attributes
    ----------
    time : ndarray, shape (N,)
        Recording instants [s].
    states : ndarray, shape (N, 10)
        State at each instant, in the order of :attr:`state_names`.
    inputs : ndarray, shape (N, n_u)
        Applied (saturated) actuator torques [N m].
    commanded_inputs : ndarray, shape (N, n_u)
        Torques the controller returned, before the simulation's torque limit [N m]. A
        controller with a limit of its own (``settings["controller_torque_limit_Nm"]``)
        has clipped them already: its unclipped demand is not here.
    references : ndarray, shape (N, 6)
        ``[x_ref, y_ref, vx_ref, vy_ref, psi_ref, psi_rate_ref]`` [m, m, m/s, m/s, rad, rad/s].
    signals : dict of str to ndarray, shape (N,)
        The controller's internal signals (see ``Controller.signals``).
    signal_units : dict of str to str
        Unit of each controller signal.
    status : str
        One of :data:`STATUSES`.
    t_end : float
        Time the run ended [s] (``t_final`` when ``status == "ok"``).
    reason : str
        Why the run ended, one line.
    plant_name, robot_name, controller_name, reference_name : str
        What was simulated.
    input_names, input_units : tuple of str
        Names and units of the actuator torques (from the plant).
    state_names, state_units : tuple of str
        Names and units of the states.
    settings : dict
        Simulation settings (sample period, integrator, tolerances, limits) for reports.
    disturbances : tuple of dict
        Descriptions of the disturbances applied.
    imu_samples : dict of str to ndarray, shape (K,)
        A run with raw sensors (``imu`` + ``estimator``): every IMU sample, which may be more
        often than the rows: ``t`` [s], the raw reading (:func:`ballbot.imu.raw_reading_names`),
        ``tau_i`` (the torque demand held from the sample on) [N m], ``v_i`` (voltages, with
        motor drivers) [V] and the true state (state names) just before the sample; the
        columns of a run log (``docs/log-file.md``). Empty for other runs.
    """

    time: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    commanded_inputs: np.ndarray
    references: np.ndarray
    status: str
    t_end: float
    reason: str
    plant_name: str
    robot_name: str
    input_names: tuple[str, ...]
    input_units: tuple[str, ...]
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    signal_units: dict[str, str] = field(default_factory=dict)
    controller_name: str = ""
    reference_name: str = ""
    state_names: tuple[str, ...] = STATE_NAMES
    state_units: tuple[str, ...] = STATE_UNITS
    settings: dict[str, Any] = field(default_factory=dict)
    disturbances: tuple[dict[str, Any], ...] = ()
    imu_samples: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        time = _readonly(self.time)
        n = time.shape[0]
        if time.ndim != 1 or n < 1:
            raise ValueError(f"time must have shape (N,) with N >= 1, got {time.shape}")
        states = _readonly(self.states)
        if states.shape != (n, len(self.state_names)):
            raise ValueError(f"states must have shape ({n}, {len(self.state_names)}), "
                             f"got {states.shape}")
        n_u = len(self.input_names)
        inputs = _readonly(self.inputs)
        commanded = _readonly(self.commanded_inputs)
        for what, arr in (("inputs", inputs), ("commanded_inputs", commanded)):
            if arr.shape != (n, n_u):
                raise ValueError(f"{what} must have shape ({n}, {n_u}), got {arr.shape}")
        references = _readonly(self.references)
        if references.shape != (n, len(REFERENCE_NAMES)):
            raise ValueError(f"references must have shape ({n}, {len(REFERENCE_NAMES)}), "
                             f"got {references.shape}")
        signals = {}
        for key, values in self.signals.items():
            arr = _readonly(values)
            if arr.shape != (n,):
                raise ValueError(f"signal '{key}' must have shape ({n},), got {arr.shape}")
            signals[key] = arr
        samples = {key: _readonly(v) for key, v in self.imu_samples.items()}
        if len({a.shape for a in samples.values()}) > 1 or any(
                a.ndim != 1 for a in samples.values()):
            raise ValueError("imu_samples must be 1-D arrays of one length")
        object.__setattr__(self, "imu_samples", samples)
        if self.status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {self.status!r}")
        if len(self.input_units) != n_u or len(self.state_units) != len(self.state_names):
            raise ValueError("names and units must have the same lengths")
        object.__setattr__(self, "time", time)
        object.__setattr__(self, "states", states)
        object.__setattr__(self, "inputs", inputs)
        object.__setattr__(self, "commanded_inputs", commanded)
        object.__setattr__(self, "references", references)
        object.__setattr__(self, "signals", signals)
        object.__setattr__(
            self, "signal_units", {k: self.signal_units.get(k, "") for k in signals}
        )
        object.__setattr__(self, "t_end", float(self.t_end))
        object.__setattr__(self, "input_names", tuple(self.input_names))
        object.__setattr__(self, "input_units", tuple(self.input_units))
        object.__setattr__(self, "state_names", tuple(self.state_names))
        object.__setattr__(self, "state_units", tuple(self.state_units))
        object.__setattr__(self, "disturbances", tuple(self.disturbances))
        names = self.names()
        if len(set(names)) != len(names):
            dup = sorted({x for x in names if names.count(x) > 1})
            raise ValueError(f"signal names must be unique, duplicated: {', '.join(dup)}")

    # ----------------------------------------------------------------- outcome
    @property
    def ok(self) -> bool:
        """Whether the run reached its final time (``status == "ok"``)."""
        return self.status == "ok"

    @property
    def n_samples(self) -> int:
        """Number of recorded rows N."""
        return int(self.time.shape[0])

    @property
    def final_state(self) -> np.ndarray:
        """State at ``t_end``, shape (10,)."""
        return self.states[-1]

    # ----------------------------------------------------------------- lookup
    def names(self) -> list[str]:
        """Every name accepted by :meth:`signal`, in column order."""
        return [name for name, _, _ in self._column_specs()]

    def state(self, name: str) -> np.ndarray:
        """One state over time, shape (N,); e.g. ``result.state("theta")``."""
        if tuple(self.state_names) == STATE_NAMES:
            return self.states[:, state_index(name)]
        try:
            return self.states[:, self.state_names.index(name)]
        except ValueError:
            raise KeyError(
                f"unknown state '{name}' (states: {', '.join(self.state_names)})"
            ) from None

    def input(self, name: str) -> np.ndarray:
        """One applied actuator torque over time, shape (N,) [N m]."""
        try:
            return self.inputs[:, self.input_names.index(name)]
        except ValueError:
            raise KeyError(
                f"unknown input '{name}' (inputs: {', '.join(self.input_names)})"
            ) from None

    def reference(self, name: str) -> np.ndarray:
        """One reference column over time, shape (N,); names in :data:`REFERENCE_NAMES`."""
        try:
            return self.references[:, REFERENCE_NAMES.index(name)]
        except ValueError:
            raise KeyError(
                f"unknown reference '{name}' (references: {', '.join(REFERENCE_NAMES)})"
            ) from None

    def signal(self, name: str) -> np.ndarray:
        """Any recorded signal by name, shape (N,).

        Accepts ``t``, ``tilt``, the state names, the input names, the input names with the
        suffix ``_cmd`` (torques before saturation), the reference names and the controller's
        signal names; see :meth:`names`.
        """
        for col_name, _, get in self._column_specs():
            if col_name == name:
                return get()
        raise KeyError(f"unknown signal '{name}' (signals: {', '.join(self.names())})")

    def unit(self, name: str) -> str:
        """Unit of a signal accepted by :meth:`signal`."""
        for col_name, unit, _ in self._column_specs():
            if col_name == name:
                return unit
        raise KeyError(f"unknown signal '{name}' (signals: {', '.join(self.names())})")

    # ----------------------------------------------------------------- derived
    def tilt(self) -> np.ndarray:
        """Tilt of the body from the vertical, ``arccos(cos(phi) cos(theta))``, shape (N,) [rad]."""
        return tilt_angle(self.state("phi"), self.state("theta"))

    def position(self) -> np.ndarray:
        """Ball centre (x, y), shape (N, 2) [m]."""
        return np.column_stack([self.state("x"), self.state("y")])

    def reference_position(self) -> np.ndarray:
        """Reference (x_ref, y_ref), shape (N, 2) [m]."""
        return self.references[:, :2]

    # ----------------------------------------------------------------- export
    def _column_specs(self) -> list[tuple[str, str, Any]]:
        specs: list[tuple[str, str, Any]] = [("t", "s", lambda: self.time)]
        for i, (n, u) in enumerate(zip(self.state_names, self.state_units, strict=True)):
            specs.append((n, u, lambda i=i: self.states[:, i]))
        specs.append(("tilt", "rad", self.tilt))
        for i, (n, u) in enumerate(zip(self.input_names, self.input_units, strict=True)):
            specs.append((n, u, lambda i=i: self.inputs[:, i]))
        for i, (n, u) in enumerate(zip(self.input_names, self.input_units, strict=True)):
            specs.append((n + COMMAND_SUFFIX, u, lambda i=i: self.commanded_inputs[:, i]))
        for i, (n, u) in enumerate(zip(REFERENCE_NAMES, REFERENCE_UNITS, strict=True)):
            specs.append((n, u, lambda i=i: self.references[:, i]))
        for n, arr in self.signals.items():
            specs.append((n, self.signal_units.get(n, ""), lambda arr=arr: arr))
        return specs

    def columns(self) -> list[tuple[str, str, np.ndarray]]:
        """Every signal as ``(name, unit, values)``, values of shape (N,), for files.

        Order: ``t``; the states; ``tilt``; the applied torques; the commanded torques
        (``<input>_cmd``); the references; the controller's signals.
        """
        return [(name, unit, get()) for name, unit, get in self._column_specs()]

    def to_pandas(self) -> Any:
        """The columns as a ``pandas.DataFrame`` indexed by time (needs pandas).

        Column labels are ``"name [unit]"``; raises ``ImportError`` without pandas.
        """
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("SimResult.to_pandas needs pandas (pip install pandas)") from exc
        cols = self.columns()
        data = {f"{n} [{u or '-'}]": v for n, u, v in cols[1:]}
        return pd.DataFrame(data, index=pd.Index(self.time, name="t [s]"))

    def __repr__(self) -> str:
        return (
            f"SimResult(plant={self.plant_name!r}, robot={self.robot_name!r}, "
            f"controller={self.controller_name!r}, status={self.status!r}, "
            f"t_end={self.t_end:.6g} s, N={self.n_samples}, reason={self.reason!r})"
        )

