"""Editable copies of robot and scenario files: what ``ballbot new robot|scenario`` writes.

The copy is the source file's text (its comments, ``source`` and provenance kept) with a header
comment saying where it came from, its top-level ``name:`` set to the new name and, for a
scenario, its ``robot:`` rewritten where needed so that it resolves from the new file's folder
(a built-in robot stays a built-in name; a robot file becomes a path relative to the new file).
The copy is loaded back before it is put in place: what is written always loads.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

import yaml

from ballbot.errors import BallbotInputError

KINDS = ("robot", "scenario")
_PLAIN = re.compile(r"^[A-Za-z0-9_.][A-Za-z0-9_.+/-]*$")
_MAX_NAME = 100


def yaml_scalar(text: str) -> str:
    """``text`` as a YAML string scalar: plain where that reads back as the same string, else
    double-quoted."""
    if _PLAIN.match(text) and yaml.safe_load(text) == text:
        return text
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _set_top_field(text: str, field: str, value: str) -> str:
    """``text`` with the top-level ``field:`` line's value replaced (a trailing comment kept),
    or the field added after the leading comments if it has none."""
    line = re.compile(rf"^{field}:[ \t]*(?P<value>[^\n]*?)(?P<comment>[ \t]+#[^\n]*)?$", re.M)
    m = line.search(text)
    new = f"{field}: {value}"
    if m is None:
        head = re.match(r"(?:[ \t]*(?:#[^\n]*)?\n)*", text)
        at = head.end() if head else 0
        return text[:at] + new + "\n" + text[at:]
    return text[:m.start()] + new + (m["comment"] or "") + text[m.end():]


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip(" "))


def _is_content(line: str) -> bool:
    stripped = line.strip()
    return bool(stripped) and not stripped.startswith("#")


def _comment_of(rest: str) -> str:
    """The trailing ``  # comment`` of a value's text (outside quotes), or ``""``."""
    quote = ""
    for i, c in enumerate(rest):
        if quote:
            quote = "" if c == quote else quote
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or rest[i - 1] in " \t"):
            j = i
            while j > 0 and rest[j - 1] in " \t":
                j -= 1
            return rest[j:]
    return ""


def set_field_text(text: str, keys: tuple[str, ...], value: str) -> str:
    """``text`` (YAML, block mappings) with the field at ``keys`` set to ``value``.

    The field's line keeps its trailing comment; a value spread over the following, deeper
    indented lines (a block list) is replaced; a missing key (or section) is added at the end
    of its mapping. The caller loads the result back: a file this does not understand (a flow
    mapping ``{...}`` holding the key) comes out unloadable or unchanged, never silently
    different elsewhere.

    Parameters
    ----------
    text : str
    keys : tuple of str
        The path, e.g. ``("body", "mass")`` or ``("provenance", "body.mass")``.
    value : str
        The new value as YAML text (a scalar or a flow list).
    """
    lines = text.split("\n")
    start, end, indent = 0, len(lines), 0
    for depth, key in enumerate(keys):
        pattern = re.compile(rf"^ {{{indent}}}(?:{re.escape(key)}|'{re.escape(key)}'|"
                             rf'"{re.escape(key)}")[ \t]*:(?P<rest>.*)$')
        found = None
        for i in range(start, end):
            if _is_content(lines[i]) and _indent(lines[i]) == indent and pattern.match(lines[i]):
                found = i
                break
        last = depth == len(keys) - 1
        if found is None:
            at = end
            while at > start and not _is_content(lines[at - 1]):
                at -= 1
            pad = " " * indent
            if last:
                lines.insert(at, f"{pad}{key}: {value}")
                return "\n".join(lines)
            lines.insert(at, f"{pad}{key}:")
            start, end, indent = at + 1, at + 1, indent + 2
            continue
        stop = found + 1
        while stop < end and (not _is_content(lines[stop]) or _indent(lines[stop]) > indent):
            stop += 1
        while stop > found + 1 and not _is_content(lines[stop - 1]):
            stop -= 1  # trailing blank lines and comments belong to what follows
        if last:
            rest = pattern.match(lines[found])["rest"]  # type: ignore[index]
            head = lines[found][:len(lines[found]) - len(rest)]
            lines[found:stop] = [f"{head} {value}{_comment_of(rest)}"]
            return "\n".join(lines)
        children = [j for j in range(found + 1, stop) if _is_content(lines[j])]
        start, end = found + 1, stop
        indent = _indent(lines[children[0]]) if children else indent + 2
    return "\n".join(lines)  # pragma: no cover - keys is never empty


def _check_name(name: str) -> None:
    if not name.strip() or len(name) > _MAX_NAME or any(not c.isprintable() for c in name):
        raise BallbotInputError(f"name {name[:_MAX_NAME]!r}: a name of 1 to {_MAX_NAME} "
                                "printable characters on one line is required")


def _robot_reference(ref: str, base_dir: Path, out_dir: Path) -> str:
    """The scenario's robot reference, as it must read from ``out_dir``.

    Resolved as :func:`ballbot.scenarios.parse_scenario` resolves it from ``base_dir``: a file
    there, else a built-in name (kept), else a file from the working directory.
    """
    from ballbot.builtins import builtin_names

    candidate = base_dir / ref
    if not Path(ref).is_absolute() and candidate.is_file():
        target = candidate
    elif ref in builtin_names("robots"):
        return ref
    elif Path(ref).is_file():
        target = Path(ref)
    else:
        return ref  # does not resolve from the old place either: the load below says why
    try:
        return Path(os.path.relpath(target.resolve(), out_dir.resolve())).as_posix()
    except ValueError:  # another drive (Windows)
        return str(target.resolve())


def new_file_text(kind: str, name: str, from_: str, out: Path, *,
                  robot: str | None = None, made_by: str = "ballbot") -> str:
    """The text of a new robot or scenario file (see the module's docstring).

    Parameters
    ----------
    kind : {"robot", "scenario"}
    name : str
        The new ``name:``.
    from_ : str
        Built-in name or path of the file to copy.
    out : Path
        Where the new file will be (robot paths are made relative to its folder).
    robot : str, optional
        For a scenario: a built-in robot name or robot file to use instead of the source's.
    made_by : str
        What made it, for the header comment (e.g. the command line).
    """
    from ballbot.builtins import builtin_dir, resolve
    from ballbot.yamlfields import load_yaml_mapping

    if kind not in KINDS:
        raise BallbotInputError(f"unknown kind '{kind}' (allowed: {', '.join(KINDS)})")
    _check_name(name)
    if robot is not None and kind != "scenario":
        raise BallbotInputError("--robot is for 'ballbot new scenario'")
    src = resolve(f"{kind}s", from_, kind)
    data = load_yaml_mapping(src)
    text = src.read_text(encoding="utf-8")
    builtin = src.resolve().parent == builtin_dir(f"{kind}s").resolve()
    what = f"the built-in {kind} '{src.stem}'" if builtin else f"{src}"
    header = (f"# Made by {made_by} from {what}.\n# The comments and the source below are "
              "the original's: update them as you edit.\n")
    text = _set_top_field(text, "name", yaml_scalar(name))
    if kind == "scenario":
        ref = robot if robot is not None else data.get("robot")
        base = Path.cwd() if robot is not None else src.parent
        if isinstance(ref, str):
            text = _set_top_field(text, "robot",
                                  yaml_scalar(_robot_reference(ref, base, out.parent)))
    return header + text


def check_new_file_target(out: str | Path, force: bool = False) -> Path:
    """``out`` as a Path if a new YAML file may be written there (one line if not)."""
    out = Path(out)
    if out.exists() and not force:
        raise BallbotInputError(f"{out} exists: choose another --out, or --force to replace it")
    if out.suffix.lower() not in (".yaml", ".yml"):
        raise BallbotInputError(f"--out {out}: a .yaml file name is required")
    return out


def write_new_file(kind: str, name: str, from_: str, out: str | Path, *,
                   robot: str | None = None, force: bool = False,
                   made_by: str = "ballbot",
                   edit: Callable[[str], str] | None = None) -> Path:
    """Write a new robot or scenario file (:func:`new_file_text`) that loads, and return its path.

    ``edit`` changes the copy's text before it is loaded back (e.g. fitted values,
    :func:`set_field_text`).

    Raises
    ------
    BallbotInputError
        If ``out`` exists (and not ``force``), the source is unknown, or the copy does not load
        (the message says why).
    """
    from ballbot.resultfiles import atomic_write_text

    out = check_new_file_target(out, force)
    text = new_file_text(kind, name, from_, out, robot=robot, made_by=made_by)
    if edit is not None:
        text = edit(text)
    out.parent.mkdir(parents=True, exist_ok=True)
    # checked from its own folder (relative robot paths), under a name no loader would take
    tmp = out.with_name(f".{out.name}.new.yaml")
    try:
        tmp.write_text(text, encoding="utf-8")
        loaded = _load(kind, tmp)
        if loaded.name != name:  # pragma: no cover - the name line was not the top-level one
            raise BallbotInputError(f"{out}: the copy's name is '{loaded.name}', not '{name}'")
    finally:
        tmp.unlink(missing_ok=True)
    return atomic_write_text(out, text)


def _load(kind: str, path: Path):  # noqa: ANN202 - RobotParams or Scenario
    if kind == "robot":
        from ballbot.robotfile import load_robot

        return load_robot(path)
    from ballbot.scenarios import load_scenario

    return load_scenario(path)
