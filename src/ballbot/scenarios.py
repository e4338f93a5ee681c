"""Scenario files: robot + model + controller + initial state + reference + disturbances.

A scenario is data (docs/scenario-file.md). :func:`load_scenario` validates a file into a
:class:`Scenario`; :func:`run_scenario` builds the plant and the controller and calls
:func:`ballbot.simulation.simulate`. Built-in scenarios live in ``ballbot/data/scenarios``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.builtins import builtin_names, is_file, resolve
from ballbot.controllers.registry import (
    CONTROLLERS,
    MODELS,
    make_controller,
    parse_params,
    robot_torque_limit,
)
from ballbot.errors import BallbotInputError, FieldError, UnknownNameError
from ballbot.models.factory import make_plant
from ballbot.models.states import COORDINATES, N_X, STATE_NAMES
from ballbot.params import RobotParams
from ballbot.robotfile import MAX_ENCODER_COUNTS, load_robot
from ballbot.yamlfields import Fields, load_yaml_mapping


@dataclass(frozen=True)
class PaperResult:
    """A number the paper reports for this scenario, to set beside ours.

    Attributes
    ----------
    quantity : str
        What it is, in words.
    value : float or None
        The reported value (None for a qualitative claim).
    unit : str
        Its unit.
    metric : str
        Key of :func:`ballbot.metrics.summary_metrics` that measures the same thing ('' if none).
    tolerance : float
        Relative tolerance for the verdict (0: report only).
    note : str
        Where it is reported and how it compares.
    """

    quantity: str
    value: float | None
    unit: str = ""
    metric: str = ""
    tolerance: float = 0.0
    note: str = ""


@dataclass(frozen=True)
class Scenario:
    """A validated scenario.

    Attributes
    ----------
    name, description, source : str
        Identification and citation.
    robot : RobotParams
    model : str
        ``"planar"`` or ``"3d"``.
    controller : str
        Controller kind (see :data:`CONTROLLERS`).
    controller_params : dict
        Raw controller parameters (validated at load time).
    design_model : str
        The model the controller is designed on (may differ from the plant ``model``).
    sample_time : float
        Controller sample period [s].
    duration : float
        Simulated time [s].
    x0 : ndarray, shape (10,)
        Initial state (SI).
    reference : object
        A reference from :mod:`ballbot.simulation.references`.
    disturbances : tuple
        Disturbances from :mod:`ballbot.simulation.disturbances`.
    integrator : str
    fall_tilt : float
        Tilt that counts as a fall [rad].
    torque_limit : float or None
        Actuator torque limit [N m] (None: from the robot's motor, else unlimited).
    paper_results : tuple of PaperResult
    source_file : str
    sensors : SensorModel or None
        Sensor model (``sensors:`` section; None: the controller sees the true state).
    actuators : ActuatorModel or None
        Motor drivers (``actuators:`` section; None: torques applied directly).
    delay_steps : int
        Computation delay in samples (``simulation.delay_steps``).
    seed : int or None
        Seed of the sensor noise (``sensors.seed``, or ``imu.seed``).
    imu : ImuModel or None
        Raw sensors (``imu:`` section, :mod:`ballbot.imu`; None: none). Its sample period is
        as given (None: the controller's); it divides ``sample_time`` (checked).
    estimator : EstimatorSpec or None
        The estimator between the raw sensors and the controller (``estimator:`` section,
        :mod:`ballbot.estimators`); given exactly when ``imu`` is.
    """

    name: str
    description: str
    source: str
    robot: RobotParams
    model: str
    controller: str
    controller_params: dict[str, Any]
    design_model: str
    sample_time: float
    duration: float
    x0: np.ndarray
    reference: Any
    disturbances: tuple[Any, ...]
    integrator: str = "rk45"
    fall_tilt: float = math.radians(30.0)
    torque_limit: float | None = None
    paper_results: tuple[PaperResult, ...] = ()
    source_file: str = ""
    tags: tuple[str, ...] = field(default_factory=tuple)
    sensors: Any = None
    actuators: Any = None
    delay_steps: int = 0
    seed: int | None = None
    imu: Any = None
    estimator: Any = None

    def with_model(self, model: str) -> Scenario:
        """The same scenario on another plant model."""
        if model not in MODELS:
            raise BallbotInputError(f"unknown model '{model}' (allowed: {', '.join(MODELS)})")
        return replace(self, model=model)


def builtin_scenario_names() -> list[str]:
    """Names of the scenarios shipped with the package, sorted."""
    return builtin_names("scenarios")


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """The file behind a built-in scenario name or a path (one-line error if neither)."""
    return resolve("scenarios", name_or_path, "scenario")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario by built-in name or path."""
    path = resolve_scenario_path(name_or_path)
    return parse_scenario(load_yaml_mapping(path), source=str(path), base_dir=path.parent)


def parse_scenario(data: dict[str, Any], source: str = "<scenario>",
                   base_dir: Path | None = None) -> Scenario:
    """Validate a parsed scenario mapping.

    Parameters
    ----------
    data : dict
        As from ``yaml.safe_load``.
    source : str
        Name used in error messages.
    base_dir : Path, optional
        Directory against which a relative robot path is resolved.
    """
    from ballbot.simulation import disturbances as dist
    from ballbot.simulation import references as refs

    top = Fields(source, data)
    name = top.string("name")
    description = top.string("description", "")
    cite = top.string("source", "")
    tags = tuple(top.raw("tags", []) or [])
    robot_ref = top.string("robot")
    robot_path = Path(robot_ref)
    if base_dir is not None and not robot_path.is_absolute() and is_file(base_dir / robot_path):
        robot_ref = str(base_dir / robot_path)
    try:
        robot = load_robot(robot_ref)
    except UnknownNameError as exc:
        raise top.error("robot", robot_ref, exc.reason) from None
    except BallbotInputError as exc:
        raise top.error("robot", robot_ref, str(exc)) from None
    model = top.string("model", "planar", choices=MODELS)

    ctrl = top.section("controller")
    kind = ctrl.string("kind", choices=tuple(CONTROLLERS))
    params = ctrl.raw("params", {}) or {}
    if not isinstance(params, dict):
        raise ctrl.error("params", params, "a mapping of controller parameters is required")
    design_model = ctrl.string("design_model", CONTROLLERS[kind].design_model, choices=MODELS)
    ctrl.finish()

    sample_time = top.number("sample_time", 0.015, positive=True, maximum=1.0, unit="s")
    duration = top.number("duration", positive=True, maximum=1e5, unit="s")
    x0 = _parse_initial_state(top.section("initial_state", {}))

    reference = _parse_reference(top.section("reference", {"kind": "hold"}), refs)
    disturbances = _parse_disturbances(top, dist)

    sim = top.section("simulation", {})
    integrator = sim.string("integrator", "rk45", choices=("rk45", "dop853", "lsoda", "rk4"))
    fall_tilt = math.radians(sim.number("fall_tilt_deg", 30.0, positive=True, maximum=89.0,
                                        unit="deg"))
    limit_raw = sim.raw("torque_limit", None)
    torque_limit = None if limit_raw is None else sim.number("torque_limit", positive=True,
                                                             unit="N m")
    delay_steps = sim.integer("delay_steps", 0, minimum=0, maximum=1000)
    sim.finish()
    sensors, seed = _parse_sensors(top, robot)
    imu, estimator, imu_seed = _parse_raw_sensors(top, robot, sample_time, sensors is not None)
    seed = seed if imu is None else imu_seed
    actuators = _parse_actuators(top, robot)

    paper = _parse_paper_results(top)
    top.finish()
    parse_params(kind, robot, params, source)
    return Scenario(
        name=name, description=description, source=cite, robot=robot, model=model,
        controller=kind, controller_params=params, design_model=design_model,
        sample_time=sample_time, duration=duration,
        x0=x0, reference=reference, disturbances=disturbances, integrator=integrator,
        fall_tilt=fall_tilt, torque_limit=torque_limit, paper_results=paper,
        source_file=source, tags=tags, sensors=sensors, actuators=actuators,
        delay_steps=delay_steps, seed=seed, imu=imu, estimator=estimator,
    )


def _parse_initial_state(f: Fields) -> np.ndarray:
    """Initial state; angles may be given in degrees with '_deg' ('_deg_per_s' for rates)."""
    x0 = np.zeros(N_X)
    angles = {c.name for c in COORDINATES if c.unit == "rad"}
    for i, name in enumerate(STATE_NAMES):
        rate = name.endswith("_dot")
        if name.removesuffix("_dot") not in angles:
            x0[i] = f.number(name, 0.0, unit="m/s" if rate else "m")
            continue
        deg_key = f"{name}_deg_per_s" if rate else f"{name}_deg"
        if f.has(deg_key) and f.has(name):
            raise f.error(name, f.data[name], f"give either '{name}' or '{deg_key}', not both")
        if f.has(deg_key):
            x0[i] = math.radians(f.number(deg_key, unit="deg/s" if rate else "deg"))
            f.raw(name, None)
        else:
            x0[i] = f.number(name, 0.0, unit="rad/s" if rate else "rad")
            f.raw(deg_key, None)
    f.finish()
    return x0


def _checked(f: Fields, build: Callable[[], Any]) -> Any:
    """Build a model object from values read from ``f``. A BallbotInputError that the
    constructor raises for their combination (e.g. an infinite speed from a huge side and a
    tiny period) becomes a FieldError naming the file and the section."""
    try:
        return build()
    except FieldError:
        raise
    except BallbotInputError as exc:
        raise FieldError(f.source, f.prefix or "<top>", dict(f.data), str(exc)) from None


def _parse_reference(f: Fields, refs: Any) -> Any:
    kind = f.string("kind", choices=("hold", "step", "ramp", "waypoints", "steps", "line",
                                     "circle", "square", "joystick"))
    yaw = math.radians(f.number("yaw_deg", 0.0, minimum=-3600.0, maximum=3600.0, unit="deg"))
    out = _checked(f, lambda: _reference(f, refs, kind, yaw))
    f.finish()
    return out


def _reference(f: Fields, refs: Any, kind: str, yaw: float) -> Any:
    """The reference of a kind from the fields of ``f`` (see :func:`_parse_reference`)."""
    if kind == "hold":
        out = refs.Hold(position=f.vector("position", 2, [0.0, 0.0], unit="m"), yaw=yaw)
    elif kind == "step":
        out = refs.Step(target=f.vector("target", 2, unit="m"),
                        time=f.number("time", 0.0, minimum=0.0, unit="s"),
                        start=f.vector("start", 2, [0.0, 0.0], unit="m"), yaw=yaw)
    elif kind == "ramp":
        out = refs.Ramp(target=f.vector("target", 2, unit="m"),
                        speed=f.number("speed", positive=True, unit="m/s"),
                        start=f.vector("start", 2, [0.0, 0.0], unit="m"),
                        t0=f.number("time", 0.0, minimum=0.0, unit="s"), yaw=yaw)
    elif kind == "steps":
        items = f.raw("targets")
        if (not isinstance(items, list) or not items
                or not all(isinstance(p, dict) for p in items)):
            raise f.error("targets", items, "a list of {position: [x, y], time: t} is required")
        positions, times = [], []
        for k, item in enumerate(items):
            g = Fields(f.source, item, f.path(f"targets[{k}]"))
            positions.append(g.vector("position", 2, unit="m"))
            times.append(g.number("time", minimum=0.0, unit="s"))
            g.finish()
        if any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise f.error("targets", items, "target times must increase")
        out = refs.StepSequence(targets=positions, times=times,
                                start=f.vector("start", 2, [0.0, 0.0], unit="m"), yaw=yaw)
    elif kind == "line":
        out = refs.Line(velocity=f.vector("velocity", 2, unit="m/s"),
                        start=f.vector("start", 2, [0.0, 0.0], unit="m"),
                        t0=f.number("time", 0.0, minimum=0.0, unit="s"), yaw=yaw)
    elif kind == "circle":
        out = refs.Circle(radius=f.number("radius", positive=True, unit="m"),
                          omega=f.number("omega", unit="rad/s"),
                          center=f.vector("center", 2, [0.0, 0.0], unit="m"),
                          phase=math.radians(f.number("phase_deg", 0.0, unit="deg")), yaw=yaw)
    elif kind == "square":
        side = f.number("side", positive=True, unit="m")
        corner = np.array(f.vector("start", 2, [0.0, 0.0], unit="m"))
        period = f.number("period", positive=True, unit="s")
        square = corner + side * np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0]], float)
        out = refs.Waypoints(points=square, speed=4 * side / period,
                             t0=f.number("time", 0.0, minimum=0.0, unit="s"), yaw=yaw)
    elif kind == "joystick":
        out = _parse_joystick(f, refs, yaw)
    else:
        points = f.raw("points")
        if (not isinstance(points, list) or len(points) < 1
                or not all(isinstance(p, list) and len(p) == 2 for p in points)):
            raise f.error("points", points, "a list of [x, y] points in m is required")
        try:
            arr = np.array(points, dtype=float)
        except (TypeError, ValueError):
            raise f.error("points", points, "a list of [x, y] points in m is required") from None
        out = refs.Waypoints(points=arr, speed=f.number("speed", positive=True, unit="m/s"))
    return out


def _parse_joystick(f: Fields, refs: Any, yaw: float) -> Any:
    """``kind: joystick``: stick commands ``{time, velocity, yaw_rate_deg_per_s}``, ramped."""
    items = f.raw("commands")
    if (not isinstance(items, list) or not items
            or not all(isinstance(c, dict) for c in items)):
        raise f.error("commands", items, "a list of {time: t, velocity: [v_x, v_y], "
                      "yaw_rate_deg_per_s: r} is required")
    times, velocities, rates = [], [], []
    for k, item in enumerate(items):
        g = Fields(f.source, item, f.path(f"commands[{k}]"))
        times.append(g.number("time", minimum=0.0, unit="s"))
        velocities.append(g.vector("velocity", 2, [0.0, 0.0], unit="m/s"))
        rates.append(math.radians(g.number("yaw_rate_deg_per_s", 0.0, unit="deg/s")))
        g.finish()
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        raise f.error("commands", items, "command times must increase")
    return refs.JoystickVelocity(
        times=tuple(times), velocities=tuple(velocities), yaw_rates=tuple(rates),
        acceleration=f.number("acceleration", 0.5, positive=True, unit="m/s^2"),
        yaw_acceleration=math.radians(f.number("yaw_acceleration_deg_per_s2", 30.0,
                                               positive=True, unit="deg/s^2")),
        start=f.vector("start", 2, [0.0, 0.0], unit="m"), yaw=yaw)


def _parse_disturbances(top: Fields, dist: Any) -> tuple[Any, ...]:
    items = top.raw("disturbances", []) or []
    if not isinstance(items, list):
        raise top.error("disturbances", items, "a list of disturbances is required")
    out = []
    for k, item in enumerate(items):
        f = Fields(top.source, item, f"disturbances[{k}]")
        kind = f.string("kind", choices=("force-impulse", "torque-pulse"))
        start = f.number("start", minimum=0.0, unit="s")
        duration = f.number("duration", positive=True, unit="s")
        if kind == "force-impulse":
            force = np.array(f.vector("force", 3, unit="N"))
            height = f.number("height", minimum=0.0, unit="m")
            out.append(_checked(f, partial(dist.ForceImpulse, start=start, duration=duration,
                                           force=force, height=height)))
        else:
            torque = np.array(f.vector("torque", 3, unit="N m"))
            out.append(_checked(f, partial(dist.TorquePulse, start=start, duration=duration,
                                           torque=torque)))
        f.finish()
    return tuple(out)


def _parse_sensors(top: Fields, robot: RobotParams) -> tuple[Any, int | None]:
    """The ``sensors:`` section: (SensorModel or None, seed). Defaults from the robot file."""
    if top.raw("sensors", None) is None:
        return None, None
    from ballbot.sensors import KINEMATICS, WHEEL_SPEED_SOURCES, SensorModel

    f = top.section("sensors")
    s = robot.sensors
    rad = math.radians
    model = _checked(f, lambda: SensorModel(
        imu_angle_noise=rad(f.number("imu_angle_noise_deg", math.degrees(s.imu_angle_noise),
                                     minimum=0.0, unit="deg")),
        imu_rate_noise=rad(f.number("imu_rate_noise_deg_per_s",
                                    math.degrees(s.imu_rate_noise), minimum=0.0,
                                    unit="deg/s")),
        imu_angle_bias=tuple(rad(v) for v in f.vector("imu_angle_bias_deg", 3, [0.0] * 3,
                                                     unit="deg")),
        imu_rate_bias=tuple(rad(v) for v in f.vector("imu_rate_bias_deg_per_s", 3, [0.0] * 3,
                                                    unit="deg/s")),
        encoder_counts_per_rev=f.integer("encoder_counts_per_rev", s.encoder_counts_per_rev,
                                         minimum=0, maximum=MAX_ENCODER_COUNTS),
        wheel_speed=f.string("wheel_speed", "difference", choices=WHEEL_SPEED_SOURCES),
        kinematics=f.string("kinematics", "auto", choices=KINEMATICS),
        delay_steps=f.integer("delay_steps", 0, minimum=0, maximum=1000),
    ))
    # seed: an integer (default 0, reproducible) or null (fresh entropy)
    seed = None if f.raw("seed", 0) is None else f.integer("seed", 0, minimum=0)
    f.finish()
    return model, seed


def _parse_raw_sensors(top: Fields, robot: RobotParams, sample_time: float,
                       has_sensors: bool) -> tuple[Any, Any, int | None]:
    """The ``imu:`` and ``estimator:`` sections: (ImuModel, EstimatorSpec, seed) or Nones.

    The IMU's fields default to the robot file's ``imu:`` section, its encoders to the robot's
    ``sensors.encoder_counts_per_rev``; the two sections come together, and not with
    ``sensors:`` (the filtered-angle model, another way to the controller's measurement).
    """
    has_imu = top.raw("imu", None) is not None
    has_estimator = top.raw("estimator", None) is not None
    if not has_imu and not has_estimator:
        return None, None, None
    if has_imu and has_sensors:
        raise top.error("imu", top.data["imu"], "give either sensors: (filtered angles and "
                        "odometry) or imu: with estimator: (raw sensors), not both")
    if has_imu != has_estimator:
        missing = "estimator" if has_imu else "imu"
        raise top.error(missing, None, "imu: (the raw sensors) and estimator: (what turns "
                        "them into the state) are given together")
    from ballbot.estimators.spec import parse_estimator
    from ballbot.imu import ImuModel
    from ballbot.robotfile import parse_imu

    f = top.section("imu")
    counts = f.integer("encoder_counts_per_rev", robot.sensors.encoder_counts_per_rev,
                       minimum=0, maximum=MAX_ENCODER_COUNTS)
    seed = None if f.raw("seed", 0) is None else f.integer("seed", 0, minimum=0)
    imu = parse_imu(f, robot.imu)  # reads the remaining keys and finishes the section
    model = _checked(f, lambda: ImuModel(imu=imu, encoder_counts_per_rev=counts))
    try:
        model.samples_per_period(sample_time)
    except BallbotInputError:
        raise f.error("sample_time", model.sample_time, f"a whole fraction of the controller's "
                      f"sample_time {sample_time:g} s is required (sample_time / "
                      "imu.sample_time = 1, 2, 3, ...)") from None
    estimator = _checked(top, lambda: parse_estimator(top.section("estimator")))
    return model, estimator, seed


def _parse_actuators(top: Fields, robot: RobotParams) -> Any:
    """The ``actuators:`` section: an ActuatorModel or None. The motor defaults to the robot's."""
    if top.raw("actuators", None) is None:
        return None
    from ballbot.actuators import ActuatorModel
    from ballbot.robotfile import _parse_motor

    f = top.section("actuators")
    if f.has("motor"):
        motor = _parse_motor(f.section("motor"))
    elif robot.motor is not None:
        motor = robot.motor
    else:
        raise f.error("motor", None, f"robot '{robot.name}' has no motor: give actuators.motor "
                      "(the fields of a robot file's motor section)")
    electrical = f.raw("electrical_dynamics", True)
    if not isinstance(electrical, bool):
        raise f.error("electrical_dynamics", electrical, "true or false is required")
    out = _checked(f, lambda: ActuatorModel(
        motor=motor,
        electrical_dynamics=electrical,
        backlash=math.radians(f.number("backlash_deg", 0.0, minimum=0.0, unit="deg")),
        gear_stiffness=f.number("gear_stiffness", 2.0e4, positive=True, unit="N m/rad"),
        gear_damping=f.number("gear_damping", 50.0, minimum=0.0, unit="N m s/rad"),
        rotor_inertia=f.number("rotor_inertia", 0.0, minimum=0.0, unit="kg m^2"),
    ))
    f.finish()
    return out


def _parse_paper_results(top: Fields) -> tuple[PaperResult, ...]:
    items = top.raw("paper_results", []) or []
    if not isinstance(items, list):
        raise top.error("paper_results", items, "a list is required")
    out = []
    for k, item in enumerate(items):
        f = Fields(top.source, item, f"paper_results[{k}]")
        value = f.raw("value", None)
        out.append(PaperResult(
            quantity=f.string("quantity"),
            value=None if value is None else f.number("value"),
            unit=f.string("unit", ""),
            metric=f.string("metric", ""),
            tolerance=f.number("tolerance", 0.0, minimum=0.0),
            note=f.string("note", ""),
        ))
        f.finish()
    return tuple(out)


# --- plants and controllers -------------------------------------------------------------------

def effective_torque_limit(scenario: Scenario) -> float | None:
    """The scenario's torque limit, else the robot motor's, else None."""
    if scenario.torque_limit is not None:
        return scenario.torque_limit
    return robot_torque_limit(scenario.robot)


def scenario_controller(scenario: Scenario) -> Any:
    """The scenario's controller: :func:`ballbot.controllers.registry.make_controller` with
    the scenario's robot, kind, design model, parameters, sample time and torque limit."""
    return make_controller(scenario.robot, scenario.controller, model=scenario.design_model,
                           params=scenario.controller_params, dt=scenario.sample_time,
                           torque_limit=effective_torque_limit(scenario),
                           source=scenario.source_file)


def run_scenario(scenario: Scenario | str | Path, *, design_robot: RobotParams | None = None,
                 controller_c: str | Path | None = None, **overrides: Any) -> Any:
    """Simulate a scenario and return its ``SimResult``.

    Parameters
    ----------
    scenario : Scenario, str or Path
        The plant side: robot, model, initial state, reference, disturbances, limits, sensors;
        a built-in scenario name or a path to a scenario file is loaded first.
    design_robot : RobotParams, optional
        The robot the controller is designed for (default: the scenario's). Another robot
        simulates a controller that does not know the plant's true parameters, e.g. one
        designed for the nominal robot running on a perturbed one. The rest of the design
        (kind, parameters, design model, sample time) comes from ``scenario``; its torque
        limit is the scenario's, else the design robot's motor's.
    controller_c : str or Path, optional
        A folder written by ``ballbot export-c`` for this scenario: its C build, compiled with
        the system C compiler, runs in place of the Python controller (software in the loop,
        :func:`ballbot.targets.sil.load_c_controller`).
    **overrides
        Keyword arguments passed on to :func:`ballbot.simulation.simulate` (e.g. ``rtol``).
    """
    from ballbot.simulation import simulate

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    plant = make_plant(scenario.robot, scenario.model)
    design = scenario if design_robot is None else replace(scenario, robot=design_robot)
    controller = scenario_controller(design)
    if controller_c is not None:
        from ballbot.targets.sil import load_c_controller

        controller = load_c_controller(controller_c, controller)
    kwargs: dict[str, Any] = dict(
        x0=scenario.x0, t_final=scenario.duration, reference=scenario.reference,
        disturbances=scenario.disturbances, torque_limit=effective_torque_limit(scenario),
        fall_tilt=scenario.fall_tilt, integrator=scenario.integrator,
    )
    if (scenario.sensors is not None or scenario.actuators is not None
            or scenario.delay_steps > 0 or scenario.imu is not None):
        kwargs.update(sensors=scenario.sensors, actuators=scenario.actuators,
                      delay_steps=scenario.delay_steps, seed=scenario.seed)
    if scenario.imu is not None:
        kwargs.update(imu=scenario.imu, estimator=scenario.estimator)
    kwargs.update(overrides)
    if hasattr(controller, "attach_reference"):
        controller.attach_reference(kwargs["reference"])  # the MPC's preview of the reference
    result = simulate(plant, controller, **kwargs)
    notes = controller.run_notes() if hasattr(controller, "run_notes") else []
    if notes:  # e.g. samples where an MPC's solve failed and its fallback acted
        result = replace(result, reason="; ".join([result.reason, *notes]))
    return result
