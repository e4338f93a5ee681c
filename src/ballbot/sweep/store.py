"""A sweep's results folder: incremental Parquet part files, a manifest, resume after a kill.

Layout of ``DIR``::

    manifest.json            what sweep this is (spec hash, runs, columns, backend, complete)
    parts/part-*.parquet     one file per finished chunk of runs, written while the sweep runs
    results.parquet          every run, sorted by run, once the sweep is complete
    summary.json, summary.md, *.png

Every file is written atomically (a temporary file in the same folder, fsync, rename; see
:func:`ballbot.resultfiles.atomic_write_bytes`), so a sweep killed at any instant (even with
``kill -9``) leaves only whole files; temporary files (named ``.*.tmp``) are ignored and
cleared on the next start. The part files on disk, not the manifest, say which runs are
finished: restarting the same sweep on the folder reads them, skips those runs and computes the
rest. A folder holds one sweep: starting a different spec (another
:attr:`~ballbot.sweep.spec.SweepSpec.spec_hash`) or another backend on it is refused (the
backend is not part of the spec hash: ``auto`` resumes with the recorded one). The
manifest also records a hash of the package's source code per session (``code_hashes``):
resuming after the code changed is allowed but flagged (``code_changed`` in the summary, a
warning on the command line), since the folder then mixes results of two code versions. While a
sweep runs the folder is locked (``.lock``, an advisory ``flock``), so two processes never
write it at once.

Reading merges ``results.parquet`` and the parts, keeps one row per run (they are identical if
a kill fell between consolidation and the removal of the parts) and sorts by run.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import functools
import hashlib
import io
import json
import uuid
from pathlib import Path
from typing import Any

from ballbot.errors import BallbotInputError
from ballbot.resultfiles import atomic_write_bytes, atomic_write_text
from ballbot.sweep.spec import SweepSpec

MANIFEST_NAME = "manifest.json"
RESULTS_NAME = "results.parquet"
PARTS_DIR = "parts"
FORMAT = "ballbot-sweep/1"


def _pa() -> Any:
    try:
        import pyarrow as pa
        import pyarrow.parquet  # noqa: F401
    except ImportError:
        raise BallbotInputError("sweeps need pyarrow: pip install 'ballbot[sweep]'") from None
    return pa


def arrow_schema(columns: list[tuple[str, str]]) -> Any:
    """The Arrow schema of a sweep's result columns."""
    pa = _pa()
    types = {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string()}
    return pa.schema([(name, types[kind]) for name, kind in columns])


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """SHA-256 of the ``ballbot`` package's Python sources (paths and bytes), to tell whether
    a resumed sweep runs the same code as the runs already stored."""
    root = Path(__file__).resolve().parents[1]  # the ballbot package folder
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode("utf-8") + b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("ballbot")
    except Exception:  # pragma: no cover - not installed as a distribution
        return "unknown"


class SweepStore:
    """The results folder of one sweep (see the module docstring).

    Use :meth:`open`; call :meth:`close` (or use it as a context manager) to release the lock.
    """

    def __init__(self, out_dir: Path, spec: SweepSpec, backend: str) -> None:
        self.out_dir = out_dir
        self.spec = spec
        self.backend = backend
        self.parts_dir = out_dir / PARTS_DIR
        self.schema = arrow_schema(spec.columns())
        self._lock: Any = None
        self.code_hashes: list[str] = [code_hash()]
        """Code hashes of every session that wrote runs here (more than one: see
        :attr:`code_changed`)."""

    # ----------------------------------------------------------------- opening
    @classmethod
    def open(cls, out_dir: str | Path, spec: SweepSpec, *, backend: str = "reference"
             ) -> SweepStore:
        """Create or reopen the results folder of ``spec``.

        Raises
        ------
        BallbotInputError
            If the folder holds another sweep, another backend's results, or is in use.
        """
        out = Path(out_dir)
        if out.exists() and not out.is_dir():
            raise BallbotInputError(f"{out}: not a folder")
        out.mkdir(parents=True, exist_ok=True)
        store = cls(out, spec, backend)
        store._acquire_lock()
        try:
            store.parts_dir.mkdir(exist_ok=True)
            manifest = out / MANIFEST_NAME
            if manifest.is_file():
                store._check_manifest(json.loads(manifest.read_text(encoding="utf-8")))
            elif any(out.glob("*.parquet")) or any(store.parts_dir.glob("*.parquet")):
                raise BallbotInputError(f"{out}: holds Parquet files but no {MANIFEST_NAME}: "
                                        "not a sweep folder; use another --out")
            else:
                store._write_manifest(complete=False)
            for tmp in [*store.parts_dir.glob(".*.tmp"), *out.glob(".*.tmp")]:
                tmp.unlink(missing_ok=True)
        except BaseException:
            store.close()
            raise
        return store

    def __enter__(self) -> SweepStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _acquire_lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        fh = open(self.out_dir / ".lock", "a+")  # noqa: SIM115 (held until close)
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise BallbotInputError(f"{self.out_dir}: another sweep is writing this folder "
                                    "right now") from None
        self._lock = fh

    def close(self) -> None:
        """Release the folder's lock."""
        if self._lock is not None:
            self._lock.close()
            self._lock = None

    def _check_manifest(self, data: dict[str, Any]) -> None:
        where = self.out_dir / MANIFEST_NAME
        if data.get("format") != FORMAT:
            raise BallbotInputError(f"{where}: format {data.get('format')!r} is not {FORMAT}")
        if data.get("spec_hash") != self.spec.spec_hash:
            raise BallbotInputError(
                f"{self.out_dir}: holds results of another sweep ('{data.get('name')}', spec "
                f"hash {str(data.get('spec_hash'))[:12]}, this one {self.spec.spec_hash[:12]}):"
                " use another --out, or remove the folder to start again")
        if data.get("backend") != self.backend:
            raise BallbotInputError(
                f"{self.out_dir}: holds results of the '{data.get('backend')}' backend, not "
                f"'{self.backend}': resume with --backend {data.get('backend')} (or auto), or "
                "use another --out")
        previous = [h for h in data.get("code_hashes", []) if isinstance(h, str)]
        self.code_hashes = previous + [h for h in self.code_hashes if h not in previous]

    @property
    def code_changed(self) -> bool:
        """Whether runs in this folder were computed by different versions of the code."""
        return len(self.code_hashes) > 1

    def _write_manifest(self, *, complete: bool, created: str | None = None) -> None:
        now = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        data = {
            "format": FORMAT, "name": self.spec.name, "spec_hash": self.spec.spec_hash,
            "n_runs": self.spec.n_runs, "backend": self.backend, "complete": complete,
            "created": created or now, "updated": now, "ballbot_version": _version(),
            "code_hashes": self.code_hashes,
            "columns": [{"name": n, "type": t} for n, t in self.spec.columns()],
            "spec": self.spec.to_dict(),
        }
        atomic_write_text(self.out_dir / MANIFEST_NAME,
                          json.dumps(data, indent=2, default=str) + "\n")

    def update_manifest(self, *, complete: bool) -> None:
        """Rewrite the manifest (keeping its creation time)."""
        path = self.out_dir / MANIFEST_NAME
        created = None
        with contextlib.suppress(OSError, ValueError):
            created = json.loads(path.read_text(encoding="utf-8")).get("created")
        self._write_manifest(complete=complete, created=created)

    # ----------------------------------------------------------------- writing
    def write_part(self, rows: list[dict[str, Any]]) -> Path | None:
        """Write the rows of some finished runs as one part file (atomically)."""
        if not rows:
            return None
        pa = _pa()
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist(rows, schema=self.schema)
        first = min(int(r["run"]) for r in rows)
        path = self.parts_dir / f"part-{first:08d}-{uuid.uuid4().hex[:8]}.parquet"
        return atomic_write_bytes(path, _parquet_bytes(pq, table))

    def consolidate(self) -> Path:
        """Merge everything into ``results.parquet`` (sorted by run), then drop the parts."""
        import pyarrow.parquet as pq

        parts = sorted(self.parts_dir.glob("part-*.parquet"))
        table = self.read()
        path = atomic_write_bytes(self.out_dir / RESULTS_NAME, _parquet_bytes(pq, table))
        for p in parts:
            p.unlink(missing_ok=True)
        return path

    # ----------------------------------------------------------------- reading
    def finished_runs(self) -> set[int]:
        """Indices of the runs already in the folder."""
        table = self.read(columns=["run"])
        return {int(v) for v in table.column("run").to_pylist()}

    def read(self, columns: list[str] | None = None) -> Any:
        """Every finished run as a ``pyarrow.Table``, one row per run, sorted by run."""
        return read_results(self.out_dir, columns=columns, schema=self.schema)


def recorded_backend(out_dir: str | Path) -> str | None:
    """The backend named in a results folder's manifest; None without a readable one (then
    :meth:`SweepStore.open` says what is wrong with the folder)."""
    try:
        data = json.loads((Path(out_dir) / MANIFEST_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    value = data.get("backend") if isinstance(data, dict) else None
    return value if isinstance(value, str) else None


def _parquet_bytes(pq: Any, table: Any) -> bytes:
    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    return buf.getvalue()


def read_results(out_dir: str | Path, columns: list[str] | None = None,
                 schema: Any = None) -> Any:
    """Read a sweep folder's results: a ``pyarrow.Table``, one row per run, sorted by run.

    Parameters
    ----------
    out_dir : str or Path
        The sweep's results folder.
    columns : list of str, optional
        Only these columns (``run`` is always read).
    schema : pyarrow.Schema, optional
        The expected schema (default: the one in the manifest).
    """
    pa = _pa()
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    out = Path(out_dir)
    if schema is None:
        manifest = out / MANIFEST_NAME
        if not manifest.is_file():
            raise BallbotInputError(f"{out}: no {MANIFEST_NAME}: not a sweep folder")
        data = json.loads(manifest.read_text(encoding="utf-8"))
        schema = arrow_schema([(c["name"], c["type"]) for c in data["columns"]])
    if columns is not None:
        columns = ["run", *[c for c in columns if c != "run"]]
        schema = pa.schema([schema.field(c) for c in columns])
    files = [out / RESULTS_NAME] if (out / RESULTS_NAME).is_file() else []
    files += sorted((out / PARTS_DIR).glob("part-*.parquet"))
    tables = [pq.read_table(f, columns=columns, schema=schema) for f in files]
    if not tables:
        return schema.empty_table()
    table = pa.concat_tables(tables)
    order = pc.sort_indices(table, sort_keys=[("run", "ascending")])
    table = table.take(order)
    runs = table.column("run").to_numpy()
    if len(runs) > 1 and (runs[1:] == runs[:-1]).any():
        keep = [0] + [i for i in range(1, len(runs)) if runs[i] != runs[i - 1]]
        table = table.take(pa.array(keep))
    return table
