"""Sweep spec files: a base scenario, a run count, a seed and distributions (docs/sweep-file.md).

A sweep spec is data, like a scenario. :func:`load_sweep` validates a file into a
:class:`SweepSpec`; :meth:`SweepSpec.case` turns a run index into the scenario that run
simulates (:class:`RunCase`). Built-in sweeps live in ``ballbot/data/sweeps``.

Runs and seeds
--------------
A sweep has ``n_runs = runs * len(controllers)`` runs. Run ``k`` uses controller
``k % len(controllers)`` and sample ``i = k // len(controllers)``, so every controller sees the
same sampled robots, initial states and disturbances (common random numbers: the comparison
between controllers is not blurred by different draws).

Sample ``i``'s seed is ``numpy.random.SeedSequence(seed).spawn(...)[i]``, i.e.
``SeedSequence(seed, spawn_key=(i,))``; each varied path has its own child stream
``SeedSequence(seed, spawn_key=(i, crc32(path)))``, so a sample never depends on other samples
(run ``k`` can be replayed alone) and adding or reordering a ``vary`` entry leaves the draws of
the other entries unchanged. Grid entries consume no randomness: with grid sizes
``n_1, ..., n_m`` (``G = n_1 ... n_m`` points, first entry varying slowest) sample ``i`` sits at
grid point ``i % G``.

Applying sampled values
-----------------------
Values are applied to the parsed base :class:`~ballbot.scenarios.Scenario` with
``dataclasses.replace`` (robot fields, initial-state entries, disturbance fields, controller
parameters). A perturbed robot is checked with the robot-file rules (positive masses, triangle
inequality, ...); a sample that breaks them, or any other input rule, makes an *invalid* run
(status ``invalid``, the one-line reason recorded), which summaries count apart.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import json
import math
import re
import warnings
import zlib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.builtins import builtin_names, is_file, resolve
from ballbot.controllers.registry import CONTROLLERS, MODELS, parse_params
from ballbot.errors import (
    BallbotInputError,
    FieldError,
    UnknownNameError,
    did_you_mean,
    listing,
    short_path,
    show_value,
)
from ballbot.models.states import IX, STATE_NAMES
from ballbot.params import RobotParams
from ballbot.robotfile import parse_robot, robot_to_dict
from ballbot.scenarios import Scenario, load_scenario, parse_scenario
from ballbot.yamlfields import Fields, load_yaml_mapping

DISTRIBUTION_KINDS: tuple[str, ...] = ("uniform", "normal", "percent", "choice", "grid")
"""Keys of a distribution mapping in ``vary``."""

DESIGNS: tuple[str, ...] = ("nominal", "perturbed")
"""What the controller is designed on: the nominal robot, or each run's sampled robot."""

INTEGRATORS: tuple[str, ...] = ("rk45", "dop853", "lsoda", "rk4")

DISTURBANCE_METRICS: tuple[str, ...] = (
    "peak_roll_after_disturbance_deg", "peak_pitch_after_disturbance_deg",
    "settling_time_tilt_after_disturbance_s",
)
"""Keys of :func:`ballbot.metrics.summary_metrics` for a run with disturbances."""

SWEEP_METRICS: tuple[str, ...] = ("final_tilt_deg",)
"""Metrics a sweep adds: ``final_tilt_deg``, the tilt at the last recorded instant [deg]."""

NOISE_SEEDS: tuple[str, ...] = ("per-sample", "scenario")
"""Sensor-noise seeding of a base scenario with a sensor model: each sample its own seed
(derived like the sampled values), or the scenario's seed for every run."""

BASE_COLUMNS: tuple[tuple[str, str], ...] = (
    ("run", "int64"), ("sample", "int64"), ("controller", "string"), ("status", "string"),
    ("reason", "string"), ("t_end_s", "float64"), ("wall_s", "float64"),
)
"""Columns of every result row, before the varied values and the metrics."""

_TOP_PATHS = ("duration", "sample_time", "simulation.torque_limit", "simulation.fall_tilt_deg")
_ROBOT_SECTIONS = ("ball", "body", "drive", "friction", "motor", "sensors")
# Robot fields that robot files give in degrees (the dataclass holds radians).
_DEGREE_FIELDS = {("drive", "zenith_angle"): "_deg", ("drive", "azimuths"): "_deg",
                  ("sensors", "imu_angle_noise"): "_deg",
                  ("sensors", "imu_rate_noise"): "_deg_per_s"}
_ANGLES = ("phi", "theta", "psi")
_TILT_KEYS = ("tilt_deg", "tilt_direction_deg")
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")
_PATHS_HELP = ("a path robot.SECTION.FIELD[i], initial_state.NAME, disturbances[k].FIELD[i], "
               "controller.params.KEY[i], estimator.KEY[i], " + ", ".join(_TOP_PATHS))


# --------------------------------------------------------------------------- metrics
@functools.lru_cache(maxsize=1)
def _metric_names() -> tuple[tuple[str, ...], frozenset[str]]:
    from ballbot.metrics import summary_metrics
    from ballbot.simulation.result import SimResult

    z = np.zeros
    dummy = SimResult(time=np.array([0.0, 1.0]), states=z((2, len(STATE_NAMES))),
                      inputs=z((2, 3)), commanded_inputs=z((2, 3)), references=z((2, 6)),
                      status="ok", t_end=1.0, reason="", plant_name="", robot_name="",
                      input_names=("tau_1", "tau_2", "tau_3"), input_units=("N m",) * 3)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        always = tuple(k for k in summary_metrics(dummy) if k != "t_end_s")
    documented = set(re.findall(r"``([a-z][A-Za-z0-9]*_[A-Za-z0-9_]*)``",
                                summary_metrics.__doc__ or ""))
    # The friction margins need a friction coefficient that sweeps do not give.
    unusable = {"t_end_s", "min_ground_friction_margin_N", "min_wheel_friction_margin_N"}
    return always, frozenset(documented | set(always) | set(DISTURBANCE_METRICS)) - unusable


def default_metrics(disturbances: bool) -> tuple[str, ...]:
    """Metrics kept when a spec names none: every key :func:`ballbot.metrics.summary_metrics`
    computes for any run (``t_end_s`` is a column of its own), the disturbance keys when the
    scenario has disturbances, and :data:`SWEEP_METRICS`."""
    always = _metric_names()[0]
    # dict.fromkeys: a sweep metric that summary_metrics also computes (final_tilt_deg) once
    return tuple(dict.fromkeys(always + (DISTURBANCE_METRICS if disturbances else ())
                               + SWEEP_METRICS))


def known_metrics() -> tuple[str, ...]:
    """Every metric name a spec may keep (sorted): the keys :func:`summary_metrics` documents
    (some exist only for runs with a sensor or actuator model, a moving reference, ...; a run
    without them records nan) and :data:`SWEEP_METRICS`."""
    return tuple(dict.fromkeys(tuple(sorted(_metric_names()[1])) + SWEEP_METRICS))


# --------------------------------------------------------------------------- distributions
@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[low, high]`` (values in the unit of the varied field)."""

    low: float
    high: float

    def draw(self, rng: np.random.Generator, nominal: Any, size: int | None) -> Any:
        """One value (a tuple of ``size`` independent values for a whole vector)."""
        if size is None:
            return float(rng.uniform(self.low, self.high))
        return tuple(float(v) for v in rng.uniform(self.low, self.high, size))

    def support(self, nominal: Any, size: int | None) -> list[Any]:
        """Values whose validity stands for the whole distribution."""
        return [_fill(self.low, size), _fill(self.high, size)]


@dataclass(frozen=True)
class Normal:
    """Gaussian with ``mean`` and standard deviation ``std`` (untruncated)."""

    mean: float
    std: float

    def draw(self, rng: np.random.Generator, nominal: Any, size: int | None) -> Any:
        """One value (a tuple of ``size`` independent values for a whole vector)."""
        if size is None:
            return float(rng.normal(self.mean, self.std))
        return tuple(float(v) for v in rng.normal(self.mean, self.std, size))

    def support(self, nominal: Any, size: int | None) -> list[Any]:
        """The mean (draws far in the tails may still be invalid)."""
        return [_fill(self.mean, size)]


@dataclass(frozen=True)
class Percent:
    """``nominal * (1 + u)``, ``u`` uniform on ``[-percent/100, +percent/100]``.

    For a whole vector (e.g. ``robot.body.inertia``) one ``u`` scales every element, so the
    vector keeps its shape (principal inertias keep the triangle inequality); with
    ``independent`` each element gets its own ``u``.
    """

    percent: float
    independent: bool = False

    def draw(self, rng: np.random.Generator, nominal: Any, size: int | None) -> Any:
        """One value, relative to the nominal value of the field."""
        p = self.percent / 100.0
        if size is None:
            return float(nominal) * (1.0 + float(rng.uniform(-p, p)))
        u = rng.uniform(-p, p, size) if self.independent else np.full(size, rng.uniform(-p, p))
        return tuple(float(n) * (1.0 + float(x)) for n, x in zip(nominal, u, strict=True))

    def support(self, nominal: Any, size: int | None) -> list[Any]:
        """Both ends of the band."""
        p = self.percent / 100.0
        if size is None:
            return [float(nominal) * (1 - p), float(nominal) * (1 + p)]
        return [tuple(float(n) * (1 - p) for n in nominal),
                tuple(float(n) * (1 + p) for n in nominal)]


@dataclass(frozen=True)
class Choice:
    """One of ``options``, each equally likely."""

    options: tuple[Any, ...]

    def draw(self, rng: np.random.Generator, nominal: Any, size: int | None) -> Any:
        """One of the options."""
        return self.options[int(rng.integers(len(self.options)))]

    def support(self, nominal: Any, size: int | None) -> list[Any]:
        """Every option."""
        return list(self.options)


@dataclass(frozen=True)
class Grid:
    """``n`` evenly spaced values from ``low`` to ``high`` (``numpy.linspace``); deterministic."""

    low: float
    high: float
    n: int

    @property
    def values(self) -> tuple[float, ...]:
        """The grid values."""
        return tuple(float(v) for v in np.linspace(self.low, self.high, self.n))

    def support(self, nominal: Any, size: int | None) -> list[Any]:
        """The two ends."""
        return [self.low, self.high]


Distribution = Uniform | Normal | Percent | Choice | Grid


def _fill(value: float, size: int | None) -> Any:
    return value if size is None else (value,) * size


# --------------------------------------------------------------------------- targets
@dataclass(frozen=True)
class Target:
    """Where a varied value goes.

    Attributes
    ----------
    path : str
        The dotted path as written, e.g. ``robot.body.inertia[0]``.
    kind : str
        ``robot``, ``initial_state``, ``disturbance``, ``controller`` or ``top``.
    keys : tuple
        Kind-specific address (robot: ``(section, field)``; initial state: ``(name,)``;
        disturbance: ``(k, field)``; controller: ``(key,)``; top: ``(path,)``).
    index : int or None
        Element of a vector field, or None.
    size : int or None
        Length when the path names a whole vector (no index), else None.
    scale : float
        Factor from the file's unit to SI (pi/180 for fields given in degrees, else 1).
    integer : bool
        Whether the field holds an integer.
    """

    path: str
    kind: str
    keys: tuple[Any, ...]
    index: int | None = None
    size: int | None = None
    scale: float = 1.0
    integer: bool = False

    def columns(self) -> list[str]:
        """Result-table column names of this target (one per scalar element)."""
        if self.size is None:
            return [self.path]
        return [f"{self.path}[{j}]" for j in range(self.size)]

    def nominal(self, scenario: Scenario) -> Any:
        """The value in ``scenario``, in the file's unit (a tuple for a whole vector)."""
        if self.kind == "robot":
            section, name = self.keys
            raw = getattr(scenario.robot, name) if section == "" else getattr(
                getattr(scenario.robot, section), name)
        elif self.kind == "initial_state":
            name = self.keys[0]
            if name in _TILT_KEYS:
                tilt, direction = _tilt_of(scenario.x0)
                return tilt if name == "tilt_deg" else direction
            raw = float(scenario.x0[IX[_state_name(name)]])
        elif self.kind == "disturbance":
            k, name = self.keys
            raw = getattr(scenario.disturbances[k], name)
        elif self.kind == "controller":
            raw = scenario.controller_params.get(self.keys[0])
            if raw is None:
                return None
        else:
            raw = _top_value(scenario, self.keys[0])
        if isinstance(raw, tuple | list):
            vec = tuple(float(v) / self.scale for v in raw)
            return vec if self.index is None else vec[self.index]
        if isinstance(raw, str):
            return raw
        return raw if self.integer else (None if raw is None else float(raw) / self.scale)


def _state_name(key: str) -> str:
    if key.endswith("_deg_per_s"):
        return key.removesuffix("_deg_per_s")
    return key.removesuffix("_deg")


def _tilt_of(x0: np.ndarray) -> tuple[float, float]:
    """Tilt [deg] and lean direction of the body's top [deg from world x] of a state."""
    phi, theta = float(x0[IX["phi"]]), float(x0[IX["theta"]])
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, math.cos(phi) * math.cos(theta)))))
    lean = (math.sin(theta) * math.cos(phi), -math.sin(phi))
    direction = math.degrees(math.atan2(lean[1], lean[0])) if tilt > 0 else 0.0
    return tilt, direction


def tilt_to_angles(tilt: float, direction: float) -> tuple[float, float]:
    """Roll and pitch that tilt the body by ``tilt`` towards ``direction``.

    Parameters
    ----------
    tilt : float
        Tilt ``arccos(cos(phi) cos(theta))`` [rad], in [0, pi/2).
    direction : float
        Horizontal direction the top of the body leans towards, from world x towards world y
        [rad] (0: towards +x, i.e. theta > 0; pi/2: towards +y, i.e. phi < 0).

    Returns
    -------
    phi, theta : float
        Roll and pitch [rad] (yaw 0), exact: the body axis is
        ``(sin(tilt) cos(direction), sin(tilt) sin(direction), cos(tilt))``.
    """
    s = math.sin(tilt)
    return -math.asin(s * math.sin(direction)), math.atan2(s * math.cos(direction),
                                                           math.cos(tilt))


def _top_value(scenario: Scenario, path: str) -> Any:
    if path == "duration":
        return scenario.duration
    if path == "sample_time":
        return scenario.sample_time
    if path == "simulation.torque_limit":
        return scenario.torque_limit
    return math.degrees(scenario.fall_tilt)


def _split_path(path: str) -> list[tuple[str, int | None]] | None:
    out: list[tuple[str, int | None]] = []
    for part in path.split("."):
        m = _SEGMENT.match(part)
        if m is None:
            return None
        out.append((m[1], None if m[2] is None else int(m[2])))
    return out


def resolve_target(path: str, scenario: Scenario) -> Target:
    """The :class:`Target` of a dotted path in a scenario.

    Raises
    ------
    BallbotInputError
        With the reason (the caller names file and field).
    """
    parts = _split_path(path)
    if not parts:
        raise BallbotInputError(f"not a valid path ({_PATHS_HELP})")
    head, head_index = parts[0]
    if path in _TOP_PATHS:
        return Target(path, "top", (path,))
    if head == "robot" and head_index is None:
        return _robot_target(path, parts[1:], scenario.robot)
    if head == "initial_state" and head_index is None and len(parts) == 2:
        key, idx = parts[1]
        rates = [f"{a}_dot_deg_per_s" for a in _ANGLES]
        degrees = [f"{a}_deg" for a in _ANGLES]
        if idx is not None or key not in (*STATE_NAMES, *degrees, *rates, *_TILT_KEYS):
            raise BallbotInputError(
                "unknown initial-state entry (allowed: " + ", ".join(
                    (*STATE_NAMES, *degrees, *rates, *_TILT_KEYS)) + ")")
        scale = math.pi / 180.0 if key in degrees or key in rates else 1.0
        return Target(path, "initial_state", (key,), scale=scale)
    if head == "disturbances" and head_index is not None and len(parts) == 2:
        n = len(scenario.disturbances)
        if head_index >= n:
            raise BallbotInputError(f"the base scenario has {n} disturbance(s) "
                                    f"(indices 0 to {n - 1})" if n else
                                    "the base scenario has no disturbances")
        dist = scenario.disturbances[head_index]
        names = [f.name for f in fields(dist) if f.init]
        key, idx = parts[1]
        if key not in names:
            raise BallbotInputError(f"unknown field of a {type(dist).__name__} "
                                    f"(allowed: {', '.join(names)})")
        return _sized(Target(path, "disturbance", (head_index, key)), getattr(dist, key), idx)
    if (head == "controller" and head_index is None and len(parts) == 3
            and parts[1] == ("params", None)):
        key, idx = parts[2]
        return Target(path, "controller", (key,), index=idx)
    if head == "estimator" and head_index is None and len(parts) == 2:
        return _estimator_target(path, parts[1], scenario)
    raise BallbotInputError(f"not a known path ({_PATHS_HELP})")


def _estimator_target(path: str, part: tuple[str, int | None], scenario: Scenario) -> Target:
    """``estimator.KEY[i]``: a numeric key of the base scenario's ``estimator:`` section, in
    the file's unit (validated per run by the section's own parser)."""
    from ballbot.estimators.spec import NUMERIC_KEYS, estimator_section

    if getattr(scenario, "estimator", None) is None:
        raise BallbotInputError("the base scenario has no estimator: section")
    section = estimator_section(scenario.estimator)
    allowed = [k for k in NUMERIC_KEYS if k in section or k == "accel_gate"]
    key, idx = part
    if key not in allowed:
        raise BallbotInputError(f"not a numeric key of the {scenario.estimator.kind} "
                                f"estimator (allowed: {', '.join(allowed)})")
    return _sized(Target(path, "estimator", (key,)), section.get(key, math.inf), idx)


def _sized(target: Target, value: Any, idx: int | None) -> Target:
    """Set index/size of a target from the field's current value."""
    if isinstance(value, tuple | list):
        if idx is None:
            return replace(target, size=len(value))
        if idx >= len(value):
            raise BallbotInputError(f"index {idx} out of range: the field has {len(value)} "
                                    f"elements")
        return replace(target, index=idx)
    if idx is not None:
        raise BallbotInputError("the field is a number, not a list: drop the [index]")
    return target


def _robot_target(path: str, parts: list[tuple[str, int | None]], robot: RobotParams) -> Target:
    if len(parts) == 1 and parts[0] == ("gravity", None):
        return Target(path, "robot", ("", "gravity"))
    if len(parts) != 2 or parts[0][1] is not None or parts[0][0] not in _ROBOT_SECTIONS:
        raise BallbotInputError("a robot path is robot.gravity or robot.SECTION.FIELD[i] with "
                                "SECTION one of " + ", ".join(_ROBOT_SECTIONS))
    section = parts[0][0]
    key, idx = parts[1]
    sub = getattr(robot, section)
    if sub is None:
        raise BallbotInputError(f"the robot has no {section} block")
    names = [f.name for f in fields(sub) if f.init]
    name, scale = key, 1.0
    for (sec, base), suffix in _DEGREE_FIELDS.items():
        if sec == section and key == base + suffix:
            name, scale = base, math.pi / 180.0
        elif sec == section and key == base:
            raise BallbotInputError(f"give it in degrees as robot.{section}.{base}{suffix}, as "
                                    f"in robot files")
    if name not in names:
        shown = [n + _DEGREE_FIELDS.get((section, n), "") for n in names]
        raise BallbotInputError(f"unknown field of robot.{section} (allowed: "
                                f"{', '.join(shown)})")
    value = getattr(sub, name)
    integer = isinstance(value, int) and not isinstance(value, bool)
    return _sized(Target(path, "robot", (section, name), scale=scale, integer=integer), value,
                  idx)


# --------------------------------------------------------------------------- applying
@dataclass
class _Draft:
    """Changes collected for one run before the scenario is rebuilt."""

    robot: dict[tuple[str, str], Any] = field(default_factory=dict)
    x0: dict[int, float] = field(default_factory=dict)
    tilt: dict[str, float] = field(default_factory=dict)
    disturbances: dict[int, dict[str, Any]] = field(default_factory=dict)
    params: dict[str, Any] | None = None
    estimator: dict[str, Any] = field(default_factory=dict)
    top: dict[str, Any] = field(default_factory=dict)


def _as_si(target: Target, value: Any) -> Any:
    """A file-unit value (number or tuple) in SI; integers checked."""
    if isinstance(value, tuple | list):
        return tuple(_as_si(target, v) for v in value)
    if isinstance(value, str):
        return value
    if target.integer:
        if isinstance(value, bool) or not float(value).is_integer():
            raise BallbotInputError(f"{target.path} = {value!r}: an integer is required")
        return int(value)
    return float(value) * target.scale


def _put(draft: _Draft, target: Target, value: Any, scenario: Scenario) -> None:
    """Record ``value`` (file unit) for ``target`` in the draft."""
    si = _as_si(target, value)
    if target.kind == "robot":
        current = draft.robot.get(target.keys)
        if current is None:
            section, name = target.keys
            sub = scenario.robot if section == "" else getattr(scenario.robot, section)
            current = getattr(sub, name)
        draft.robot[target.keys] = _with_element(current, target.index, si)
    elif target.kind == "initial_state":
        key = target.keys[0]
        if key in _TILT_KEYS:
            draft.tilt[key] = float(value)
        else:
            draft.x0[IX[_state_name(key)]] = si
    elif target.kind == "disturbance":
        k, name = target.keys
        changes = draft.disturbances.setdefault(k, {})
        current = changes.get(name, getattr(scenario.disturbances[k], name))
        changes[name] = _with_element(current, target.index, si)
    elif target.kind == "controller":
        if draft.params is None:
            draft.params = copy.deepcopy(scenario.controller_params)
        key = target.keys[0]
        if target.index is None:
            draft.params[key] = list(si) if isinstance(si, tuple) else si
        else:
            current = draft.params.get(key)
            if not isinstance(current, list) or target.index >= len(current):
                raise BallbotInputError(
                    f"{target.path}: the controller's params.{key} must be a list with an "
                    f"element {target.index} to vary one element")
            current = list(current)
            current[target.index] = si
            draft.params[key] = current
    elif target.kind == "estimator":
        from ballbot.estimators.spec import estimator_section

        key = target.keys[0]
        current = draft.estimator.get(key)
        if current is None:
            current = estimator_section(scenario.estimator).get(key, math.inf)
        value = _with_element(current, target.index, si)
        draft.estimator[key] = list(value) if isinstance(value, tuple) else value
    else:
        draft.top[target.keys[0]] = si


def _with_element(current: Any, index: int | None, value: Any) -> Any:
    if index is None:
        return value
    out = list(current)
    out[index] = value
    return tuple(out)


def _finish(draft: _Draft, scenario: Scenario, source: str) -> Scenario:
    """Rebuild the scenario from a draft, validating what changed."""
    changes: dict[str, Any] = {}
    if draft.robot:
        robot = scenario.robot
        sections: dict[str, dict[str, Any]] = {}
        for (section, name), value in draft.robot.items():
            sections.setdefault(section, {})[name] = value
        top_changes = sections.pop("", {})
        for section, values in sections.items():
            top_changes[section] = replace(getattr(robot, section), **values)
        robot = replace(robot, **top_changes)
        check_robot(robot, source)
        changes["robot"] = robot
    if draft.x0 or draft.tilt:
        x0 = np.array(scenario.x0, dtype=float)
        for i, v in draft.x0.items():
            x0[i] = v
        if draft.tilt:
            tilt0, dir0 = _tilt_of(scenario.x0)
            tilt = draft.tilt.get("tilt_deg", tilt0)
            if not (math.isfinite(tilt) and 0.0 <= tilt < 90.0):
                raise BallbotInputError(f"{source}: initial_state.tilt_deg = {tilt!r}: a tilt "
                                        f"in [0, 90) deg is required")
            direction = draft.tilt.get("tilt_direction_deg", dir0)
            phi, theta = tilt_to_angles(math.radians(tilt), math.radians(direction))
            x0[IX["phi"]], x0[IX["theta"]] = phi, theta
        if not np.all(np.isfinite(x0)):
            raise BallbotInputError(f"{source}: the initial state must be finite")
        changes["x0"] = x0
    if draft.disturbances:
        items = list(scenario.disturbances)
        for k, values in draft.disturbances.items():
            try:
                items[k] = replace(items[k], **values)
            except BallbotInputError as exc:
                raise BallbotInputError(f"{source}: disturbances[{k}]: {exc}") from None
        changes["disturbances"] = tuple(items)
    if draft.params is not None:
        parse_params(scenario.controller, scenario.robot, draft.params, source)
        changes["controller_params"] = draft.params
    if draft.estimator:
        changes["estimator"] = _estimator_with(scenario.estimator, draft.estimator, source)
    for path, value in draft.top.items():
        if path == "duration":
            if not (math.isfinite(value) and 0.0 < value <= 1e5):
                raise BallbotInputError(f"{source}: duration = {value!r}: a duration in "
                                        f"(0, 1e5] s is required")
            changes["duration"] = value
        elif path == "sample_time":
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise BallbotInputError(f"{source}: sample_time = {value!r}: a sample time in "
                                        f"(0, 1] s is required")
            changes["sample_time"] = value
        elif path == "simulation.torque_limit":
            if not (math.isfinite(value) and value > 0.0):
                raise BallbotInputError(f"{source}: simulation.torque_limit = {value!r}: a "
                                        f"torque > 0 N m is required")
            changes["torque_limit"] = value
        else:
            if not (math.isfinite(value) and 0.0 < value <= 89.0):
                raise BallbotInputError(f"{source}: simulation.fall_tilt_deg = {value!r}: an "
                                        f"angle in (0, 89] deg is required")
            changes["fall_tilt"] = math.radians(value)
    return replace(scenario, **changes) if changes else scenario


def _estimator_with(spec: Any, values: dict[str, Any], source: str) -> Any:
    """``spec`` with the section keys ``values`` changed, validated by the section's parser;
    the fields not changed keep their bits (no round trip through degrees)."""
    from ballbot.estimators.spec import NUMERIC_KEYS, estimator_section, parse_estimator
    from ballbot.yamlfields import Fields

    section = estimator_section(spec) | values
    parsed = parse_estimator(Fields(source, section, "estimator"))
    return replace(spec, **{NUMERIC_KEYS[k]: getattr(parsed, NUMERIC_KEYS[k]) for k in values})


def check_robot(robot: RobotParams, source: str) -> None:
    """Check a (perturbed) robot against the robot-file rules.

    The robot is written as robot-file data (:func:`ballbot.robotfile.robot_to_dict`) and read
    back with :func:`ballbot.robotfile.parse_robot`, so exactly the rules of robot files apply.

    Raises
    ------
    BallbotInputError
        One line: ``SOURCE: field 'body.mass' = -1.0: a finite number > 0 (in kg) is required``.
    """
    data = robot_to_dict(robot)
    data.pop("provenance", None)
    if data.get("motor") is None:
        data.pop("motor", None)
    parse_robot(data, source=source)


# --------------------------------------------------------------------------- controllers
@dataclass(frozen=True)
class ControllerChoice:
    """One controller of a sweep.

    Attributes
    ----------
    label : str
        Name in results and summaries (default: the kind).
    kind : str
        Controller kind (see :data:`ballbot.controllers.registry.CONTROLLERS`).
    params : dict
        Controller parameters, as under ``controller.params`` of a scenario.
    design_model : str
        Model the controller is designed on.
    sample_time : float
        Controller sample period [s].
    """

    label: str
    kind: str
    params: dict[str, Any]
    design_model: str
    sample_time: float


@dataclass(frozen=True)
class Parameter:
    """A varied path and its distribution."""

    target: Target
    distribution: Distribution


@dataclass(frozen=True)
class RunCase:
    """What one run of a sweep simulates.

    Attributes
    ----------
    run : int
        Run index in ``[0, n_runs)``.
    sample : int
        Sample index (``run // n_controllers``).
    controller : str
        Label of the run's controller.
    values : dict
        Result column -> sampled value, in the units of the spec file.
    scenario : Scenario or None
        The perturbed scenario (the plant side); None for an invalid sample.
    design_scenario : Scenario or None
        The scenario the controller is designed from: the nominal robot with the run's
        controller parameters and sample time (``design: nominal``), or ``scenario`` itself
        (``design: perturbed``).
    invalid : str
        Why the sample is invalid ('' if it is valid).
    """

    run: int
    sample: int
    controller: str
    values: dict[str, Any]
    scenario: Scenario | None
    design_scenario: Scenario | None
    invalid: str = ""


# --------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep spec.

    Attributes
    ----------
    name, description, source : str
        Identification and citation.
    source_file : str
        The file it was read from.
    base : Scenario
        The nominal scenario: the base scenario with ``model``, ``integrator``, ``duration``
        and ``set`` applied.
    controllers : tuple of ControllerChoice
    controller_scenarios : tuple of Scenario
        ``base`` with each controller in turn.
    runs : int
        Samples per controller.
    seed : int
        Root seed of :class:`numpy.random.SeedSequence`.
    design : str
        ``nominal`` or ``perturbed`` (see :data:`DESIGNS`).
    parameters : tuple of Parameter
        The varied paths, in file order.
    metrics : tuple of str
        Metrics kept per run.
    success : dict
        Metric -> upper bound a successful run must meet (besides status ``ok``).
    spec_hash : str
        SHA-256 of everything that determines the runs' results (not ``name``,
        ``description`` or ``success``): a results folder is resumed only with the same hash.
    noise_seed : str
        See :data:`NOISE_SEEDS`.
    run_limit : bool
        A run whose sampled duration and sample time give more than
        :data:`ballbot.runcost.MAX_SAMPLES` samples is invalid (default); False (``ballbot
        sweep --force``) runs it. Not part of ``spec_hash``. The other limits of
        :mod:`ballbot.runcost` are checked on :meth:`extreme_scenarios` before a sweep starts.
    """

    name: str
    description: str
    source: str
    source_file: str
    base: Scenario
    controllers: tuple[ControllerChoice, ...]
    controller_scenarios: tuple[Scenario, ...]
    runs: int
    seed: int
    design: str
    parameters: tuple[Parameter, ...]
    metrics: tuple[str, ...]
    success: dict[str, float]
    spec_hash: str
    noise_seed: str = "per-sample"
    run_limit: bool = True

    @property
    def has_sensor_noise(self) -> bool:
        """Whether runs get their own sensor-noise seed (a base scenario with a sensor model
        or a raw IMU, and ``noise_seed: per-sample``)."""
        return (self.noise_seed == "per-sample"
                and (getattr(self.base, "sensors", None) is not None
                     or getattr(self.base, "imu", None) is not None))

    def noise_seed_of(self, sample: int) -> int:
        """The sensor-noise seed of a sample: the first 32-bit word of
        ``SeedSequence(seed, spawn_key=(sample, crc32("sensors.seed")))``."""
        key = zlib.crc32(b"sensors.seed")
        ss = np.random.SeedSequence(self.seed, spawn_key=(sample, key))
        return int(ss.generate_state(1, np.uint32)[0])

    @property
    def n_runs(self) -> int:
        """Total number of runs (samples times controllers)."""
        return self.runs * len(self.controllers)

    @property
    def grid_parameters(self) -> tuple[Parameter, ...]:
        """The grid entries, in file order."""
        return tuple(p for p in self.parameters if isinstance(p.distribution, Grid))

    @property
    def grid_shape(self) -> tuple[int, ...]:
        """Sizes of the grid entries (``()`` without grids)."""
        return tuple(p.distribution.n for p in self.grid_parameters)  # type: ignore[union-attr]

    @property
    def parameter_columns(self) -> list[str]:
        """Result columns of the varied values."""
        return [c for p in self.parameters for c in p.target.columns()]

    def columns(self) -> list[tuple[str, str]]:
        """Every result column with its type (``int64``, ``string`` or ``float64``)."""
        out = list(BASE_COLUMNS)
        for p in self.parameters:
            kind = "float64"
            if isinstance(p.distribution, Choice) and any(
                    isinstance(o, str) for o in p.distribution.options):
                kind = "string"
            out += [(c, kind) for c in p.target.columns()]
        if self.has_sensor_noise:
            out.append(("sensors.seed", "int64"))
        out += [(m, "float64") for m in self.metrics]
        return out

    def sample_values(self, sample: int, controller: int = 0) -> dict[str, Any]:
        """Sampled value of each varied path for a sample, in file units.

        Parameters
        ----------
        sample : int
            Sample index in ``[0, runs)``.
        controller : int
            Controller index (matters only for ``percent`` of a controller parameter).

        Returns
        -------
        dict
            Path -> value (a float, a string, or a tuple for a whole vector).
        """
        scenario = self.controller_scenarios[controller]
        grid = self.grid_shape
        point = np.unravel_index(sample % math.prod(grid), grid) if grid else ()
        out: dict[str, Any] = {}
        g = 0
        for p in self.parameters:
            dist, target = p.distribution, p.target
            if isinstance(dist, Grid):
                out[target.path] = dist.values[int(point[g])]
                g += 1
                continue
            key = zlib.crc32(target.path.encode("utf-8"))
            rng = np.random.default_rng(np.random.SeedSequence(self.seed,
                                                               spawn_key=(sample, key)))
            out[target.path] = dist.draw(rng, target.nominal(scenario), target.size)
        return out

    def case(self, run: int) -> RunCase:
        """The scenario of run ``run`` (never raises for an invalid sample: see ``invalid``).

        Raises
        ------
        BallbotInputError
            If ``run`` is out of range.
        """
        if isinstance(run, bool) or not isinstance(run, int | np.integer) or not (
                0 <= run < self.n_runs):
            raise BallbotInputError(f"run {run!r} out of range: the sweep '{self.name}' has "
                                    f"{self.n_runs} runs (0 to {self.n_runs - 1})")
        run = int(run)
        c, sample = run % len(self.controllers), run // len(self.controllers)
        base = self.controller_scenarios[c]
        values = self.sample_values(sample, c)
        columns: dict[str, Any] = {}
        for p in self.parameters:
            v = values[p.target.path]
            if p.target.size is None:
                columns[p.target.path] = v
            else:
                for col, x in zip(p.target.columns(), v, strict=True):
                    columns[col] = x
        if self.has_sensor_noise:
            columns["sensors.seed"] = self.noise_seed_of(sample)
        label = self.controllers[c].label
        where = f"{self.source_file}: run {run}"
        try:
            draft = _Draft()
            for p in self.parameters:
                _put(draft, p.target, values[p.target.path], base)
            scenario = _finish(draft, base, where)
        except BallbotInputError as exc:
            return RunCase(run, sample, label, columns, None, None, invalid=str(exc))
        if self.run_limit and any(p.target.kind == "top" for p in self.parameters):
            from ballbot.runcost import check_samples

            try:  # a sampled duration or sample time; the rest: extreme_scenarios()
                check_samples(scenario, where)
            except BallbotInputError as exc:
                return RunCase(run, sample, label, columns, None, None, invalid=str(exc))
        if self.has_sensor_noise:
            scenario = replace(scenario, seed=columns["sensors.seed"])
        design = scenario if self.design == "perturbed" else replace(scenario, robot=base.robot)
        return RunCase(run, sample, label, columns, scenario, design)

    def extreme_scenarios(self) -> list[tuple[str, Scenario]]:
        """The scenarios whose run size stands for the sweep's (``ballbot sweep`` checks them
        with :func:`ballbot.runcost.check_run_cost` before it starts).

        Each controller's base scenario, and it with each varied robot field, duration or
        sample time at the values of its distribution's support (both ends of a uniform,
        percent or grid, every choice, a normal's mean), one at a time. A value that is not
        allowed is left out (its runs are invalid anyway).

        Returns
        -------
        list of (str, Scenario)
            What to name in a message (file, controller, path and value), and the scenario.
        """
        out: list[tuple[str, Scenario]] = []
        for choice, base in zip(self.controllers, self.controller_scenarios, strict=True):
            where = f"{short_path(self.source_file)}: controller {choice.label}"
            out.append((where, base))
            for p in self.parameters:
                if p.target.kind not in ("robot", "top"):
                    continue
                for value in p.distribution.support(p.target.nominal(base), p.target.size):
                    at = f"{where}, {p.target.path} = {show_value(value, 40)}"
                    try:
                        draft = _Draft()
                        _put(draft, p.target, value, base)
                        out.append((at, _finish(draft, base, at)))
                    except BallbotInputError:
                        continue
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain data describing the sweep (for manifests and summaries)."""
        return {
            "name": self.name, "description": self.description, "source": self.source,
            "source_file": self.source_file, "scenario": self.base.name,
            "robot": self.base.robot.name, "model": self.base.model,
            "integrator": self.base.integrator, "duration_s": self.base.duration,
            "runs_per_controller": self.runs, "n_runs": self.n_runs, "seed": self.seed,
            "design": self.design,
            "controllers": [{"label": c.label, "kind": c.kind, "params": c.params,
                             "design_model": c.design_model, "sample_time_s": c.sample_time}
                            for c in self.controllers],
            "vary": {p.target.path: _dist_dict(p.distribution) for p in self.parameters},
            "grid_shape": list(self.grid_shape), "metrics": list(self.metrics),
            "success": {"status": "ok", "max": dict(self.success)},
            "noise_seed": self.noise_seed if (getattr(self.base, "sensors", None) is not None
                                              or getattr(self.base, "imu", None) is not None)
            else None,
            "spec_hash": self.spec_hash,
        }


def _dist_dict(dist: Distribution) -> dict[str, Any]:
    if isinstance(dist, Uniform):
        return {"uniform": [dist.low, dist.high]}
    if isinstance(dist, Normal):
        return {"normal": [dist.mean, dist.std]}
    if isinstance(dist, Percent):
        return {"percent": dist.percent, **({"independent": True} if dist.independent else {})}
    if isinstance(dist, Choice):
        return {"choice": [list(o) if isinstance(o, tuple) else o for o in dist.options]}
    return {"grid": [dist.low, dist.high, dist.n]}


# --------------------------------------------------------------------------- files
def builtin_sweep_names() -> list[str]:
    """Names of the sweeps shipped with the package, sorted."""
    return builtin_names("sweeps")


def resolve_sweep_path(name_or_path: str | Path) -> Path:
    """The file behind a built-in sweep name or a path (one-line error if neither)."""
    return resolve("sweeps", name_or_path, "sweep")


def load_sweep(name_or_path: str | Path) -> SweepSpec:
    """Load and validate a sweep spec by built-in name or path."""
    path = resolve_sweep_path(name_or_path)
    return parse_sweep(load_yaml_mapping(path), source=str(path), base_dir=path.parent)


def parse_sweep(data: dict[str, Any], source: str = "<sweep>",
                base_dir: Path | None = None) -> SweepSpec:
    """Validate a parsed sweep mapping.

    Parameters
    ----------
    data : dict
        As from ``yaml.safe_load``.
    source : str
        Name used in error messages.
    base_dir : Path, optional
        Directory against which a relative scenario path is resolved.

    Raises
    ------
    BallbotInputError
        One line naming the file, the field, the value and what is allowed.
    """
    top = Fields(source, data)
    stem = Path(source).stem if source and not source.startswith("<") else "sweep"
    name = top.string("name", stem)
    description = top.string("description", "")
    cite = top.string("source", "")
    scenario, scenario_data = _read_base_scenario(top, base_dir)

    model = top.string("model", scenario.model, choices=MODELS)
    integrator = top.string("integrator", scenario.integrator, choices=INTEGRATORS)
    duration = top.number("duration", scenario.duration, positive=True, maximum=1e5, unit="s")
    scenario = replace(scenario, model=model, integrator=integrator, duration=duration)
    design = top.string("design", "nominal", choices=DESIGNS)

    controllers = _parse_controllers(top, scenario)

    # `set`: fixed overrides of the nominal scenario, applied before anything is sampled.
    fixed = top.raw("set", {}) or {}
    if not isinstance(fixed, dict):
        raise top.error("set", fixed, "a mapping of path: value is required")
    scenarios = []
    for choice in controllers:
        sc = replace(scenario, controller=choice.kind, controller_params=choice.params,
                     design_model=choice.design_model, sample_time=choice.sample_time)
        draft = _Draft()
        for path, value in fixed.items():
            where = top.path(f"set.{path}")
            try:
                target = resolve_target(str(path), sc)
                single = _Draft()
                _put(single, target, _fixed_value(value, target), sc)
                _finish(single, sc, f"set.{path}")
                _put(draft, target, _fixed_value(value, target), sc)
            except BallbotInputError as exc:
                raise FieldError(source, where, value, _reason(exc)) from None
        try:
            sc = _finish(draft, sc, f"{source} (set)")
        except BallbotInputError as exc:
            raise FieldError(source, "set", fixed, _reason(exc)) from None
        scenarios.append(sc)
    base = scenarios[0]

    parameters = _parse_vary(top, scenarios)
    grid_points = math.prod(p.distribution.n for p in parameters  # type: ignore[union-attr]
                            if isinstance(p.distribution, Grid))
    has_grid = any(isinstance(p.distribution, Grid) for p in parameters)
    random = any(not isinstance(p.distribution, Grid) for p in parameters)
    if has_grid:
        runs = top.integer("runs", grid_points, minimum=1, maximum=10_000_000)
        if runs % grid_points:
            raise top.error("runs", runs, f"a multiple of the {grid_points} grid points is "
                            "required (every grid point the same number of times)")
    else:
        runs = top.integer("runs", minimum=1, maximum=10_000_000)
    seed = top.integer("seed", 0, minimum=0) if not random else top.integer("seed", minimum=0)

    known = known_metrics()
    metrics = _parse_metrics(top, known, default_metrics(bool(base.disturbances)))
    noise_seed = top.string("noise_seed", "per-sample", choices=NOISE_SEEDS)
    success = _parse_success(top, known)
    metrics = metrics + tuple(m for m in success if m not in metrics)
    top.finish()

    identity = {
        "scenario": scenario_data, "robot": _robot_identity(base.robot),
        "model": model, "integrator": integrator, "duration": duration, "design": design,
        "controllers": [vars(c) for c in controllers], "set": fixed, "runs": runs,
        "seed": seed, "vary": {p.target.path: _dist_dict(p.distribution) for p in parameters},
        "metrics": list(metrics), "noise_seed": noise_seed,
    }
    digest = hashlib.sha256(json.dumps(identity, sort_keys=True, default=_json_default)
                            .encode("utf-8")).hexdigest()
    return SweepSpec(
        name=name, description=description, source=cite, source_file=source, base=base,
        controllers=controllers, controller_scenarios=tuple(scenarios), runs=runs, seed=seed,
        design=design, parameters=parameters, metrics=metrics, success=success,
        spec_hash=digest, noise_seed=noise_seed,
    )


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    return str(obj)


def _robot_identity(robot: RobotParams) -> dict[str, Any]:
    data = robot_to_dict(robot)
    data.pop("provenance", None)
    data.pop("source", None)
    return data


def _reason(exc: BallbotInputError) -> str:
    """The 'allowed' part of an error, without a repeated file name."""
    if isinstance(exc, FieldError):
        return f"{exc.field}: {exc.allowed}"
    return str(exc)


def _read_base_scenario(top: Fields, base_dir: Path | None) -> tuple[Scenario, Any]:
    """The base scenario (built-in name, path or inline mapping) and its raw data."""
    raw = top.raw("scenario")
    if isinstance(raw, dict):
        try:
            scenario = parse_scenario(raw, source=f"{top.source} (scenario)", base_dir=base_dir)
        except FieldError as exc:
            raise FieldError(top.source, f"scenario.{exc.field}", exc.value,
                             exc.allowed) from None
        return scenario, raw
    if not isinstance(raw, str):
        raise top.error("scenario", raw, "a built-in scenario name, a path to a scenario file, "
                        "or an inline scenario mapping is required")
    ref = raw
    if base_dir is not None and not Path(ref).is_absolute() and is_file(base_dir / ref):
        ref = str(base_dir / ref)
    try:
        scenario = load_scenario(ref)
    except UnknownNameError as exc:
        raise top.error("scenario", raw, exc.reason) from None
    except BallbotInputError as exc:
        raise top.error("scenario", raw, str(exc)) from None
    path = Path(scenario.source_file)
    data = load_yaml_mapping(path) if is_file(path) else raw
    return scenario, data


def _parse_controllers(top: Fields, scenario: Scenario) -> tuple[ControllerChoice, ...]:
    raw = top.raw("controllers", None)
    if raw is None:
        return (ControllerChoice(scenario.controller, scenario.controller,
                                 dict(scenario.controller_params), scenario.design_model,
                                 scenario.sample_time),)
    if not isinstance(raw, list) or not raw:
        raise top.error("controllers", raw, "a non-empty list of controller kinds or "
                        "{kind, params, design_model, sample_time, label} mappings is required")
    out: list[ControllerChoice] = []
    for k, item in enumerate(raw):
        where = f"controllers[{k}]"
        f = Fields(top.source, {"kind": item} if isinstance(item, str) else item, where)
        kind = f.string("kind", choices=tuple(CONTROLLERS))
        same = kind == scenario.controller
        params = f.raw("params", dict(scenario.controller_params) if same else {})
        params = {} if params is None else params
        if not isinstance(params, dict):
            raise f.error("params", params, "a mapping of controller parameters is required")
        default_model = scenario.design_model if same else CONTROLLERS[kind].design_model
        design_model = f.string("design_model", default_model, choices=MODELS)
        sample_time = f.number("sample_time", scenario.sample_time, positive=True,
                               maximum=1.0, unit="s")
        label = f.string("label", kind)
        f.finish()
        if any(c.label == label for c in out):
            raise FieldError(top.source, f"{where}.label", label,
                             "labels must be unique (give each entry its own label)")
        parse_params(kind, scenario.robot, params, top.source, prefix=f"{where}.params")
        out.append(ControllerChoice(label, kind, params, design_model, sample_time))
    return tuple(out)


def _fixed_value(value: Any, target: Target) -> Any:
    """A `set` value as a number, string or tuple, checked against the target's shape."""
    if isinstance(value, list):
        if target.kind != "controller" and target.size != len(value):
            raise BallbotInputError("a single number is required" if target.size is None
                                    else f"a list of {target.size} numbers is required")
        return tuple(_number(v) for v in value)
    if isinstance(value, str) and target.kind == "controller":
        return value
    if target.size is not None:
        raise BallbotInputError(f"a list of {target.size} numbers is required")
    return _number(value)


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise BallbotInputError("a finite number is required")
    try:
        v = float(value)
    except OverflowError:  # an integer beyond the float range
        v = math.inf
    if not math.isfinite(v):
        raise BallbotInputError("a finite number is required")
    return v


def _parse_vary(top: Fields, scenarios: list[Scenario]) -> tuple[Parameter, ...]:
    raw = top.raw("vary", {}) or {}
    if not isinstance(raw, dict):
        raise top.error("vary", raw, "a mapping of path: {distribution} is required")
    out: list[Parameter] = []
    tilt_paths = {f"initial_state.{k}" for k in _TILT_KEYS}
    angle_paths = {f"initial_state.{a}{s}" for a in ("phi", "theta") for s in ("", "_deg")}
    for path, spec in raw.items():
        where = f"vary.{path}"
        try:
            target = resolve_target(str(path), scenarios[0])
        except BallbotInputError as exc:
            raise FieldError(top.source, where, spec, _reason(exc)) from None
        target = _size_controller_target(target, scenarios, None)
        dist = _parse_distribution(Fields(top.source, spec, where), target)
        try:
            target = _size_controller_target(target, scenarios, dist)
        except BallbotInputError as exc:
            raise FieldError(top.source, where, spec, str(exc)) from None
        for sc in scenarios:
            _check_support(top.source, where, spec, target, dist, sc)
        out.append(Parameter(target, dist))
    paths = {p.target.path for p in out}
    if paths & tilt_paths and paths & angle_paths:
        raise FieldError(top.source, "vary", sorted(paths & (tilt_paths | angle_paths)),
                         "vary either initial_state.tilt_deg / tilt_direction_deg or phi / "
                         "theta, not both")
    if "initial_state.tilt_direction_deg" in paths and "initial_state.tilt_deg" not in paths:
        tilt, _ = _tilt_of(scenarios[0].x0)
        if tilt == 0.0:
            raise FieldError(top.source, "vary.initial_state.tilt_direction_deg", raw[
                "initial_state.tilt_direction_deg"], "a direction needs a tilt: vary "
                "initial_state.tilt_deg too or give the base scenario an initial tilt")
    return tuple(out)


def _size_controller_target(target: Target, scenarios: list[Scenario],
                            dist: Distribution | None) -> Target:
    """A whole-list controller parameter gets its length from the controllers' nominal lists
    or from the options of a choice, so that it is stored one column per element."""
    if target.kind != "controller" or target.index is not None or target.size is not None:
        return target
    sizes = {len(n) for n in (target.nominal(sc) for sc in scenarios) if isinstance(n, tuple)}
    if isinstance(dist, Choice) and isinstance(dist.options[0], tuple):
        sizes |= {len(o) for o in dist.options}
    if len(sizes) > 1:
        raise BallbotInputError(f"{target.path}: lists of one length are required (got "
                                f"lengths {sorted(sizes)})")
    return replace(target, size=sizes.pop()) if sizes else target


def _parse_distribution(f: Fields, target: Target) -> Distribution:
    present = [k for k in DISTRIBUTION_KINDS if f.has(k)]
    extra = 1 if present == ["percent"] and f.has("independent") else 0
    if len(present) != 1 or len(f.data) != 1 + extra:
        raise FieldError(f.source, f.prefix, dict(f.data),
                         "exactly one of {uniform: [lo, hi]}, {normal: [mean, std]}, "
                         "{percent: p[, independent: true]}, {choice: [...]}, {grid: [lo, hi, n]} "
                         "is required")
    kind = present[0]
    whole = target.size is not None
    if whole and kind not in ("percent", "choice"):
        raise f.error(kind, f.data[kind], f"{target.path} is a list of {target.size} numbers: "
                      f"vary one element ({target.path}[0], ...) or use percent or choice")
    if target.integer and kind not in ("choice", "grid"):
        raise f.error(kind, f.data[kind], f"{target.path} is an integer: use choice or grid")
    if kind == "uniform":
        lo, hi = f.vector("uniform", 2)
        if not lo < hi:
            raise f.error("uniform", [lo, hi], "[low, high] with low < high is required")
        return Uniform(lo, hi)
    if kind == "normal":
        mean, std = f.vector("normal", 2)
        if not std > 0:
            raise f.error("normal", [mean, std], "[mean, std] with std > 0 is required")
        return Normal(mean, std)
    if kind == "percent":
        p = f.number("percent", positive=True, maximum=99.999, unit="%")
        independent = f.raw("independent", False)
        if not isinstance(independent, bool):
            raise f.error("independent", independent, "true or false is required")
        if independent and not whole:
            raise f.error("independent", independent, f"only for a whole vector; "
                          f"{target.path} is a single number")
        return Percent(p, independent)
    if kind == "grid":
        raw = f.raw("grid")
        if (not isinstance(raw, list) or len(raw) != 3 or isinstance(raw[2], bool)
                or not isinstance(raw[2], int)):
            raise f.error("grid", raw, "[low, high, n] with n an integer >= 1 is required")
        lo, hi = (Fields(f.source, {"v": v}, f.path("grid")).number("v") for v in raw[:2])
        n = raw[2]
        if n < 1 or n > 100_000 or (n > 1 and lo == hi) or (n == 1 and lo != hi):
            raise f.error("grid", raw, "[low, high, n] with 1 <= n <= 100000 (n = 1 only with "
                          "low = high) and low != high is required")
        return Grid(lo, hi, n)
    options = f.raw("choice")
    if not isinstance(options, list) or not options:
        raise f.error("choice", options, "a non-empty list of values is required")
    parsed = []
    for opt in options:
        try:
            parsed.append(_fixed_value(opt, target))
        except BallbotInputError as exc:
            raise f.error("choice", options, f"every option: {exc}") from None
    if len({type(o) for o in parsed}) > 1:
        raise f.error("choice", options, "options must be all numbers, all strings or all "
                      "lists")
    return Choice(tuple(parsed))


def _check_support(source: str, where: str, spec: Any, target: Target, dist: Distribution,
                   scenario: Scenario) -> None:
    """Raise a FieldError if a representative value of the distribution is not allowed."""
    nominal = target.nominal(scenario)
    if isinstance(dist, Percent):
        if nominal is None or isinstance(nominal, str):
            raise FieldError(source, where, spec, f"percent needs a numeric nominal value; "
                             f"{target.path} has none here: use uniform or choice")
        if (not isinstance(nominal, tuple) and nominal == 0.0) or (
                isinstance(nominal, tuple) and any(v == 0.0 for v in nominal)):
            raise FieldError(source, where, spec, f"the nominal {target.path} is 0, so a "
                             f"percentage of it is always 0: use uniform")
    for value in dist.support(nominal, target.size):
        draft = _Draft()
        try:
            _put(draft, target, value, scenario)
            _finish(draft, scenario, f"{target.path} = {show_value(value)}")
        except BallbotInputError as exc:
            raise FieldError(source, where, spec, f"{target.path} = {show_value(value)} is not "
                             f"allowed: {_reason(exc)}") from None


def _parse_metrics(top: Fields, known: tuple[str, ...],
                   default: tuple[str, ...]) -> tuple[str, ...]:
    raw = top.raw("metrics", None)
    if raw is None:
        return default
    if (not isinstance(raw, list) or not raw or not all(isinstance(m, str) for m in raw)):
        raise top.error("metrics", raw, "a non-empty list of metric names is required "
                        f"(allowed: {listing(known, 120)}; docs/sweep-file.md, Metrics)")
    for m in raw:
        if m not in known:
            raise top.error("metrics", raw, f"unknown metric '{m}'{did_you_mean(m, known)} "
                            f"(allowed: {listing(known, 120)}; docs/sweep-file.md, Metrics)")
    if len(set(raw)) != len(raw):
        raise top.error("metrics", raw, "each metric once")
    return tuple(raw)


def _parse_success(top: Fields, known: tuple[str, ...]) -> dict[str, float]:
    f = top.section("success", {})
    out: dict[str, float] = {}
    for key in list(f.data):
        if key not in known:
            raise f.error(str(key), f.data[key], f"unknown metric{did_you_mean(key, known)} "
                          f"(allowed: {listing(known, 120)}; docs/sweep-file.md, Metrics)")
        out[str(key)] = f.number(str(key))
    f.finish()
    return out
