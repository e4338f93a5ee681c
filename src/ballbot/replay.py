"""Replay a run log: a scenario's estimator and controller offline on logged raw readings.

``ballbot replay LOG --scenario S --out DIR`` (:func:`replay_log`, :func:`write_replay`). The log
(:mod:`ballbot.logs`, ``docs/log-file.md``) gives a row per IMU sample: the raw readings and the
torques applied from the row on. The scenario gives the estimator (``estimator:``, with its
``imu:`` for the mounting point and the sample period), the controller, its reference, torque
limit and computation delay.

Order, per log row ``i`` (time order):

1. the estimator steps (:class:`ballbot.estimators.LawEstimator`, the one the simulation loop
   runs) on the row's reading, with the **logged** torques of the previous row as its
   previous-command port (zero at the first row). The log's, not the replayed ones: they are
   what the robot applied while the readings were taken, so the estimate is the robot's own
   whatever the replayed controller would have done; a changed controller then changes the
   commands only, and the comparison isolates it;
2. if the row is a controller sample (the first row at or after ``t_0 + k dt``, ``dt`` the
   scenario's ``sample_time``, ``t_0`` the first row's time, ``k = 0, 1, ...``; a simulated log's
   rows ``k m``), the controller steps on the latest estimate and the scenario's reference at
   ``t - t_0``; its command is clipped to the scenario's torque limit and delayed by its
   ``simulation.delay_steps`` controller samples (zero before the first arrives): the torques it
   would have applied, compared with the logged torques of that row.

A log that ``ballbot simulate --log`` wrote of a run with the same scenario replays to its
commands exactly (tested to 1e-12 N m): the same readings, the same estimator and controller,
the same order.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError, short_path
from ballbot.logs import RunLog, torque_names
from ballbot.models.states import STATE

DEFAULT_TOLERANCE = 1e-9
"""Largest difference [N m] between replayed and logged torques that counts as reproduced."""

RECORDED_SUFFIX = "_recorded"
DIFFERENCE_SUFFIX = "_difference"
REPLAY_NAME = "replay.json"
PLOT_NAME = "commands.png"


@dataclass(frozen=True, eq=False)
class Replay:
    """The outcome of a replay.

    Attributes
    ----------
    result : SimResult
        One row per controller sample: ``time`` the log's times, ``states`` the log's truth
        where it has one (else the replayed estimate), ``inputs`` the torques the replay would
        have applied, ``commanded_inputs`` the controller's commands; signals ``<state>_meas``
        (the estimate), ``<state>_est_err`` (with a truth), ``tau_i_recorded`` (the logged
        torques), ``tau_i_difference`` (replayed minus logged) and the estimator's ``est_*``.
    max_difference : float
        Largest ``|replayed - logged|`` over the rows and motors [N m].
    at_time : float
        Where it is [s].
    at_column : str
        Which torque column (``tau_i``).
    estimates : ndarray, shape (N, 10)
        The estimate at every log row.
    """

    result: Any
    max_difference: float
    at_time: float
    at_column: str
    estimates: np.ndarray


def _controller_rows(time: np.ndarray, dt: float) -> np.ndarray:
    """Indices of the rows where the controller samples (module docstring, step 2)."""
    rel = time - time[0]
    k_max = int(math.floor(rel[-1] / dt + 1e-9))
    targets = np.arange(k_max + 1) * dt - 1e-9 * dt
    rows = np.searchsorted(rel, targets, side="left")
    rows = rows[rows < time.shape[0]]
    return np.unique(rows)


def replay_log(log: RunLog, scenario: Any) -> Replay:
    """Run the scenario's estimator and controller on a log (module docstring).

    Parameters
    ----------
    log : RunLog
    scenario : Scenario
        With ``imu:`` and ``estimator:``.

    Raises
    ------
    BallbotInputError
        If the scenario has no estimator, or its motors or IMU period do not fit the log.
    """
    from ballbot.estimators import LawEstimator
    from ballbot.models.factory import make_plant
    from ballbot.scenarios import effective_torque_limit, scenario_controller
    from ballbot.sensors import plant_kinematics
    from ballbot.simulation.rawpath import ESTIMATE_ERROR_SUFFIX, ESTIMATOR_PREFIX
    from ballbot.simulation.references import Hold
    from ballbot.simulation.result import REFERENCE_NAMES, SimResult

    where = short_path(log.name)
    name = scenario.source_file or scenario.name
    if scenario.imu is None or scenario.estimator is None:
        raise BallbotInputError(f"{name}: the scenario has no imu: and estimator: sections: a "
                                "replay runs the scenario's estimator on the logged readings")
    plant = make_plant(scenario.robot, scenario.model)
    n = len(plant.inputs)
    if log.n_wheels != n:
        raise BallbotInputError(f"{where}: {log.n_wheels} motors (tau_1..tau_{log.n_wheels}) but "
                                f"scenario {scenario.name}'s robot has {n}")
    dt = float(scenario.sample_time)
    model = scenario.imu.resolved(dt)
    if log.meta.sample_time is not None and abs(log.meta.sample_time - model.sample_time) > (
            1e-9 * model.sample_time):
        raise BallbotInputError(
            f"{where}: IMU sample period {log.meta.sample_time:g} s (metadata 'sample_time_s') "
            f"but scenario {scenario.name}'s estimator runs every {model.sample_time:g} s: give "
            "imu.sample_time to match (--set imu.sample_time=...)")
    est = LawEstimator.build(scenario.estimator, scenario.robot, model.sample_time,
                             imu=model.imu, kinematics=plant_kinematics(plant), x0=scenario.x0)
    ctrl = scenario_controller(scenario)
    reference = scenario.reference if scenario.reference is not None else Hold()
    if hasattr(ctrl, "attach_reference"):
        ctrl.attach_reference(reference)
    ctrl.reset()
    est.reset()
    limit = effective_torque_limit(scenario)
    lim = None if limit is None else np.broadcast_to(np.asarray(limit, dtype=float), (n,))
    delay = int(scenario.delay_steps)

    rows = _controller_rows(log.time, dt)
    is_ctrl = np.zeros(log.n_samples, bool)
    is_ctrl[rows] = True
    estimates = np.empty((log.n_samples, len(STATE)))
    t_rows, commands, applied, refs, sig_rows = [], [], [], [], []
    queue: list[np.ndarray] = []
    for i in range(log.n_samples):
        last = np.zeros(n) if i == 0 else log.torques[i - 1]
        estimates[i] = est.step(log.readings[i], last)
        if not is_ctrl[i]:
            continue
        t = float(log.time[i] - log.time[0])
        ref = reference.sample(t)
        u_cmd = np.asarray(ctrl.step(t, estimates[i].copy(), ref), dtype=float)
        u = u_cmd.copy() if lim is None else np.clip(u_cmd, -lim, lim)
        queue.append(u)
        held = queue.pop(0) if len(queue) > delay else np.zeros(n)
        t_rows.append(float(log.time[i]))
        commands.append(u_cmd)
        applied.append(held)
        pos = np.asarray(ref.position, dtype=float).reshape(2)
        vel = np.asarray(ref.velocity, dtype=float).reshape(2)
        refs.append([pos[0], pos[1], vel[0], vel[1], float(ref.yaw), float(ref.yaw_rate)])
        sig_rows.append(est.signals())

    applied_a = np.array(applied).reshape(-1, n)
    recorded = log.torques[rows]
    diff = applied_a - recorded
    absd = np.abs(diff)
    k, j = np.unravel_index(int(np.argmax(absd)), absd.shape)
    est_rows = estimates[rows]
    truth = None if log.truth is None else log.truth[rows]
    signals: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for c, sig in enumerate(STATE):
        signals[sig.name + "_meas"] = est_rows[:, c]
        units[sig.name + "_meas"] = sig.unit
        if truth is not None:
            signals[sig.name + ESTIMATE_ERROR_SUFFIX] = est_rows[:, c] - truth[:, c]
            units[sig.name + ESTIMATE_ERROR_SUFFIX] = sig.unit
    for c, tau in enumerate(torque_names(n)):
        signals[tau + RECORDED_SUFFIX] = recorded[:, c]
        signals[tau + DIFFERENCE_SUFFIX] = diff[:, c]
        units[tau + RECORDED_SUFFIX] = units[tau + DIFFERENCE_SUFFIX] = "N m"
    for key, unit in est.signal_units().items():
        signals[ESTIMATOR_PREFIX + key] = np.array([r.get(key, math.nan) for r in sig_rows])
        units[ESTIMATOR_PREFIX + key] = unit
    result = SimResult(
        time=np.array(t_rows), states=est_rows if truth is None else truth, inputs=applied_a,
        commanded_inputs=np.array(commands).reshape(-1, n),
        references=np.array(refs).reshape(-1, len(REFERENCE_NAMES)), signals=signals,
        signal_units=units, status="ok", t_end=float(log.time[rows[-1]]),
        reason=f"replayed {log.n_samples} log rows of {where}", plant_name=str(plant.name),
        robot_name=scenario.robot.name,
        controller_name=str(getattr(ctrl, "name", type(ctrl).__name__)),
        reference_name=str(getattr(reference, "name", type(reference).__name__)),
        input_names=tuple(s.name for s in plant.inputs),
        input_units=tuple(s.unit for s in plant.inputs),
        settings={"dt_s": dt, "imu_sample_time_s": model.sample_time,
                  "torque_limit_Nm": None if lim is None else lim.tolist(),
                  "delay_steps": delay, "estimator": scenario.estimator.describe(),
                  "states_are": "the log's truth" if truth is not None
                  else "the replayed estimate (the log has no truth)"},
    )
    return Replay(result=result, max_difference=float(absd[k, j]), at_time=float(t_rows[k]),
                  at_column=torque_names(n)[j], estimates=estimates)


def replay_summary(rep: Replay, log: RunLog, scenario: Any,
                   tolerance: float = DEFAULT_TOLERANCE) -> dict[str, Any]:
    """The short summary of a replay (``replay.json``; JSON types)."""
    same = rep.max_difference <= tolerance
    return {
        "log": short_path(log.name), "scenario": scenario.name,
        "log_rows": log.n_samples, "controller_samples": rep.result.n_samples,
        "max_torque_difference_Nm": rep.max_difference,
        "at_time_s": rep.at_time, "at_column": rep.at_column,
        "tolerance_Nm": tolerance, "reproduced": same,
        "verdict": (f"the replayed commands reproduce the logged torques (largest difference "
                    f"{rep.max_difference:.3g} N m <= {tolerance:g} N m)" if same else
                    f"the replayed commands differ from the logged torques: largest difference "
                    f"{rep.max_difference:.3g} N m in {rep.at_column} at t = {rep.at_time:.6g} s"),
        "previous_command_port": "the logged torques of the previous row",
    }


def write_replay(rep: Replay, log: RunLog, scenario: Any, out_dir: str | Path, *,
                 plots: bool = True, tolerance: float = DEFAULT_TOLERANCE) -> dict[str, Any]:
    """Write ``timeseries.csv`` + ``summary.json`` (the project's result format), the plot
    ``commands.png`` (replayed against logged torques) and ``replay.json``; each atomically,
    after the whole replay has run. Returns the replay summary."""
    from ballbot.resultfiles import _jsonable, atomic_write_text, write_result

    out = Path(out_dir)
    summary = replay_summary(rep, log, scenario, tolerance)
    files = {"timeseries": "timeseries.csv", "summary": "summary.json", "replay": REPLAY_NAME}
    if plots:
        files["plot"] = PLOT_NAME
    summary["files"] = files
    write_result(rep.result, out, scenario_name=scenario.name,
                 extra_summary={"replay": {k: v for k, v in summary.items() if k != "files"}})
    if plots:
        from ballbot.plotting import plot_replay_commands

        plot_replay_commands(rep.result, out / PLOT_NAME, scenario=scenario.name)
    atomic_write_text(out / REPLAY_NAME, json.dumps(_jsonable(summary), indent=2) + "\n")
    return summary
