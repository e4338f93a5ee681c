"""Files shipped with the package (robots, scenarios, sweeps), found by name or by path."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from ballbot.errors import UnknownNameError, did_you_mean, listing


def builtin_dir(kind: str) -> Path:
    """The folder of the built-in files of a kind (``robots``, ``scenarios``, ``sweeps``)."""
    return Path(str(resources.files("ballbot") / "data" / kind))


def builtin_names(kind: str) -> list[str]:
    """Names of the built-in files of a kind, sorted."""
    return sorted(p.stem for p in builtin_dir(kind).glob("*.yaml"))


def is_file(path: str | Path) -> bool:
    """Whether ``path`` is an existing file; False for a name the system cannot look up (too
    long, a NUL character) instead of an exception."""
    try:
        return Path(path).is_file()
    except (OSError, ValueError):
        return False


def resolve(kind: str, name_or_path: str | Path, what: str) -> Path:
    """The file behind a built-in name or a path.

    Parameters
    ----------
    kind : str
        ``robots``, ``scenarios`` or ``sweeps``.
    name_or_path : str or Path
        A built-in name (the file's stem) or a path to a file.
    what : str
        The word for one item in the error message (``robot``, ``scenario``, ...).

    Raises
    ------
    BallbotInputError
        If it is neither a built-in name nor an existing file.
    """
    text = str(name_or_path)
    names = builtin_names(kind)
    if text in names:
        return builtin_dir(kind) / f"{text}.yaml"
    path = Path(text)
    try:
        found = path.is_file()
    except (OSError, ValueError) as exc:  # e.g. a name too long for the file system
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise UnknownNameError(what, text, f"not a built-in {what}, and not a file "
                               f"({reason})") from None
    if found:
        return path
    raise UnknownNameError(what, text, f"not a file and not a built-in {what}"
                           f"{did_you_mean(text, names)} (built-in: {listing(names)})")
