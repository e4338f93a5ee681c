"""Command-line interface: a thin shell over library calls.

Every command that prints numbers takes ``--format json``. Exit status: 0 success; 1 a run
that ended with status fell, diverged or failed (said in its summary); 2 a user's mistake (bad
file, unknown name, bad value, a run beyond the size limit without ``--force``): one line on
stderr, never a traceback; 3 an internal error (a bug in ballbot): one line asking to report it
(``BALLBOT_DEBUG=1`` shows the traceback); 130 interrupted.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ballbot.errors import BallbotInputError

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 3
DEBUG_ENV = "BALLBOT_DEBUG"
"""Environment variable: set (to anything but ``0`` or empty) to get the traceback of an
internal error instead of the one-line report."""


def _to_jsonable(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return _to_jsonable(obj.tolist())
    if isinstance(obj, complex | np.complexfloating):
        return {"re": float(obj.real), "im": float(obj.imag)}
    if isinstance(obj, np.generic):
        return _to_jsonable(obj.item())
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_to_jsonable(v) for v in obj]
    return obj


def _print_json(data: Any) -> None:
    print(json.dumps(_to_jsonable(data), indent=2))


def _print_text(data: Any, indent: int = 0) -> None:
    pad = "  " * indent
    if isinstance(data, dict):
        for key, value in data.items():
            if isinstance(value, dict | list) and not _is_flat_list(value) or isinstance(
                    value, np.ndarray) and value.ndim > 1:
                print(f"{pad}{key}:")
                if isinstance(value, np.ndarray):
                    for line in np.array2string(value, precision=5, suppress_small=True,
                                                max_line_width=120).splitlines():
                        print(f"{pad}  {line}")
                else:
                    _print_text(value, indent + 1)
            else:
                print(f"{pad}{key}: {_fmt(value)}")
    elif isinstance(data, list):
        for item in data:
            if isinstance(item, dict):
                print(f"{pad}-")
                _print_text(item, indent + 1)
            else:
                print(f"{pad}- {_fmt(item)}")
    else:
        print(f"{pad}{_fmt(data)}")


def _is_flat_list(value: Any) -> bool:
    return isinstance(value, list) and all(not isinstance(v, dict | list) for v in value)


def _fmt(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return f"{value:.6g}"
    if isinstance(value, np.ndarray):
        return np.array2string(value, precision=5, suppress_small=True, max_line_width=120)
    if isinstance(value, list):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return str(value)


def _emit(args: argparse.Namespace, data: Any) -> None:
    if args.format == "json":
        _print_json(data)
    else:
        _print_text(data)


# --- commands ---------------------------------------------------------------------------------

def cmd_robots(args: argparse.Namespace) -> None:
    """List the built-in robots."""
    from ballbot.robotfile import builtin_robot_names, load_robot

    rows = []
    for name in builtin_robot_names():
        robot = load_robot(name)
        rows.append({"name": name, "drive": robot.drive.kind, "total_mass_kg": robot.total_mass,
                     "source": robot.source})
    if args.format == "json":
        _print_json(rows)
    else:
        for row in rows:
            print(f"{row['name']:<24} {row['drive']:<11} {row['total_mass_kg']:8.3f} kg  "
                  f"{row['source'][:70]}")


def cmd_show(args: argparse.Namespace) -> None:
    """Print a robot's parameters and derived quantities."""
    from ballbot.robotfile import load_robot
    from ballbot.robotinfo import describe_robot

    _emit(args, describe_robot(load_robot(args.robot)))


def cmd_scenarios(args: argparse.Namespace) -> None:
    """List the built-in scenarios."""
    from ballbot.scenarios import builtin_scenario_names, load_scenario

    rows = []
    for name in builtin_scenario_names():
        sc = load_scenario(name)
        rows.append({"name": name, "robot": sc.robot.name, "model": sc.model,
                     "controller": sc.controller, "duration_s": sc.duration,
                     "description": sc.description})
    if args.format == "json":
        _print_json(rows)
    else:
        for row in rows:
            print(f"{row['name']:<22} {row['robot']:<20} {row['model']:<7} "
                  f"{row['controller']:<17} {row['description']}")


def cmd_linearize(args: argparse.Namespace) -> None:
    """Linearize a robot's model at the upright equilibrium."""
    from ballbot.analysis.linearize import linearize
    from ballbot.models.factory import make_plant
    from ballbot.robotfile import load_robot

    plant = make_plant(load_robot(args.robot), args.model)
    lin = linearize(plant)
    data = lin.to_dict()
    data["model"] = args.model
    data["robot"] = plant.robot.name
    _emit(args, data)


def cmd_analyze(args: argparse.Namespace) -> None:
    """Analyse a robot's linearization: eigenvalues, ranks, modes, subsystems, normal form."""
    from ballbot.analysis.report import analyze_robot
    from ballbot.robotfile import load_robot

    data = analyze_robot(load_robot(args.robot), args.model,
                         normal_form=not args.no_normal_form)
    if args.format == "json":
        _print_json(data)
        return
    print(f"{data['robot']} ({data['model']} model) at upright")
    eig = data["eigenvalues"]
    print("eigenvalues [1/s]: " + ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" for e in eig))
    for line in data["summary"]:
        print(line)


def cmd_design(args: argparse.Namespace) -> None:
    """Design a controller for a robot and print its gains."""
    from ballbot.controllers.registry import design
    from ballbot.robotfile import load_robot

    robot = load_robot(args.robot)
    params = None
    if args.params:
        from ballbot.yamlfields import load_yaml_mapping

        params = load_yaml_mapping(args.params)
    data = design(robot, args.controller, model=args.model, params=params,
                  dt=args.sample_time, source=args.params or "<parameters>").to_dict()
    data["robot"] = robot.name
    data["controller"] = args.controller
    _emit(args, data)


def cmd_controllers(args: argparse.Namespace) -> None:
    """List the controller kinds."""
    from ballbot.controllers.registry import CONTROLLERS

    rows = [{"name": k.name, "design_model": k.design_model, "default_sample_time_s":
             k.default_dt, "description": k.description} for k in CONTROLLERS.values()]
    if args.format == "json":
        _print_json(rows)
    else:
        for row in rows:
            print(f"{row['name']:<22} {row['description']}")


def _say(message: str) -> None:
    print(f"ballbot: {message}", file=sys.stderr, flush=True)


def cmd_simulate(args: argparse.Namespace) -> int:
    """Simulate one scenario, with the command line's changes, and write its results."""
    from contextlib import nullcontext

    from ballbot.plotjob import PlotJob

    # started first: the plot process imports matplotlib while this one loads and simulates
    with nullcontext(False) if args.no_plots else PlotJob() as plots:
        from ballbot.backends import simulate_scenario
        from ballbot.overrides import load_scenario_with
        from ballbot.runner import run_and_write

        scenario, changes = load_scenario_with(
            args.scenario, robot=args.robot, controller=args.controller,
            duration=args.duration, sets=args.set)
        if args.model:
            scenario = scenario.with_model(args.model)
            changes.append(f"--model {args.model}")
        if not args.force:
            from ballbot.runcost import check_run_cost

            check_run_cost(scenario)
        result, choice = simulate_scenario(scenario, backend=args.backend, notify=_say,
                                           controller_c=args.controller_c)
        run_log = None
        if args.log:  # made before anything is written: a run it cannot log writes nothing
            from ballbot.logs import log_format, log_from_result

            log_format(args.log)
            if not result.imu_samples:
                _say("note: the run has no raw sensors in the loop (no imu: + estimator:): "
                     "the log's readings are computed along its rows with the robot file's "
                     "IMU, noise seed 0, one per controller sample")
            run_log = log_from_result(result, scenario.robot,
                                      disturbances=scenario.disturbances)
        summary, _ = run_and_write(scenario, Path(args.out), plots=plots, result=result,
                                   extra_summary={"backend": choice.name,
                                                  "backend_note": choice.note,
                                                  "changes": changes})
        if run_log is not None:
            from ballbot.logs import write_log

            write_log(run_log, args.log)
    for warning in summary.get("warnings", []):
        print(f"ballbot: warning: {warning}", file=sys.stderr)
    _emit(args, summary)
    return 0 if summary["status"] == "ok" else 1


def cmd_replay(args: argparse.Namespace) -> int:
    """Run a scenario's estimator and controller on a logged run and compare the commands."""
    from ballbot.logs import read_log
    from ballbot.overrides import load_scenario_with
    from ballbot.replay import replay_log, write_replay

    log = read_log(args.log)  # a bad log: one line, exit 2, nothing written
    scenario, _ = load_scenario_with(args.scenario, sets=args.set)
    rep = replay_log(log, scenario)
    summary = write_replay(rep, log, scenario, Path(args.out), plots=not args.no_plots,
                           tolerance=args.tolerance)
    if args.format == "json":
        _print_json(summary)
    else:
        print(summary["verdict"])
        print(f"results written to {args.out}")
    return 0 if summary["reproduced"] else 1


def cmd_export_c(args: argparse.Namespace) -> None:
    """Write a scenario's (or a robot's) controller as a C99 library."""
    from ballbot.targets.sil import export_c

    if args.scenario is not None:
        if args.params or args.sample_time or args.torque_limit:
            raise BallbotInputError("--params, --sample-time and --torque-limit are for an "
                                    "export without a scenario: change a scenario with --set")
        from ballbot.overrides import load_scenario_with
        from ballbot.scenarios import scenario_controller

        scenario, changes = load_scenario_with(args.scenario, robot=args.robot,
                                               controller=args.controller, sets=args.set)
        controller = scenario_controller(scenario)
        title = f"{scenario.controller} for {scenario.robot.name} (scenario {scenario.name})"
        details = {"scenario": scenario.name, "robot": scenario.robot.name,
                   "changes": ", ".join(changes) or "none"}
    else:
        if args.robot is None or args.controller is None:
            raise BallbotInputError("give a scenario, or --robot and --controller")
        if args.set:
            raise BallbotInputError("--set changes a scenario: give one, or use --params")
        from ballbot.controllers.registry import make_controller
        from ballbot.robotfile import load_robot

        robot = load_robot(args.robot)
        params = None
        if args.params:
            from ballbot.yamlfields import load_yaml_mapping

            params = load_yaml_mapping(args.params)
        controller = make_controller(robot, args.controller, params=params,
                                     dt=args.sample_time, torque_limit=args.torque_limit,
                                     source=args.params or "<parameters>")
        title = f"{args.controller} for {robot.name}"
        details = {"robot": robot.name}
    details["exported by"] = f"ballbot {version()}"
    real = "float" if args.float else "double"
    written = export_c(controller, args.out, real=real, prefix=args.prefix, title=title,
                       details=details)
    print(f"wrote {', '.join(p.name for p in written)} into {args.out} ({real}, sample "
          f"period {controller.dt:g} s): see its README.md")


def cmd_new(args: argparse.Namespace) -> None:
    """Write an editable copy of a built-in robot or scenario (or of a file)."""
    from ballbot.newfiles import write_new_file

    out = args.out or f"{args.name}.yaml"
    command = f"ballbot new {args.kind} {args.name} --from {args.from_}" + (
        f" --robot {args.robot}" if args.robot else "")
    path = write_new_file(args.kind, args.name, args.from_, out, robot=args.robot,
                          force=args.force, made_by=f"'{command}' (ballbot {version()})")
    use = ("ballbot simulate SCENARIO --robot " if args.kind == "robot"
           else "ballbot simulate ") + str(path)
    print(f"wrote {path}: edit it, then: {use}")


def cmd_identify(args: argparse.Namespace) -> None:
    """Fit a robot's parameters to logged runs and write the identified robot file."""
    from ballbot.identification import (
        IdentifyOptions,
        identify,
        plot_identification,
        report_text,
        write_robot_file,
    )
    from ballbot.newfiles import check_new_file_target

    out = check_new_file_target(args.out, args.force)  # before the fit, which takes a while
    options = IdentifyOptions(window=args.window, sensor_bias=not args.no_sensor_bias,
                              initial_states=args.initial_states)
    ident = identify(args.logs, args.robot, args.free, model=args.model, options=options)
    logs = (" ".join(args.logs) if len(args.logs) <= 3
            else f"{args.logs[0]} ... ({len(args.logs)} logs)")
    path = write_robot_file(ident, out, base=args.robot, name=args.name, log_names=args.logs,
                            force=args.force,
                            made_by=f"'ballbot identify {logs} --robot {args.robot} --free "
                                    f"{args.free}' (ballbot {version()})")
    plots = plot_identification(ident, args.plot) if args.plot else []
    report = dict(ident.report, robot_file=str(path), plots=[str(p) for p in plots])
    if args.format == "json":
        _print_json(report)
        return
    print(report_text(report))
    print(f"wrote {path}" + (f" and {', '.join(map(str, plots))}" if plots else ""))


def cmd_compare(args: argparse.Namespace) -> int:
    """Run several scenarios, or one under several controllers, and write them side by side."""
    from ballbot.compare import comparison_runs, run_comparison

    controllers = [k.strip() for k in (args.controllers or "").split(",") if k.strip()]
    runs = comparison_runs(args.scenarios, controllers=controllers, duration=args.duration,
                           sets=args.set)
    if not args.force:
        from ballbot.runcost import check_run_cost

        for run in runs:
            check_run_cost(run.scenario)
    table = run_comparison(runs, Path(args.out), backend=args.backend,
                           plots=not args.no_plots, notify=_say,
                           progress=lambda line: _say(line))
    if args.format == "json":
        _print_json(table)
    else:
        print((Path(args.out) / "comparison.md").read_text(encoding="utf-8"), end="")
        print(f"\nresults written to {args.out}")
    return 0 if all(r["status"] == "ok" for r in table["runs"]) else 1


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the four Pham scenarios and write results, plots and a metrics table."""
    from ballbot.runner import group_warnings, run_demo

    table = run_demo(Path(args.out), model=args.model)
    for warning, names in group_warnings(table["rows"]).items():
        print(f"ballbot: warning: {', '.join(names)}: {warning}", file=sys.stderr)
    if args.format == "json":
        _print_json(table)
    else:
        from ballbot.runner import format_table

        print(format_table(table["rows"]))
        print(f"\nresults written to {args.out}")
    return 0 if all(r["status"] == "ok" for r in table["rows"]) else 1


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Run the papers' built-in scenarios and write one HTML report and its Markdown copy."""
    from ballbot.report.reproduce import reproduce

    report = reproduce(Path(args.out), args.papers, max_duration=args.max_duration,
                       integrator=args.integrator, scenarios=args.scenario or None,
                       validation=args.validation, viewer=not args.no_viewer,
                       progress=False if args.no_progress else None, jobs=args.jobs)
    if args.format == "json":
        _print_json(report.to_dict())
    else:
        for r in report.runs:
            v = r.verdicts()
            print(f"{r.paper:<10} {r.name:<36} {r.status:<6} reproduced {v['reproduced']}, "
                  f"not reproduced {v['not reproduced']}, reported {v['reported']}  "
                  f"{r.wall_s:6.1f} s" + (f"  {r.error}" if r.error else ""))
        print(f"\nreport written to {report.html_path} (Markdown copy {report.md_path}) "
              f"in {report.wall_s:.1f} s")
    return 0 if report.ok else 1


def _result_robot(summary: dict[str, Any], result_dir: str, robot: str | None) -> Any:
    from ballbot.robotfile import load_robot

    name = robot or summary.get("robot")
    if not name:
        raise BallbotInputError(f"{result_dir}/summary.json names no robot: pass --robot")
    try:
        return load_robot(name)
    except BallbotInputError:
        if robot:
            raise
        raise BallbotInputError(f"{result_dir}/summary.json names robot '{name}', which is not "
                                f"a built-in robot: pass --robot FILE") from None


def _frame_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not WIDTHxHEIGHT in pixels") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"{text}: width and height must be 16 to 4096 px")
    return w, h


def cmd_animate(args: argparse.Namespace) -> None:
    """Write a 3D animation (GIF, MP4) or the interactive viewer (HTML) of a result."""
    from ballbot.animation import animation_format, require_writer, write_animation
    from ballbot.exports import read_result_dir

    fmt = animation_format(args.out)
    require_writer(fmt)  # before reading and rendering: a missing extra is said at once
    result, summary = read_result_dir(args.result_dir)
    robot = _result_robot(summary, args.result_dir, args.robot)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    title = f"{summary.get('scenario', '')}: {result.robot_name} | {result.plant_name} | " \
            f"{result.controller_name}"
    if fmt == "html":
        from ballbot.viewer import write_viewer

        write_viewer(result, robot, out, title=title)
    else:
        bar = None
        if sys.stderr.isatty():
            try:
                from tqdm import tqdm

                from ballbot.animation import frame_indices

                n = len(frame_indices(result.time, args.fps, args.speed, args.max_frames)[0])
                bar = tqdm(total=n, file=sys.stderr, unit="frame", desc="animate")
            except ImportError:
                bar = None
        try:
            write_animation(result, robot, out, fps=args.fps, speed=args.speed,
                            max_frames=args.max_frames, size=args.size, title=title,
                            progress=None if bar is None else lambda _k: bar.update(1))
        finally:
            if bar is not None:
                bar.close()
    print(f"wrote {out}")


def cmd_export(args: argparse.Namespace) -> None:
    """Export a result directory as Parquet or MATLAB .mat."""
    from ballbot.exports import export_result, format_from_suffix, read_result_dir

    fmt = args.format or format_from_suffix(args.out)
    if fmt is None:
        raise BallbotInputError(f"cannot tell the format from '{args.out}': give --format "
                                f"parquet or mat")
    result, summary = read_result_dir(args.result_dir)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    export_result(result, out, fmt, scenario=str(summary.get("scenario", "")))
    print(f"wrote {out} ({fmt}: {result.n_samples} rows, {len(result.names())} signals)")


def cmd_export_model(args: argparse.Namespace) -> None:
    """Write a robot's model as MJCF (MuJoCo) or URDF."""
    from ballbot.modelexport import export_model, format_from_suffix

    fmt = args.format or format_from_suffix(args.out)
    if fmt is None:
        raise BallbotInputError(f"cannot tell the format from '{args.out}': give --format "
                                f"mjcf or urdf")
    out = export_model(args.robot, fmt, args.out)
    print(f"wrote {out} ({fmt})")


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run, resume or replay a sweep and write its results and summaries."""
    from ballbot.sweep import load_sweep, replay_run, run_sweep

    for flag, value, low in (("--workers", args.workers, 1), ("--replay", args.replay, 0)):
        if value is not None and value < low:
            raise BallbotInputError(f"{flag} {value}: an integer >= {low} is required")
    spec = load_sweep(args.spec)
    if args.force:
        from dataclasses import replace

        spec = replace(spec, run_limit=False)
    else:
        from ballbot.runcost import check_run_cost

        for where, sc in spec.extreme_scenarios():
            check_run_cost(sc, where)
    if args.replay is not None:
        summary, _ = replay_run(spec, args.replay, Path(args.out), plots=not args.no_plots)
        _emit(args, summary)
        return 0 if summary["status"] == "ok" else 1
    summary = run_sweep(spec, Path(args.out), workers=args.workers, scheduler=args.scheduler,
                        backend=args.backend, progress=False if args.quiet else None,
                        plots=not args.no_plots)
    if summary.get("code_changed"):
        print(f"ballbot: warning: {args.out} holds runs computed by another version of the "
              "code (resumed after a change); remove it and rerun for one version",
              file=sys.stderr)
    if args.format == "json":
        _print_json(summary)
    elif not args.quiet:
        for label, g in summary["controllers"].items():
            lo, hi = g["ci95_wilson"]
            rate = "n/a" if g["success_rate"] is None else f"{g['success_rate']:.3f}"
            line = (f"{label:<22} success {g['successes']}/{g['valid']} = {rate} "
                    f"(95 % CI {lo:.3f}-{hi:.3f})")
            roa = g.get("region_of_attraction")
            if roa:
                line += f", recovers {roa['min_radius_deg']:.3g} deg tilt in every direction"
            print(line)
        print(f"results written to {args.out} (backend: {summary['backend']})")
    return 0


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text} is not a positive number")
    return value


def version() -> str:
    """The installed package's version (``unknown`` when run from a source tree that was never
    installed)."""
    from importlib import metadata

    try:
        return metadata.version("ballbot")
    except metadata.PackageNotFoundError:
        return "unknown"


class _Parser(argparse.ArgumentParser):
    """argparse with "did you mean" for a mistyped command or choice."""

    def _check_value(self, action: argparse.Action, value: Any) -> None:
        choices = action.choices
        if choices is None or value in choices:
            return super()._check_value(action, value)
        names = [str(c) for c in choices]
        close = difflib.get_close_matches(str(value), names, n=1, cutoff=0.6)
        hint = f"did you mean '{close[0]}'?" if close else "choose from " + ", ".join(names)
        if isinstance(action, argparse._SubParsersAction):
            raise argparse.ArgumentError(None, f"unknown command '{value}' ({hint})")
        raise argparse.ArgumentError(action, f"invalid choice: '{value}' ({hint})")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ballbot`` command."""
    parser = _Parser(
        prog="ballbot",
        description="Model, simulate and control ball-balancing robots (ballbots).",
        epilog="exit status: 0 ok; 1 a run fell, diverged or failed (see its summary); 2 a "
               "mistake in the input (one line on stderr); 3 an internal error (a bug: please "
               f"report it; {DEBUG_ENV}=1 shows the traceback); 130 interrupted",
    )
    parser.add_argument("--version", action="version", version=f"ballbot {version()}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name: str, func: Any, help_text: str, fmt: bool = True) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        p.set_defaults(func=func)
        if fmt:
            p.add_argument("--format", choices=("text", "json"), default="text",
                           help="output format (default: text)")
        return p

    add("robots", cmd_robots, "list the built-in robots")
    p = add("show", cmd_show, "show a robot's parameters and derived quantities (an editable "
            "robot file: 'ballbot new robot NAME --from ROBOT')")
    p.add_argument("robot", help="built-in robot name or path to a robot file")
    add("scenarios", cmd_scenarios, "list the built-in scenarios")
    p = add("linearize", cmd_linearize, "linearize a robot's model at upright")
    p.add_argument("robot", help="built-in robot name or path to a robot file")
    p.add_argument("--model", choices=("planar", "3d"), default="planar",
                   help="plant model (default: planar)")
    p = add("analyze", cmd_analyze,
            "analyse a robot's linearization: eigenvalues, ranks, modes, subsystems")
    p.add_argument("robot", help="built-in robot name or path to a robot file")
    p.add_argument("--model", choices=("planar", "3d"), default="3d",
                   help="plant model (default: 3d)")
    p.add_argument("--no-normal-form", action="store_true",
                   help="skip Lotfiani's normal-form check")
    add("controllers", cmd_controllers, "list the controller kinds")
    p = add("design", cmd_design, "design a controller and print its gains")
    p.add_argument("robot", help="built-in robot name or path to a robot file")
    p.add_argument("--controller", default="pham-double-loop",
                   help="controller kind, see 'ballbot controllers' (default: pham-double-loop)")
    p.add_argument("--model", choices=("planar", "3d"), default=None,
                   help="model the design uses (default: the controller's own)")
    p.add_argument("--sample-time", type=_positive_float, default=None,
                   help="controller sample period in s (default: the controller's own)")
    p.add_argument("--params", default=None,
                   help="YAML file of controller parameters, as under controller.params")
    p = add("simulate", cmd_simulate, "simulate a scenario, with your robot and changes, and "
            "write results and plots (the compiled loop where it applies: the 'fast' extra)")
    p.add_argument("scenario", help="built-in scenario name or path to a scenario file")
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--robot", default=None, metavar="ROBOT",
                   help="built-in robot name or robot file that replaces the scenario's robot "
                        "(the controller is designed for it)")
    p.add_argument("--controller", default=None, metavar="KIND",
                   help="controller kind instead of the scenario's (see 'ballbot "
                        "controllers'); its parameters with --set controller.params.KEY=VALUE")
    p.add_argument("--duration", type=_positive_float, default=None, metavar="S",
                   help="simulated time in s instead of the scenario's")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change one field of the scenario file, e.g. initial_state.phi_deg=5, "
                        "reference.target=[1,0], disturbances[0].start=2 (a YAML value; "
                        "repeatable, applied after the options above, in order)")
    p.add_argument("--model", choices=("planar", "3d"), default=None,
                   help="override the scenario's plant model")
    p.add_argument("--backend", choices=("auto", "fast", "reference"), default="auto",
                   help="simulator: fast (the compiled loop, needs numba: pip install "
                        "'ballbot[fast]'; 3d model, controllers with a compiled form, no "
                        "actuators: section), reference (the Python loop) or auto (default: "
                        "fast where it applies, else reference); summary.json says which ran")
    p.add_argument("--controller-c", default=None, metavar="DIR",
                   help="software in the loop: compile the C library that 'ballbot export-c' "
                        "wrote into DIR (needs a C compiler) and run it in place of the "
                        "scenario's Python controller (the Python loop)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--force", action="store_true",
                   help="run even if the run is predicted beyond the size limit (5e5 controller "
                        "samples or 2e6 integrator steps, docs/scenario-file.md)")
    p.add_argument("--log", default=None, metavar="FILE",
                   help="also write the run as a log (docs/log-file.md; .csv, .parquet or .mat): "
                        "with imu: + estimator: every IMU sample the loop took, else readings "
                        "computed along the rows; 'ballbot replay' reads it")
    p = add("replay", cmd_replay, "run a scenario's estimator and controller offline on a "
            "logged run (raw readings, torques) and compare its commands with the logged ones "
            "(exit 0: reproduced within --tolerance, 1: they differ)")
    p.add_argument("log", help="the log: .csv, .parquet or .mat (docs/log-file.md)")
    p.add_argument("--scenario", required=True,
                   help="built-in scenario name or scenario file with imu: and estimator: (its "
                        "estimator, controller, reference, torque limit and delay are replayed)")
    p.add_argument("--out", required=True, help="output directory: timeseries.csv, "
                   "summary.json, replay.json, commands.png")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change one field of the scenario, e.g. controller.params.KEY=VALUE, "
                        "estimator.accel_noise=1 (repeatable)")
    p.add_argument("--tolerance", type=_positive_float, default=1e-9, metavar="N_M",
                   help="largest torque difference in N m that counts as reproduced "
                        "(default 1e-9)")
    p.add_argument("--no-plots", action="store_true", help="skip commands.png")
    p = add("export-c", cmd_export_c, "write a controller as a self-contained C99 library "
            "(header, source, README): for a scenario, or for --robot and --controller",
            fmt=False)
    p.add_argument("scenario", nargs="?", default=None,
                   help="built-in scenario name or scenario file whose controller to export "
                        "(or leave out and give --robot and --controller)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (created; other files in it are left alone)")
    p.add_argument("--robot", default=None, metavar="ROBOT",
                   help="built-in robot name or robot file (replaces a scenario's robot)")
    p.add_argument("--controller", default=None, metavar="KIND",
                   help="controller kind (see 'ballbot controllers'); instead of a scenario's")
    p.add_argument("--params", default=None, metavar="FILE",
                   help="YAML file of controller parameters, as under controller.params "
                        "(without a scenario)")
    p.add_argument("--sample-time", type=_positive_float, default=None, metavar="S",
                   help="controller sample period in s (without a scenario; default: the "
                        "controller's own)")
    p.add_argument("--torque-limit", type=_positive_float, default=None, metavar="NM",
                   help="motor torque limit in N m (without a scenario; default: the robot "
                        "motor's, else none)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change one field of the scenario file first (as for simulate)")
    p.add_argument("--float", action="store_true",
                   help="single precision (float) instead of double")
    p.add_argument("--prefix", default="ballbot_controller",
                   help="file stem and C identifier prefix (default: ballbot_controller)")
    p = add("new", cmd_new, "write an editable robot or scenario file, a copy of a built-in one "
            "(or of a file) with its comments and source", fmt=False)
    p.add_argument("kind", choices=("robot", "scenario"), help="robot or scenario")
    p.add_argument("name", metavar="NAME", help="the new file's name field")
    p.add_argument("--from", dest="from_", required=True, metavar="BUILTIN",
                   help="built-in robot or scenario name (or a file) to copy")
    p.add_argument("--out", default=None, metavar="FILE",
                   help="file to write (default: NAME.yaml)")
    p.add_argument("--robot", default=None, metavar="ROBOT",
                   help="scenario only: built-in robot name or robot file to use instead")
    p.add_argument("--force", action="store_true", help="replace FILE if it exists")
    p = add("identify", cmd_identify, "fit a robot's parameters (masses, centre of mass, "
            "inertias, friction, motor constants) to logged runs and write the identified "
            "robot file (docs/identification.md; Parquet logs need the 'export' extra)")
    p.add_argument("logs", nargs="+", metavar="LOG",
                   help="run logs: .csv, .parquet or .mat (docs/log-file.md)")
    p.add_argument("--robot", required=True, metavar="ROBOT",
                   help="built-in robot name or robot file: the fixed values, the free ones' "
                        "starting values and the IMU's mounting")
    p.add_argument("--free", required=True, metavar="PATHS",
                   help="comma-separated robot-file paths to fit, e.g. body.mass,"
                        "body.com_height,friction.ball_ground_viscous (body.inertia: all "
                        "three, body.inertia[1]: one)")
    p.add_argument("--out", required=True, metavar="FILE",
                   help="identified robot file to write (.yaml)")
    p.add_argument("--name", default=None,
                   help="its name field (default: the robot's name with -identified)")
    p.add_argument("--model", choices=("3d", "planar"), default=None,
                   help="model to fit (default: the logs' own where they say, else 3d)")
    p.add_argument("--window", type=_positive_float, default=0.5, metavar="S",
                   help="length of the fitted windows in s (default: 0.5)")
    p.add_argument("--initial-states", choices=("estimator", "truth"), default="estimator",
                   help="where each window's state starts: an EKF over the readings "
                        "(default) or a simulated log's true_ columns")
    p.add_argument("--no-sensor-bias", action="store_true",
                   help="do not fit the gyro's and accelerometer's constant biases")
    p.add_argument("--plot", default=None, metavar="FILE.png",
                   help="also plot fitted against logged readings and the residuals")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p = add("compare", cmd_compare,
            "run several scenarios, or one scenario under several controllers, and write "
            "their metrics side by side (comparison.md, .json) and their tilt and position "
            "overlaid (comparison.png)")
    p.add_argument("scenarios", nargs="+", metavar="SCENARIO",
                   help="built-in scenario names or scenario files (two or more, or one with "
                        "--controllers)")
    p.add_argument("--controllers", default=None, metavar="KIND,KIND",
                   help="compare the one scenario under these controller kinds (see 'ballbot "
                        "controllers'), each designed by the scenario's design settings")
    p.add_argument("--out", required=True, help="output directory (one folder per run)")
    p.add_argument("--duration", type=_positive_float, default=None, metavar="S",
                   help="simulated time in s of every run instead of the scenarios'")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="change one field of every scenario (as 'ballbot simulate --set')")
    p.add_argument("--backend", choices=("auto", "fast", "reference"), default="auto",
                   help="simulator of every run (as 'ballbot simulate --backend')")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--force", action="store_true",
                   help="run even if a run is predicted beyond the size limit")
    p = add("demo", cmd_demo, "run the Pham et al. scenarios and write results and plots")
    p.add_argument("--out", default="demo-out", help="output directory (default: demo-out)")
    p.add_argument("--model", choices=("planar", "3d"), default="planar",
                   help="plant model (default: planar)")
    p = add("reproduce", cmd_reproduce,
            "run the papers' built-in scenarios and write an HTML report with paper-style "
            "figures, the papers' numbers beside ours and the model tables")
    p.add_argument("papers", nargs="*", metavar="PAPER",
                   help="pham, zhou-hong, bonci, lotfiani or all (default: all)")
    p.add_argument("--out", default="reproduce-out",
                   help="output directory (default: reproduce-out)")
    p.add_argument("--scenario", action="append", default=[], metavar="NAME",
                   help="only this scenario (repeatable)")
    p.add_argument("--max-duration", type=_positive_float, default=None, metavar="S",
                   help="cap every scenario at S seconds, for a quick look (the report says so)")
    p.add_argument("--integrator", choices=("rk45", "dop853", "lsoda", "rk4"), default=None,
                   help="integrator for every scenario instead of its own (the report says so)")
    p.add_argument("--validation", default=None, metavar="FILE",
                   help="docs/validation.md for the model tables (default: found in the "
                        "source tree or under the working directory)")
    p.add_argument("--no-viewer", action="store_true",
                   help="skip each scenario's 3D viewer page")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="scenarios run at once in worker processes (default: one per CPU)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p = add("animate", cmd_animate,
            "3D animation of a result directory: .gif (the 'anim' extra: pip install "
            "'ballbot[anim]'), .mp4 (also imageio-ffmpeg) or an interactive .html viewer "
            "(no extra)", fmt=False)
    p.add_argument("result_dir", metavar="RESULT_DIR",
                   help="directory written by 'ballbot simulate --out'")
    p.add_argument("--out", required=True, metavar="FILE", help="FILE.gif, FILE.mp4 or "
                   "FILE.html")
    p.add_argument("--fps", type=_positive_float, default=20.0,
                   help="frames per second (default: 20)")
    p.add_argument("--speed", type=_positive_float, default=1.0,
                   help="simulated seconds per second of animation (default: 1; raised "
                        "when --max-frames would be exceeded)")
    p.add_argument("--max-frames", type=int, default=400,
                   help="most frames of a GIF or MP4 (default: 400)")
    p.add_argument("--size", type=_frame_size, default=(640, 480), metavar="WxH",
                   help="frame size in pixels (default: 640x480)")
    p.add_argument("--robot", default=None,
                   help="robot file, if summary.json names one that is not built in")
    p = add("export", cmd_export, "export a result directory as Parquet (the 'export' extra: "
            "pip install 'ballbot[export]') or MATLAB .mat", fmt=False)
    p.add_argument("result_dir", metavar="RESULT_DIR",
                   help="directory written by 'ballbot simulate --out'")
    p.add_argument("--format", choices=("parquet", "mat"), default=None,
                   help="file format (default: from the suffix of --out)")
    p.add_argument("--out", required=True, metavar="FILE", help="file to write")
    p = add("export-model", cmd_export_model, "write a robot's model for another tool: the "
            "MJCF that the MuJoCo cross-check runs, or a URDF (docs/model-export.md)",
            fmt=False)
    p.add_argument("robot", help="built-in robot name or path to a robot file")
    p.add_argument("--format", default=None, metavar="mjcf|urdf",
                   help="model format (default: from the suffix of --out: .xml or .mjcf, "
                        ".urdf)")
    p.add_argument("--out", required=True, metavar="FILE", help="file to write (replaced)")
    p = add("sweep", cmd_sweep, "run a sweep (Monte Carlo or grid) of a scenario and "
            "summarize it; rerun the same command to resume (the 'sweep' extra: pip install "
            "'ballbot[sweep]'; 'fast' for the compiled loop)")
    p.add_argument("spec", help="built-in sweep name or path to a sweep file")
    p.add_argument("--out", required=True, help="results folder")
    p.add_argument("--workers", type=int, default=None,
                   help="local worker processes (default: number of cores; 1: in-process)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--replay", type=int, default=None, metavar="K",
                   help="simulate run K alone and write its full result files into --out")
    p.add_argument("--backend", default="auto",
                   help="simulation backend: fast (the compiled loop for the runs it can "
                        "do, needs numba), reference (the Python simulator) or auto (default: "
                        "the results folder's when resuming, else fast when numba is "
                        "installed, else reference)")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no text summary")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--force", action="store_true",
                   help="run even runs predicted beyond the size limit (5e5 controller samples "
                        "or 2e6 integrator steps each, docs/sweep-file.md); without it the base "
                        "scenario is refused and a sampled run beyond it is recorded invalid")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ballbot`` console script.

    Returns the exit status: 0, 1 (a run ended fell, diverged or failed), 2 (a user's
    mistake, one line), 3 (an internal error, one line; :data:`DEBUG_ENV` shows the
    traceback) or 130 (interrupted).
    """
    from ballbot.errors import one_line, short_path

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code = args.func(args)
    except BallbotInputError as exc:
        print(f"ballbot: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:
        # The reader (e.g. `| head`) went away: nothing more to say.
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("ballbot: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        where = f"{short_path(exc.filename)}: " if exc.filename else ""
        print(f"ballbot: error: {one_line(where + str(exc.strerror or exc))}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Exception as exc:  # a bug: one line, never a traceback for a user's file
        if os.environ.get(DEBUG_ENV, "") not in ("", "0"):
            raise
        what = one_line(f"{type(exc).__name__}: {exc}", 160)
        print(f"ballbot: internal error: {what}: a bug in ballbot, please report it with the "
              f"command and its input files ({DEBUG_ENV}=1 shows the traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL_ERROR
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
