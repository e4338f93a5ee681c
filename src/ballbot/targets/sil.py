"""Software in the loop: build an exported C library and call it from Python.

:func:`build_library` compiles the files of :func:`ballbot.targets.c.c_library` with the system
C compiler (``$CC``, else ``cc``, ``gcc`` or ``clang``) into a shared library, under the flags
the export promises (:data:`ballbot.targets.c.C_FLAGS`); :class:`CLaw` loads it with
:mod:`ctypes` and runs its ``step`` on NumPy vectors, so that the simulation loop can run the C
build in place of the Python controller (:class:`ballbot.controllers.law_controller.
LawController` with a :class:`CLaw` inside).

Each build is loaded from a file of its own: the library keeps its state in one static struct,
so two loaded copies are two independent controllers.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.targets.c import C_FLAGS, CLibrary


class CompilerNotFound(BallbotInputError):
    """No C compiler on this machine."""


def find_compiler() -> str:
    """The C compiler to use: ``$CC``, else the first of cc, gcc, clang on the PATH."""
    env = os.environ.get("CC")
    if env:
        if shutil.which(env.split()[0]) is None:
            raise CompilerNotFound(f"$CC = {env!r}: no such program")
        return env
    for name in ("cc", "gcc", "clang"):
        if shutil.which(name):
            return name
    raise CompilerNotFound("no C compiler found (looked for $CC, cc, gcc, clang): install one, "
                           "e.g. 'apt install gcc', to build the exported controller")


def compile_shared(source_dir: Path, library: CLibrary, out: Path,
                   extra_flags: tuple[str, ...] = ("-O2",)) -> Path:
    """Compile ``<prefix>.c`` in ``source_dir`` into the shared library ``out``.

    Raises
    ------
    BallbotInputError
        If no compiler is found or it reports an error (its first lines are in the message).
    """
    cc = find_compiler()
    cmd = [*cc.split(), *C_FLAGS, *extra_flags, "-fPIC", "-shared", "-o", str(out),
           str(source_dir / f"{library.prefix}.c"), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=source_dir)
    if proc.returncode != 0:
        first = " | ".join(proc.stderr.strip().splitlines()[:3])
        raise BallbotInputError(f"{source_dir / (library.prefix + '.c')}: the C compiler "
                                f"failed ({' '.join(cmd[:2])} ...): {first[:200]}")
    return out


def write_library(library: CLibrary, out_dir: Path) -> list[Path]:
    """Write the library's files into ``out_dir`` (created); other files there are kept."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, text in library.files.items():
        path = out_dir / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


def _struct(name: str, members: list[str], ctype: Any) -> type:
    return type(name, (ctypes.Structure,), {"_fields_": [(m, ctype) for m in members]})


class CLaw:
    """A compiled C build of a law, called through :mod:`ctypes`.

    Parameters
    ----------
    library : CLibrary
        The printed library.
    build_dir : Path, optional
        Where to write and compile it (default: a new temporary folder, removed with the
        object's process).

    Attributes
    ----------
    path : Path
        The shared library loaded.
    """

    def __init__(self, library: CLibrary, build_dir: Path | None = None) -> None:
        self.library = library
        d = library.definition
        if build_dir is None:
            build_dir = Path(tempfile.mkdtemp(prefix="ballbot-sil-"))
        write_library(library, build_dir)
        self.path = compile_shared(build_dir, library, build_dir / f"lib{library.prefix}.so")
        self._lib = ctypes.CDLL(str(self.path))
        real = ctypes.c_double if library.real == "double" else ctypes.c_float
        self._m_t = _struct("Measurement", [p.name for p in d.measurement], real)
        self._r_t = _struct("Reference", [p.name for p in d.reference], real)
        self._u_t = _struct("Command", [p.name for p in d.command], real)
        sig_fields = []
        for f in d.signals.fields:
            ctype = real if f.dtype == "real" else ctypes.c_long
            for n in reversed(f.shape):
                ctype = ctype * max(n, 1)
            sig_fields.append((f.name, ctype))
        self._s_t = type("Signals", (ctypes.Structure,), {"_fields_": sig_fields or
                                                          [("unused", real)]})
        p = library.prefix
        self._init = getattr(self._lib, f"{p}_init")
        self._reset = getattr(self._lib, f"{p}_reset")
        self._step = getattr(self._lib, f"{p}_step")
        self._signals = getattr(self._lib, f"{p}_last_signals")
        self._step.argtypes = [ctypes.POINTER(self._m_t), ctypes.POINTER(self._r_t),
                               ctypes.POINTER(self._u_t)]
        self._step.restype = None
        self._signals.restype = ctypes.POINTER(self._s_t)
        self._m = self._m_t()
        self._r = self._r_t()
        self._u = self._u_t()
        self._init()

    def reset(self) -> None:
        """Call the library's ``reset``."""
        self._reset()

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One sample of the C build: the command, shape (n_u,)."""
        d = self.library.definition
        for port, v in zip(d.measurement, y, strict=True):
            setattr(self._m, port.name, float(v))
        for port, v in zip(d.reference, r, strict=True):
            setattr(self._r, port.name, float(v))
        self._step(ctypes.byref(self._m), ctypes.byref(self._r), ctypes.byref(self._u))
        return np.array([getattr(self._u, p.name) for p in d.command], dtype=float)

    def signal_values(self) -> dict[str, float]:
        """The library's signals of the last step, by entry name."""
        sig = self._signals().contents
        out: dict[str, float] = {}
        for f in self.library.definition.signals.fields:
            arr = np.ctypeslib.as_array(getattr(sig, f.name)).astype(float).ravel()
            for name, x in zip(f.entry_names(), arr[: f.size], strict=True):
                out[name] = float(x)
        return out
