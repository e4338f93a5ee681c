"""A scenario with changes from the command line: ``--robot``, ``--controller``, ``--duration``
and ``--set KEY=VALUE``.

The changes are made to the scenario file's parsed mapping before it is validated
(:func:`ballbot.scenarios.parse_scenario`), so a value given on the command line is checked
exactly as the same value written in the file; an error it causes names the option that gave
it (``--set initial_state.phi_deg=abc: field 'initial_state.phi_deg' = 'abc': a number is
required (in deg)``). A ``--set`` value is YAML (:func:`ballbot.yamlfields.load_yaml_text`): a
number, a string, ``null``, a flow list ``[1, 0]`` or a flow mapping ``{kind: step, target: [1,
0]}``. Keys are dotted paths into the file, with ``[i]`` for a list element:
``initial_state.phi_deg``, ``controller.params.pi_gains``, ``disturbances[0].start``. Missing
mappings on the way are created (``--set sensors.seed=3`` adds a ``sensors`` section). See
docs/scenario-file.md, "Changing a scenario from the command line".
"""

from __future__ import annotations

import copy
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ballbot.errors import BallbotInputError, FieldError

_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
_ROBOT_KEYS = frozenset({"ball", "body", "drive"})


@dataclass(frozen=True)
class Override:
    """One change to a scenario mapping.

    Attributes
    ----------
    path : tuple of str and int
        Keys (str) and list indices (int) from the top of the mapping.
    value : object
        The new value, as YAML would parse it.
    origin : str
        The option that gave it, as typed (``--set a.b=1``), for error messages.
    """

    path: tuple[str | int, ...]
    value: Any
    origin: str

    @property
    def key(self) -> str:
        """The path as written in error messages: ``a.b[0].c``."""
        out = ""
        for seg in self.path:
            out += f"[{seg}]" if isinstance(seg, int) else (f".{seg}" if out else seg)
        return out


def parse_set(text: str) -> Override:
    """An :class:`Override` from ``KEY=VALUE`` (the text of one ``--set``).

    Raises
    ------
    BallbotInputError
        One line naming ``--set`` and the key, if the key is not a dotted path or the value is
        not valid YAML.
    """
    from ballbot.yamlfields import load_yaml_text

    origin = f"--set {text}"
    key, eq, value = text.partition("=")
    key = key.strip()
    if not eq or not key:
        raise BallbotInputError(f"{origin}: KEY=VALUE is required (e.g. --set "
                                "initial_state.phi_deg=5)")
    path: list[str | int] = []
    for part in key.split("."):
        m = _SEGMENT.match(part.strip())
        if m is None:
            raise BallbotInputError(f"--set {key}: the key must be a dotted path of field "
                                    "names, with [i] for a list element (e.g. "
                                    "disturbances[0].start)")
        path.append(m[1])
        path.extend(int(i) for i in re.findall(r"\[(\d+)\]", m[2]))
    return Override(tuple(path), load_yaml_text(value, f"--set {key}"), origin)


def apply_overrides(data: dict[str, Any], overrides: Sequence[Override]) -> dict[str, Any]:
    """A copy of a scenario mapping with the overrides applied in order (later ones win).

    Raises
    ------
    BallbotInputError
        If a path runs through a value that is not a mapping or a list, or past a list's end.
    """
    out = copy.deepcopy(data)
    for ov in overrides:
        node: Any = out
        for depth, seg in enumerate(ov.path):
            last = depth == len(ov.path) - 1
            where = Override(ov.path[:depth], None, "").key or "the top level"
            if node is None:
                raise BallbotInputError(f"{ov.origin}: '{where}' is not in this scenario")
            if isinstance(seg, int):
                if not isinstance(node, list):
                    raise BallbotInputError(f"{ov.origin}: '{where}' is {_short(node)}, not a "
                                            "list")
                if seg >= len(node):
                    n = len(node)
                    raise BallbotInputError(
                        f"{ov.origin}: '{where}' has {n} entries"
                        + (f" (indices 0 to {n - 1})" if n else ""))
            elif not isinstance(node, dict):
                raise BallbotInputError(f"{ov.origin}: '{where}' is {_short(node)}, not a "
                                        "mapping of fields")
            if last:
                node[seg] = copy.deepcopy(ov.value)
                break
            nxt = node[seg] if isinstance(seg, int) else node.get(seg)
            if nxt is None and isinstance(seg, str) and isinstance(ov.path[depth + 1], str):
                nxt = node[seg] = {}  # a missing section: create it
            node = nxt
    return out


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def blame(exc: BallbotInputError, overrides: Sequence[Override]) -> BallbotInputError:
    """The error, naming the option that set its field if one did (the last such one)."""
    if not isinstance(exc, FieldError):
        return exc
    field = exc.field
    for ov in reversed(overrides):
        key = ov.key
        if field == key or any(a.startswith(b + sep) for a, b in ((field, key), (key, field))
                               for sep in (".", "[")):
            return FieldError(ov.origin, field, exc.value, exc.allowed)
    return exc


def _kind_hint(path: Path, data: dict[str, Any], option: str) -> None:
    """A one-line hint when a robot file is given as a scenario, or the other way round."""
    if option == "scenario" and "robot" not in data and _ROBOT_KEYS <= data.keys():
        raise BallbotInputError(f"{path} is a robot file: use 'ballbot simulate SCENARIO "
                                f"--robot {path}' (built-in scenarios: ballbot scenarios)")
    if option == "scenario" and "robot" not in data and "scenario" in data:
        raise BallbotInputError(f"{path} is a sweep file: use 'ballbot sweep {path} --out DIR'")
    if option == "robot" and "robot" in data and not _ROBOT_KEYS <= data.keys():
        raise BallbotInputError(f"--robot {path}: a scenario file, not a robot file: give it "
                                "as the SCENARIO argument")


def robot_reference(name_or_path: str) -> str:
    """What ``--robot`` puts in the scenario: a built-in name, or the file's absolute path (so
    that it resolves from the scenario's folder too). Checks that the robot loads."""
    from ballbot.builtins import builtin_names
    from ballbot.robotfile import load_robot, resolve_robot_path
    from ballbot.yamlfields import load_yaml_mapping

    text = str(name_or_path)
    if text in builtin_names("robots"):
        return text
    try:
        path = resolve_robot_path(text)
    except BallbotInputError as exc:
        raise BallbotInputError(f"--robot {text}: {exc}") from None
    _kind_hint(path, load_yaml_mapping(path), "robot")
    load_robot(path)
    return str(path.resolve())


def load_scenario_with(
    name_or_path: str | Path, *, robot: str | None = None, controller: str | None = None,
    duration: float | None = None, sets: Sequence[str] = (),
) -> tuple[Any, list[str]]:
    """Load a scenario with command-line changes.

    Parameters
    ----------
    name_or_path : str or Path
        Built-in scenario name or path to a scenario file.
    robot : str, optional
        Built-in robot name or robot file that replaces the scenario's robot (the controller
        is designed for it).
    controller : str, optional
        Controller kind that replaces the scenario's; its parameters are dropped unless the
        kind is the scenario's own (give new ones with ``--set controller.params.KEY=VALUE``).
    duration : float, optional
        Simulated time [s].
    sets : sequence of str
        ``KEY=VALUE`` texts (:func:`parse_set`), applied last, in order.

    Returns
    -------
    scenario : Scenario
    changes : list of str
        The options applied, as typed (for the result's summary).
    """
    from ballbot.scenarios import parse_scenario, resolve_scenario_path
    from ballbot.yamlfields import load_yaml_mapping

    path = resolve_scenario_path(name_or_path)
    data = load_yaml_mapping(path)
    _kind_hint(path, data, "scenario")
    overrides: list[Override] = []
    if robot is not None:
        overrides.append(Override(("robot",), robot_reference(robot), f"--robot {robot}"))
    if controller is not None:
        current = data.get("controller")
        same = isinstance(current, dict) and current.get("kind") == controller
        if not same:
            overrides.append(Override(("controller",), {"kind": controller},
                                      f"--controller {controller}"))
    if duration is not None:
        overrides.append(Override(("duration",), duration, f"--duration {duration:g}"))
    overrides += [parse_set(text) for text in sets]
    changed = apply_overrides(data, overrides)
    try:
        scenario = parse_scenario(changed, source=str(path), base_dir=path.parent)
    except BallbotInputError as exc:
        raise blame(exc, overrides) from None
    return scenario, [ov.origin for ov in overrides]
