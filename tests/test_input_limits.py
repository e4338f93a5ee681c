"""The safe YAML loader's limits and the one-line errors, one test per defect of issue 14.

Each test here failed on the code before the issue's fix: the exception named in its docstring
escaped, the file loaded though it should not, or the message was not one line naming the file.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import yaml

from ballbot.builtins import builtin_dir
from ballbot.cli import main
from ballbot.errors import BallbotInputError, FieldError, show_value
from ballbot.metrics import _distance_to_polyline
from ballbot.robotfile import load_robot
from ballbot.scenarios import load_scenario
from ballbot.sensors import quantize_angle
from ballbot.yamlfields import MAX_ALIASES, MAX_FILE_BYTES, load_yaml_mapping

ROBOT = (builtin_dir("robots") / "pham-ball-segway.yaml").read_text(encoding="utf-8")
MAX_LINE = 300


def _one_line(exc: BaseException, *names: str) -> str:
    msg = str(exc)
    assert "\n" not in msg and len(f"ballbot: error: {msg}") < MAX_LINE, msg
    for name in names:
        assert name in msg, msg
    return msg


def _robot_file(tmp_path, text: str, name: str = "r.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------- YAML
def test_exponent_floats_without_dot_are_numbers(tmp_path):
    """YAML 1.1 reads 1e-2 as a string ("a number is required" before the fix)."""
    text = (ROBOT.replace("gravity: 9.81", "gravity: 981e-2")
            .replace("mass: 19.6 ", "mass: 1.96E1 ").replace("radius: 0.22", "radius: 22E-2"))
    robot = load_robot(_robot_file(tmp_path, text))
    ref = load_robot("pham-ball-segway")
    # decimal literals parse to the same doubles as the plain forms (981e-2 == 9.81 exactly)
    assert (robot.gravity, robot.ball.mass, robot.ball.radius) == (
        ref.gravity, ref.ball.mass, ref.ball.radius)


def test_yaml_11_forms_unchanged(tmp_path):
    path = _robot_file(tmp_path, "a: 1.0e-3\nb: 12\nc: .inf\nd: '1e-3'\ne: 1_000\nf: 2024-01-01\n")
    assert load_yaml_mapping(path) == {"a": 0.001, "b": 12, "c": math.inf, "d": "1e-3",
                                       "e": 1000, "f": "2024-01-01"}


def test_yaml_text_from_the_command_line():
    from ballbot.yamlfields import load_yaml_text

    assert load_yaml_text("1e-3", "--set x") == 0.001
    assert load_yaml_text("[1, 2]", "--set x") == [1, 2]
    with pytest.raises(BallbotInputError, match=r"^--set x: not valid YAML .*duplicate key"):
        load_yaml_text("{a: 1, a: 2}", "--set x")


def test_duplicate_key_refused(tmp_path):
    """PyYAML keeps the last of two equal keys; the loader refuses them."""
    text = ROBOT.replace("  mass: 68.0 ", "  mass: 68.0\n  mass: 70.0 ")
    path = _robot_file(tmp_path, text)
    with pytest.raises(BallbotInputError) as info:
        load_robot(path)
    msg = _one_line(info.value, str(path), "duplicate key 'mass'")
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if ln.startswith("  mass: 70"))
    assert f"line {line}," in msg and f"first at line {line - 1}" in msg


def test_merge_keys_still_override(tmp_path):
    path = _robot_file(tmp_path, "base: &b {x: 1, y: 2}\nc:\n  <<: *b\n  x: 3\n")
    assert load_yaml_mapping(path)["c"] == {"x": 3, "y": 2}
    # a merged mapping that overrides a key is merged again later: not a duplicate
    text = "a: &a {x: 1, q: 0}\nouter:\n  b: &b {<<: *a, x: 5}\nc: {<<: *b, z: 3}\n"
    assert load_yaml_mapping(_robot_file(tmp_path, text))["c"] == {"x": 5, "q": 0, "z": 3}


def _bomb(levels: int, width: int = 9) -> str:
    lines = [f"l0: &l0 [{', '.join(['lol'] * width)}]"]
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * width)}]" for i in range(1, levels)]
    return "\n".join(lines) + "\n"


def test_alias_bomb_refused(tmp_path):
    """9^6 strings under `name:` loaded and the error echoed all of them (over 3 MB)."""
    path = _robot_file(tmp_path, _bomb(6) + ROBOT.replace("name: pham-ball-segway",
                                                          "name: *l5"))
    with pytest.raises(BallbotInputError) as info:
        load_robot(path)
    _one_line(info.value, str(path), "aliases expand to more than")


def test_alias_count_and_recursion_refused(tmp_path):
    many = "a: &a 1\nb: [" + ", ".join(["*a"] * (MAX_ALIASES + 1)) + "]\n"
    with pytest.raises(BallbotInputError, match=f"more than {MAX_ALIASES} aliases"):
        load_yaml_mapping(_robot_file(tmp_path, many))
    with pytest.raises(BallbotInputError, match="recursive alias"):
        load_yaml_mapping(_robot_file(tmp_path, "a: &a [1, *a]\n"))


def test_small_aliases_load(tmp_path):
    path = _robot_file(tmp_path, "v: &v [1.0, 2.0, 3.0]\nw: *v\n")
    assert load_yaml_mapping(path) == {"v": [1.0, 2.0, 3.0], "w": [1.0, 2.0, 3.0]}


@pytest.mark.parametrize("text", [
    "a: " + "[" * 1000 + "]" * 1000 + "\n",
    "a: " + "{b: " * 1000 + "1" + "}" * 1000 + "\n",
    "a: &a " + "[" * 40 + "1" + "]" * 40 + "\nb: " + "[" * 20 + "*a" + "]" * 20 + "\n",
])
def test_deep_nesting_refused(tmp_path, text):
    """A thousand nested lists raised RecursionError in PyYAML's composer."""
    path = _robot_file(tmp_path, text)
    with pytest.raises(BallbotInputError) as info:
        load_yaml_mapping(path)
    _one_line(info.value, str(path), "nesting deeper than 50 levels")


@pytest.mark.parametrize(("data", "what"), [
    (b"name: caf\xe9\n", "not UTF-8 text (byte 0xe9 at offset 9)"),
    (b"name: x\n\x00\x01\x02", "binary file (NUL byte at offset 8)"),
    ("name: x\n".encode("utf-16"), "binary file"),
    (b"name: \x07\n", "unacceptable character #x0007"),
    (b"# " + b"x" * MAX_FILE_BYTES, "file larger than 1024 KiB"),
    (b"", "the file is empty"),
])
def test_bytes_refused_with_one_line(tmp_path, data, what):
    """Non-UTF-8 bytes raised UnicodeDecodeError."""
    path = tmp_path / "r.yaml"
    path.write_bytes(data)
    with pytest.raises(BallbotInputError) as info:
        load_robot(path)
    _one_line(info.value, str(path), what)


@pytest.mark.parametrize(("value", "what"), [
    ("!!int abc", "cannot read 'abc' as !!int"),
    ("!!bool maybe", "cannot read 'maybe' as !!bool"),
    ("!!int ''", "cannot read '' as !!int"),
    ("!!float x", "cannot read 'x' as !!float"),
    ("!!python/object:os.system x", "tag 'tag:yaml.org,2002:python/object:os.system' is not"),
    ("!!binary aGVsbG8=", "tag 'tag:yaml.org,2002:binary' is not allowed"),
    ("!custom 3", "tag '!custom' is not allowed"),
    ("9" * 5000, "as !!int"),
])
def test_tags_refused_with_one_line(tmp_path, value, what):
    """A tag that fails to construct raised ValueError, KeyError or IndexError."""
    path = _robot_file(tmp_path, ROBOT.replace("gravity: 9.81", f"gravity: {value}"))
    with pytest.raises(BallbotInputError) as info:
        load_robot(path)
    line = ROBOT.splitlines().index("gravity: 9.81") + 1
    _one_line(info.value, str(path), what, f"line {line}")


# --------------------------------------------------------------------------- fields
def test_integer_beyond_float_range(tmp_path):
    """float(10**400) raised OverflowError."""
    path = _robot_file(tmp_path, ROBOT.replace("mass: 68.0", "mass: 1" + "0" * 400))
    with pytest.raises(FieldError) as info:
        load_robot(path)
    _one_line(info.value, str(path), "'body.mass' = <an integer of about 401 digits>",
              "a finite number > 0")


def test_long_value_shown_cut(tmp_path):
    """The whole offending value was echoed (here 200,000 characters)."""
    path = _robot_file(tmp_path, ROBOT.replace("mass: 68.0", "mass: [" + "1.5, " * 40000 + "]"))
    with pytest.raises(FieldError) as info:
        load_robot(path)
    msg = _one_line(info.value, str(path), "field 'body.mass' = [1.5, 1.5,")
    assert "..." in msg


def test_errors_survive_pickling():
    """Sweep workers send a run's exception back pickled; FieldError(message) failed."""
    import pickle

    from ballbot.errors import MISSING, UnknownNameError

    for exc in (FieldError("f.yaml", "a.b", [1.0, 2.0], "a number is required"),
                FieldError("f.yaml", "a.b", MISSING, "this field is required"),
                UnknownNameError("robot", "x", "not a file"), BallbotInputError("one line")):
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc)


def test_show_value_is_bounded():
    assert show_value([0.5, 1.0]) == "[0.5, 1.0]"  # small values as repr writes them
    assert len(show_value("x" * 10**6)) <= 80
    assert len(show_value([[[[[list(range(10**5))]]]]])) <= 80


@pytest.mark.parametrize("name", ["x" * 5000, "/" + "d" * 300 + "/r.yaml", "nul\x00byte"])
def test_over_long_or_odd_names(name):
    """load_robot('x' * 5000) raised OSError (file name too long)."""
    with pytest.raises(BallbotInputError) as info:
        load_robot(name)
    _one_line(info.value, "unknown robot")


def test_unknown_names_and_fields_suggest(tmp_path):
    with pytest.raises(BallbotInputError, match="did you mean 'pham-ball-segway'"):
        load_robot("pham-ball-segwy")
    path = _robot_file(tmp_path, ROBOT.replace("  wheel_inertia: 0.26", "  wheel_inertai: 0.26"))
    with pytest.raises(FieldError, match="did you mean 'wheel_inertia'"):
        load_robot(path)


def test_scenario_robot_error_names_it_once(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text((builtin_dir("scenarios") / "pham-balance.yaml").read_text()
                    .replace("robot: pham-ball-segway", "robot: pham-ball-segwy"))
    with pytest.raises(FieldError) as info:
        load_scenario(path)
    msg = _one_line(info.value, str(path), "field 'robot' = 'pham-ball-segwy'",
                    "did you mean 'pham-ball-segway'")
    assert msg.count("pham-ball-segwy") == 1


def test_reference_error_names_file_and_field(tmp_path):
    """A square with a huge side and a tiny period gave 'Waypoints speed [m/s] must be finite,
    got inf', naming no file and no field."""
    text = ((builtin_dir("scenarios") / "zhou-square.yaml").read_text()
            .replace("side: 1.3", "side: 1.0e+300").replace("period: 40.0", "period: 1.0e-10"))
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(FieldError) as info:
        load_scenario(path)
    _one_line(info.value, str(path), "field 'reference'", "Waypoints speed [m/s] must be finite")


def test_encoder_counts_limited(tmp_path):
    path = _robot_file(tmp_path, ROBOT.replace("encoder_counts_per_rev: 4000",
                                               "encoder_counts_per_rev: " + "9" * 30))
    with pytest.raises(FieldError, match=r"an integer in \[0, 4294967296\]"):
        load_robot(path)


def test_quantize_angle_huge_counts():
    """2 pi / 10**400 raised OverflowError; beyond 2**53 counts the reading is the angle."""
    angles = np.array([0.1, -2.5])
    assert np.array_equal(quantize_angle(angles, 10**400), angles)
    assert np.array_equal(quantize_angle(angles, 2**60), angles)
    q = 2 * math.pi / 4000
    assert np.allclose(quantize_angle(angles, 4000), np.floor(angles / q) * q, rtol=0, atol=0)


def test_distance_to_polyline_huge_and_non_finite():
    """Positions of 1e300 m made the k-d tree raise ValueError (overflow)."""
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    d = _distance_to_polyline(np.array([[1e300, 0.0], [math.nan, 0.0]]), square)
    # exact: (1e300 - 1) rounds to 1e300
    assert d[0] == pytest.approx(1e300, rel=1e-12) and math.isnan(d[1])
    # (2, 0.5) is 1 m from the segment x = 1 (a finite-point run keeps full precision)
    assert _distance_to_polyline(np.array([[2.0, 0.5]]), square)[0] == pytest.approx(1.0,
                                                                                    abs=1e-15)
    huge = np.array([[0.0, 0.0], [1e308, 0.0], [1e308, 1e308]])
    d = _distance_to_polyline(np.array([[5e307, 1.0], [1e308, 5e307]]), huge)
    assert d == pytest.approx([1.0, 0.0], abs=1e292)  # scaled by 1e308: 1 m is below rounding
    tiny = np.array([[0.0, 0.0], [1e-250, 0.0]])
    d = _distance_to_polyline(np.array([[5e-251, 2e-250]]), tiny)
    assert d[0] == pytest.approx(2e-250, rel=1e-12)


# --------------------------------------------------------------------------- CLI
def test_cli_internal_error_exit_3(monkeypatch, capsys):
    """Any other exception was a traceback with exit 1, the code of a documented fall."""
    import ballbot.cli as cli

    def boom(args):
        raise RuntimeError("kaputt " + "x" * 1000)

    monkeypatch.setattr(cli, "cmd_robots", boom)
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    assert main(["robots"]) == cli.EXIT_INTERNAL_ERROR == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) < MAX_LINE and "Traceback" not in err
    assert err.startswith("ballbot: internal error: RuntimeError: kaputt") and "report" in err
    monkeypatch.setenv(cli.DEBUG_ENV, "1")
    with pytest.raises(RuntimeError, match="kaputt"):
        main(["robots"])


def test_cli_help_documents_exit_codes(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "3 an internal error" in out and "BALLBOT_DEBUG=1" in out


def test_cli_bad_file_one_line(tmp_path, capsys):
    path = _robot_file(tmp_path, _bomb(8) + ROBOT.replace("name: pham-ball-segway",
                                                          "name: *l7"))
    assert main(["show", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) < MAX_LINE and str(path) in err


def test_cli_design_params_file_uses_the_loader(tmp_path, capsys):
    params = _robot_file(tmp_path, "pi_gains: published\npi_gains: derived\n", "p.yaml")
    assert main(["design", "pham-ball-segway", "--params", str(params)]) == 2
    assert "duplicate key 'pi_gains'" in capsys.readouterr().err


def test_cli_exit_1_has_a_status(tmp_path, capsys):
    data = yaml.safe_load((builtin_dir("scenarios") / "pham-balance.yaml").read_text())
    data.update(duration=0.1, initial_state={"phi_deg": 40.0})  # beyond the 30 deg fall limit
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(data))
    assert main(["simulate", str(path), "--out", str(tmp_path / "o"), "--no-plots"]) == 1
    capsys.readouterr()
    assert json.loads((tmp_path / "o" / "summary.json").read_text())["status"] == "fell"
