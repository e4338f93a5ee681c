"""How much work a scenario's run is, predicted before it starts, and the limit on it.

A run costs ``ceil(duration / sample_time)`` controller samples and some integrator steps
between them. The error-controlled explicit integrators (``rk45``, ``dop853``) cannot take a
step much longer than the fastest time constant of the ODE, however smooth the solution, so a
stiff mode (a motor's electrical time constant L/R, a stiff gear, a smoothed Coulomb friction,
a tiny inertia) sets their step count: about ``duration * rate / c`` with ``rate`` the largest
eigenvalue magnitude of the linearised ODE at upright and ``c`` the integrator's stability
bound on the negative real axis (about 3.3 for RK45, 6 for DOP853). ``lsoda`` switches to a
stiff method, ``rk4`` takes a fixed number of steps per sample.

A model whose mass matrix at upright is ill-conditioned (condition number beyond
:data:`MAX_CONDITION`, e.g. a wheel radius of a nanometre, whose reflected inertia is 1e16
times the body's) makes every integrator crawl too: its accelerations carry rounding noise of
the size of the solution, and the error control halves the step until it fits the noise.

``ballbot simulate`` and ``ballbot sweep`` refuse a run beyond :data:`MAX_SAMPLES` samples,
:data:`MAX_STEPS` predicted integrator steps or :data:`MAX_CONDITION` with one line saying how to
go on, unless given ``--force`` (docs/scenario-file.md, "Run size"). The prediction is an
estimate (the linearised ODE at upright, without saturation); it errs on the side of running.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError, one_line, short_path

MAX_SAMPLES = 500_000
"""Most controller samples of one run without ``--force``."""

MAX_STEPS = 2_000_000
"""Most predicted integrator steps of one run without ``--force``."""

MAX_CONDITION = 1e12
"""Largest condition number of the plant's mass matrix at upright without ``--force`` (beyond
it fewer than 4 of a double's 16 digits of the accelerations are left)."""

# Stability bound |h lambda| of the explicit error-controlled methods on the negative real axis
# (Hairer & Wanner, Solving ODEs II, fig. IV.2.1/IV.2.2: about 3.3 for Dormand-Prince 5(4),
# about 6 for DOP853).
_STABILITY = {"rk45": 3.3, "dop853": 6.0}
_RK4_SUBSTEPS = 15  # simulate()'s default rk4_substeps, which scenarios do not change


@dataclass(frozen=True)
class RunCost:
    """The predicted size of a run.

    Attributes
    ----------
    samples : int
        Controller samples, ``ceil(duration / sample_time)``.
    steps : float
        Predicted integrator steps (``inf`` when a rate overflows).
    rate : float
        Largest eigenvalue magnitude of the linearised ODE at upright [1/s] (``nan`` if it
        could not be computed).
    source : str
        What sets ``rate``, in words.
    condition : float
        Condition number of the plant's mass matrix at upright (``nan`` if unknown).
    """

    samples: int
    steps: float
    rate: float
    source: str
    condition: float = math.nan

    @property
    def within_limits(self) -> bool:
        """Whether the run is within :data:`MAX_SAMPLES`, :data:`MAX_STEPS` and
        :data:`MAX_CONDITION`."""
        return (self.samples <= MAX_SAMPLES and self.steps <= MAX_STEPS
                and not self.condition > MAX_CONDITION)


def sample_count(scenario: Any) -> int:
    """Controller samples of a run, ``ceil(duration / sample_time)`` (at most 1e18)."""
    ratio = float(scenario.duration) / float(scenario.sample_time)
    if not (math.isfinite(ratio) and ratio < 1e18):
        return 10**18
    return max(1, math.ceil(ratio - 1e-9))


def predict_run_cost(scenario: Any) -> RunCost:
    """Predict the controller samples and integrator steps of a scenario's run.

    Parameters
    ----------
    scenario : Scenario
        As from :func:`ballbot.scenarios.load_scenario`.

    Returns
    -------
    RunCost
    """
    samples = sample_count(scenario)
    method = scenario.integrator
    try:
        plant = _plant(scenario)
    except Exception:  # a model that cannot be built: the run itself reports it
        plant = None
    condition = mass_matrix_condition(plant)
    if method == "rk4":
        return RunCost(samples, float(samples) * _RK4_SUBSTEPS, math.nan, "", condition)
    if method not in _STABILITY:  # lsoda: stiff-capable, about a step per sample and more
        return RunCost(samples, float(samples), math.nan, "", condition)
    rate, source = fastest_rate(scenario, plant)
    stiff = float(scenario.duration) * rate / _STABILITY[method] if math.isfinite(rate) else (
        math.inf if rate == math.inf else 0.0)
    return RunCost(samples, float(samples) + stiff, rate, source, condition)


def _plant(scenario: Any) -> Any:
    from ballbot.models.factory import make_plant

    return make_plant(scenario.robot, scenario.model)


def mass_matrix_condition(plant: Any) -> float:
    """Condition number of a plant's mass matrix at upright (``nan`` if there is no plant, it
    has no mass matrix, or it cannot be computed)."""
    try:
        M = np.asarray(plant.mass_matrix(np.zeros(len(plant.state))), dtype=float)
        with np.errstate(all="ignore"):
            return float(np.linalg.cond(M)) if np.all(np.isfinite(M)) else math.inf
    except Exception:  # no mass matrix, or a model that cannot be built: no prediction
        return math.nan


def fastest_rate(scenario: Any, plant: Any = None) -> tuple[float, str]:
    """Largest eigenvalue magnitude [1/s] of the scenario's linearised ODE at upright, and what
    sets it: the plant (with the actuators' back-EMF damping) or the actuators' own states.

    Parameters
    ----------
    scenario : Scenario
    plant : Plant, optional
        The scenario's plant, if already built.

    Returns ``(nan, '')`` if the plant cannot be built or linearised (the run itself then
    reports what is wrong).
    """
    from ballbot.analysis.linearize import linearize
    from ballbot.sensors import wheel_speed_function

    try:
        plant = _plant(scenario) if plant is None else plant
        with np.errstate(all="ignore"):
            lin = linearize(plant)
            A, B = np.array(lin.A, dtype=float), np.array(lin.B, dtype=float)
            W = _jacobian(wheel_speed_function(plant), A.shape[0])
    except Exception:  # the run reports a model that cannot be built; no prediction here
        return math.nan, ""
    act = scenario.actuators
    rates: list[tuple[float, str]] = []
    with np.errstate(all="ignore"):
        M = A if act is None else _with_actuators(A, B, W, act, rates)
        try:
            eig = np.abs(np.linalg.eigvals(M)) if np.all(np.isfinite(M)) else np.array([])
        except np.linalg.LinAlgError:
            eig = np.array([])
    eig = eig[np.isfinite(eig)]
    own = max(rates, key=lambda r: r[0]) if rates else (0.0, "")
    if eig.size and float(eig.max()) > 2.0 * own[0]:
        return float(eig.max()), "the plant" if act is None else "the plant with its motors"
    if not rates:
        return math.nan, ""
    # a driver's own rate named when it is about the fastest (coupling moves it a little)
    return max(own[0], float(eig.max()) if eig.size else 0.0), own[1]


def _jacobian(f: Any, n: int) -> np.ndarray:
    """d f / d x at x = 0 by central differences (f is linear in the rates at upright)."""
    h = 1e-6
    cols = []
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        cols.append((np.asarray(f(e), dtype=float) - np.asarray(f(-e), dtype=float)) / (2 * h))
    return np.array(cols).T


def _with_actuators(A: np.ndarray, B: np.ndarray, W: np.ndarray, act: Any,
                    rates: list[tuple[float, str]]) -> np.ndarray:
    """The linearised ODE of plant and motor drivers (voltage held, no limits active) on
    ``[x, currents (if inductive), gear gaps, motor speeds (if backlash)]``; adds the drivers'
    own rates, computed on their own so they survive an overflowing eigenvalue problem."""
    m = act.motor
    n_x, n = A.shape[0], B.shape[1]
    N, kt, ke, R, kf = (float(m.gear_ratio), float(m.torque_constant),
                        float(m.back_emf_constant), float(m.resistance),
                        float(m.viscous_friction))
    inductive, backlash = bool(act.inductive), bool(act.has_backlash)
    L = float(m.inductance)
    if inductive:
        rates.append((R / L, f"the motors' L/R = {L / R:.2g} s"))
    if backlash:
        J, k, c = float(act.rotor_inertia), float(act.gear_stiffness), float(act.gear_damping)
        rates.append((math.sqrt(k / J), "the gear spring on the rotor inertia"))
        rates.append((c / J, "the gear damping on the rotor inertia"))
    n_z = n_x + n * (int(inductive) + 2 * int(backlash))
    i_c = n_x
    i_gap = n_x + (n if inductive else 0)
    i_om = i_gap + n

    def rhs(z: np.ndarray) -> np.ndarray:
        x = z[:n_x]
        w = W @ x
        w_mot = z[i_om:i_om + n] if backlash else w
        current = z[i_c:i_c + n] if inductive else -(ke * N / R) * w_mot
        tau_m = N * (kt * current - kf * N * w_mot)
        if backlash:
            tau_w = k * z[i_gap:i_gap + n] + c * (w_mot - w)
        else:
            tau_w = tau_m
        out = [A @ x + B @ tau_w]
        if inductive:
            out.append((-R * current - ke * N * w_mot) / L)
        if backlash:
            out += [w_mot - w, (tau_m - tau_w) / J]
        return np.concatenate(out)

    return np.array([rhs(e) for e in np.eye(n_z)]).T


def _where(scenario: Any, where: str | None) -> str:
    """What a message names: ``where`` as given (up to 150 characters), else the file."""
    if where is not None:
        return one_line(where, 150)
    return short_path(scenario.source_file or scenario.name)


def check_samples(scenario: Any, where: str | None = None) -> int:
    """:func:`check_run_cost` for the sample count alone (no plant is built: cheap enough for
    every run of a sweep); returns the count."""
    samples = sample_count(scenario)
    if samples > MAX_SAMPLES:
        raise BallbotInputError(
            f"{_where(scenario, where)}: the run would take "
            f"{samples:.2g} controller samples (duration {scenario.duration:g} s / sample_time "
            f"{scenario.sample_time:g} s; limit {MAX_SAMPLES:.0e}): raise sample_time, shorten "
            "duration, or pass --force")
    return samples


def check_run_cost(scenario: Any, where: str | None = None) -> RunCost:
    """Raise a one-line error if a run is beyond :data:`MAX_SAMPLES` or :data:`MAX_STEPS`.

    Parameters
    ----------
    scenario : Scenario
    where : str, optional
        What to name in the message (default: the scenario's file, its name cut to 100
        characters).

    Returns
    -------
    RunCost
        The prediction, when within the limits.

    Raises
    ------
    BallbotInputError
        Naming the run, the predicted count, the limit and how to go on (``--force``).
    """
    check_samples(scenario, where)
    cost = predict_run_cost(scenario)
    name = _where(scenario, where)
    if cost.steps > MAX_STEPS:
        raise BallbotInputError(
            f"{name}: the run would take about {cost.steps:.1e} {scenario.integrator} steps "
            f"(limit {MAX_STEPS:.0e}; fastest rate {cost.rate:.2g} 1/s: {cost.source}): use "
            "integrator lsoda (stiff), change that parameter, or pass --force")
    if cost.condition > MAX_CONDITION:
        raise BallbotInputError(
            f"{name}: the robot's mass matrix has condition number {cost.condition:.1e} (limit "
            f"{MAX_CONDITION:.0e}): the run would be rounding noise; check the robot or pass "
            "--force")
    return cost
