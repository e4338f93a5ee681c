"""The front door ``import ballbot as bb``: the README's example as written, every public name,
the version's one source, a cheap import, and one factory each for plants and controllers."""

from __future__ import annotations

import importlib.metadata
import re
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import ballbot as bb
from ballbot.simulation.references import Hold

ROOT = Path(__file__).resolve().parents[1]
SRC = Path(bb.__file__).resolve().parents[1]


def readme_python_block() -> str:
    """The python block of the README's "Python API" section, verbatim."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("\n## Python API\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"^```python\n(.*?)^```$", section, flags=re.S | re.M)
    assert len(blocks) == 1, "the Python API section has one python block"
    return blocks[0]


def test_readme_python_api_runs_as_written(capsys):
    code = readme_python_block()
    assert "import ballbot as bb" in code
    namespace: dict[str, object] = {"__name__": "__readme__"}
    exec(compile(code, "README.md (Python API)", "exec"), namespace)  # noqa: S102 (our README)
    out = capsys.readouterr().out.splitlines()
    result = namespace["result"]
    assert result.status == "ok"
    assert out[0].startswith("ok {'peak_tilt_deg'")      # print(result.status, metrics)
    assert out[-1] == "ok"                               # the built-in scenario's status


def test_every_public_name_resolves_and_is_listed():
    for name in bb.__all__:
        value = getattr(bb, name)
        assert value is not None, name
        assert getattr(value, "__module__", "").startswith("ballbot."), name
    assert set(bb.__all__) <= set(dir(bb))
    assert "__version__" in dir(bb)
    with pytest.raises(AttributeError, match="no attribute 'no_such_verb'"):
        bb.no_such_verb  # noqa: B018


def test_the_verbs_are_the_library_functions_not_copies():
    from ballbot.controllers import registry
    from ballbot.models import factory
    from ballbot.scenarios import run_scenario
    from ballbot.simulation import simulate

    assert bb.make_plant is factory.make_plant
    assert bb.make_controller is registry.make_controller
    assert bb.design is registry.design
    assert bb.simulate is simulate
    assert bb.run_scenario is run_scenario


def test_version_has_one_source():
    # pyproject.toml takes the version from ballbot.__version__; the installed metadata is
    # built from that (an editable install made before a version change needs reinstalling).
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert "version" not in project["project"]
    assert "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "ballbot.__version__"}
    assert re.fullmatch(r"\d+\.\d+\.\d+", bb.__version__)
    try:
        installed = importlib.metadata.version("ballbot")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("ballbot is not installed (run from a source tree)")
    assert installed == bb.__version__


def test_import_ballbot_loads_neither_scipy_nor_sympy():
    code = ("import ballbot, sys; print(ballbot.__file__); "
            "print('scipy' in sys.modules, 'sympy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": str(SRC)}).stdout.splitlines()
    assert Path(out[0]).resolve() == Path(bb.__file__).resolve()
    assert out[1] == "False False"


def test_unknown_model_is_one_line_naming_the_models(pham):
    with pytest.raises(bb.BallbotInputError) as err:
        bb.make_plant(pham, "bad")
    assert str(err.value) == "unknown model 'bad' (allowed: planar, 3d)"
    with pytest.raises(bb.BallbotInputError, match=r"^model 'planar': unknown option 'ball_spin' "
                                                     r"\(allowed: none\)$"):
        bb.make_plant(pham, "planar", ball_spin="free")


def test_make_plant_takes_a_robot_name_and_passes_the_3d_options_on():
    plant = bb.make_plant("pham-ball-segway", "3d")
    assert (type(plant).__name__, plant.robot.name) == ("Ballbot3D", "pham-ball-segway")
    assert type(bb.make_plant("pham-ball-segway")).__name__ == "PlanarPlant"
    # the options reach Ballbot3D, which checks them before deriving anything
    with pytest.raises(bb.BallbotInputError, match="pivot_friction must be finite"):
        bb.make_plant("pham-ball-segway", "3d", ball_spin="free", pivot_friction=-1.0)


def test_design_and_make_controller_agree(pham):
    ctrl = bb.make_controller(pham, "lqr", model="planar", dt=0.02)
    alone = bb.design(pham, "lqr", model="planar", dt=0.02)
    assert ctrl.dt == 0.02
    assert np.array_equal(ctrl.design.K, alone.K)
    assert ctrl.torque_limit == np.inf                   # no motor section: no limit
    none = bb.make_controller(pham, "none")
    assert none.design.to_dict()["sample_time_s"] == none.dt


@pytest.mark.parametrize("kind", ["lqr", "pham-double-loop"])
def test_default_torque_limit_is_the_robot_motors(pham, kind):
    # as a scenario without its own torque_limit does (scenarios.effective_torque_limit)
    from ballbot.params import Motor

    robot = pham.with_changes(motor=Motor(torque_constant=0.1, back_emf_constant=0.1,
                                          resistance=1.0, torque_limit=7.0))
    assert bb.make_controller(robot, kind, model="planar").torque_limit == 7.0
    assert bb.make_controller(robot, kind, model="planar", torque_limit=3.0).torque_limit == 3.0


@pytest.mark.parametrize("name, changes", [
    ("pham-balance", {}),
    ("pham-balance", {"controller_params": {"pi_gains": "derived", "xi": 0.5},
                      "design_model": "3d", "sample_time": 0.01}),
    ("pham-balance", {"controller": "lqr", "controller_params": {}, "design_model": "planar",
                      "torque_limit": 2.0}),
    ("zhou-point-to-point", {}),
    ("lotfiani-circle-ctm", {}),                    # non-default gains k_p, k_v
])
def test_make_controller_and_run_scenario_command_the_same(name, changes):
    # The same robot, kind, parameters, design model, sample time and torque limit through the
    # front door give, sample for sample, the commands the scenario's own run recorded
    # (bit-identical: one code path, no tolerance). The parameters, kind, sample time and torque
    # limit each change the commands here; the design model does not (the planar and 3D
    # linearizations at upright agree to 1e-14), so it is carried along but not probed.
    s = replace(bb.load_scenario(name), **changes)
    result = bb.run_scenario(s if changes else name, t_final=5 * s.sample_time)
    ctrl = bb.make_controller(s.robot, s.controller, model=s.design_model,
                              params=s.controller_params, dt=s.sample_time,
                              torque_limit=s.torque_limit)
    reference = s.reference if s.reference is not None else Hold()
    ctrl.reset()
    for k, t in enumerate(result.time[:-1]):
        u = ctrl.step(float(t), result.states[k], reference.sample(float(t)))
        assert np.array_equal(u, result.commanded_inputs[k]), (name, k)


def test_no_module_of_the_package_imports_the_front_door():
    # The front door imports the modules (lazily), never the reverse: a module that took a verb
    # from ``ballbot`` would tie the layers into a cycle through the root.
    import ast

    offenders = []
    for path in sorted((SRC / "ballbot").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module == "ballbot" and node.level == 0:
                offenders += [f"{path.name}: {a.name}" for a in node.names
                              if a.name in bb.__all__ or a.name == "__version__"]
    assert offenders == []
