"""Export a controller to C, and run an exported C build in the loop (software in the loop).

:func:`export_c` prints a controller's law with its parameters (:func:`ballbot.targets.c.
c_library`) into a folder: ``<prefix>.h``, ``<prefix>.c``, a README and ``<prefix>.json``, a
manifest of the signal layout that :func:`load_c_controller` reads back. Loading compiles the
folder's ``<prefix>.c`` (as it is there: a user's edit is what runs) with the system C compiler
(``$CC``, else ``cc``, ``gcc`` or ``clang``) under the flags the export promises
(:data:`ballbot.targets.c.C_FLAGS`) into a temporary folder, loads the shared library with
:mod:`ctypes` and puts it in place of the Python law of a
:class:`~ballbot.controllers.law_controller.LawController`, so the simulation loop runs the C
build through the same sensors, delays and actuators.

Each load is a library of its own: the C build keeps its state in one static struct, so two
loaded copies are two independent controllers.
"""

from __future__ import annotations

import ctypes
import json
import os
import shutil
import subprocess
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.targets.c import C_FLAGS, REALS, CLibrary, c_library

MANIFEST_VERSION = 1


class CompilerNotFound(BallbotInputError):
    """No C compiler on this machine."""


class NotExportable(BallbotInputError):
    """The controller has no law definition to print."""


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


def compile_shared(c_file: Path, out: Path, extra_flags: tuple[str, ...] = ("-O2",)) -> Path:
    """Compile ``c_file`` into the shared library ``out`` (C99, warnings as errors).

    Raises
    ------
    BallbotInputError
        If no compiler is found or it reports an error (its first lines are in the message).
    """
    cc = find_compiler()
    cmd = [*cc.split(), *C_FLAGS, *extra_flags, "-fPIC", "-shared", "-o", str(out),
           str(c_file), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        first = " | ".join(proc.stderr.strip().splitlines()[:3])
        raise BallbotInputError(f"{c_file}: the C compiler failed ({' '.join(cmd[:2])} ...): "
                                f"{first[:200]}")
    return out


def _law_of(controller: Any) -> tuple[Any, Any]:
    definition = getattr(controller, "definition", None)
    params = getattr(controller, "params", None)
    if definition is None or params is None:
        name = getattr(controller, "name", type(controller).__name__)
        raise NotExportable(f"controller '{name}' has no law definition to export to C")
    return definition, params


def controller_library(controller: Any, *, real: str = "double",
                       prefix: str = "ballbot_controller", title: str = "",
                       details: Mapping[str, str] | None = None) -> CLibrary:
    """The C library of a controller that runs a law (a ``LawController``)."""
    definition, params = _law_of(controller)
    return c_library(definition, params, real=real, prefix=prefix,
                     title=title or getattr(controller, "name", definition.name),
                     details=details)


def manifest(library: CLibrary, extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """What :func:`load_c_controller` needs to call a build: sizes, names, units, layout."""
    d = library.definition
    return {
        "manifest_version": MANIFEST_VERSION,
        "prefix": library.prefix,
        "real": library.real,
        "law": d.name,
        "sample_time_s": d.dt,
        "measurement": [{"name": p.name, "unit": p.unit} for p in d.measurement],
        "reference": [{"name": p.name, "unit": p.unit} for p in d.reference],
        "command": [{"name": p.name, "unit": p.unit} for p in d.command],
        "signals": [{"name": f.name, "shape": list(f.shape), "dtype": f.dtype,
                     "entries": list(f.entry_names()), "units": list(f.entry_units())}
                    for f in d.signals.fields],
        **dict(extra or {}),
    }


def export_c(controller: Any, out_dir: str | Path, *, real: str = "double",
             prefix: str = "ballbot_controller", title: str = "",
             details: Mapping[str, str] | None = None) -> list[Path]:
    """Write a controller's C library into ``out_dir``.

    Parameters
    ----------
    controller : LawController
        A built controller (``bb.make_controller``, or a scenario's).
    out_dir : str or Path
        Created if missing; files of other names there are left alone (the library's own
        files are replaced).
    real : str
        ``"double"`` (default) or ``"float"``.
    prefix : str
        File stem and C identifier prefix.
    title : str
        What was exported, in words (for the headers and the README).
    details : mapping, optional
        Further README lines (key: value).

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    BallbotInputError
        For a controller without a law, a bad ``real`` or ``prefix``, or an output folder that
        cannot be written.
    """
    if real not in REALS:
        raise BallbotInputError(f"real '{real}': allowed {', '.join(REALS)}")
    try:
        library = controller_library(controller, real=real, prefix=prefix, title=title,
                                     details=details)
    except ValueError as exc:
        if isinstance(exc, BallbotInputError):
            raise
        raise BallbotInputError(str(exc)) from None
    out = Path(out_dir)
    files = dict(library.files)
    info = {"controller": getattr(controller, "name", ""), "title": title}
    files[f"{prefix}.json"] = json.dumps(manifest(library, info), indent=2) + "\n"
    written = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            path = out / name
            tmp = path.with_name(f".{name}.tmp")
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, path)
            written.append(path)
    except OSError as exc:
        raise BallbotInputError(f"{exc.filename or out}: cannot write the C library: "
                                f"{exc.strerror or exc}") from None
    return written


def read_manifest(directory: str | Path) -> tuple[Path, dict[str, Any]]:
    """The manifest of an exported folder (one ``*.json`` written by :func:`export_c`)."""
    d = Path(directory)
    if not d.is_dir():
        raise BallbotInputError(f"{d}: not a folder written by 'ballbot export-c'")
    found = []
    for path in sorted(d.glob("*.json")):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if isinstance(data, dict) and data.get("manifest_version") == MANIFEST_VERSION:
            found.append((path, data))
    if len(found) != 1:
        what = "no" if not found else "more than one"
        raise BallbotInputError(f"{d}: {what} export manifest (*.json written by 'ballbot "
                                "export-c') found")
    path, data = found[0]
    c_file = d / f"{data['prefix']}.c"
    if not c_file.is_file():
        raise BallbotInputError(f"{c_file}: missing (the manifest {path.name} names it)")
    return c_file, data


class CLaw:
    """A compiled C build of a law, called through :mod:`ctypes` (a ``LawRunner``).

    Parameters
    ----------
    c_file : Path
        The library's ``<prefix>.c`` (its header beside it).
    info : mapping
        Its manifest (:func:`manifest`).

    Attributes
    ----------
    path : Path
        The shared library loaded (in a temporary folder).
    """

    def __init__(self, c_file: Path, info: Mapping[str, Any]) -> None:
        self.info = dict(info)
        build = Path(tempfile.mkdtemp(prefix="ballbot-sil-"))
        prefix = info["prefix"]
        self.path = compile_shared(c_file, build / f"lib{prefix}.so")
        self._lib = ctypes.CDLL(str(self.path))
        real = ctypes.c_double if info["real"] == "double" else ctypes.c_float
        self._names = {k: [p["name"] for p in info[k]]
                       for k in ("measurement", "reference", "command")}

        def struct(name: str, members: list[str]) -> type:
            return type(name, (ctypes.Structure,), {"_fields_": [(m, real) for m in members]})

        self._m_t = struct("Measurement", self._names["measurement"])
        self._r_t = struct("Reference", self._names["reference"])
        self._u_t = struct("Command", self._names["command"])
        fields = []
        for f in info["signals"]:
            ctype: Any = real if f["dtype"] == "real" else ctypes.c_long
            for n in reversed(f["shape"]):
                ctype = ctype * max(n, 1)
            fields.append((f["name"], ctype))
        self._s_t = type("Signals", (ctypes.Structure,),
                         {"_fields_": fields or [("unused", real)]})
        self._init = getattr(self._lib, f"{prefix}_init")
        self._reset = getattr(self._lib, f"{prefix}_reset")
        self._step = getattr(self._lib, f"{prefix}_step")
        self._signals = getattr(self._lib, f"{prefix}_last_signals")
        self._step.argtypes = [ctypes.POINTER(self._m_t), ctypes.POINTER(self._r_t),
                               ctypes.POINTER(self._u_t)]
        self._step.restype = None
        self._signals.restype = ctypes.POINTER(self._s_t)
        self._m, self._r, self._u = self._m_t(), self._r_t(), self._u_t()
        self._init()

    @classmethod
    def from_library(cls, library: CLibrary) -> CLaw:
        """Write a printed library to a temporary folder and load it."""
        folder = Path(tempfile.mkdtemp(prefix="ballbot-export-"))
        for name, text in library.files.items():
            (folder / name).write_text(text, encoding="utf-8")
        return cls(folder / f"{library.prefix}.c", manifest(library))

    def reset(self) -> None:
        """Call the library's ``reset``."""
        self._reset()

    def step(self, y: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One sample of the C build: the command, shape (n_u,)."""
        for name, v in zip(self._names["measurement"], y, strict=True):
            setattr(self._m, name, float(v))
        for name, v in zip(self._names["reference"], r, strict=True):
            setattr(self._r, name, float(v))
        self._step(ctypes.byref(self._m), ctypes.byref(self._r), ctypes.byref(self._u))
        return np.array([getattr(self._u, n) for n in self._names["command"]], dtype=float)

    def signal_values(self) -> dict[str, float]:
        """The library's signals of the last step, by entry name."""
        sig = self._signals().contents
        out: dict[str, float] = {}
        for f in self.info["signals"]:
            arr = np.ctypeslib.as_array(getattr(sig, f["name"])).astype(float).ravel()
            for name, x in zip(f["entries"], arr[: len(f["entries"])], strict=True):
                out[name] = float(x)
        return out


def load_c_controller(directory: str | Path, controller: Any) -> Any:
    """``controller`` with its law run by the C build exported into ``directory``.

    Parameters
    ----------
    directory : str or Path
        A folder written by :func:`export_c` (its ``.c`` as it is now).
    controller : LawController
        The Python controller the build stands for: the build must have its sizes and sample
        period (checked); its signal units and design are kept.

    Raises
    ------
    BallbotInputError
        If the folder holds no export, the build does not match, or it does not compile.
    """
    definition, _ = _law_of(controller)
    c_file, info = read_manifest(directory)
    want = {"law": definition.name, "sample time [s]": definition.dt,
            "measurement size": definition.n_y, "reference size": definition.n_r,
            "command size": definition.n_u}
    got = {"law": info.get("law"), "sample time [s]": info.get("sample_time_s"),
           "measurement size": len(info.get("measurement", [])),
           "reference size": len(info.get("reference", [])),
           "command size": len(info.get("command", []))}
    for key, value in want.items():
        if got[key] != value:
            raise BallbotInputError(f"{c_file}: the export's {key} is {got[key]!r}, the "
                                    f"scenario's controller has {value!r}: export it again "
                                    "for this scenario")
    return controller.with_runner(CLaw(c_file, info))
