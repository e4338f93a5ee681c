"""Drawing a result's plots in helper processes, started before the simulation.

Importing matplotlib and drawing the PNGs of :func:`ballbot.plotting.plot_result` take about
as long as loading a scenario and simulating it. ``ballbot simulate`` therefore starts the plot
processes first: each imports matplotlib and draws a throw-away figure (fonts, caches) while the
caller imports SciPy and simulates, then waits for the result folder's name on its standard
input, reads the result back from the files just written (:func:`ballbot.exports.read_result_dir`:
the CSV keeps every float exactly) and draws its share of the plots. The import overlaps the
simulation, and with two processes (where there are cores for them, :func:`default_processes`)
the plots are drawn two at a time. They are the same as drawn in the caller's process.

Only a folder name and a share (``k n``: plots ``k, k + n, ...`` of
:func:`ballbot.plotting.result_plot_names`) cross the pipe; the processes read only files this
package wrote, and print the paths they wrote as JSON.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import TracebackType


class PlotJobError(RuntimeError):
    """A plot process failed; the message holds its last line of error output."""


def default_processes() -> int:
    """Two plot processes where there are four cores or more, else one.

    On two cores a second plot process takes CPU from the simulation while it imports
    matplotlib, and the plots come out no sooner (measured: the same wall time, 0.3 s more CPU).
    """
    return 2 if (os.cpu_count() or 1) >= 4 else 1


class PlotJob:
    """Plot processes waiting for a result folder.

    Use as a context manager around the simulation; call :meth:`draw` once the result files are
    written. Leaving the block without :meth:`draw` (an error in between) ends the processes
    without drawing.

    Parameters
    ----------
    processes : int, optional
        How many processes share the plots (default :func:`default_processes`).

    Examples
    --------
    >>> with PlotJob() as job:                                # doctest: +SKIP
    ...     result = run_scenario(scenario)
    ...     write_result(result, out_dir)
    ...     job.draw(out_dir)
    """

    def __init__(self, processes: int | None = None) -> None:
        n = default_processes() if processes is None else int(processes)
        if n < 1:
            raise ValueError(f"processes must be >= 1, got {processes!r}")
        env = dict(os.environ)
        # the children must import this same package, also where it was put on sys.path by hand
        paths = [p for p in sys.path if p] + [env.get("PYTHONPATH", "")]
        env["PYTHONPATH"] = os.pathsep.join(p for p in paths if p)
        self._procs: list[subprocess.Popen[str]] = []
        try:
            for _ in range(n):
                self._procs.append(subprocess.Popen(
                    [sys.executable, "-m", "ballbot.plotjob"], stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env))
        except BaseException:
            self.close()
            raise

    def draw(self, out_dir: str | Path) -> dict[str, Path]:
        """Draw the plots of the result in ``out_dir`` and wait for them.

        Returns
        -------
        dict of str to Path
            As :func:`ballbot.plotting.plot_result`.

        Raises
        ------
        PlotJobError
            If a process failed, or the job was used already.
        """
        if not self._procs:
            raise PlotJobError("this plot job has been used or closed")
        procs, self._procs = self._procs, []
        folder = Path(out_dir).resolve()
        n = len(procs)
        for k, proc in enumerate(procs):  # all start drawing before any is waited for
            assert proc.stdin is not None
            proc.stdin.write(f"{folder}\n{k} {n}\n")
            proc.stdin.flush()
        paths: dict[str, Path] = {}
        errors = []
        for proc in procs:
            out, err = proc.communicate()  # closes stdin, reads both pipes without blocking
            if proc.returncode != 0:
                lines = [ln for ln in err.splitlines() if ln.strip()]
                errors.append(lines[-1] if lines else f"exit status {proc.returncode}")
            else:
                paths.update((name, Path(p)) for name, p in json.loads(out).items())
        if errors:
            raise PlotJobError(f"plotting {folder} failed in a plot process: {errors[0]}")
        return paths

    def close(self) -> None:
        """End the processes without drawing (nothing happens after :meth:`draw`)."""
        procs, self._procs = self._procs, []
        for proc in procs:
            proc.communicate("")

    def __enter__(self) -> PlotJob:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def _warm_up() -> None:
    """Draw a throw-away figure while the caller simulates.

    The first figure of a process loads the fonts and builds the text-layout caches and the PNG
    writer; done here, that time overlaps the simulation instead of delaying the plots.
    """
    import io

    from ballbot.plotting import warm_up_figure

    warm_up_figure().savefig(io.BytesIO(), format="png", dpi=30)


def _main() -> int:
    from ballbot.exports import read_result_dir
    from ballbot.plotting import plot_result, result_plot_names

    _warm_up()
    folder = sys.stdin.readline().strip()
    if not folder:  # the caller gave up before a result existed
        return 0
    k, n = (int(v) for v in sys.stdin.readline().split())
    result, summary = read_result_dir(folder)
    names = result_plot_names(result)[k::n]
    paths = plot_result(result, folder, names, scenario=summary.get("scenario"))
    print(json.dumps({name: str(path) for name, path in paths.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(_main())
