"""Tests that the plots are written as PNG files without a display."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from ballbot import plotting
from ballbot.controllers.base import ZeroController
from ballbot.models.states import STATE, actuator_signals
from ballbot.simulation import Step, simulate

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class Pendulum:
    """Inverted pendulum in theta, driven by input 1; ball x follows (a toy Plant)."""

    name = "toy-pendulum"
    state = STATE
    inputs = actuator_signals(3)
    robot = SimpleNamespace(name="toy")

    def dynamics(self, t, x, u, q_ext=None):
        thdd = 19.62 * np.sin(x[3]) + u[1]
        dx = np.zeros(10)
        dx[:5] = x[5:]
        dx[5], dx[8] = 0.5 * thdd, thdd
        return dx

    def external_generalized_force(self, x, force, height, torque):
        return np.zeros(5)

    def energy(self, x):
        return 0.0


class PD(ZeroController):
    def step(self, t, measurement, reference):
        th, thd = measurement[3], measurement[8]
        return np.array([0.0, -60.0 * th - 10.0 * thd, 0.0])


def _is_png(path):
    data = path.read_bytes()
    return data[:8] == PNG_MAGIC and len(data) > 2000


@pytest.fixture(scope="module")
def results():
    x0 = np.zeros(10)
    x0[3] = math.radians(5.0)
    ok = simulate(Pendulum(), PD(3, 0.01), x0=x0, t_final=1.0, torque_limit=[1.0, 5.0, 1.0],
                  reference=Step((0.5, 0.2), time=0.2))
    fell = simulate(Pendulum(), ZeroController(3, 0.01), x0=x0, t_final=2.0)
    return ok, fell


def test_plot_result_writes_four_pngs(results, tmp_path):
    ok, fell = results
    for res, sub in ((ok, "ok"), (fell, "fell")):
        paths = plotting.plot_result(res, tmp_path / sub)
        assert set(paths) == {"tilt", "position", "path", "torques"}
        for key, path in paths.items():
            assert path == tmp_path / sub / f"{key}.png"
            assert _is_png(path), path
    assert not list(tmp_path.rglob("*.tmp"))


def test_overlays(results, tmp_path):
    ok, fell = results
    p = plotting.overlay_tilt([ok, fell], ["controlled", "open loop"], tmp_path / "tilt.png")
    assert _is_png(p)
    q = plotting.overlay_signal([ok, fell], ["a", "b"], tmp_path / "x.png", "x")
    assert _is_png(q)
    with pytest.raises(ValueError, match="labels"):
        plotting.overlay_tilt([ok, fell], ["only one"], tmp_path / "bad.png")


def test_degrees_only_for_display():
    values, unit = plotting._display(np.array([math.pi]), "rad")
    assert unit == "deg" and values[0] == pytest.approx(180.0)
    assert plotting._display(np.array([1.0]), "m")[1] == "m"


def test_result_plot_method(results, tmp_path):
    paths = results[0].plot(tmp_path)
    assert all(_is_png(p) for p in paths.values())


def test_plot_result_names_and_unknown_name(results, tmp_path):
    ok, _ = results
    paths = plotting.plot_result(ok, tmp_path, names=("path", "tilt"))
    assert set(paths) == {"path", "tilt"}
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["path.png", "tilt.png"]
    with pytest.raises(ValueError, match="unknown plots \\['bode'\\]"):
        plotting.plot_result(ok, tmp_path, names=("bode",))


@pytest.mark.parametrize("processes", [1, 2])
def test_plot_job_draws_what_plot_result_draws(results, tmp_path, processes):
    # The plot processes read the result back from its files (exact floats) and draw the same
    # figures: the PNG bytes equal those drawn in this process (Agg is deterministic).
    from ballbot.plotjob import PlotJob
    from ballbot.resultfiles import write_result

    for res, sub in zip(results, ("ok", "fell"), strict=True):
        folder = tmp_path / sub
        write_result(res, folder, scenario_name=sub)
        with PlotJob(processes) as job:
            paths = job.draw(folder)
        assert set(paths) == set(plotting.PLOT_NAMES)
        here = plotting.plot_result(res, tmp_path / f"{sub}-here")
        for name, path in paths.items():
            assert path == folder.resolve() / f"{name}.png"
            assert path.read_bytes() == here[name].read_bytes(), name


def test_plot_job_failure_and_close(tmp_path):
    from ballbot.plotjob import PlotJob, PlotJobError

    with PlotJob(2) as job:
        with pytest.raises(PlotJobError, match="failed in a plot process: .*not a result"):
            job.draw(tmp_path)  # no result files there
        with pytest.raises(PlotJobError, match="used or closed"):
            job.draw(tmp_path)
    job = PlotJob(1)
    job.close()  # leaving without drawing: the process ends, nothing is written
    assert not list(tmp_path.iterdir())
    with pytest.raises(ValueError, match="processes must be >= 1"):
        PlotJob(0)
