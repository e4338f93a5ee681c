"""Sweeps: a scenario fanned out over sampled parameters, initial states, disturbances and
controllers, run locally or on a Dask cluster, stored incrementally, summarized.

``load_sweep(SPEC) -> SweepSpec`` (docs/sweep-file.md); ``run_sweep(spec, out_dir, ...)`` runs
or resumes it and writes Parquet results and summaries; ``replay_run(spec, k, out_dir)`` writes
run ``k``'s full result files; ``read_results(out_dir)`` reads the results back.
"""

from ballbot.sweep.executor import (
    backend_names,
    evaluate_runs,
    register_backend,
    replay_run,
    resolve_backend,
    run_sweep,
    simulate_case,
)
from ballbot.sweep.spec import (
    Choice,
    ControllerChoice,
    Grid,
    Normal,
    Parameter,
    Percent,
    RunCase,
    SweepSpec,
    Target,
    Uniform,
    builtin_sweep_names,
    load_sweep,
    parse_sweep,
    resolve_sweep_path,
    tilt_to_angles,
)
from ballbot.sweep.store import SweepStore, read_results
from ballbot.sweep.summary import (
    clopper_pearson_interval,
    region_of_attraction,
    summarize,
    wilson_interval,
    write_summary,
)

__all__ = [
    "Choice",
    "ControllerChoice",
    "Grid",
    "Normal",
    "Parameter",
    "Percent",
    "RunCase",
    "SweepSpec",
    "SweepStore",
    "Target",
    "Uniform",
    "backend_names",
    "builtin_sweep_names",
    "clopper_pearson_interval",
    "evaluate_runs",
    "load_sweep",
    "parse_sweep",
    "read_results",
    "region_of_attraction",
    "register_backend",
    "replay_run",
    "resolve_backend",
    "resolve_sweep_path",
    "run_sweep",
    "simulate_case",
    "summarize",
    "tilt_to_angles",
    "wilson_interval",
    "write_summary",
]
