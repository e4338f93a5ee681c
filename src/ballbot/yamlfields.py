"""Typed, validated reading of the fields of a YAML mapping.

Robot files and scenario files share this reader so that every error reads the same:
``FILE: field 'a.b' = VALUE: what is allowed``. Unknown keys are errors, missing keys are errors
unless a default is given, and files are parsed with ``yaml.safe_load`` only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ballbot.errors import MISSING, BallbotInputError, FieldError

_NO_DEFAULT = object()


def load_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """Parse a YAML file that must hold a mapping at the top level.

    Parameters
    ----------
    path : str or Path
        The file to read.

    Returns
    -------
    dict
        The parsed mapping.

    Raises
    ------
    BallbotInputError
        If the file cannot be read, is not valid YAML, or is not a mapping.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise BallbotInputError(f"{p}: cannot read file: {exc.strerror}") from None
    data = load_yaml_text(text, str(p))
    if not isinstance(data, dict):
        raise BallbotInputError(
            f"{p}: top level is {type(data).__name__}: a mapping of fields is required"
        )
    return data


def load_yaml_text(text: str, source: str) -> Any:
    """Parse YAML text (a file's, or a value given on the command line) with the project's rules.

    Parameters
    ----------
    text : str
    source : str
        Name used in error messages (a file, or e.g. ``--set KEY``).

    Raises
    ------
    BallbotInputError
        If the text is not valid YAML.
    """
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "invalid YAML"
        raise BallbotInputError(f"{source}: not valid YAML{where}: {problem}") from None


class Fields:
    """A view of one YAML mapping that hands out validated values and rejects unknown keys.

    Parameters
    ----------
    source : str
        Name of the file the mapping came from, used in error messages.
    data : Mapping
        The mapping.
    prefix : str, optional
        Dotted path of this mapping inside the file (``''`` for the top level).

    Notes
    -----
    Call :meth:`finish` after reading every field: it raises for keys that were never read.
    """

    def __init__(self, source: str, data: Any, prefix: str = "") -> None:
        if not isinstance(data, Mapping):
            raise FieldError(source, prefix or "<top>", data, "a mapping of fields is required")
        self.source = source
        self.data = data
        self.prefix = prefix
        self._used: set[str] = set()

    def path(self, key: str) -> str:
        """Dotted path of ``key`` inside the file."""
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, value: object, allowed: str) -> FieldError:
        """Build the one-line error for ``key``."""
        return FieldError(self.source, self.path(key), value, allowed)

    def has(self, key: str) -> bool:
        """Whether ``key`` is present."""
        return key in self.data

    def raw(self, key: str, default: Any = _NO_DEFAULT) -> Any:
        """The value of ``key`` as parsed, marking it read."""
        self._used.add(key)
        if key not in self.data:
            if default is _NO_DEFAULT:
                raise self.error(key, MISSING, "this field is required")
            return default
        return self.data[key]

    def section(self, key: str, default: Any = _NO_DEFAULT) -> Fields:
        """A nested mapping as its own :class:`Fields` (``{}`` if absent and a default is given)."""
        value = self.raw(key, default)
        if value is None and default is not _NO_DEFAULT:
            value = {}
        return Fields(self.source, value, self.path(key))

    def string(self, key: str, default: Any = _NO_DEFAULT, choices: tuple[str, ...] = ()) -> str:
        """A string, optionally one of ``choices``."""
        value = self.raw(key, default)
        if not isinstance(value, str):
            raise self.error(key, value, "a string is required")
        if choices and value not in choices:
            raise self.error(key, value, "allowed: " + ", ".join(choices))
        return value

    def number(
        self,
        key: str,
        default: Any = _NO_DEFAULT,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
        unit: str = "",
    ) -> float:
        """A finite real number within the given bounds."""
        value = self.raw(key, default)
        return self._check_number(key, value, minimum, maximum, positive, unit)

    def integer(
        self, key: str, default: Any = _NO_DEFAULT, *, minimum: int | None = None,
        maximum: int | None = None,
    ) -> int:
        """An integer within the given bounds."""
        value = self.raw(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, "an integer is required")
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            raise self.error(key, value, f"an integer in [{minimum}, {maximum}] is required")
        return value

    def vector(
        self,
        key: str,
        length: int | None = None,
        default: Any = _NO_DEFAULT,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
        unit: str = "",
    ) -> tuple[float, ...]:
        """A list of finite numbers, of a given length if ``length`` is set."""
        value = self.raw(key, default)
        if not isinstance(value, list | tuple) or (length is not None and len(value) != length):
            n = f"{length} " if length is not None else ""
            raise self.error(key, value, f"a list of {n}numbers is required")
        out = []
        for item in value:
            try:
                out.append(self._check_number(key, item, minimum, maximum, positive, unit))
            except FieldError:
                raise self.error(key, value, self._bounds_text(minimum, maximum, positive, unit)
                                 + " for every element") from None
        return tuple(out)

    def _check_number(self, key, value, minimum, maximum, positive, unit) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, value, "a number is required" + (f" (in {unit})" if unit else ""))
        v = float(value)
        bad = (
            not math.isfinite(v)
            or (positive and v <= 0.0)
            or (minimum is not None and v < minimum)
            or (maximum is not None and v > maximum)
        )
        if bad:
            raise self.error(key, value, self._bounds_text(minimum, maximum, positive, unit))
        return v

    @staticmethod
    def _bounds_text(minimum, maximum, positive, unit) -> str:
        parts = []
        if positive:
            parts.append("> 0")
        if minimum is not None:
            parts.append(f">= {minimum:g}")
        if maximum is not None:
            parts.append(f"<= {maximum:g}")
        text = "a finite number" + (" " + " and ".join(parts) if parts else "")
        return text + (f" (in {unit})" if unit else "") + " is required"

    def finish(self) -> None:
        """Raise for the first key that no accessor read."""
        for key in self.data:
            if key not in self._used:
                allowed = ", ".join(sorted(self._used)) or "no fields"
                raise FieldError(
                    self.source, self.path(str(key)), self.data[key],
                    f"unknown field (allowed here: {allowed})",
                )
