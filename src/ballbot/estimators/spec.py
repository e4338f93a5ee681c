"""The scenario file's ``estimator:`` section (docs/scenario-file.md, docs/estimation.md).

Degrees at the file's edge (``_deg`` keys), SI inside (:class:`~ballbot.estimators.definition.
EstimatorSpec`). Each kind reads its own keys; another kind's key is an unknown field.
"""

from __future__ import annotations

import math
from typing import Any

from ballbot.estimators.definition import ESTIMATOR_KINDS, EstimatorSpec
from ballbot.yamlfields import Fields

_DEG = math.pi / 180.0
_BASE = EstimatorSpec()

#: The section's numeric keys and the :class:`EstimatorSpec` field each sets (what a sweep
#: can vary: ``estimator.KEY[i]``, in the key's unit).
NUMERIC_KEYS: dict[str, str] = {
    "accel_gate": "accel_gate",
    "velocity_time_constant": "velocity_time_constant",
    "gyro_bias_deg_per_s": "gyro_bias",
    "time_constant": "time_constant",
    "gyro_noise_density_deg_per_s_per_sqrt_hz": "gyro_noise",
    "gyro_bias_walk_deg_per_s2_per_sqrt_hz": "bias_walk",
    "accel_noise": "accel_noise",
    "attitude_std_deg": "attitude_std",
    "bias_std_deg_per_s": "bias_std",
}


def parse_estimator(f: Fields) -> EstimatorSpec:
    """An :class:`EstimatorSpec` from the ``estimator:`` section (one-line errors).

    Parameters
    ----------
    f : Fields
        The section.
    """
    kind = f.string("kind", _BASE.kind, choices=ESTIMATOR_KINDS)
    initial = _initial_attitude(f)
    gate = math.inf if f.raw("accel_gate", None) is None else f.number(
        "accel_gate", positive=True, unit="m/s^2")
    flags = {}
    for key in ("compensate_rotation", "compensate_ball"):
        flags[key] = f.raw(key, getattr(_BASE, key))
        if not isinstance(flags[key], bool):
            raise f.error(key, flags[key], "true or false is required")
    values = dict(
        kind=kind, initial_attitude=initial, accel_gate=gate, **flags,
        velocity_time_constant=f.number("velocity_time_constant", _BASE.velocity_time_constant,
                                        minimum=0.0, maximum=1e3, unit="s"),
        gyro_bias=tuple(_DEG * v for v in f.vector(
            "gyro_bias_deg_per_s", 3, [v / _DEG for v in _BASE.gyro_bias], minimum=-1e4,
            maximum=1e4, unit="deg/s")),
    )
    if kind == "complementary":
        values["time_constant"] = f.number("time_constant", _BASE.time_constant, minimum=0.0,
                                           maximum=1e4, unit="s")
    else:
        values.update(
            gyro_noise=_DEG * f.number("gyro_noise_density_deg_per_s_per_sqrt_hz",
                                       _BASE.gyro_noise / _DEG, minimum=0.0, maximum=1e3,
                                       unit="deg/s/sqrt(Hz)"),
            bias_walk=_DEG * f.number("gyro_bias_walk_deg_per_s2_per_sqrt_hz",
                                      _BASE.bias_walk / _DEG, minimum=0.0, maximum=1e3,
                                      unit="deg/s^2/sqrt(Hz)"),
            accel_noise=f.number("accel_noise", _BASE.accel_noise, positive=True, maximum=1e3,
                                 unit="m/s^2"),
            attitude_std=tuple(_DEG * v for v in f.vector(
                "attitude_std_deg", 3, [v / _DEG for v in _BASE.attitude_std], minimum=0.0,
                maximum=180.0, unit="deg")),
            bias_std=_DEG * f.number("bias_std_deg_per_s", _BASE.bias_std / _DEG, minimum=0.0,
                                     maximum=1e4, unit="deg/s"),
        )
    f.finish()
    return EstimatorSpec(**values)


def estimator_section(spec: EstimatorSpec) -> dict[str, Any]:
    """The ``estimator:`` section that :func:`parse_estimator` reads back as ``spec``.

    The keys of ``spec.kind`` only, in the file's units (degrees where the key says so);
    what sweeps change and re-validate through :func:`parse_estimator`.
    """
    out: dict[str, Any] = {"kind": spec.kind}
    if spec.initial_attitude is not None:
        out["initial_attitude"] = {f"{n}_deg": v / _DEG for n, v in
                                   zip(("phi", "theta", "psi"), spec.initial_attitude,
                                       strict=True)}
    if math.isfinite(spec.accel_gate):
        out["accel_gate"] = spec.accel_gate
    out.update(compensate_rotation=spec.compensate_rotation,
               compensate_ball=spec.compensate_ball,
               velocity_time_constant=spec.velocity_time_constant,
               gyro_bias_deg_per_s=[v / _DEG for v in spec.gyro_bias])
    if spec.kind == "complementary":
        out["time_constant"] = spec.time_constant
    else:
        out.update(gyro_noise_density_deg_per_s_per_sqrt_hz=spec.gyro_noise / _DEG,
                   gyro_bias_walk_deg_per_s2_per_sqrt_hz=spec.bias_walk / _DEG,
                   accel_noise=spec.accel_noise,
                   attitude_std_deg=[v / _DEG for v in spec.attitude_std],
                   bias_std_deg_per_s=spec.bias_std / _DEG)
    return out


def _initial_attitude(f: Fields) -> tuple[float, float, float] | None:
    """``initial_attitude``: ``accelerometer`` (default) or ``{phi_deg, theta_deg, psi_deg}``."""
    raw = f.raw("initial_attitude", "accelerometer")
    if raw == "accelerometer":
        return None
    if not isinstance(raw, dict):
        raise f.error("initial_attitude", raw, "'accelerometer' or a mapping of phi_deg, "
                      "theta_deg, psi_deg is required")
    g = f.section("initial_attitude")
    # pitch short of the Euler-angle singularity at 90 deg
    out = tuple(_DEG * g.number(f"{name}_deg", 0.0, minimum=-limit, maximum=limit, unit="deg")
                for name, limit in (("phi", 360.0), ("theta", 89.0), ("psi", 360.0)))
    g.finish()
    return out  # type: ignore[return-value]
