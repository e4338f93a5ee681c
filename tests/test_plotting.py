"""Tests that the plots are written as PNG files without a display."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from ballbot import plotting
from ballbot.controllers.lti import ZeroController
from ballbot.models.states import STATE, actuator_signals
from ballbot.simulation import ForceImpulse, Hold, Step, simulate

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


def test_plot_result_writes_five_pngs(results, tmp_path):
    ok, fell = results
    for res, sub in ((ok, "ok"), (fell, "fell")):
        paths = plotting.plot_result(res, tmp_path / sub)
        assert set(paths) == {"tilt", "position", "path", "torques", "yaw"}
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


def test_front_door_plot_result(results, tmp_path):
    import ballbot as bb

    paths = bb.plot_result(results[0], tmp_path)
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
        # the plot processes take the scenario's name for the titles from summary.json
        here = plotting.plot_result(res, tmp_path / f"{sub}-here", scenario=sub)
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


# --------------------------------------------------------------------------- issue 14
# The figures are checked through their matplotlib objects (titles, artists, legend entries),
# not their pixels.
@pytest.fixture(scope="module")
def kicked():
    """The PD pendulum holding the origin, kicked at 0.3 s for 0.1 s."""
    x0 = np.zeros(10)
    x0[3] = math.radians(1.0)
    kick = ForceImpulse(start=0.3, duration=0.1, force=(2.0, 0.0, 0.0), height=0.5)
    return simulate(Pendulum(), PD(3, 0.01), x0=x0, t_final=1.0, torque_limit=5.0,
                    reference=Hold(), disturbances=(kick,))


@pytest.mark.parametrize("name", plotting.PLOT_NAMES)
def test_every_plot_title_names_the_scenario(results, name):
    # Old code: titles were "robot | plant | controller" only; plot_result took no name.
    fig = plotting.result_figure(name, results[0], scenario="my-scenario")
    assert fig.axes[0].get_title().startswith("my-scenario: toy | toy-pendulum | ")


@pytest.mark.parametrize("name", ["tilt", "position", "torques", "yaw"])
def test_time_plots_shade_the_disturbance(kicked, name):
    # Old code: nothing marked the kick on any plot.
    fig = plotting.result_figure(name, kicked)
    for ax in fig.axes:
        spans = [a for a in ax.patches if a.get_label() == "disturbance"]
        assert len(spans) == 1, name
        box = spans[0].get_bbox()  # the shaded rectangle; x in data coordinates
        assert (box.x0, box.x1) == pytest.approx((0.3, 0.4), abs=1e-12)
        assert "disturbance" in ax.get_legend_handles_labels()[1]
    assert plotting.disturbance_intervals(kicked) == [pytest.approx((0.3, 0.4))]


def _visible(line):
    """A legend line draws something: a marker, or a line between two distinct points."""
    if line.get_marker() not in (None, "", "None", " "):
        return True
    xy = np.column_stack([line.get_xdata(), line.get_ydata()])
    return line.get_linestyle() not in ("None", "") and bool(np.any(xy != xy[0]))


def test_every_path_legend_entry_has_a_visible_artist(kicked):
    # Old code: a reference holding one point was a dashed line through that one point:
    # nothing on the axes, but a "reference" legend entry.
    fig = plotting.result_figure("path", kicked)
    handles, labels = fig.axes[0].get_legend_handles_labels()
    assert "reference (held point)" in labels
    for handle, label in zip(handles, labels, strict=True):
        assert _visible(handle), label


def test_overlay_tilt_has_a_title(results, tmp_path):
    # Old code: the step-vs-ramp figure of the demo (overlay_tilt) had no title at all.
    ok, fell = results
    fig = plotting.overlay_tilt_figure([ok, fell], ["controlled", "open loop"])
    assert fig.axes[0].get_title().startswith("controlled vs open loop\ntoy | toy-pendulum")
    fig = plotting.overlay_tilt_figure([ok, fell], ["a", "b"], title="step vs ramp")
    assert fig.axes[0].get_title() == "step vs ramp"


def test_yaw_plot_shows_yaw_and_its_reference(results):
    # Old code: plot_result drew no yaw plot.
    fig = plotting.result_figure("yaw", results[0])
    labels = [line.get_label() for line in fig.axes[0].get_lines()]
    assert labels[:2] == ["psi [deg]", "psi_ref [deg]"]
    assert fig.axes[0].get_ylabel() == "yaw [deg]"


def test_report_and_plotting_overlays_draw_the_same_panels(results):
    # One panel drawer (plotting.draw_overlay) serves both the CLI's overlays and the
    # reproduce report's: the same lines (degrees, one style per run, a cross where a run
    # fell), only the figure layout differs.
    from ballbot.report.figures import overlay_figure as report_overlay

    ok, fell = results
    names = plotting.overlay_signals([ok, fell])
    figs = (plotting.overlay_figure([ok, fell], ["a", "b"], names),
            report_overlay([ok, fell], ["a", "b"], names))
    drawn = []
    for fig in figs:
        ax = fig.axes[0]
        drawn.append([(ln.get_linestyle(), ln.get_marker(), len(ln.get_xdata()))
                      for ln in ax.get_lines()])
        assert ax.get_ylabel() == "phi [deg]"
        np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(),
                                      np.degrees(ok.signal("phi")))
    assert drawn[0] == drawn[1]
    assert [d[0] for d in drawn[0] if d[1] != "x"] == ["-", "--"]
    assert drawn[0][-1][1] == "x"  # the open-loop run fell


def test_overlay_signals_add_position_only_when_a_run_moves(results):
    ok, _ = results
    # the step reference moves the ball by 0.5 m (source: the fixture's Step((0.5, 0.2)))
    assert float(np.ptp(ok.position(), axis=0).max()) > 0.02
    assert plotting.overlay_signals([ok]) == ("phi", "theta", "x", "y")
    still = simulate(Pendulum(), PD(3, 0.01), x0=np.zeros(10), t_final=0.5)
    assert float(np.ptp(still.position(), axis=0).max()) == 0.0  # upright at rest stays
    assert plotting.overlay_signals([still]) == ("phi", "theta")
    assert plotting.overlay_signals([still, ok]) == ("phi", "theta", "x", "y")
