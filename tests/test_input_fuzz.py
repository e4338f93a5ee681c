"""Generated bad and odd robot, scenario and sweep files (issue 14, "no traceback for any input").

A seeded generator mutates the built-in files (``ballbot/data/*/``) in the categories a tester
found holes in: wrong types, huge / tiny / negative / non-finite numbers, integers beyond the
float range, exponent floats written as YAML 1.2 does, deep nesting, alias bombs, duplicate keys,
binary and non-UTF-8 bytes, control characters, unknown or failing tags, over-long names and
paths, missing and extra fields, lists of the wrong length, random vary entries of sweeps.

In process, each file is loaded with its loader (``load_robot``, ``load_scenario``,
``load_sweep``): it loads, or raises :class:`BallbotInputError` whose message is one line under
300 characters (with the CLI's prefix) that names the file. Any other exception fails the test
with the case's seed and category, so a failure can be replayed with :func:`make_case`.

Through the CLI (``ballbot.cli.main`` in process), ``show`` and ``design`` of robots,
``simulate`` of scenarios and ``sweep`` of sweeps (runs and durations made tiny) exit 0, 1 (only
with a fell / diverged / failed status in summary.json), or 2 (one line under 300 characters),
never 3 (an internal error) and never with a traceback.

A few hundred cases run by default, 12,000 (loaders) and 400 (CLI) under ``-m slow``.
"""

from __future__ import annotations

import copy
import functools
import json
import math
import random
import string
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import yaml

from ballbot.builtins import builtin_dir, builtin_names
from ballbot.cli import main
from ballbot.errors import BallbotInputError, short_path
from ballbot.robotfile import load_robot
from ballbot.runcost import MAX_SAMPLES
from ballbot.scenarios import load_scenario
from ballbot.sweep import load_sweep

KINDS = ("robot", "scenario", "sweep")
_DIRS = {"robot": "robots", "scenario": "scenarios", "sweep": "sweeps"}
_LOADERS = {"robot": load_robot, "scenario": load_scenario, "sweep": load_sweep}
MAX_LINE = 300  # characters of the printed error line, "ballbot: error: " included


def _bases() -> dict[str, list[tuple[str, str]]]:
    out = {}
    for kind, folder in _DIRS.items():
        d = builtin_dir(folder)
        out[kind] = [(n, (d / f"{n}.yaml").read_text(encoding="utf-8"))
                     for n in builtin_names(folder)]
    return out


BASES = _bases()

_BIG_INT = 10**400
_BAD_NUMBERS: list[Any] = [
    -1, 0, -0.0, 1e-300, 5e-324, 1e-7, 1e300, 1.7e308, math.inf, -math.inf, math.nan,
    _BIG_INT, -_BIG_INT, 2**63, 2**64 + 1, 10**30, 123456789.0, -1e5, 0.5, 3, 1e5,
]
_BAD_OTHER: list[Any] = [
    "abc", "", " ", "1e-3", "nan", "∞", True, False, None, [], {}, [1, 2], [[1, 2], [3]],
    {"a": 1}, [None], ["x", "y", "z"], "x" * 5000, [1.0] * 2000, {"kind": "hold"},
    [math.nan, 1.0, 2.0], [1e300, 1e300, 1e300], [0, 0, 0], [-1, -1, -1],
]
_TAGS = [
    "!!python/object:os.system 'echo'", "!!python/name:os.system", "!foo 3", "!!int abc",
    "!!float abc", "!!bool maybe", "!!int ''", "!!binary '@@@'", "!!timestamp 2020-13-45",
    "!!set {a, b}", "!!omap [a: 1]", "!!str", "!<tag:example.com,2000:x> 1", "!!null x",
    "!!map [1, 2]", "!!seq {a: 1}", "!!int " + "9" * 5000,
]
_KEYS = ["mass", "radius", "inertia", "kind", "name", "x" * 3000, "duration", "sample_time",
         "unknown_field", "Mass", "masss", "robot", "vary", "runs", "params", "ball", "body",
         "motor", "actuators", "sensors", "reference", "1", "", "émoji🙂"]
_VARY_PATHS = [
    "robot.body.mass", "robot.body.inertia", "robot.body.inertia[0]", "robot.body.inertia[9]",
    "robot.gravity", "robot.ball.radius", "robot.drive.wheel_radius", "robot.drive.wheels",
    "robot.drive.azimuths_deg[1]", "robot.motor.inductance", "robot.friction.smoothing_velocity",
    "robot.sensors.encoder_counts_per_rev", "initial_state.phi_deg", "initial_state.tilt_deg",
    "initial_state.tilt_direction_deg", "initial_state.nope", "disturbances[0].start",
    "disturbances[0].force[2]", "disturbances[99].start", "controller.params.pi_gains",
    "controller.params.Q[0]", "controller.params.R", "sample_time", "duration",
    "simulation.torque_limit", "simulation.fall_tilt_deg", "robot", "", "a..b", "robot.body",
    "robot.body.inertia[99999999999999999999999]", "x" * 2000,
]
_DISTRIBUTIONS: list[Any] = [
    {"uniform": [0.5, 2.0]}, {"uniform": [1e-7, 0.01]}, {"uniform": [2.0, 0.5]},
    {"uniform": [-1e300, 1e300]}, {"normal": [1.0, 0.1]}, {"normal": [0.01, -1]},
    {"percent": 30}, {"percent": 100}, {"percent": 30, "independent": True},
    {"choice": [1e-7, 1e-300]}, {"choice": []}, {"choice": [1, "a"]}, {"grid": [0.1, 1.0, 3]},
    {"grid": [0.1, 1.0, 10**9]}, {"grid": [1, 1, 1]}, {"grid": [0, 1, 2.5]}, {"uniform": 3},
    {"uniform": [0, 1], "normal": [0, 1]}, {}, None, "uniform", [1, 2],
    {"choice": [[1, 2, 3], [4, 5]]}, {"uniform": [_BIG_INT, _BIG_INT + 1]},
]

TEXT_CATEGORIES = ("binary", "non_utf8", "control_char", "truncate", "alias_bomb", "nesting",
                   "duplicate_key", "tag", "huge_file", "not_a_mapping", "bom_crlf")
DATA_CATEGORIES = ("bad_number", "bad_other", "delete", "extra_key", "list_length",
                   "exp_float", "long_name", "alias_ok", "multi", "scale")
SWEEP_CATEGORIES = ("sweep_vary", "sweep_set")


@dataclass(frozen=True)
class Case:
    """One generated file."""

    seed: int
    kind: str
    base: str
    category: str
    content: bytes
    load_path: str | None = None  # load this (missing) path instead of the file


class _ExpText(str):
    """A number written the YAML 1.2 way (1e-3, 2.5E4), dumped as a plain scalar."""


class _Dumper(yaml.SafeDumper):
    pass


def _represent_exp(dumper: yaml.SafeDumper, value: _ExpText) -> yaml.ScalarNode:
    # the tag the YAML 1.1 resolver gives the text, so that the emitter writes it plain
    tag = dumper.resolve(yaml.ScalarNode, str(value), (True, False))
    return dumper.represent_scalar(tag, str(value))


_Dumper.add_representer(_ExpText, _represent_exp)


def _dump(data: Any) -> str:
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, allow_unicode=True, width=1000)


def _slots(node: Any, out: list[tuple[Any, Any]]) -> list[tuple[Any, Any]]:
    """Every (container, key) of a parsed document."""
    if isinstance(node, dict):
        for k in list(node):
            out.append((node, k))
            _slots(node[k], out)
    elif isinstance(node, list):
        for i in range(len(node)):
            out.append((node, i))
            _slots(node[i], out)
    return out


def _exp_text(rng: random.Random, v: float) -> str:
    if v == 0:
        return rng.choice(["0e0", "0E+0", "0.0e-0"])
    e = math.floor(math.log10(abs(v)))
    m = v / 10**e
    mant = f"{m:.12g}" if rng.random() < 0.5 else f"{m:.12g}".rstrip("0").rstrip(".")
    return f"{mant}{rng.choice('eE')}{rng.choice(['', '+']) if e >= 0 else ''}{e}"


def _to_exp(rng: random.Random, node: Any) -> Any:
    if isinstance(node, dict):
        return {k: _to_exp(rng, v) for k, v in node.items()}
    if isinstance(node, list):
        return [_to_exp(rng, v) for v in node]
    if isinstance(node, float) and math.isfinite(node) and rng.random() < 0.7:
        return _ExpText(_exp_text(rng, node))
    return node


def _nested(rng: random.Random) -> str:
    depth = rng.choice([20, 48, 49, 51, 60, 200, 3000, 100_000])
    if rng.random() < 0.5:
        return "[" * depth + "1" + "]" * depth
    return "{a: " * depth + "1" + "}" * depth


def _bomb(rng: random.Random) -> str:
    width, levels = rng.choice([(9, 9), (10, 6), (3, 30), (2, 40), (50, 3)])
    lines = [f"lol0: &lol0 [{', '.join(['lol'] * width)}]"]
    for i in range(1, levels):
        lines.append(f"lol{i}: &lol{i} [{', '.join([f'*lol{i - 1}'] * width)}]")
    return "\n".join(lines) + "\n"


def _with_value(rng: random.Random, lines: list[str], value_lines: list[int],
                value: str) -> bytes:
    """The text with the value of a random ``key: value`` line replaced (or a line added)."""
    if value_lines:
        i = rng.choice(value_lines)
        lines[i] = f"{lines[i].split(': ')[0]}: {value}\n"
    else:
        lines.append(f"x: {value}\n")
    return "".join(lines).encode("utf-8")


def _text_mutation(rng: random.Random, category: str, text: str) -> bytes:
    raw = text.encode("utf-8")
    lines = text.splitlines(keepends=True)
    value_lines = [i for i, ln in enumerate(lines)
                   if ": " in ln and not ln.lstrip().startswith("#")]
    if category == "binary":
        n = rng.choice([1, 10, 1000, 100_000])
        blob = rng.randbytes(n)
        return blob if rng.random() < 0.5 else raw[: rng.randrange(len(raw))] + blob
    if category == "non_utf8":
        pos = rng.randrange(len(raw))
        bad = rng.choice([b"\xff", b"\xe9", b"\xc3\x28", b"\xed\xa0\x80", b"\xfe\xff"])
        return raw[:pos] + bad + raw[pos:] if rng.random() < 0.7 else text.encode("utf-16")
    if category == "control_char":
        pos = rng.randrange(len(text))
        ch = chr(rng.choice([1, 7, 8, 0x1B, 0x7F, 0xFFFE, 0x9F]))
        return (text[:pos] + ch + text[pos:]).encode("utf-8", "surrogatepass")
    if category == "truncate":
        return raw[: rng.randrange(len(raw))]
    if category == "alias_bomb":
        bomb = _bomb(rng)
        if value_lines and rng.random() < 0.5:
            i = rng.choice(value_lines)
            key = lines[i].split(": ")[0]
            last = bomb.splitlines()[-1].split(":")[0]
            lines[i] = f"{key}: *{last}\n"
            return (bomb + "".join(lines)).encode("utf-8")
        return (text + bomb).encode("utf-8")
    if category == "nesting":
        return _with_value(rng, lines, value_lines, _nested(rng))
    if category == "duplicate_key":
        if value_lines:
            i = rng.choice(value_lines)
            lines.insert(rng.randrange(i, len(lines)) + 1 if rng.random() < 0.5 else i, lines[i])
            return "".join(lines).encode("utf-8")
        return (text + text).encode("utf-8")
    if category == "tag":
        return _with_value(rng, lines, value_lines, rng.choice(_TAGS))
    if category == "huge_file":
        return raw + b"# " + b"x" * (1 << 20) + b"\n"
    if category == "not_a_mapping":
        return rng.choice([b"", b"\n", b"- a\n- b\n", b"42\n", b"null\n", b"'text'\n",
                           b"---\n...\n", b"[1, 2\n", b"a: 1\n---\nb: 2\n", b"{a: 1}}\n"])
    # bom_crlf: valid text in another dress; must load as the original does
    return b"\xef\xbb\xbf" + text.replace("\n", "\r\n").encode("utf-8")


def _bad_value(rng: random.Random) -> Any:
    return rng.choice(_BAD_NUMBERS) if rng.random() < 0.6 else copy.deepcopy(
        rng.choice(_BAD_OTHER))


def _data_mutation(rng: random.Random, category: str, kind: str, data: Any) -> Any:
    slots = _slots(data, [])
    if category == "exp_float":
        return _to_exp(rng, data)
    if category == "multi":
        for _ in range(rng.randint(2, 6)):
            data = _data_mutation(rng, rng.choice(("bad_number", "bad_other", "delete",
                                                   "extra_key", "list_length")), kind, data)
        return data
    if category == "long_name":
        target = {"robot": "name", "scenario": "robot", "sweep": "scenario"}[kind]
        if isinstance(data, dict):
            data[target] = rng.choice(["x" * 5000, "/" + "d" * 300 + "/r.yaml",
                                       "a/" * 3000 + "r.yaml", "nul\x00byte", "../" * 50,
                                       "pham-ball-segwy", "pham-balanse", "pham-robustnes"])
        return data
    if category == "alias_ok":
        # the same list or mapping in two places: the dumper writes an anchor and an alias
        shared = [(c, k) for c, k in slots if isinstance(c[k], list | dict)]
        if len(shared) >= 2:
            (c1, k1), (c2, k2) = rng.sample(shared, 2)
            c2[k2] = c1[k1]
        return data
    if not slots:
        return data
    container, key = rng.choice(slots)
    if category == "scale":
        # a valid but extreme robot or scenario: numbers scaled by up to 1e8 either way
        numeric = [(c, k) for c, k in slots
                   if isinstance(c[k], int | float) and not isinstance(c[k], bool)]
        for c, k in rng.sample(numeric, min(len(numeric), rng.randint(1, 3))):
            c[k] = c[k] * 10 ** rng.uniform(-8, 8) if c[k] else rng.choice([1e-6, 1e6])
    elif category == "bad_number":
        container[key] = rng.choice(_BAD_NUMBERS)
    elif category == "bad_other":
        container[key] = copy.deepcopy(rng.choice(_BAD_OTHER))
    elif category == "delete":
        del container[key]
    elif category == "extra_key":
        target = container if isinstance(container, dict) else data
        if isinstance(target, dict):
            target[rng.choice(_KEYS)] = _bad_value(rng)
    elif category == "list_length":
        value = container[key]
        if isinstance(value, list) and value and rng.random() < 0.5:
            value.pop(rng.randrange(len(value)))
        elif isinstance(value, list):
            value.append(rng.choice([0.0, 1.0, -1.0, "x"]))
        else:
            container[key] = [value] * rng.randint(0, 5)
    return data


def _sweep_mutation(rng: random.Random, category: str, data: dict[str, Any]) -> dict[str, Any]:
    if category == "sweep_vary":
        vary = data.setdefault("vary", {}) if isinstance(data.get("vary"), dict) else {}
        data["vary"] = vary
        for _ in range(rng.randint(1, 3)):
            vary[rng.choice(_VARY_PATHS)] = copy.deepcopy(rng.choice(_DISTRIBUTIONS))
    else:
        s = data.setdefault("set", {}) if isinstance(data.get("set"), dict) else {}
        data["set"] = s
        s[rng.choice(_VARY_PATHS)] = _bad_value(rng)
    return data


def make_case(seed: int, kind: str | None = None, *, cheap: bool = False) -> Case:
    """The generated file of a seed (the same seed gives the same file); ``cheap``: mutate
    the built-in files with tiny durations and few runs (:func:`_cheapen`), for the CLI."""
    rng = random.Random(seed)
    kind = kind or rng.choice(KINDS)
    base, text = rng.choice(_cheap_bases()[kind] if cheap else BASES[kind])
    categories = TEXT_CATEGORIES + DATA_CATEGORIES + (SWEEP_CATEGORIES if kind == "sweep"
                                                      else ())
    category = rng.choice(categories)
    if category in TEXT_CATEGORIES:
        return Case(seed, kind, base, category, _text_mutation(rng, category, text))
    data = yaml.safe_load(text)
    if category in SWEEP_CATEGORIES:
        data = _sweep_mutation(rng, category, data)
    else:
        data = _data_mutation(rng, category, kind, data)
    body = _dump(_cheapen(data, kind) if cheap else data)
    load_path = None
    if category == "long_name" and rng.random() < 0.3:
        load_path = rng.choice(["x" * 5000, "/" + "d" * 300 + "/f.yaml", "n\x00ul",
                                "".join(rng.choices(string.ascii_letters, k=300)) + ".yaml"])
    return Case(seed, kind, base, category, body.encode("utf-8"), load_path)


def _write(case: Case, folder: Path) -> Path:
    path = folder / f"case-{case.seed}-{case.kind}.yaml"
    path.write_bytes(case.content)
    return path


def check_message(msg: str, must_name: str, case: Case) -> None:
    """One line, under MAX_LINE characters with the CLI's prefix, naming ``must_name``."""
    line = f"ballbot: error: {msg}"
    assert "\n" not in msg and "\r" not in msg, f"{case}: message spans lines: {msg!r}"
    assert len(line) < MAX_LINE, f"{case.seed} {case.category}: {len(line)} chars: {line}"
    assert must_name in msg, f"{case.seed} {case.category}: does not name {must_name!r}: {msg}"


def check_load(case: Case, folder: Path) -> str:
    """Load a case in process; 'ok' or 'error'. Anything but BallbotInputError fails."""
    path = _write(case, folder)
    target = case.load_path if case.load_path is not None else str(path)
    must_name = short_path(target)[:20] if case.load_path is not None else path.name
    try:
        _LOADERS[case.kind](target)
    except BallbotInputError as exc:
        check_message(str(exc), must_name, case)
        return "error"
    except Exception as exc:
        raise AssertionError(f"seed {case.seed} ({case.kind} {case.base}, {case.category}): "
                             f"{type(exc).__name__} escaped the loader: {exc!s:.300}") from exc
    return "ok"


def _run_loads(seeds: range, tmp_path: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for seed in seeds:
        case = make_case(seed, KINDS[seed % 3])
        outcome = check_load(case, tmp_path)
        counts[f"{case.category}:{outcome}"] = counts.get(f"{case.category}:{outcome}", 0) + 1
    return counts


def _assert_coverage(counts: dict[str, int], n: int) -> None:
    """Every category was generated; most bad files were refused, some mutants loaded."""
    seen = {k.split(":")[0] for k in counts}
    assert seen == set(TEXT_CATEGORIES + DATA_CATEGORIES + SWEEP_CATEGORIES), seen
    errors = sum(v for k, v in counts.items() if k.endswith(":error"))
    assert 0.3 * n < errors < n, counts


def test_generated_files_load_or_fail_one_line(tmp_path):
    n = 360
    counts = _run_loads(range(n), tmp_path)
    _assert_coverage(counts, n)


@pytest.mark.slow
def test_generated_files_load_or_fail_one_line_many(tmp_path):
    n = 12_000
    counts = _run_loads(range(10_000, 10_000 + n), tmp_path)
    _assert_coverage(counts, n)


# --------------------------------------------------------------------------- through the CLI
def _number_or_none(value: Any) -> float | None:
    if isinstance(value, int | float) and not isinstance(value, bool) and 0 < value < 1e300:
        return float(value)
    return None


def _cheapen(data: Any, kind: str) -> Any:
    """Make a (possibly mutated) file cheap to run: at most a few samples of the shortest
    sample time (and 0.06 s), two runs per controller, grids of two points."""
    if not isinstance(data, dict):
        return data
    holders = [data]
    if kind == "sweep":
        if isinstance(data.get("scenario"), dict):
            holders.append(data["scenario"])
        if isinstance(data.get("controllers"), list):
            holders += [c for c in data["controllers"] if isinstance(c, dict)]
        data.setdefault("duration", 0.02)
    dts = [dt for d in holders if (dt := _number_or_none(d.get("sample_time"))) is not None]
    shortest = min(dts, default=0.015)
    for d in holders[:2]:
        dur = _number_or_none(d.get("duration"))
        # a run the size limit would refuse is left as it is: its refusal is tested too
        if dur is not None and dur / shortest <= MAX_SAMPLES:
            d["duration"] = min(dur, 0.06, 4 * shortest)
    if kind == "sweep":
        if isinstance(data.get("runs"), int) and not isinstance(data.get("runs"), bool):
            data["runs"] = min(data["runs"], 2)
        vary = data.get("vary") if isinstance(data.get("vary"), dict) else {}
        grids = [s["grid"] for s in vary.values() if isinstance(s, dict)
                 and isinstance(s.get("grid"), list) and len(s["grid"]) == 3]
        for g in grids:
            if isinstance(g[2], int) and not isinstance(g[2], bool) and g[2] > 2:
                g[2] = 2
        if grids:
            data["runs"] = 2 ** len(grids)
    return data


@functools.cache
def _cheap_bases() -> dict[str, list[tuple[str, str]]]:
    return {kind: [(name, _dump(_cheapen(yaml.safe_load(text), kind))) for name, text in items]
            for kind, items in BASES.items()}


def check_cli(case: Case, folder: Path, capsys) -> int:
    path = _write(case, folder)
    target = case.load_path if case.load_path is not None else str(path)
    out_dir = folder / f"out-{case.seed}"
    if case.kind == "robot":
        argvs = [["show", target], ["design", target]]
    elif case.kind == "scenario":
        argvs = [["simulate", target, "--out", str(out_dir), "--no-plots", "--format", "json"]]
    else:
        argvs = [["sweep", target, "--out", str(out_dir), "--workers", "1", "--quiet",
                  "--no-plots", "--backend", "reference"]]
    code = 0
    for argv in argvs:
        code = main(argv)
        out, err = capsys.readouterr()
        where = f"seed {case.seed} ({case.kind} {case.base}, {case.category}) {argv[0]}"
        assert "Traceback" not in out + err, f"{where}: {err[-2000:]}"
        assert code in (0, 1, 2), f"{where}: exit {code}: {err[-600:]}"
        if code == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and len(lines[0]) < MAX_LINE, f"{where}: {err!r:.1000}"
        if code == 1:
            summary = json.loads((out_dir / "summary.json").read_text())
            assert summary["status"] in ("fell", "diverged", "failed"), f"{where}: {summary}"
        if code == 2:
            break
    return code


def _run_cli(seeds: range, tmp_path: Path, capsys) -> dict[int, int]:
    codes: dict[int, int] = {}
    for seed in seeds:
        code = check_cli(make_case(seed, KINDS[seed % 3], cheap=True), tmp_path, capsys)
        codes[code] = codes.get(code, 0) + 1
    return codes


def test_generated_files_through_cli(tmp_path, capsys):
    codes = _run_cli(range(30), tmp_path, capsys)
    assert codes.get(2, 0) > 0 and codes.get(0, 0) > 0, codes


@pytest.mark.slow
def test_generated_files_through_cli_many(tmp_path, capsys):
    codes = _run_cli(range(50_000, 50_400), tmp_path, capsys)
    assert codes.get(2, 0) > 0 and codes.get(0, 0) > 0, codes
