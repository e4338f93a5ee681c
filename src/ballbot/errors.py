"""Exceptions raised for a user's mistake, and the helpers that keep their messages one line.

Every error that a user can cause (a bad robot or scenario file, an unknown name, a value out of
range) is a :class:`BallbotInputError` whose message is one line naming the file, the field, the
value and what is allowed. The CLI prints that line and exits with status 2.

A message is kept to one line of at most :data:`MAX_MESSAGE` characters whatever the input: the
offending value is shown through :func:`show_value` (a bounded repr, never the repr of a whole
huge value), long file names through :func:`short_path`, and a message that is still too long is
cut in the middle by :func:`one_line` (the file at its start and the rule at its end stay).
"""

from __future__ import annotations

import difflib
import math
import re
import reprlib
from collections.abc import Iterable

MAX_MESSAGE = 280
"""Longest message of a :class:`BallbotInputError` [characters]; with the CLI's ``ballbot:
error:`` prefix a printed error stays under 300 characters."""

MAX_VALUE = 80
"""Longest shown value in a :class:`FieldError` [characters]."""

MAX_PATH = 100
"""Longest shown file name [characters]."""

_WHITESPACE = re.compile(r"\s+")


def one_line(text: object, limit: int = MAX_MESSAGE) -> str:
    """``text`` on one line of at most ``limit`` characters.

    Runs of whitespace (newlines included) become one space; a longer text keeps its start and
    its end around ``' ... '``.
    """
    s = _WHITESPACE.sub(" ", str(text)).strip()
    if len(s) <= limit:
        return s
    tail = max(1, (limit - 5) * 2 // 5)
    head = limit - 5 - tail
    return f"{s[:head]} ... {s[-tail:]}"


def short_path(path: object, limit: int = MAX_PATH) -> str:
    """A file name as shown in messages (long names cut in the middle, unprintable characters
    escaped as in a repr)."""
    text = str(path)
    if not text.isprintable():
        text = repr(text)[1:-1]
    return one_line(text, limit)


_REPR = reprlib.Repr()
_REPR.maxlevel = 3
_REPR.maxlist = _REPR.maxtuple = _REPR.maxset = _REPR.maxfrozenset = 6
_REPR.maxdict = 4
_REPR.maxstring = _REPR.maxother = MAX_VALUE
_REPR.maxlong = 40


def show_value(value: object, limit: int = MAX_VALUE) -> str:
    """A bounded ``repr`` of a user's value, on one line of at most ``limit`` characters.

    The repr is built with :mod:`reprlib` (only the first elements of a list or mapping and the
    first levels of nesting are visited), so a huge value costs no more than a small one; an
    integer too long for ``repr`` is described by its number of digits.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        digits = int(value.bit_length() * math.log10(2)) + 1
        return f"<an integer of about {digits} digits>"
    try:
        text = _REPR.repr(value)
    except (ValueError, RecursionError, TypeError):
        text = f"<{type(value).__name__}>"
    return one_line(text, limit)


def did_you_mean(name: object, options: Iterable[str]) -> str:
    """`` (did you mean 'X'?)`` for the closest option to ``name``, or ``''`` if none is close."""
    if not isinstance(name, str) or len(name) > 200:
        return ""
    close = difflib.get_close_matches(name, list(options), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def listing(options: Iterable[str], limit: int = 160) -> str:
    """Options joined by commas, cut to about ``limit`` characters with the count of the rest."""
    items = [str(o) for o in options]
    out: list[str] = []
    used = 0
    for k, item in enumerate(items):
        if out and used + len(item) + 2 > limit:
            return ", ".join(out) + f", ... ({len(items) - k} more)"
        out.append(item)
        used += len(item) + 2
    return ", ".join(out)


class BallbotInputError(ValueError):
    """A user-supplied file, name or value is invalid; the message is one line.

    The message is passed through :func:`one_line`, so it never spans lines or exceeds
    :data:`MAX_MESSAGE` characters.
    """

    def __init__(self, message: object = "") -> None:
        super().__init__(one_line(message))


class UnknownNameError(BallbotInputError):
    """A name that is neither a built-in item nor a file.

    Parameters
    ----------
    what : str
        The kind of item (``robot``, ``scenario``, ``sweep``).
    name : str
        The name as given.
    detail : str
        Why it is not found, with the closest built-in names.
    """

    def __init__(self, what: str, name: str, detail: str) -> None:
        self.what = what
        self.name = name
        self.detail = detail
        super().__init__(f"unknown {what} '{short_path(name)}': {detail}")

    @property
    def reason(self) -> str:
        """The message without the name, for a caller that shows the name already."""
        return f"unknown {self.what}: {self.detail}"

    def __reduce__(self) -> tuple[object, ...]:
        return (type(self), (self.what, self.name, self.detail))


class FieldError(BallbotInputError):
    """A field of a YAML file is invalid.

    Parameters
    ----------
    source : str
        The file (or built-in name) the field was read from.
    field : str
        Dotted path of the field, e.g. ``body.inertia``.
    value : object
        The offending value (``None`` when the field is missing).
    allowed : str
        What is allowed instead.
    """

    def __init__(self, source: str, field: str, value: object, allowed: str) -> None:
        self.source = source
        self.field = field
        self.value = value
        self.allowed = allowed
        shown = "missing" if value is _MISSING else f"= {show_value(value)}"
        super().__init__(f"{short_path(source)}: field '{one_line(field, MAX_VALUE)}' {shown}: "
                         f"{allowed}")

    def __reduce__(self) -> tuple[object, ...]:
        # the exception's args hold the message only; rebuild it from its parts (e.g. when it
        # crosses a process boundary), the "missing" sentinel included
        missing = self.value is _MISSING
        return (_field_error, (type(self), self.source, self.field,
                               None if missing else self.value, self.allowed, missing))


def _field_error(cls: type[FieldError], source: str, field: str, value: object, allowed: str,
                 missing: bool) -> FieldError:
    return cls(source, field, _MISSING if missing else value, allowed)


_MISSING = object()
MISSING = _MISSING
"""Sentinel for a field that is absent from its file."""
