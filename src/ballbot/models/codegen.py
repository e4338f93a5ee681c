"""Generation and on-disk caching of the numeric code of symbolic models.

A model's equations are derived once with SymPy and printed as a plain Python module of scalar
functions (``math`` calls on floats, common subexpressions eliminated). The module is written to
a cache directory under a name made of a hash of everything that determines its text, and later
imported from that file with :mod:`importlib`. Nothing is pickled and nothing read from the cache
is passed to ``eval``: the file is a module this package wrote, imported like any other.

Cache directory: ``$BALLBOT_CACHE_DIR`` if set, else ``~/.cache/ballbot``. Files are written to a
temporary name in that directory and renamed into place (:func:`os.replace`), so concurrent
processes (a parallel sweep) never see half a file; two processes generating the same key at once
both write the same text. A file that cannot be imported, or whose recorded key differs from its
name, is regenerated.

The generated functions are pure scalar code: arguments are indexable sequences of floats (lists
from CPython callers, float arrays from a future compiled backend), results are tuples of floats.
Nothing in them depends on Python objects other than :mod:`math`, so a later backend can compile
them (e.g. with ``numba.njit``) unchanged.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
import json
import os
import sys
import tempfile
import threading
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # SymPy is imported only when generating
    import sympy as sp

CODE_VERSION = 1
"""Version of the generator; bump it whenever the printed code changes for the same inputs."""

ENV_CACHE_DIR = "BALLBOT_CACHE_DIR"
FOOTER_NAME = "KEY_END"

_MEMORY: dict[str, ModuleType] = {}
_LOCK = threading.Lock()


@dataclass
class GenerationStats:
    """Counters of the work done by :func:`load_or_generate` in this process.

    Attributes
    ----------
    generated : int
        Modules derived and written (cache misses).
    loaded_from_disk : int
        Modules imported from an existing cache file.
    memory_hits : int
        Requests answered from the in-process table.
    """

    generated: int = 0
    loaded_from_disk: int = 0
    memory_hits: int = 0


STATS = GenerationStats()


def cache_dir() -> Path:
    """The directory where generated modules are cached (not created here)."""
    env = os.environ.get(ENV_CACHE_DIR)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "ballbot"


def cache_key(parts: Mapping[str, object]) -> str:
    """A hex digest identifying generated code.

    Parameters
    ----------
    parts : mapping
        JSON-serialisable description of everything the generated text depends on (model
        options, versions). The SymPy version and :data:`CODE_VERSION` are added here.

    Returns
    -------
    str
        64 hex digits (SHA-256).
    """
    full = dict(parts)
    full["sympy"] = _sympy_version()
    full["codegen_version"] = CODE_VERSION
    text = json.dumps(full, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def _sympy_version() -> str:
    """The installed SymPy version, without importing SymPy (which takes a while)."""
    from importlib import metadata

    try:
        return metadata.version("sympy")
    except metadata.PackageNotFoundError:  # pragma: no cover - e.g. a vendored SymPy
        import sympy

        return sympy.__version__


@functools.cache
def source_digest(*paths: Path) -> str:
    """SHA-256 of the given source files and of this generator.

    Part of a model's cache key, so that editing its derivation (or the printer) invalidates the
    generated code.
    """
    h = hashlib.sha256()
    for path in (*paths, Path(__file__)):
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def clear_memory_cache() -> None:
    """Forget the modules imported in this process (the files on disk stay)."""
    with _LOCK:
        _MEMORY.clear()


def cache_path(prefix: str, key: str) -> Path:
    """File name of a generated module in the cache directory."""
    return cache_dir() / f"{prefix}_{key[:24]}.py"


def load_or_generate(prefix: str, key: str, generate: Callable[[], str]) -> ModuleType:
    """Import the module cached under ``key``, generating and writing it first if needed.

    Parameters
    ----------
    prefix : str
        File name prefix (a valid identifier), e.g. ``"threed"``.
    key : str
        From :func:`cache_key`. The generated text must define ``KEY = "<key>"``.
    generate : callable
        Returns the module's source text; called only on a cache miss. A last line
        ``KEY_END = "<key>"`` is appended, so that a cut-off file is never taken for whole.

    Returns
    -------
    module
    """
    with _LOCK:
        mod = _MEMORY.get(key)
        if mod is not None:
            STATS.memory_hits += 1
            return mod
        path = cache_path(prefix, key)
        mod = _try_import(path, key)
        if mod is not None:
            STATS.loaded_from_disk += 1
        else:
            source = generate() + f"\n\n{FOOTER_NAME} = {key!r}  # last line: the file is whole\n"
            path = _write_atomic(path, source)
            STATS.generated += 1
            mod = _try_import(path, key, strict=True)
            if mod is None:
                raise RuntimeError(f"generated module {path} does not carry its key {key}")
        _MEMORY[key] = mod
        return mod


def _module_name(path: Path) -> str:
    return f"ballbot._generated.{path.stem}"


def _try_import(path: Path, key: str, strict: bool = False) -> ModuleType | None:
    """The module at ``path`` if it imports and carries ``key``; errors raise if ``strict``."""
    if not path.is_file():
        return None
    name = _module_name(path)
    try:
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            return None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    except Exception:  # a truncated or stale file: regenerate it
        if strict:
            raise
        return None
    if getattr(mod, "KEY", None) != key or getattr(mod, FOOTER_NAME, None) != key:
        return None
    sys.modules.setdefault(name, mod)
    return mod


def _write_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file and a rename; fall back to a temp dir."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_replace(path, text)
        return path
    except OSError as exc:
        fallback = Path(tempfile.mkdtemp(prefix="ballbot-cache-")) / path.name
        warnings.warn(
            f"cannot write the model cache {path} ({exc}); using {fallback} for this process "
            f"(set ${ENV_CACHE_DIR} to a writable directory)",
            RuntimeWarning,
            stacklevel=3,
        )
        _write_replace(fallback, text)
        return fallback


def _write_replace(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


# --------------------------------------------------------------------------------------------
# Printing


def scalar_printer() -> Any:
    """A SymPy printer of plain Python using bare ``math`` names.

    Small integer powers become products (``a*a`` is faster than ``a**2`` on floats and compiles
    to the same machine code), negative integer powers reciprocals, ``**(1/2)`` ``sqrt``.
    """
    import sympy as sp
    from sympy.printing.pycode import PythonCodePrinter

    class ScalarPrinter(PythonCodePrinter):
        def _print_Pow(self, expr: sp.Pow, rational: bool = False) -> str:
            base, exp = expr.args
            if exp.is_Integer and 1 < abs(int(exp)) <= 4:
                b = self.parenthesize(base, 1000)  # an atom, or parenthesised
                prod = "*".join([b] * abs(int(exp)))
                return f"({prod})" if exp > 0 else f"(1.0/({prod}))"
            if exp == -1:
                return f"(1.0/{self.parenthesize(base, 1000)})"
            if exp == sp.Rational(1, 2):
                return f"sqrt({self._print(base)})"
            if exp == -sp.Rational(1, 2):
                return f"(1.0/sqrt({self._print(base)}))"
            return super()._print_Pow(expr, rational=rational)

        def _print_Rational(self, expr: sp.Rational) -> str:
            return repr(float(expr.p) / float(expr.q))

        def _print_Half(self, expr: sp.Rational) -> str:
            return "0.5"

    return ScalarPrinter({"fully_qualified_modules": False, "standard": "python3"})


MATH_IMPORT = "from math import cos, sin, sqrt, tan, tanh  # noqa: F401"


@dataclass(frozen=True)
class Arg:
    """A function argument: an indexable sequence of floats whose entries are given symbols.

    Attributes
    ----------
    name : str
        Argument name in the generated signature.
    symbols : sequence of Symbol
        Symbol bound to ``name[i]``.
    """

    name: str
    symbols: Sequence[sp.Symbol]


def _identifier_map(args: Sequence[Arg]) -> dict[sp.Symbol, sp.Symbol]:
    """Rename argument symbols to safe local identifiers ``<arg>_<i>``."""
    import sympy as sp

    out: dict[sp.Symbol, sp.Symbol] = {}
    for a in args:
        for i, s in enumerate(a.symbols):
            out[s] = sp.Symbol(f"{a.name}_{i}", real=True)
    return out


def cse_block(
    exprs: Sequence[sp.Expr], args: Sequence[Arg], *, indent: str = "    ", tag: str = "c"
) -> tuple[list[str], list[str]]:
    """Lines computing ``exprs`` from the arguments, with common subexpressions eliminated.

    Parameters
    ----------
    exprs : sequence of Expr
        Expressions in the symbols of ``args``.
    args : sequence of Arg
        The arguments the expressions read.
    indent : str
        Prefix of every line.
    tag : str
        Prefix of the temporaries' names.

    Returns
    -------
    lines : list of str
        Unpacking of the used argument entries and the temporaries' assignments.
    results : list of str
        One Python expression (usually a name or a literal) per input expression.
    """
    import sympy as sp

    printer = scalar_printer()
    rename = _identifier_map(args)
    renamed = [sp.sympify(e).xreplace(rename) for e in exprs]
    replacements, reduced = sp.cse(
        renamed, symbols=sp.numbered_symbols(f"{tag}_", real=True), order="none"
    )
    used: set[sp.Symbol] = set()
    for _, e in replacements:
        used |= e.free_symbols
    for e in reduced:
        used |= e.free_symbols
    lines: list[str] = []
    for a in args:
        for i, s in enumerate(a.symbols):
            if rename[s] in used:
                lines.append(f"{indent}{a.name}_{i} = {a.name}[{i}]")
    for sym, e in replacements:
        lines.append(f"{indent}{sym} = {printer.doprint(e)}")
    results = [printer.doprint(e) if e != 0 else "0.0" for e in reduced]
    results = [r if r not in ("0", "1") else f"{r}.0" for r in results]
    return lines, results


def function_source(
    name: str,
    args: Sequence[Arg],
    outputs: Sequence[sp.Expr],
    doc: str,
    *,
    extra_args: Iterable[str] = (),
) -> str:
    """Source of a function returning a flat tuple of the ``outputs``.

    Parameters
    ----------
    name : str
        Function name.
    args : sequence of Arg
        Positional arguments, in order.
    outputs : sequence of Expr
        Returned values, in order.
    doc : str
        Docstring (one paragraph).
    extra_args : iterable of str
        Further argument names (unused by the body), appended to the signature.
    """
    lines, results = cse_block(outputs, args)
    sig = ", ".join([a.name for a in args] + list(extra_args))
    body = [f"def {name}({sig}):", f'    """{doc}"""', *lines]
    body.append("    return (" + ", ".join(results) + ("," if len(results) == 1 else "") + ")")
    return "\n".join(body) + "\n"


def ldl_solve_lines(n: int, m: Callable[[int, int], str], f: Callable[[int], str],
                    out: Callable[[int], str], indent: str = "    ") -> list[str]:
    """Unrolled solution of ``M a = f`` for a symmetric ``M`` by ``L D L^T`` factorisation.

    No pivoting and no square roots; ``M`` must be symmetric with nonzero leading minors, as a
    positive definite mass matrix is. A zero pivot raises ``ZeroDivisionError``.

    Parameters
    ----------
    n : int
        Size.
    m : callable
        ``m(i, j)`` -> name of M[i, j], for i >= j (the lower triangle is read).
    f : callable
        ``f(i)`` -> name of the right-hand side entry.
    out : callable
        ``out(i)`` -> name to assign the solution entry to.
    indent : str
        Prefix of every line.
    """
    lines: list[str] = []
    w = indent

    def lname(i: int, j: int) -> str:
        return f"L_{i}_{j}"

    for j in range(n):
        for k in range(j):
            lines.append(f"{w}E_{j}_{k} = {lname(j, k)}*D_{k}")
        acc = "".join(f" - {lname(j, k)}*E_{j}_{k}" for k in range(j))
        lines.append(f"{w}D_{j} = {m(j, j)}{acc}")
        lines.append(f"{w}R_{j} = 1.0/D_{j}")
        for i in range(j + 1, n):
            acc = "".join(f" - {lname(i, k)}*E_{j}_{k}" for k in range(j))
            lines.append(f"{w}{lname(i, j)} = ({m(i, j)}{acc})*R_{j}")
    for i in range(n):
        acc = "".join(f" - {lname(i, k)}*Z_{k}" for k in range(i))
        lines.append(f"{w}Z_{i} = {f(i)}{acc}")
    for i in reversed(range(n)):
        acc = "".join(f" - {lname(k, i)}*{out(k)}" for k in range(i + 1, n))
        if acc:
            lines.append(f"{w}{out(i)} = Z_{i}*R_{i}{acc}")
        else:
            lines.append(f"{w}{out(i)} = Z_{i}*R_{i}")
    return lines


def module_header(title: str, key: str, details: str) -> str:
    """Top of a generated module: docstring, imports, ``KEY`` and ``CODE_VERSION``."""
    return (
        f'"""{title}\n\nGenerated by ballbot.models.codegen; do not edit. Delete the file to '
        f"regenerate it.\n\n{details}\n\"\"\"\n\n"
        f"{MATH_IMPORT}\n\nKEY = {key!r}\nCODE_VERSION = {CODE_VERSION}\n\n"
    )
