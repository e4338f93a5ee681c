"""Model files of a robot for other tools: MJCF (MuJoCo) and URDF (docs/model-export.md).

:func:`export_model` is ``ballbot export-model ROBOT --format mjcf|urdf --out FILE``: the MJCF
that the MuJoCo cross-check runs (:mod:`ballbot.modelexport.mjcf`) or a URDF of the same robot
(:mod:`ballbot.modelexport.urdf`). Writing needs nothing beyond the base install.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ballbot.errors import BallbotInputError

FORMATS: tuple[str, ...] = ("mjcf", "urdf")
"""Formats of :func:`model_text` and :func:`export_model`."""

_SUFFIXES = {".xml": "mjcf", ".mjcf": "mjcf", ".urdf": "urdf"}


def format_from_suffix(path: str | Path) -> str | None:
    """The format a file name's suffix implies (``.xml``/``.mjcf``: mjcf, ``.urdf``), or None."""
    return _SUFFIXES.get(Path(path).suffix.lower())


def model_text(robot: Any, fmt: str) -> str:
    """The model file's text of a robot.

    Parameters
    ----------
    robot : RobotParams, str or Path
        A loaded robot, a built-in robot name or a robot file.
    fmt : {"mjcf", "urdf"}

    Raises
    ------
    BallbotInputError
        An unknown robot or format, or a robot the format cannot hold (MJCF: friction).
    """
    from ballbot.robotfile import load_robot

    if fmt not in FORMATS:
        raise BallbotInputError(f"model format '{fmt}': choose from {', '.join(FORMATS)}")
    params = load_robot(robot)
    if fmt == "mjcf":
        from ballbot.modelexport.mjcf import mjcf

        return mjcf(params)
    from ballbot.modelexport.urdf import urdf

    return urdf(params)


def export_model(robot: Any, fmt: str, out: str | Path) -> Path:
    """Write a robot's model file atomically (its folder created) and return its path.

    Parameters
    ----------
    robot : RobotParams, str or Path
        A loaded robot, a built-in robot name or a robot file.
    fmt : {"mjcf", "urdf"}
    out : str or Path
        The file to write (replaced if it exists).

    Raises
    ------
    BallbotInputError
        As :func:`model_text`, or if ``out`` cannot be written (one line, the reason).
    """
    from ballbot.resultfiles import atomic_write_text

    text = model_text(robot, fmt)
    out = Path(out)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        if out.is_dir():
            raise IsADirectoryError(21, "is a folder, not a file")
        return atomic_write_text(out, text)
    except OSError as exc:
        raise BallbotInputError(f"--out {out}: cannot write it: "
                                f"{exc.strerror or exc}") from None
