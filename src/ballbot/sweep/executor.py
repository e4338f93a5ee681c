"""Run a sweep: every run of a :class:`~ballbot.sweep.spec.SweepSpec`, in-process, across local
cores, or on a Dask distributed cluster, with results written as they finish.

One function does the work of any executor: :func:`evaluate_runs` turns a list of run indices
into result rows (plain dicts, one per run). The executors only decide where it runs:

* ``workers=1``: in this process;
* ``workers=N`` (default: the number of cores): a :class:`concurrent.futures.ProcessPoolExecutor`
  with the ``forkserver`` start method (``spawn`` where there is none), never ``fork``;
* ``scheduler=ADDRESS`` (or ``client=``): a ``dask.distributed`` cluster. The workers need
  ``ballbot`` installed; they receive the parsed spec and return rows, so they need no access
  to the results folder.

Only this process writes files (see :mod:`ballbot.sweep.store`): a part file per finished chunk
of runs. Each run is independent and seeded by its own index, so the results do not depend on
the executor, the number of workers, the chunking or the order in which runs finish.

Simulation backends
-------------------
:func:`evaluate_runs` simulates a chunk through a *backend*: a function
``(cases: Sequence[RunCase]) -> list[SimResult | BaseException]``, found by name in a table.
``"reference"`` runs :func:`ballbot.scenarios.run_scenario` per case; ``"fast"``
(:func:`ballbot.fastsim.batch.sweep_backend`, imported when first used) receives whole chunks
and runs the cases it can in the compiled loop, the others through ``"reference"``;
``"fast-vecmath"`` is the same with the compiled loop's ``fast`` math mode (vectorised
``sin``, ``cos``, ``tanh`` within a few ulp of libm: docs/performance.md). Further
backends can be added with :func:`register_backend`. :func:`run_sweep`'s default, ``"auto"``,
is the backend already recorded in the results folder when resuming (a folder never mixes
backends: their results agree to rounding, not bit for bit), else ``"fast"`` when numba can
be imported, else ``"reference"``.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from pathlib import Path
from typing import Any

from ballbot.errors import BallbotInputError
from ballbot.sweep.spec import RunCase, SweepSpec

Backend = Callable[[Sequence[RunCase]], list[Any]]

_BACKENDS: dict[str, Backend] = {}

AUTO = "auto"
"""The backend name that picks one (see :func:`resolve_backend`)."""


def register_backend(name: str, backend: Backend) -> None:
    """Make a simulation backend available to sweeps under ``name``.

    Parameters
    ----------
    name : str
        The name given to :func:`run_sweep` (``--backend`` on the command line).
    backend : callable
        ``backend(cases) -> results``: one :class:`~ballbot.simulation.SimResult` (or the
        exception raised for it) per :class:`~ballbot.sweep.spec.RunCase`, in order. Each case
        holds the plant-side ``scenario`` and the ``design_scenario`` its controller is
        designed from. It must give the reference simulator's results to its stated tolerance.
    """
    _BACKENDS[name] = backend


def backend_names() -> list[str]:
    """Names of the registered simulation backends."""
    return sorted(_BACKENDS)


def fast_available() -> bool:
    """Whether the ``"fast"`` backend can run here (numba imports)."""
    try:
        from ballbot.fastsim import require_numba

        require_numba()
    except ImportError:
        return False
    return True


def resolve_backend(name: str, recorded: str | None = None) -> str:
    """The backend a sweep runs with: ``name``, with ``"auto"`` resolved.

    Parameters
    ----------
    name : str
        A registered backend or ``"auto"``.
    recorded : str, optional
        The backend recorded in the results folder being resumed.

    Returns
    -------
    str
        ``"auto"`` gives ``recorded`` when there is one, else ``"fast"`` when numba imports,
        else ``"reference"``; any other name is returned as it is.

    Raises
    ------
    BallbotInputError
        If the backend is unknown, or is ``"fast"`` or ``"fast-vecmath"`` and numba is not
        installed.
    """
    if name == AUTO:
        name = recorded or ("fast" if fast_available() else "reference")
    get_backend(name)
    if name in ("fast", "fast-vecmath") and not fast_available():
        from ballbot.fastsim.compiled import INSTALL_HINT

        raise BallbotInputError(f"simulation backend '{name}': {INSTALL_HINT}")
    return name


def get_backend(name: str) -> Backend:
    """A backend by name (``"auto"`` resolved), or a one-line error listing the names."""
    if name == AUTO:
        name = resolve_backend(name)
    try:
        return _BACKENDS[name]
    except KeyError:
        raise BallbotInputError(f"unknown simulation backend '{name}' (available: "
                                f"{', '.join([AUTO, *sorted(_BACKENDS)])})") from None


# --------------------------------------------------------------------------- one run
def simulate_case(case: RunCase) -> Any:
    """Simulate one valid run with the reference simulator and return its ``SimResult``.

    :func:`ballbot.scenarios.run_scenario` of ``case.scenario`` (the sampled robot) with the
    controller designed for ``case.design_scenario``'s robot.
    """
    from ballbot.scenarios import run_scenario

    scenario, design = case.scenario, case.design_scenario
    if scenario is None or design is None:
        raise BallbotInputError(case.invalid or "invalid run")
    return run_scenario(scenario, design_robot=design.robot)


def _reference_backend(cases: Sequence[RunCase]) -> list[Any]:
    out: list[Any] = []
    for case in cases:
        try:
            out.append(simulate_case(case))
        except Exception as exc:  # recorded per run, never fatal for the sweep
            out.append(exc)
    return out


def _fast_backend(cases: Sequence[RunCase]) -> list[Any]:
    """The compiled loop (numba) for the cases it can run, the reference simulator for the rest."""
    from ballbot.fastsim.batch import sweep_backend

    return sweep_backend(cases, simulate_case)


def _fast_vecmath_backend(cases: Sequence[RunCase]) -> list[Any]:
    """As ``"fast"``, the compiled loop in its ``fast`` math mode (vectorised sin, cos, tanh)."""
    from ballbot.fastsim.batch import sweep_backend

    return sweep_backend(cases, simulate_case, math_mode="fast")


register_backend("reference", _reference_backend)
register_backend("fast", _fast_backend)
register_backend("fast-vecmath", _fast_vecmath_backend)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if not isinstance(exc, BallbotInputError) else text


# Metrics that summary_metrics computes only when given the simulated robot.
_ROBOT_METRICS = ("ground_friction_ratio_max",)


def result_row(spec: SweepSpec, case: RunCase, outcome: Any, wall_s: float) -> dict[str, Any]:
    """The result row of one run (see :meth:`SweepSpec.columns`).

    Parameters
    ----------
    spec : SweepSpec
    case : RunCase
    outcome : SimResult, BaseException or None
        The simulation result, the exception it raised, or None for an invalid sample.
    wall_s : float
        Wall-clock time of the run [s] (the only column that is not reproducible).
    """
    from ballbot.metrics import summary_metrics

    row: dict[str, Any] = {"run": case.run, "sample": case.sample, "controller": case.controller,
                           "status": "", "reason": "", "t_end_s": math.nan, "wall_s": wall_s}
    row.update(case.values)
    metrics = dict.fromkeys(spec.metrics, math.nan)
    if case.invalid:
        row.update(status="invalid", reason=case.invalid)
    elif isinstance(outcome, BallbotInputError):
        row.update(status="invalid", reason=_one_line(outcome))
    elif isinstance(outcome, BaseException) or outcome is None:
        row.update(status="error", reason=_one_line(outcome or RuntimeError("no result")))
    else:
        row.update(status=outcome.status, reason=outcome.reason, t_end_s=float(outcome.t_end))
        needs_robot = any(m in _ROBOT_METRICS for m in spec.metrics)
        robot = case.scenario.robot if needs_robot and case.scenario is not None else None
        values = {k: v for k, (v, _) in summary_metrics(outcome, robot=robot).items()}
        values["final_tilt_deg"] = math.degrees(float(outcome.tilt()[-1]))
        for key in metrics:
            v = values.get(key, math.nan)
            metrics[key] = float(v) if v is not None else math.nan
    row.update(metrics)
    return row


def evaluate_runs(spec: SweepSpec, runs: Sequence[int],
                  backend: str = "reference") -> list[dict[str, Any]]:
    """Simulate some runs of a sweep and return their result rows, in the order given.

    This is the one function every executor calls (in-process, in a worker process, on a Dask
    worker). Exceptions of a run are recorded in its row (status ``error`` or ``invalid``);
    they do not stop the others.

    Parameters
    ----------
    spec : SweepSpec
    runs : sequence of int
        Run indices.
    backend : str
        Simulation backend (see :func:`register_backend`), or ``"auto"`` (see
        :func:`resolve_backend`).
    """
    simulate_many = get_backend(backend)
    cases = [spec.case(int(k)) for k in runs]
    valid = [c for c in cases if not c.invalid]
    t0 = time.perf_counter()
    results = iter(simulate_many(valid)) if valid else iter(())
    wall = (time.perf_counter() - t0) / max(len(valid), 1)
    rows = []
    for case in cases:
        outcome = None if case.invalid else next(results)
        rows.append(result_row(spec, case, outcome, 0.0 if case.invalid else wall))
    return rows


def _evaluate_timed(spec: SweepSpec, runs: Sequence[int], backend: str) -> list[dict[str, Any]]:
    """:func:`evaluate_runs` one run at a time with the reference backend, so ``wall_s`` is per
    run; a batch backend gets the whole chunk."""
    if backend != "reference":
        return evaluate_runs(spec, runs, backend)
    out = []
    for k in runs:
        out += evaluate_runs(spec, [k], backend)
    return out


# --------------------------------------------------------------------------- executors
def _chunks(todo: Sequence[int], size: int) -> list[list[int]]:
    return [list(todo[i:i + size]) for i in range(0, len(todo), size)]


def default_chunk_size(n_todo: int, n_workers: int) -> int:
    """Runs per task (and per part file): about 8 tasks per worker, at most 8 runs, at least 1.

    Small chunks keep the work lost to a kill small (at most one chunk per worker); each costs
    one task dispatch and one small Parquet file.
    """
    return max(1, min(8, math.ceil(n_todo / (8 * max(n_workers, 1)))))


def _worker_init() -> None:
    # Ctrl-C is the parent's business: it cancels the pool.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _mp_context() -> Any:
    methods = multiprocessing.get_all_start_methods()
    if "forkserver" in methods:
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(["ballbot.sweep.executor", "ballbot.scenarios"])
        return ctx
    return multiprocessing.get_context("spawn")


def _run_local(spec: SweepSpec, chunks: list[list[int]], workers: int, backend: str,
               on_done: Callable[[list[dict[str, Any]]], None]) -> None:
    if workers == 1:
        for chunk in chunks:
            on_done(_evaluate_timed(spec, chunk, backend))
        return
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(),
                               initializer=_worker_init)
    try:
        pending: set[Future] = {pool.submit(_evaluate_timed, spec, c, backend) for c in chunks}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                on_done(fut.result())
    except BaseException:
        # Interrupted (Ctrl-C) or failed: the in-flight chunks would be thrown away anyway, so
        # stop this pool's own worker processes now instead of waiting for them.
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _run_dask(spec: SweepSpec, chunks: list[list[int]], backend: str,
              on_done: Callable[[list[dict[str, Any]]], None], *, scheduler: str | None,
              client: Any) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise BallbotInputError("--scheduler needs dask.distributed: pip install "
                                "'ballbot[sweep]'") from None
    own = client is None
    if own:
        try:
            client = Client(scheduler, timeout="20s", set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise BallbotInputError(f"cannot reach the Dask scheduler at '{scheduler}': "
                                    f"{' '.join(str(exc).split())}") from None
    try:
        [spec_future] = client.scatter([spec], broadcast=True)
        futures = [client.submit(_evaluate_timed, spec_future, chunk, backend, pure=False)
                   for chunk in chunks]
        try:
            for fut in as_completed(futures, loop=client.loop):
                on_done(fut.result())
        except BaseException:
            client.cancel(futures)
            raise
    finally:
        if own:
            client.close()


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client: Any = None,
    backend: str = AUTO,
    progress: bool | None = None,
    chunk_size: int | None = None,
    plots: bool = True,
    max_runs: int | None = None,
) -> dict[str, Any]:
    """Run (or resume) a sweep, write its results and summaries, return the summary.

    Parameters
    ----------
    spec : SweepSpec
    out_dir : str or Path
        Results folder. If it holds finished runs of the same spec (same
        :attr:`SweepSpec.spec_hash`), those runs are skipped; the rest run with the backend
        that computed them (another one given explicitly is refused).
    workers : int, optional
        Local worker processes (default: the number of cores); 1 runs in this process.
        Ignored with a Dask scheduler.
    scheduler : str, optional
        Address of a Dask distributed scheduler (e.g. ``tcp://10.0.0.5:8786``).
    client : distributed.Client, optional
        A connected Dask client to use instead of ``scheduler``.
    backend : str
        Simulation backend (see :func:`register_backend`), or ``"auto"`` (see
        :func:`resolve_backend`): the folder's when resuming, else ``"fast"`` when numba
        imports, else ``"reference"``. The one that ran is in the summary's ``backend`` and
        the manifest.
    progress : bool, optional
        Show a progress bar on stderr (default: when stderr is a terminal).
    chunk_size : int, optional
        Runs per task and per part file (default: :func:`default_chunk_size`).
    plots : bool
        Write the PNG plots of the summary.
    max_runs : int, optional
        Stop after this many new runs (the sweep stays resumable); for tests and budgets.

    Returns
    -------
    dict
        The summary (also written to ``out_dir/summary.json``), with ``runs_new`` (runs
        computed by this call), ``complete`` and ``code_changed`` (the folder holds runs of
        another version of the package's code: see :mod:`ballbot.sweep.store`).
    """
    from ballbot.sweep.store import SweepStore, recorded_backend
    from ballbot.sweep.summary import write_summary

    recorded = recorded_backend(out_dir) if backend == AUTO else None
    try:
        backend = resolve_backend(backend, recorded)  # fails early on an unknown backend
    except BallbotInputError as exc:
        if recorded is None:
            raise
        raise BallbotInputError(f"{out_dir}: holds results of the '{recorded}' backend, which "
                                f"cannot run here ({exc}): use another --out") from None
    store = SweepStore.open(out_dir, spec, backend=backend)
    try:
        done = store.finished_runs()
        todo = [k for k in range(spec.n_runs) if k not in done]
        if max_runs is not None:
            todo = todo[:max(0, int(max_runs))]
        if workers is None:
            workers = os.cpu_count() or 1
        if workers < 1:
            raise BallbotInputError(f"workers = {workers}: at least 1 is required")
        n_workers = 1 if scheduler or client else workers
        size = chunk_size or default_chunk_size(len(todo), n_workers)
        chunks = _chunks(todo, size)
        workers = max(1, min(workers, len(chunks)))
        bar = _progress_bar(spec, len(done), progress)
        new = 0

        def on_done(rows: list[dict[str, Any]]) -> None:
            nonlocal new
            store.write_part(rows)
            new += len(rows)
            if bar is not None:
                bar.update(len(rows))

        try:
            if chunks and (scheduler or client is not None):
                _run_dask(spec, chunks, backend, on_done, scheduler=scheduler, client=client)
            elif chunks:
                _run_local(spec, chunks, workers, backend, on_done)
        finally:
            if bar is not None:
                bar.close()
        complete = len(done) + new >= spec.n_runs
        if complete:
            store.consolidate()
        store.update_manifest(complete=complete)
        summary = write_summary(store.out_dir, spec, store.read(), plots=plots and complete,
                                backend=backend,
                                extra={"code_changed": store.code_changed,
                                       "code_hashes": store.code_hashes})
    finally:
        store.close()
    summary["runs_new"] = new
    summary["complete"] = complete
    return summary


def _progress_bar(spec: SweepSpec, initial: int, progress: bool | None) -> Any:
    show = sys.stderr.isatty() if progress is None else progress
    if not show:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=spec.n_runs, initial=initial, desc=spec.name, unit="run",
                file=sys.stderr, dynamic_ncols=True)


# --------------------------------------------------------------------------- replay
def replay_run(spec: SweepSpec, run: int, out_dir: str | Path, *,
               plots: bool = True) -> tuple[dict[str, Any], Any]:
    """Simulate run ``run`` of a sweep alone and write its full result files.

    Writes what ``ballbot simulate`` writes (``timeseries.csv``, ``summary.json``, plots:
    :func:`ballbot.runner.run_and_write` with the run's design robot) plus ``sweep_run.json``:
    the sweep, the run, the sample, the controller and the sampled values. If ``out_dir`` is a
    sweep's results folder, the files go to ``out_dir/replay-K`` instead, so they do not mix
    with the sweep's.

    Returns
    -------
    summary : dict
        The content of ``summary.json``.
    result : SimResult
    """
    import json

    from ballbot.resultfiles import atomic_write_text
    from ballbot.runner import run_and_write
    from ballbot.sweep.store import MANIFEST_NAME

    out = Path(out_dir)
    if (out / MANIFEST_NAME).is_file():
        out = out / f"replay-{run}"
    case = spec.case(run)
    info = {"sweep": spec.name, "spec_hash": spec.spec_hash, "run": case.run,
            "sample": case.sample, "controller": case.controller, "design": spec.design,
            "values": case.values}
    if case.invalid:
        raise BallbotInputError(f"run {run} is invalid: {case.invalid}")
    out.mkdir(parents=True, exist_ok=True)
    assert case.scenario is not None and case.design_scenario is not None
    summary, result = run_and_write(case.scenario, out, plots=plots,
                                    design_robot=case.design_scenario.robot)
    atomic_write_text(out / "sweep_run.json", json.dumps(_plain(info), indent=2) + "\n")
    return summary, result


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
