"""Results as Parquet and MATLAB ``.mat`` files, and back into a :class:`SimResult`.

Both formats hold the same columns, with the same names and units, as ``timeseries.csv``
(:meth:`SimResult.columns`: ``t``, the states, ``tilt``, the applied torques, the commanded
torques ``<input>_cmd``, the references and the controller's signals), SI values in float64,
plus everything else a :class:`SimResult` carries (status, end time, reason, names, settings,
disturbances), so that ``from_parquet(to_parquet(r))`` and ``from_mat(to_mat(r))`` give back
identical arrays, names, units and status.

Parquet
    One column per signal, in CSV order, each field's metadata ``{"unit": ...}``; the schema
    metadata key ``ballbot`` holds the rest as JSON. Needs pyarrow (``pip install
    ballbot[export]``).
MATLAB ``.mat`` (version 5, :func:`scipy.io.savemat`)
    One struct variable, ``result`` by default::

        result.t, result.x, ..., result.tau_1, ...  % column vectors (N x 1), SI
        result.names   % 1 x n cell of the column names, in CSV order
        result.units   % 1 x n cell of their units ('-' for dimensionless, as in the CSV)
        result.meta    % struct: status, t_end, reason, scenario, plant_name, robot_name,
                       % controller_name, reference_name, state_names, input_names
                       % (cells), settings_json, disturbances_json (char, use jsondecode)

    In MATLAB: ``load('run.mat'); plot(result.t, rad2deg(result.theta))``.

A result directory written by ``ballbot simulate`` (``timeseries.csv`` + ``summary.json``) is
read back with :func:`read_result_dir`.
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError
from ballbot.resultfiles import (
    SUMMARY_NAME,
    TIMESERIES_NAME,
    _jsonable,
    atomic_write_bytes,
    read_summary,
    read_timeseries,
    read_units,
)
from ballbot.simulation.result import COMMAND_SUFFIX, REFERENCE_NAMES, SimResult

FORMAT_VERSION = 1
"""Version of the metadata layout written into Parquet and ``.mat`` files."""

FORMATS: tuple[str, ...] = ("parquet", "mat")
"""Export formats of :func:`export_result`."""

_META_KEY = b"ballbot"
_MATLAB_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")
_RESERVED_MAT_FIELDS = ("names", "units", "meta")


# --------------------------------------------------------------------------- metadata
def _metadata(result: SimResult, scenario: str) -> dict[str, Any]:
    """Everything of a result except its columns, as plain JSON types (as summary.json)."""
    return _jsonable({
        "format_version": FORMAT_VERSION,
        "scenario": scenario,
        "status": result.status,
        "t_end": result.t_end,
        "reason": result.reason,
        "plant_name": result.plant_name,
        "robot_name": result.robot_name,
        "controller_name": result.controller_name,
        "reference_name": result.reference_name,
        "state_names": list(result.state_names),
        "state_units": list(result.state_units),
        "input_names": list(result.input_names),
        "input_units": list(result.input_units),
        "signal_names": list(result.signals),
        "signal_units": dict(result.signal_units),
        "settings": dict(result.settings),
        "disturbances": list(result.disturbances),
    })


def _assemble(meta: dict[str, Any], columns: dict[str, np.ndarray], source: str) -> SimResult:
    """A SimResult from metadata and columns by name."""

    def col(name: str) -> np.ndarray:
        try:
            return np.asarray(columns[name], dtype=float).reshape(-1)
        except KeyError:
            raise BallbotInputError(f"{source}: column '{name}' is missing") from None

    try:
        state_names = list(meta["state_names"])
        input_names = list(meta["input_names"])
        signal_names = list(meta["signal_names"])
        time = col("t")
        n_u = len(input_names)

        def stack(names: list[str], width: int) -> np.ndarray:
            if not names:
                return np.zeros((time.shape[0], width))
            return np.column_stack([col(n) for n in names])

        return SimResult(
            time=time,
            states=stack(state_names, 0),
            inputs=stack(input_names, n_u),
            commanded_inputs=stack([n + COMMAND_SUFFIX for n in input_names], n_u),
            references=stack(list(REFERENCE_NAMES), 0),
            signals={n: col(n) for n in signal_names},
            signal_units=dict(meta.get("signal_units") or {}),
            status=str(meta["status"]),
            t_end=float(meta["t_end"]),
            reason=str(meta.get("reason", "")),
            plant_name=str(meta.get("plant_name", "")),
            robot_name=str(meta.get("robot_name", "")),
            controller_name=str(meta.get("controller_name", "")),
            reference_name=str(meta.get("reference_name", "")),
            input_names=tuple(input_names),
            input_units=tuple(meta["input_units"]),
            state_names=tuple(state_names),
            state_units=tuple(meta["state_units"]),
            settings=dict(meta.get("settings") or {}),
            disturbances=tuple(meta.get("disturbances") or ()),
        )
    except KeyError as exc:
        raise BallbotInputError(f"{source}: metadata field {exc} is missing") from None
    except (TypeError, ValueError) as exc:
        raise BallbotInputError(f"{source}: not a ballbot result ({exc})") from None


# --------------------------------------------------------------------------- result dirs
def read_result_dir(result_dir: str | Path) -> tuple[SimResult, dict[str, Any]]:
    """Read a directory written by ``ballbot simulate`` back into a result.

    Parameters
    ----------
    result_dir : str or Path
        Folder holding ``timeseries.csv`` and ``summary.json``.

    Returns
    -------
    result : SimResult
        Columns exactly as recorded (the CSV keeps the shortest round-trip repr of each float).
    summary : dict
        The content of ``summary.json``.

    Raises
    ------
    BallbotInputError
        If the folder or one of its files is missing or malformed (one-line message).
    """
    folder = Path(result_dir)
    if not folder.is_dir():
        raise BallbotInputError(f"result directory '{folder}' does not exist or is not a folder "
                                f"(give a folder written by 'ballbot simulate --out')")
    ts_path, sm_path = folder / TIMESERIES_NAME, folder / SUMMARY_NAME
    for p in (ts_path, sm_path):
        if not p.is_file():
            raise BallbotInputError(f"'{folder}' is not a result directory: {p.name} is missing "
                                    f"(give a folder written by 'ballbot simulate --out')")
    try:
        summary = read_summary(sm_path)
        columns = read_timeseries(ts_path)
        units = read_units(ts_path)
    except (ValueError, UnicodeDecodeError) as exc:
        raise BallbotInputError(f"{folder}: cannot read the result files ({exc})") from None
    if not isinstance(summary, dict) or "status" not in summary:
        raise BallbotInputError(f"{sm_path}: not a ballbot summary (no 'status')")
    names = list(columns)
    try:
        i_tilt = names.index("tilt")
        i_ref = names.index(REFERENCE_NAMES[0])
    except ValueError:
        raise BallbotInputError(f"{ts_path}: not a ballbot time series (columns 'tilt' and "
                                f"'{REFERENCE_NAMES[0]}' are required)") from None
    if names[:1] != ["t"] or names[i_ref:i_ref + len(REFERENCE_NAMES)] != list(REFERENCE_NAMES):
        raise BallbotInputError(f"{ts_path}: columns are not in the order of timeseries.csv")
    state_names = names[1:i_tilt]
    torque_cols = names[i_tilt + 1:i_ref]
    n_u = len(torque_cols) // 2
    input_names = torque_cols[:n_u]
    if torque_cols[n_u:] != [n + COMMAND_SUFFIX for n in input_names]:
        raise BallbotInputError(f"{ts_path}: torque columns are not '<name>' then "
                                f"'<name>{COMMAND_SUFFIX}'")
    signal_names = names[i_ref + len(REFERENCE_NAMES):]

    def unit(name: str) -> str:
        u = units[name]
        return "" if u == "-" else u

    meta = {
        "status": summary.get("status"),
        "t_end": summary.get("t_end_s", float(columns["t"][-1]) if columns["t"].size else 0.0),
        "reason": summary.get("reason", ""),
        "plant_name": summary.get("model", ""),
        "robot_name": summary.get("robot", ""),
        "controller_name": summary.get("controller", ""),
        "reference_name": summary.get("reference", ""),
        "state_names": state_names,
        "state_units": [unit(n) for n in state_names],
        "input_names": input_names,
        "input_units": [unit(n) for n in input_names],
        "signal_names": signal_names,
        "signal_units": {n: unit(n) for n in signal_names},
        "settings": summary.get("settings") or {},
        "disturbances": summary.get("disturbances") or [],
    }
    if meta["t_end"] is None:
        meta["t_end"] = float(columns["t"][-1])
    return _assemble(meta, columns, str(folder)), summary


# --------------------------------------------------------------------------- parquet
def require_pyarrow() -> tuple[Any, Any]:
    """``(pyarrow, pyarrow.parquet)``, or one line naming the ``export`` extra."""
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise BallbotInputError("Parquet files need pyarrow (pip install 'ballbot[export]')") \
            from None
    return pa, pq


def to_parquet(result: SimResult, path: str | Path, *, scenario: str = "") -> Path:
    """Write a result as a Parquet file (atomically).

    Parameters
    ----------
    result : SimResult
        The run.
    path : str or Path
        File to write (``.parquet``).
    scenario : str
        Scenario name recorded in the metadata.

    Returns
    -------
    Path
        The file written.
    """
    pa, pq = require_pyarrow()
    fields, arrays = [], []
    for name, unit, values in result.columns():
        fields.append(pa.field(name, pa.float64(), metadata={b"unit": unit.encode()}))
        arrays.append(pa.array(np.asarray(values, dtype=np.float64)))
    meta = json.dumps(_metadata(result, scenario), allow_nan=False)
    schema = pa.schema(fields, metadata={_META_KEY: meta.encode()})
    table = pa.Table.from_arrays(arrays, schema=schema)
    buf = pa.BufferOutputStream()
    pq.write_table(table, buf)
    return atomic_write_bytes(path, buf.getvalue().to_pybytes())


def from_parquet(path: str | Path) -> SimResult:
    """Read a Parquet file written by :func:`to_parquet` into a :class:`SimResult`."""
    pa, pq = require_pyarrow()
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise BallbotInputError(f"{path}: cannot read as Parquet ({exc})") from None
    raw = (table.schema.metadata or {}).get(_META_KEY)
    if raw is None:
        raise BallbotInputError(f"{path}: no ballbot metadata (not written by ballbot)")
    meta = json.loads(raw.decode())
    columns = {name: table.column(name).to_numpy() for name in table.column_names}
    return _assemble(meta, columns, str(path))


# --------------------------------------------------------------------------- MATLAB
def mat_cell(items: list[str]) -> np.ndarray:
    """A 1 x n MATLAB cell array of strings (for :func:`scipy.io.savemat`)."""
    out = np.empty((1, len(items)), dtype=object)
    for i, s in enumerate(items):
        out[0, i] = s
    return out


def to_mat(result: SimResult, path: str | Path, *, scenario: str = "",
           variable: str = "result") -> Path:
    """Write a result as a MATLAB ``.mat`` file (version 5, atomically).

    Parameters
    ----------
    result : SimResult
        The run.
    path : str or Path
        File to write (``.mat``).
    scenario : str
        Scenario name recorded in ``meta``.
    variable : str
        Name of the struct variable in the file.

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    BallbotInputError
        If a column name is not a valid MATLAB field name.
    """
    from scipy.io import savemat

    if not _MATLAB_NAME.match(variable):
        raise BallbotInputError(f"'{variable}' is not a valid MATLAB variable name")
    cols = result.columns()
    struct: dict[str, Any] = {}
    for name, _, values in cols:
        if not _MATLAB_NAME.match(name) or name in _RESERVED_MAT_FIELDS:
            raise BallbotInputError(f"signal '{name}' cannot be a MATLAB struct field name")
        struct[name] = np.asarray(values, dtype=np.float64).reshape(-1, 1)
    struct["names"] = mat_cell([n for n, _, _ in cols])
    struct["units"] = mat_cell([u or "-" for _, u, _ in cols])
    meta = _metadata(result, scenario)
    struct["meta"] = {
        "format_version": float(FORMAT_VERSION),
        "scenario": scenario,
        "status": result.status,
        "t_end": result.t_end,
        "reason": result.reason,
        "plant_name": result.plant_name,
        "robot_name": result.robot_name,
        "controller_name": result.controller_name,
        "reference_name": result.reference_name,
        "state_names": mat_cell(list(result.state_names)),
        "input_names": mat_cell(list(result.input_names)),
        "signal_names": mat_cell(list(result.signals)),
        "settings_json": json.dumps(meta["settings"], allow_nan=False),
        "disturbances_json": json.dumps(meta["disturbances"], allow_nan=False),
    }
    buf = io.BytesIO()
    savemat(buf, {variable: struct}, do_compression=True, oned_as="column")
    return atomic_write_bytes(path, buf.getvalue())


def mat_strings(value: Any) -> list[str]:
    """A cell array as loaded with ``simplify_cells=True``: list, str or array."""
    if isinstance(value, str):
        return [value]
    items = np.asarray(value, dtype=object).reshape(-1).tolist() if not isinstance(
        value, list) else value
    return [v if isinstance(v, str) else "" for v in items]


def from_mat(path: str | Path, *, variable: str = "result") -> SimResult:
    """Read a ``.mat`` file written by :func:`to_mat` into a :class:`SimResult`."""
    from scipy.io import loadmat

    try:
        data = loadmat(path, simplify_cells=True)
    except (OSError, ValueError, TypeError) as exc:
        raise BallbotInputError(f"{path}: cannot read as a MATLAB file ({exc})") from None
    if variable not in data or not isinstance(data[variable], dict):
        raise BallbotInputError(f"{path}: no struct variable '{variable}'")
    struct = data[variable]
    try:
        names = mat_strings(struct["names"])
        units = ["" if u == "-" else u for u in mat_strings(struct["units"])]
        m = struct["meta"]
        unit_of = dict(zip(names, units, strict=True))
        state_names = mat_strings(m["state_names"])
        input_names = mat_strings(m["input_names"])
        signal_names = mat_strings(m["signal_names"])
        meta = {
            "status": m["status"], "t_end": float(m["t_end"]), "reason": m["reason"],
            "plant_name": m["plant_name"], "robot_name": m["robot_name"],
            "controller_name": m["controller_name"], "reference_name": m["reference_name"],
            "state_names": state_names, "state_units": [unit_of[n] for n in state_names],
            "input_names": input_names, "input_units": [unit_of[n] for n in input_names],
            "signal_names": signal_names,
            "signal_units": {n: unit_of[n] for n in signal_names},
            "settings": json.loads(m["settings_json"]),
            "disturbances": json.loads(m["disturbances_json"]),
        }
    except (KeyError, TypeError, ValueError) as exc:
        raise BallbotInputError(f"{path}: not a ballbot result ({exc!r})") from None
    for key in ("status", "reason", "plant_name", "robot_name", "controller_name",
                "reference_name"):
        if not isinstance(meta[key], str):  # '' loads as an empty array
            meta[key] = ""
    columns = {n: np.atleast_1d(np.asarray(struct[n], dtype=float)) for n in names}
    return _assemble(meta, columns, str(path))


# --------------------------------------------------------------------------- dispatch
def format_from_suffix(path: str | Path) -> str | None:
    """``"parquet"`` or ``"mat"`` from a file name's suffix, else None."""
    suffix = Path(path).suffix.lower()
    return {".parquet": "parquet", ".pq": "parquet", ".mat": "mat"}.get(suffix)


def export_result(result: SimResult, path: str | Path, fmt: str, *, scenario: str = "") -> Path:
    """Write a result in one of :data:`FORMATS`."""
    if fmt == "parquet":
        return to_parquet(result, path, scenario=scenario)
    if fmt == "mat":
        return to_mat(result, path, scenario=scenario)
    raise BallbotInputError(f"unknown export format '{fmt}' (use one of: {', '.join(FORMATS)})")


def load_export(path: str | Path) -> SimResult:
    """Read a Parquet or ``.mat`` export back, by its suffix."""
    fmt = format_from_suffix(path)
    if fmt == "parquet":
        return from_parquet(path)
    if fmt == "mat":
        return from_mat(path)
    raise BallbotInputError(f"{path}: unknown suffix (use .parquet or .mat)")
