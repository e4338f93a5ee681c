"""Typed, validated reading of the fields of a YAML mapping, and the one safe YAML loader.

Robot files, scenario files, sweep files and ``--params`` files share this reader so that every
error reads the same: ``FILE: field 'a.b' = VALUE: what is allowed``. Unknown keys are errors,
missing keys are errors unless a default is given, and every file is parsed by
:func:`load_yaml_mapping` only, whose loader (a :class:`yaml.SafeLoader`) also refuses, with one
line each (limits in docs/robot-file.md, "File format and limits"):

* files over :data:`MAX_FILE_BYTES`, binary files (a NUL byte) and files that are not UTF-8;
* duplicate keys in a mapping (YAML says keys are unique; PyYAML would keep the last one);
* more than :data:`MAX_ALIASES` aliases, aliases that add more than :data:`MAX_ALIAS_NODES`
  nodes when expanded ("billion laughs") and recursive aliases;
* nesting deeper than :data:`MAX_DEPTH` levels (aliases expanded);
* tags other than the plain ones (``!!str``, ``!!int``, ``!!float``, ``!!bool``, ``!!null``,
  ``!!seq``, ``!!map``), and tagged values that cannot be read as their tag.

Numbers follow YAML 1.1 as PyYAML reads them, with one addition from YAML 1.2: an exponent
without a dot or without a sign (``1e-3``, ``2E5``) is a float, not a string. Dates are not
read as timestamps (``2024-01-01`` is a string).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from ballbot.errors import (
    MISSING,
    BallbotInputError,
    FieldError,
    did_you_mean,
    listing,
    one_line,
    short_path,
    show_value,
)

_NO_DEFAULT = object()

MAX_FILE_BYTES = 1 << 20
"""Largest YAML file read [bytes] (1 MiB)."""

MAX_DEPTH = 50
"""Deepest nesting of lists and mappings, aliases expanded."""

MAX_ALIASES = 100
"""Most aliases (``*name``) in one file."""

MAX_ALIAS_NODES = 10_000
"""Most nodes that expanding the aliases of one file may add."""

_YAML = "tag:yaml.org,2002:"
_ALLOWED_TAGS = frozenset(_YAML + t for t in ("str", "int", "float", "bool", "null", "seq", "map",
                                             "merge"))
# YAML 1.2 floats that the YAML 1.1 resolver reads as strings: an exponent without a dot or
# without a sign (1e-3, 1.5e3, .5E2); the 1.1 rule still handles 1.0e-3, .inf, .nan, 1_000.5.
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")

_OPENERS = re.compile(r"[\[{](?:[ \t\r\n]*[\[{]){" + str(MAX_DEPTH) + "}")


class _RefusedYAML(yaml.MarkedYAMLError):
    """A YAML document this loader refuses (limits, duplicate keys, tags)."""


class _SafeLoader(yaml.SafeLoader):
    """PyYAML's safe loader with limits that make every refusal fast and one line."""

    yaml_implicit_resolvers: dict[Any, list[tuple[str, Any]]] = {}

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0
        self._open_anchors: list[str] = []
        self._checked: set[int] = set()

    # --- composing: depth, alias count, recursive aliases ---------------------------------
    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise _RefusedYAML(None, None, f"more than {MAX_ALIASES} aliases",
                                   event.start_mark)
            if event.anchor in self._open_anchors:
                raise _RefusedYAML(None, None, f"recursive alias *{one_line(event.anchor, 40)}",
                                   event.start_mark)
            return super().compose_node(parent, index)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _RefusedYAML(None, None, f"nesting deeper than {MAX_DEPTH} levels",
                               event.start_mark)
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            self._open_anchors.append(anchor)
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1
            if anchor is not None:
                self._open_anchors.pop()

    def get_single_node(self) -> Any:
        node = super().get_single_node()
        if node is not None:
            _check_graph(node)
        return node

    # --- constructing: duplicate keys, values that do not fit their tag -------------------
    def flatten_mapping(self, node: Any) -> None:
        # Checked once per mapping, as written: merging (`<<: *base`) rewrites node.value,
        # and a key given explicitly may override a merged one.
        if id(node) not in self._checked:
            self._checked.add(id(node))
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                if key_node.tag == _YAML + "merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # an unhashable key: PyYAML refuses it
                if first is not None:
                    raise _RefusedYAML(
                        "while reading a mapping", node.start_mark,
                        f"duplicate key {show_value(key, 60)} (first at line "
                        f"{first.line + 1})", key_node.start_mark)
                seen[key] = key_node.start_mark
        super().flatten_mapping(node)

    def construct_object(self, node: Any, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep=deep)
        except yaml.YAMLError:
            raise
        except (ValueError, TypeError, KeyError, IndexError, OverflowError,
                AttributeError) as exc:
            tag = str(node.tag).removeprefix(_YAML)
            shown = show_value(node.value, 40) if isinstance(node, yaml.ScalarNode) else ""
            raise _RefusedYAML(None, None, f"cannot read {shown} as !!{one_line(tag, 30)} "
                               f"({one_line(exc, 60)})", node.start_mark) from None


# Only the plain resolvers (bool, int, float, merge, null), plus the YAML 1.2 floats; no
# timestamps, no '=' value key, no '!'/'&'/'*' plain scalars as YAML tags.
_SafeLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in rules if tag in _ALLOWED_TAGS]
    for first, rules in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_SafeLoader.add_implicit_resolver(_YAML + "float", _FLOAT_12, list("-+0123456789."))


def _check_graph(root: Any) -> None:
    """Refuse tags other than the plain ones, nesting beyond MAX_DEPTH with aliases expanded,
    and aliases whose expansion adds more than MAX_ALIAS_NODES nodes."""
    size: dict[int, int] = {}
    height: dict[int, int] = {}

    def visit(node: Any, depth: int) -> None:
        if node.tag not in _ALLOWED_TAGS:
            raise _RefusedYAML(None, None, f"tag {show_value(node.tag, 60)} is not allowed "
                               "(plain values, lists and mappings only)", node.start_mark)
        if isinstance(node, yaml.ScalarNode):
            size[id(node)], height[id(node)] = 1, 1
            return
        children = ([c for pair in node.value for c in pair]
                    if isinstance(node, yaml.MappingNode) else list(node.value))
        total, tallest = 1, 0
        for child in children:
            if id(child) not in size:
                if depth + 1 > MAX_DEPTH:
                    raise _RefusedYAML(None, None, f"nesting deeper than {MAX_DEPTH} levels "
                                       "(aliases expanded)", child.start_mark)
                visit(child, depth + 1)
            if depth + height[id(child)] > MAX_DEPTH:
                raise _RefusedYAML(None, None, f"nesting deeper than {MAX_DEPTH} levels "
                                   "(aliases expanded)", child.start_mark)
            total += size[id(child)]
            tallest = max(tallest, height[id(child)])
            if total - len(size) > MAX_ALIAS_NODES:
                raise _RefusedYAML(None, None, f"aliases expand to more than "
                                   f"{MAX_ALIAS_NODES} extra nodes", child.start_mark)
        size[id(node)], height[id(node)] = total, tallest + 1

    visit(root, 1)


def _yaml_problem(exc: yaml.YAMLError) -> str:
    """Where and what of a YAML error, one line."""
    if isinstance(exc, yaml.reader.ReaderError):
        return (f"at character {exc.position + 1}: unacceptable character "
                f"#x{exc.character:04x}" if isinstance(exc.character, int)
                else f"at byte {exc.position + 1}: {exc.reason}")
    mark = getattr(exc, "problem_mark", None)
    where = f"at line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
    problem = getattr(exc, "problem", None) or "invalid YAML"
    return where + one_line(problem, 150)


def load_yaml_text(text: str, source: str) -> Any:
    """Parse YAML text (a file's, or a value given on the command line) with the safe loader.

    Parameters
    ----------
    text : str
    source : str
        Name used in error messages (a file, or e.g. ``--set KEY``).

    Returns
    -------
    object
        The document (``None`` for an empty one).

    Raises
    ------
    BallbotInputError
        One line, if the text is not valid YAML or breaks a limit of the loader (see the module
        docstring).
    """
    # A run of openers deeper than the limit is refused before the scanner, whose look-ahead
    # over a long run of '[' costs about a second.
    deep = _OPENERS.search(text)
    if deep is not None:
        line = text.count("\n", 0, deep.start()) + 1
        raise BallbotInputError(f"{source}: not valid YAML at line {line}: nesting deeper "
                                f"than {MAX_DEPTH} levels")
    loader = None
    try:
        loader = _SafeLoader(text)
        return loader.get_single_data()
    except yaml.YAMLError as exc:
        raise BallbotInputError(f"{source}: not valid YAML {_yaml_problem(exc)}") from None
    except RecursionError:
        raise BallbotInputError(f"{source}: not valid YAML: nesting too deep") from None
    finally:
        if loader is not None:
            loader.dispose()


def load_yaml_mapping(path: str | Path) -> dict[str, Any]:
    """Parse a YAML file that must hold a mapping at the top level, with the safe loader.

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
        One line, if the file cannot be read, is too large, binary or not UTF-8, is not valid
        YAML, breaks a limit of the loader (see the module docstring), or is not a mapping.
    """
    p = Path(path)
    shown = short_path(p)
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise BallbotInputError(f"{shown}: cannot read file: {exc.strerror or exc}") from None
    except ValueError as exc:  # e.g. a NUL character in the name
        raise BallbotInputError(f"{shown}: cannot read file: {exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise BallbotInputError(f"{shown}: file larger than {MAX_FILE_BYTES // 1024} KiB: "
                                "not a robot, scenario or sweep file")
    nul = raw.find(b"\0")
    if nul >= 0:
        raise BallbotInputError(f"{shown}: binary file (NUL byte at offset {nul}): a YAML text "
                                "file is required")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise BallbotInputError(f"{shown}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at "
                                f"offset {exc.start}): save the file as UTF-8") from None
    data = load_yaml_text(text, shown)
    if data is None:
        raise BallbotInputError(f"{shown}: the file is empty: a mapping of fields is required")
    if not isinstance(data, dict):
        raise BallbotInputError(
            f"{shown}: top level is {type(data).__name__}: a mapping of fields is required"
        )
    return data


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
            raise self.error(key, value, "allowed: " + listing(choices)
                             + did_you_mean(value, choices))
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
            if maximum is None:
                raise self.error(key, value, f"an integer >= {minimum} is required")
            if minimum is None:
                raise self.error(key, value, f"an integer <= {maximum} is required")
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
        try:
            v = float(value)
        except OverflowError:  # an integer beyond the float range
            v = math.inf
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
                allowed = listing(sorted(self._used)) or "no fields"
                raise FieldError(
                    self.source, self.path(str(key)), self.data[key],
                    f"unknown field{did_you_mean(key, self._used)} (allowed here: {allowed})",
                )
