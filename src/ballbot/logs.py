"""Run logs: what a ballbot recorded (or a simulation made up), in CSV, Parquet or MATLAB .mat.

A log is one row per IMU sample (``docs/log-file.md``), with the columns

``t [s]``
    sample time, strictly increasing (a real logger's jitter is fine);
``gyro_x .. gyro_z [rad/s]``, ``acc_x .. acc_z [m/s^2]``, ``enc_1 .. enc_n [rad]``
    the raw reading vector of :mod:`ballbot.imu` (:func:`ballbot.imu.raw_reading_names`);
``tau_1 .. tau_n [N m]``
    the torques the drive applied over the interval that *follows* the row (the command after
    the torque limit and any computation delay; for a direct drive the body-axes torques
    ``T_x, T_y, T_z`` in that order); the reading of a row saw the previous row's torques;
``v_1 .. v_n [V]`` (optional)
    the voltages the motor drivers applied over the same interval;
``true_x [m] .. true_psi_dot [rad/s]`` (optional, simulated logs only)
    the true state (:mod:`ballbot.models.states`), so that a replay or an identification can be
    checked against it.

Other columns are kept as they are (``RunLog.extra``). The metadata (:class:`LogMeta`: robot,
model, sample periods, where the log came from) is in leading ``# key: value`` comment lines
of a CSV file, in the schema metadata of a Parquet file and in a ``meta`` struct of a .mat file.

A log is checked when it is read or made (:class:`RunLog`): a missing column, a wrong unit, a
value that is not a finite number, a time that does not increase, columns of different lengths
or an empty file give one line naming the file, the column and the row
(:class:`~ballbot.errors.BallbotInputError`, exit code 2 at the command line). Files are written
atomically (a temporary name, then a rename), so a log is either whole or not there.

:func:`log_from_result` makes a log of a simulated run, raw readings computed along it with
:mod:`ballbot.imu` (noise from a seeded generator), so that logs with a known truth exist
without running the raw sensors in the simulation loop.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError, short_path, show_value
from ballbot.imu import raw_reading_names, raw_reading_units
from ballbot.models.states import STATE_NAMES, STATE_UNITS

FORMAT_VERSION = 1
"""Version of the log layout (written into every file's metadata)."""

LOG_FORMATS: tuple[str, ...] = ("csv", "parquet", "mat")
"""File formats of :func:`write_log` and :func:`read_log`."""

TIME = ("t", "s")
TRUE_PREFIX = "true_"
"""Prefix of the true-state columns of a simulated log."""

_SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".pq": "parquet", ".mat": "mat"}
_HEADER = re.compile(r"^\s*(?P<name>[^\[\]]*?)\s*\[(?P<unit>[^\[\]]*)\]\s*$")
_META_LINE = re.compile(r"^#\s*(?P<key>[A-Za-z_][A-Za-z0-9_]*)\s*:\s*(?P<value>.*?)\s*$")
_MATLAB_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")
_PARQUET_META = b"ballbot-log"
_MAT_RESERVED = ("names", "units", "meta")
_FIRST_LINE = f"# ballbot run log, format {FORMAT_VERSION} (docs/log-file.md)"


# --------------------------------------------------------------------------- columns
def torque_names(n: int) -> tuple[str, ...]:
    """``tau_1 .. tau_n``."""
    return tuple(f"tau_{i + 1}" for i in range(int(n)))


def voltage_names(n: int) -> tuple[str, ...]:
    """``v_1 .. v_n``."""
    return tuple(f"v_{i + 1}" for i in range(int(n)))


def truth_names() -> tuple[str, ...]:
    """``true_x .. true_psi_dot``, in state order."""
    return tuple(TRUE_PREFIX + n for n in STATE_NAMES)


def log_columns(n_wheels: int, *, voltages: bool = False,
                truth: bool = False) -> list[tuple[str, str]]:
    """(name, unit) of the columns of a log with ``n_wheels`` motors, in file order."""
    n = int(n_wheels)
    cols = [TIME, *zip(raw_reading_names(n), raw_reading_units(n), strict=True)]
    cols += [(name, "N m") for name in torque_names(n)]
    if voltages:
        cols += [(name, "V") for name in voltage_names(n)]
    if truth:
        cols += list(zip(truth_names(), STATE_UNITS, strict=True))
    return cols


def log_format(path: str | Path) -> str:
    """``"csv"``, ``"parquet"`` or ``"mat"`` from a file name's suffix (one line if none)."""
    fmt = _SUFFIXES.get(Path(path).suffix.lower())
    if fmt is None:
        raise BallbotInputError(f"{short_path(path)}: unknown log format (use a .csv, .parquet "
                                "or .mat file name)")
    return fmt


# --------------------------------------------------------------------------- the log
def _optional_period(value: Any, what: str) -> float | None:
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v > 0.0) or isinstance(value, bool):
        raise BallbotInputError(f"{what} = {show_value(value)}: a period > 0 s (or null) is "
                                "required")
    return v


@dataclass(frozen=True)
class LogMeta:
    """What a log says about itself.

    Attributes
    ----------
    robot : str
        The robot's name (or file) the log is of; ``""`` when unknown.
    model : str
        The plant model of a simulated log (``planar``, ``3d``); ``""`` for a real robot.
    sample_time : float or None
        The IMU's sample period, the rows' nominal spacing [s].
    control_sample_time : float or None
        The controller's sample period [s].
    source : str
        Where the log comes from, in words (robot and date, or the simulation and its seed).
    details : dict
        More facts as JSON types (e.g. the simulated IMU's errors, the scenario).
    """

    robot: str = ""
    model: str = ""
    sample_time: float | None = None
    control_sample_time: float | None = None
    source: str = ""
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON types, keyed as in the files (periods with ``_s``; nan and inf as None)."""
        from ballbot.resultfiles import _jsonable

        return {"format_version": FORMAT_VERSION, "robot": self.robot, "model": self.model,
                "sample_time_s": self.sample_time,
                "control_sample_time_s": self.control_sample_time, "source": self.source,
                "details": _jsonable(self.details)}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str) -> LogMeta:
        """From :meth:`to_dict`'s keys (missing ones: unknown); ``where`` names the file."""
        details = data.get("details") or {}
        if not isinstance(details, dict):
            raise BallbotInputError(f"{where}: metadata 'details' = {show_value(details)}: a "
                                    "mapping is required")
        text = {}
        for key in ("robot", "model", "source"):
            value = data.get(key) or ""
            text[key] = value if isinstance(value, str) else str(value)
        return cls(sample_time=_optional_period(data.get("sample_time_s"),
                                                f"{where}: metadata 'sample_time_s'"),
                   control_sample_time=_optional_period(
                       data.get("control_sample_time_s"),
                       f"{where}: metadata 'control_sample_time_s'"),
                   details=dict(details), **text)


def _readonly(values: Any) -> np.ndarray:
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class RunLog:
    """One run's log: time, raw readings, torques and, where known, voltages and the truth.

    Build one with :meth:`from_columns` (what the readers do; every check below names the
    column and the row) or directly from arrays (the same checks).

    Attributes
    ----------
    time : ndarray, shape (N,)
        Sample times [s], strictly increasing, N >= 1.
    readings : ndarray, shape (N, 6 + n)
        Raw readings (:func:`ballbot.imu.raw_reading_names` order).
    torques : ndarray, shape (N, n)
        Torques applied over ``[time[k], time[k + 1])`` [N m].
    voltages : ndarray, shape (N, n), or None
        Voltages applied over the same interval [V].
    truth : ndarray, shape (N, 10), or None
        True state at each row (simulated logs).
    meta : LogMeta
    extra : dict of str to ndarray, shape (N,)
        Other columns, kept as they are.
    extra_units : dict of str to str
        Their units.
    name : str
        The file (or name) the log was read from, for messages.
    """

    time: np.ndarray
    readings: np.ndarray
    torques: np.ndarray
    voltages: np.ndarray | None = None
    truth: np.ndarray | None = None
    meta: LogMeta = LogMeta()
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    extra_units: dict[str, str] = field(default_factory=dict)
    name: str = "<log>"

    def __post_init__(self) -> None:
        _checked_columns(short_path(self.name), _split_columns(self), lambda k: f"row {k + 1}")
        object.__setattr__(self, "time", _readonly(self.time))
        object.__setattr__(self, "readings", _readonly(self.readings))
        object.__setattr__(self, "torques", _readonly(self.torques))
        for key in ("voltages", "truth"):
            value = getattr(self, key)
            object.__setattr__(self, key, None if value is None else _readonly(value))
        object.__setattr__(self, "extra", {k: _readonly(v) for k, v in self.extra.items()})
        object.__setattr__(self, "extra_units",
                           {k: str(self.extra_units.get(k, "")) for k in self.extra})

    # ----------------------------------------------------------------- sizes
    @property
    def n_samples(self) -> int:
        """Rows N."""
        return int(self.time.shape[0])

    @property
    def n_wheels(self) -> int:
        """Motors (encoders, torques) n."""
        return int(self.torques.shape[1])

    @property
    def duration(self) -> float:
        """``time[-1] - time[0]`` [s]."""
        return float(self.time[-1] - self.time[0])

    def columns(self) -> list[tuple[str, str, np.ndarray]]:
        """(name, unit, values) of every column, in file order."""
        return _split_columns(self)

    # ----------------------------------------------------------------- from columns
    @classmethod
    def from_columns(cls, columns: Sequence[tuple[str, str, Any]], *, meta: LogMeta | None = None,
                     name: str = "<log>", row_label: Callable[[int], str] | None = None,
                     header: str = "header row") -> RunLog:
        """A log from named columns, checked (one line naming the file, column and row).

        Parameters
        ----------
        columns : sequence of (name, unit, values)
            In any order; values are 1-D (numbers; non-numbers are refused by the readers).
        meta : LogMeta, optional
        name : str
            The file, for messages.
        row_label : callable, optional
            ``k -> "row k+1 (line L)"``: how a message names the 0-based data row ``k``.
        header : str
            How a message names the header (``"header row, line 8"``).
        """
        label = row_label or (lambda k: f"row {k + 1}")
        where = short_path(name)
        by_name = _checked_columns(where, list(columns), label, header)
        n = _wheel_count(by_name)
        col = {k: np.asarray(v[1], dtype=float) for k, v in by_name.items()}
        known = {n_ for n_, _ in log_columns(n, voltages=True, truth=True)}

        def stack(names: Iterable[str]) -> np.ndarray:
            return np.column_stack([col[k] for k in names])

        return cls(
            time=col["t"], readings=stack(raw_reading_names(n)), torques=stack(torque_names(n)),
            voltages=stack(voltage_names(n)) if "v_1" in col else None,
            truth=stack(truth_names()) if TRUE_PREFIX + STATE_NAMES[0] in col else None,
            meta=meta or LogMeta(),
            extra={k: col[k] for k in by_name if k not in known},
            extra_units={k: by_name[k][0] for k in by_name if k not in known},
            name=name,
        )


def _split_columns(log: RunLog) -> list[tuple[str, str, np.ndarray]]:
    """A log's arrays as (name, unit, values), checking their shapes."""
    where = short_path(log.name)

    def two_d(values: Any, width: int | None, what: str) -> np.ndarray:
        a = np.asarray(values, dtype=float)
        if a.ndim != 2 or (width is not None and a.shape[1] != width):
            want = f"(N, {width})" if width is not None else "(N, n)"
            raise BallbotInputError(f"{where}: {what} must have shape {want}, got {a.shape}")
        return a

    torques = two_d(log.torques, None, "torques")
    n = torques.shape[1]
    if n < 1:
        raise BallbotInputError(f"{where}: column 'tau_1' is missing: a log needs one torque "
                                "per motor")
    readings = two_d(log.readings, 6 + n, "readings")
    cols = [(TIME[0], TIME[1], np.asarray(log.time, dtype=float))]
    cols += [(nm, u, readings[:, i]) for i, (nm, u) in
             enumerate(zip(raw_reading_names(n), raw_reading_units(n), strict=True))]
    cols += [(nm, "N m", torques[:, i]) for i, nm in enumerate(torque_names(n))]
    if log.voltages is not None:
        v = two_d(log.voltages, n, "voltages")
        cols += [(nm, "V", v[:, i]) for i, nm in enumerate(voltage_names(n))]
    if log.truth is not None:
        x = two_d(log.truth, len(STATE_NAMES), "truth")
        cols += [(nm, u, x[:, i]) for i, (nm, u) in
                 enumerate(zip(truth_names(), STATE_UNITS, strict=True))]
    cols += [(k, str(log.extra_units.get(k, "")), np.asarray(v, dtype=float))
             for k, v in log.extra.items()]
    return cols


def _wheel_count(by_name: Mapping[str, Any]) -> int:
    n = 0
    while f"enc_{n + 1}" in by_name:
        n += 1
    return n


def _checked_columns(where: str, columns: list[tuple[str, str, Any]],
                     label: Callable[[int], str],
                     header: str = "header row") -> dict[str, tuple[str, np.ndarray]]:
    """The columns by name, after every check of the module docstring (one line each)."""
    if not columns:
        raise BallbotInputError(f"{where}: empty log (no columns): a log needs "
                                f"'{TIME[0]} [{TIME[1]}]', the raw readings and the torques "
                                "(docs/log-file.md)")
    by_name: dict[str, tuple[str, np.ndarray]] = {}
    for k, (name, unit, values) in enumerate(columns):
        if name in by_name:
            raise BallbotInputError(f"{where}: column '{name}' appears twice (column {k + 1} "
                                    "again): column names must be unique")
        a = np.asarray(values, dtype=float)
        if a.ndim != 1:
            raise BallbotInputError(f"{where}: column '{name}' holds an array of shape "
                                    f"{a.shape}: one value per row is required")
        by_name[name] = (str(unit), a)
    n = _wheel_count(by_name)
    if n == 0:
        raise BallbotInputError(f"{where}: column 'enc_1' is missing ({header}): a log needs "
                                "one encoder column per motor, enc_1 .. enc_n [rad]")
    required = log_columns(n)
    for flag in ("voltages", "truth"):  # optional groups: all of a group's columns or none
        group = log_columns(n, **{flag: True})[len(log_columns(n)):]
        if any(c[0] in by_name for c in group):
            required += group
    for name, unit in required:
        if name not in by_name:
            if name.startswith("tau_") and n > 0:
                what = f"one torque per encoder (enc_1 .. enc_{n})"
            elif name.startswith(TRUE_PREFIX):
                what = "all ten true_ state columns or none"
            elif name.startswith("v_"):
                what = f"one voltage per motor (v_1 .. v_{n}) or none"
            else:
                what = "the columns of docs/log-file.md"
            raise BallbotInputError(f"{where}: column '{name}' is missing ({header}): a "
                                    f"log needs {what}")
        got = by_name[name][0]
        if got != unit:
            raise BallbotInputError(f"{where}: column '{name}' ({header}) has unit "
                                    f"[{show_value(got, 30)[1:-1]}]: [{unit}] is required "
                                    "(SI units, docs/log-file.md)")
    extra_tau = f"tau_{n + 1}"
    if extra_tau in by_name:
        raise BallbotInputError(f"{where}: column '{extra_tau}' ({header}) has no encoder "
                                f"enc_{n + 1}: one torque per encoder is required")
    n_rows = by_name["t"][1].shape[0]
    if n_rows == 0:
        raise BallbotInputError(f"{where}: column 't', row 1: the log has no data rows")
    for name, (_, a) in by_name.items():
        if a.shape[0] != n_rows:
            raise BallbotInputError(f"{where}: column '{name}' has {a.shape[0]} rows, column "
                                    f"'t' {n_rows}: every column needs one value per row")
    needed = [c[0] for c in required]
    bad_row, bad_name = n_rows, ""
    for name in needed:
        bad = np.flatnonzero(~np.isfinite(by_name[name][1]))
        if bad.size and bad[0] < bad_row:
            bad_row, bad_name = int(bad[0]), name
    if bad_name:
        value = float(by_name[bad_name][1][bad_row])
        raise BallbotInputError(f"{where}: column '{bad_name}', {label(bad_row)}: value "
                                f"{value!r}: a finite number is required")
    t = by_name["t"][1]
    if n_rows > 1:
        steps = np.flatnonzero(np.diff(t) <= 0.0)
        if steps.size:
            k = int(steps[0]) + 1
            raise BallbotInputError(f"{where}: column 't', {label(k)}: t = {float(t[k])!r} s is "
                                    f"not after the row before ({float(t[k - 1])!r} s): time must "
                                    "increase from row to row")
    return by_name


# --------------------------------------------------------------------------- CSV
def _meta_lines(meta: LogMeta) -> list[str]:
    lines = [_FIRST_LINE]
    for key, value in meta.to_dict().items():
        if key != "format_version":
            lines.append(f"# {key}: {json.dumps(value, allow_nan=False)}")
    return lines


def _csv_text(log: RunLog) -> str:
    from ballbot.resultfiles import header_label

    buf = io.StringIO()
    buf.write("\n".join(_meta_lines(log.meta)) + "\n")
    cols = log.columns()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([header_label(n, u) for n, u, _ in cols])
    data = np.column_stack([v for _, _, v in cols])
    writer.writerows(data.tolist())  # Python floats: str() is the shortest exact repr
    return buf.getvalue()


def _parse_meta_comment(lines: list[tuple[int, str]], where: str) -> LogMeta:
    data: dict[str, Any] = {}
    keys = set(LogMeta().to_dict())
    for number, line in lines:
        m = _META_LINE.match(line)
        if m is None or m["key"] not in keys:
            continue  # a comment of the logger's own
        try:
            value = json.loads(m["value"])
        except ValueError:
            value = m["value"]  # a plain string, as a person may write it
        data[m["key"]] = value
        try:
            LogMeta.from_dict({m["key"]: value}, f"{where}: line {number}")
        except BallbotInputError as exc:
            raise BallbotInputError(str(exc)) from None
    return LogMeta.from_dict(data, where)


def _read_csv(path: Path) -> RunLog:
    where = short_path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise BallbotInputError(f"{where}: not a UTF-8 text file (byte {exc.start}): a CSV log "
                                "is text") from None
    comments: list[tuple[int, str]] = []
    header: list[str] | None = None
    header_line = 0
    rows: list[list[str]] = []
    lines: list[int] = []
    for number, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        if not row or all(not c.strip() for c in row):
            continue
        if row[0].lstrip().startswith("#"):
            if header is None:
                comments.append((number, ",".join(row)))
            continue
        if header is None:
            header, header_line = row, number
            continue
        rows.append(row)
        lines.append(number)
    if header is None:
        raise BallbotInputError(f"{where}: column '{TIME[0]}' is missing (no header row, "
                                "line 1): the file holds no log; a log needs "
                                f"'{TIME[0]} [{TIME[1]}]', the raw readings and the torques "
                                "(docs/log-file.md)")
    names_units = []
    for k, cell in enumerate(header):
        m = _HEADER.match(cell)
        if m is None or not m["name"]:
            raise BallbotInputError(f"{where}: column {k + 1} header {show_value(cell, 40)} "
                                    f"(line {header_line}): 'name [unit]' is required, e.g. "
                                    "'gyro_x [rad/s]'")
        unit = m["unit"].strip()
        names_units.append((m["name"], "" if unit == "-" else unit))
    width = len(header)
    data = np.empty((len(rows), width))
    for k, row in enumerate(rows):
        if len(row) != width:
            missing = names_units[len(row)][0] if len(row) < width else None
            what = f" (no value for column '{missing}')" if missing else ""
            raise BallbotInputError(f"{where}: row {k + 1} (line {lines[k]}) has {len(row)} "
                                    f"values for {width} columns{what}: one value per column "
                                    "is required")
        for j, cell in enumerate(row):
            try:
                data[k, j] = float(cell)
            except ValueError:
                raise BallbotInputError(
                    f"{where}: column '{names_units[j][0]}', row {k + 1} (line {lines[k]}): "
                    f"{show_value(cell.strip(), 40)} is not a number") from None
    meta = _parse_meta_comment(comments, where)
    cols = [(n, u, data[:, j]) for j, (n, u) in enumerate(names_units)]
    return RunLog.from_columns(cols, meta=meta, name=str(path),
                               row_label=lambda k: f"row {k + 1} (line {lines[k]})",
                               header=f"header row, line {header_line}")


# --------------------------------------------------------------------------- Parquet
def _parquet_bytes(log: RunLog) -> bytes:
    from ballbot.exports import require_pyarrow

    pa, pq = require_pyarrow()
    fields, arrays = [], []
    for name, unit, values in log.columns():
        fields.append(pa.field(name, pa.float64(), metadata={b"unit": unit.encode()}))
        arrays.append(pa.array(np.asarray(values, dtype=np.float64)))
    meta = json.dumps(log.meta.to_dict(), allow_nan=False).encode()
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields,
                                                          metadata={_PARQUET_META: meta}))
    buf = pa.BufferOutputStream()
    pq.write_table(table, buf)
    return buf.getvalue().to_pybytes()


def _read_parquet(path: Path) -> RunLog:
    from ballbot.exports import require_pyarrow

    pa, pq = require_pyarrow()
    where = short_path(path)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise BallbotInputError(f"{where}: cannot read as Parquet ({exc})") from None
    raw = (table.schema.metadata or {}).get(_PARQUET_META)
    try:
        meta = LogMeta.from_dict(json.loads(raw.decode()) if raw else {}, where)
    except ValueError as exc:
        if isinstance(exc, BallbotInputError):
            raise
        raise BallbotInputError(f"{where}: the ballbot-log metadata is not JSON ({exc})") \
            from None
    cols = []
    for k, f in enumerate(table.schema):
        m = _HEADER.match(f.name)
        if m is not None and m["name"]:  # 'name [unit]' column names (e.g. from pandas)
            name, unit = m["name"], m["unit"].strip()
        else:
            unit_raw = (f.metadata or {}).get(b"unit")
            if unit_raw is None:
                raise BallbotInputError(f"{where}: column '{f.name}' (column {k + 1}) has no "
                                        "unit: name it 'name [unit]' or give it the field "
                                        "metadata 'unit'")
            name, unit = f.name, unit_raw.decode()
        if not (pa.types.is_floating(f.type) or pa.types.is_integer(f.type)):
            raise BallbotInputError(f"{where}: column '{name}' holds {f.type}: numbers are "
                                    "required")
        values = table.column(k).to_numpy(zero_copy_only=False)
        if table.column(k).null_count:
            values = np.where(np.asarray(table.column(k).is_null()), np.nan,
                              np.nan_to_num(values.astype(float)))
        cols.append((name, "" if unit == "-" else unit, np.asarray(values, dtype=float)))
    return RunLog.from_columns(cols, meta=meta, name=str(path))


# --------------------------------------------------------------------------- MATLAB
def _mat_bytes(log: RunLog) -> bytes:
    from scipy.io import savemat

    from ballbot.exports import mat_cell

    cols = log.columns()
    data: dict[str, Any] = {}
    for name, _, values in cols:
        if not _MATLAB_NAME.match(name) or name in _MAT_RESERVED:
            raise BallbotInputError(f"{short_path(log.name)}: column '{name}' cannot be a "
                                    "MATLAB variable name")
        data[name] = np.asarray(values, dtype=np.float64).reshape(-1, 1)
    data["names"] = mat_cell([n for n, _, _ in cols])
    data["units"] = mat_cell([u or "-" for _, u, _ in cols])
    m = log.meta
    data["meta"] = {
        "format_version": float(FORMAT_VERSION), "robot": m.robot, "model": m.model,
        "source": m.source,
        "sample_time_s": math.nan if m.sample_time is None else m.sample_time,
        "control_sample_time_s": (math.nan if m.control_sample_time is None
                                  else m.control_sample_time),
        "details_json": json.dumps(m.to_dict()["details"], allow_nan=False),
    }
    buf = io.BytesIO()
    savemat(buf, data, do_compression=True, oned_as="column")
    return buf.getvalue()


def _read_mat(path: Path) -> RunLog:
    from scipy.io import loadmat

    from ballbot.exports import mat_strings

    where = short_path(path)
    try:
        data = loadmat(path, simplify_cells=True)
    except (OSError, ValueError, TypeError, NotImplementedError) as exc:
        raise BallbotInputError(f"{where}: cannot read as a MATLAB file ({exc})") from None
    variables = [k for k in data if not k.startswith("__") and k not in _MAT_RESERVED]
    names = mat_strings(data["names"]) if "names" in data else variables
    if "units" not in data:
        raise BallbotInputError(f"{where}: no 'units' cell (header row): a .mat log needs one "
                                "unit per column variable, in the order of 'names'")
    units = mat_strings(data["units"])
    if len(units) != len(names):
        raise BallbotInputError(f"{where}: the 'units' cell (header row) has {len(units)} "
                                f"entries for {len(names)} columns: one unit per column is "
                                "required")
    cols = []
    for name, unit in zip(names, units, strict=True):
        if name not in data:
            raise BallbotInputError(f"{where}: column '{name}' is missing (a name of the "
                                    "'names' cell without its variable)")
        try:
            values = np.asarray(data[name], dtype=float)
        except (TypeError, ValueError):
            raise BallbotInputError(f"{where}: column '{name}' does not hold numbers") from None
        if values.ndim == 2 and 1 in values.shape:
            values = values.reshape(-1)
        values = np.atleast_1d(values)
        cols.append((name, "" if unit == "-" else unit, values))
    raw = data.get("meta")
    meta = LogMeta()
    if isinstance(raw, dict):
        try:
            details = json.loads(raw.get("details_json") or "{}")
        except ValueError as exc:
            raise BallbotInputError(f"{where}: meta.details_json is not JSON ({exc})") from None

        def period(key: str) -> float | None:
            v = raw.get(key)
            v = float(v) if isinstance(v, int | float) else math.nan
            return None if math.isnan(v) else v

        text = {k: raw.get(k) if isinstance(raw.get(k), str) else ""
                for k in ("robot", "model", "source")}
        meta = LogMeta.from_dict({**text, "sample_time_s": period("sample_time_s"),
                                  "control_sample_time_s": period("control_sample_time_s"),
                                  "details": details}, where)
    return RunLog.from_columns(cols, meta=meta, name=str(path))


# --------------------------------------------------------------------------- front
def write_log(log: RunLog, path: str | Path, fmt: str | None = None) -> Path:
    """Write a log (atomically: a temporary file in the folder, then a rename).

    Parameters
    ----------
    log : RunLog
    path : str or Path
        The file; its folder is created.
    fmt : {"csv", "parquet", "mat"}, optional
        Default: from the suffix (:func:`log_format`).

    Returns
    -------
    Path
    """
    from ballbot.resultfiles import atomic_write_bytes

    path = Path(path)
    fmt = fmt or log_format(path)
    if fmt == "csv":
        data = _csv_text(log).encode("utf-8")
    elif fmt == "parquet":
        data = _parquet_bytes(log)
    elif fmt == "mat":
        data = _mat_bytes(log)
    else:
        raise BallbotInputError(f"unknown log format '{fmt}' (use one of: "
                                f"{', '.join(LOG_FORMATS)})")
    path.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write_bytes(path, data)


def read_log(path: str | Path) -> RunLog:
    """Read and check a log (format from the suffix); one line naming the file, column and row
    for a bad one (:class:`~ballbot.errors.BallbotInputError`)."""
    path = Path(path)
    fmt = log_format(path)
    if not path.is_file():
        raise BallbotInputError(f"{short_path(path)}: no such log file")
    if path.stat().st_size == 0:
        raise BallbotInputError(f"{short_path(path)}: column '{TIME[0]}' is missing (no header "
                                "row, line 1): the file is empty; a log needs "
                                f"'{TIME[0]} [{TIME[1]}]', the raw readings and the torques "
                                "(docs/log-file.md)")
    return {"csv": _read_csv, "parquet": _read_parquet, "mat": _read_mat}[fmt](path)


# --------------------------------------------------------------------------- simulated logs
def _log_of_samples(result: Any, source: str | None, truth: bool) -> RunLog:
    """The log of a run whose loop sampled raw sensors (:attr:`SimResult.imu_samples`)."""
    s = result.imu_samples
    n = len(result.input_names)
    settings = result.settings
    imu = settings.get("imu") or {}
    dt = float(settings["dt_s"])
    seed = settings.get("seed")
    meta = LogMeta(
        robot=result.robot_name, model=result.plant_name,
        sample_time=imu.get("sample_time_s"), control_sample_time=dt,
        source=source or (f"simulated with raw sensors in the loop: {result.controller_name} on "
                          f"{result.robot_name} ({result.plant_name} model), "
                          f"{settings.get('estimator', {}).get('kind', '')} estimator, "
                          f"{result.status} at {result.t_end:g} s, seed {seed}"),
        details={"imu": imu, "estimator": settings.get("estimator"), "seed": seed,
                 "status": result.status, "controller": result.controller_name,
                 "reference": result.reference_name,
                 "disturbances": [dict(d) for d in result.disturbances]},
    )
    volts = (np.column_stack([s[v] for v in voltage_names(n)]) if "v_1" in s else None)
    return RunLog(time=s["t"], readings=np.column_stack([s[k] for k in raw_reading_names(n)]),
                  torques=np.column_stack([s[k] for k in torque_names(n)]), voltages=volts,
                  truth=np.column_stack([s[k] for k in STATE_NAMES]) if truth else None,
                  meta=meta, name=f"log of {result.robot_name}")


def _disturbance_force(plant: Any, disturbances: Sequence[Any], t: float, x: np.ndarray,
                       left: bool) -> np.ndarray | None:
    """Sum of the generalised forces acting just before (``left``) or just after ``t``."""
    if left:  # a pulse acts on [start, end): just before t it acts when start < t <= end
        active = [d for d in disturbances if d.start < t <= d.end]
    else:
        active = [d for d in disturbances if d.active(t)]
    if not active:
        return None
    return np.sum([d.generalized_force(plant, x) for d in active], axis=0)


def _motor_from_settings(settings: Mapping[str, Any], where: str) -> Any:
    """The L = 0 motor law of a run with an ``actuators:`` section (else one line)."""
    from ballbot.motors import MotorModel
    from ballbot.params import Motor

    act = settings.get("actuators") or {}
    if act.get("electrical_dynamics") or act.get("backlash_rad"):
        raise BallbotInputError(f"{where}: a log of a run with motor inductance or backlash "
                                "needs the torques the loop integrated (ballbot simulate "
                                "--log); log_from_result takes the L = 0 motor law only")
    fields = {k: (math.inf if v is None else float(v)) for k, v in act["motor"].items()}
    return MotorModel(Motor(**fields))


def _wheel_angles(plant: Any, result: Any, inputs: np.ndarray,
                  disturbances: Sequence[Any]) -> np.ndarray:
    """Wheel angles relative to the body, zero at the first row, integrated between the rows.

    The wheel speeds ``w(x)`` are smooth between two rows (the torques are held), so the
    corrected trapezoidal rule ``h (w_0 + w_1) / 2 + h^2 (w'_0 - w'_1) / 12`` with the one-sided
    derivatives ``w' = Dw(x) x_dot`` is fourth order in the row spacing h (a disturbance that
    starts or ends inside an interval makes that interval second order).
    """
    from ballbot.sensors import wheel_speed_function

    speed = wheel_speed_function(plant)
    t, xs = result.time, result.states

    def rate(x: np.ndarray, x_dot: np.ndarray) -> np.ndarray:
        eps = 1e-6 / max(1.0, float(np.linalg.norm(x_dot)))
        return (speed(x + eps * x_dot) - speed(x - eps * x_dot)) / (2.0 * eps)

    out = np.zeros((t.shape[0], inputs.shape[1]))
    for i in range(t.shape[0] - 1):
        h = t[i + 1] - t[i]
        x0, x1 = xs[i], xs[i + 1]
        d0 = plant.dynamics(t[i], x0, inputs[i],
                            _disturbance_force(plant, disturbances, t[i], x0, False))
        d1 = plant.dynamics(t[i + 1], x1, inputs[i],
                            _disturbance_force(plant, disturbances, t[i + 1], x1, True))
        out[i + 1] = out[i] + 0.5 * h * (speed(x0) + speed(x1)) + h * h / 12.0 * (
            rate(x0, d0) - rate(x1, d1))
    return out


def log_from_result(result: Any, robot: Any, *, imu: Any = None, seed: Any = 0,
                    disturbances: Sequence[Any] = (), source: str | None = None,
                    truth: bool = True) -> RunLog:
    """The log of a simulated run: raw readings at its rows, its torques and its true states.

    ``ballbot simulate --log`` writes this same log of a run. A run with raw sensors in the
    loop (``imu`` + ``estimator``) logs what the loop sampled, one row per IMU sample
    (:attr:`~ballbot.simulation.SimResult.imu_samples`: the readings the estimator read, the
    torque demand held from each sample on, the voltages, the truth just before the sample;
    ``imu`` and ``seed`` are then not used). Otherwise, where the run's result holds the raw
    readings as signals (:func:`ballbot.imu.raw_reading_names`), they are taken as they are;
    else they are computed here along the recorded states, one IMU sample per row, exactly as
    :class:`ballbot.imu.RawSensors` samples in a run:

    * the reading of row k sees the state ``x_k`` and its derivative under the torques held
      *before* ``t_k`` (row k-1's; none before the first row): the IMU samples before the
      controller's new command acts, and the run starts without torque;
    * the wheel angles are the run's ``wheel_angle_i`` signals when it recorded them (a run with
      sensors or actuators), else integrated between the rows (fourth order, see
      ``_wheel_angles``);
    * the noise: one :meth:`~ballbot.imu.RawSensors.sample` per row in time order, from the
      generator of ``seed``.

    Parameters
    ----------
    result : SimResult
        A run of a 10-state plant (``planar`` or ``3d``).
    robot : RobotParams, str or Path
        The simulated robot (its model gives the derivatives).
    imu : ImuModel, optional
        The raw sensors (default: the robot file's ``imu:`` and encoders); its sample period
        must be the run's controller period (one sample per row).
    seed : int, numpy Generator or None
        The noise (``None``: fresh entropy, not reproducible).
    disturbances : sequence of Disturbance
        The run's disturbances: the accelerometer feels their forces.
    source : str, optional
        The log's ``source`` text (default: what was simulated, with the seed).
    truth : bool
        Write the ``true_`` state columns (default).

    Returns
    -------
    RunLog
    """
    from ballbot.imu import ImuModel
    from ballbot.models.factory import make_plant
    from ballbot.robotfile import load_robot
    from ballbot.sensors import make_rng, wheel_speed_function

    robot = load_robot(robot)
    where = f"run of {result.robot_name}"
    if result.imu_samples:
        return _log_of_samples(result, source, truth)
    if robot.name != result.robot_name:
        raise BallbotInputError(f"{where}: the robot given is '{robot.name}': give the run's "
                                "robot (its model computes the readings)")
    if result.plant_name not in ("planar", "3d"):
        raise BallbotInputError(f"{where}: model '{result.plant_name}': a log needs a "
                                "10-state plant (planar or 3d)")
    dt = float(result.settings["dt_s"])
    model = (ImuModel.from_robot(robot) if imu is None else imu)
    if model.samples_per_period(dt) != 1:
        raise BallbotInputError(f"{where}: imu.sample_time = {model.sample_time:g} s: a log "
                                f"made from a run's rows has one IMU sample per controller "
                                f"sample ({dt:g} s)")
    model = model.resolved(dt)
    plant = make_plant(robot, result.plant_name)
    n = len(result.input_names)
    t, xs = result.time, result.states
    settings = result.settings
    voltages = None
    if settings.get("actuators"):
        motor = _motor_from_settings(settings, where)
        voltages = np.column_stack([result.signals[f"voltage_{i + 1}"] for i in range(n)])
        limit = settings.get("torque_limit_Nm")
        delay = int(settings.get("delay_steps") or 0)
        held = np.asarray(result.commanded_inputs, dtype=float)
        if limit is not None:
            held = np.clip(held, -np.asarray(limit), np.asarray(limit))
        held = np.vstack([np.zeros((delay, n)), held])[:held.shape[0]]
        speed = wheel_speed_function(plant)

        def torque_before(k: int) -> np.ndarray:
            return motor.torque_from_voltage(voltages[k - 1], speed(xs[k]))
        torques = held
    else:
        torques = np.asarray(result.inputs, dtype=float)

        def torque_before(k: int) -> np.ndarray:
            return torques[k - 1]
    names = raw_reading_names(n)
    if all(name in result.signals for name in names):
        readings = np.column_stack([result.signals[name] for name in names])
    else:
        if all(f"wheel_angle_{i + 1}" in result.signals for i in range(n)):
            angles = np.column_stack([result.signals[f"wheel_angle_{i + 1}"]
                                      for i in range(n)])
        else:
            angles = _wheel_angles(plant, result, torques, disturbances)
        rng = make_rng(seed)
        sensors = model.build(plant, rng)
        readings = np.empty((t.shape[0], 6 + n))
        for k in range(t.shape[0]):
            u = np.zeros(n) if k == 0 else torque_before(k)
            q_ext = _disturbance_force(plant, disturbances, t[k], xs[k], True)
            readings[k] = sensors.sample(xs[k], plant.dynamics(t[k], xs[k], u, q_ext),
                                         angles[k])
    seed_text = seed if isinstance(seed, int | None) else "a numpy Generator"
    meta = LogMeta(
        robot=result.robot_name, model=result.plant_name, sample_time=dt,
        control_sample_time=dt,
        source=source or (f"simulated: {result.controller_name} on {result.robot_name} "
                          f"({result.plant_name} model), {result.status} at "
                          f"{result.t_end:g} s, IMU noise seed {seed_text}"),
        details={"imu": model.describe(), "seed": seed_text, "status": result.status,
                 "controller": result.controller_name, "reference": result.reference_name,
                 "disturbances": [dict(d) for d in result.disturbances]},
    )
    return RunLog(time=t, readings=readings, torques=torques, voltages=voltages,
                  truth=xs if truth else None, meta=meta,
                  name=f"log of {result.robot_name}")
