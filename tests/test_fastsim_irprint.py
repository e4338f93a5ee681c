"""The straight-line model functions lowered to LLVM IR (ballbot.fastsim.irprint) compute bit
for bit what numba computes from the same printed Python function."""

import numpy as np
import pytest

pytest.importorskip("numba")

from ballbot.fastsim import irprint  # noqa: E402
from ballbot.fastsim import model_source as ms  # noqa: E402
from ballbot.fastsim.schedule import rk4_step_source  # noqa: E402
from ballbot.models import threed  # noqa: E402
from ballbot.models.threed import ModelOptions  # noqa: E402

STRUCTURES = [ModelOptions("neglected", True), ModelOptions("free", True),
              ModelOptions("neglected", False)]


def _rhs(options):
    text = ms.model_module_text(options)[1]
    return ms._Rhs(ms._function(text, "rhs"), len(threed.PARAMETER_NAMES))


def _both(printed, name):
    """(the IR version, the numba-compiled Python version) of a printed kernel text."""
    from math import cos, sin, sqrt, tan, tanh  # noqa: F401  (the printed code's names)

    from numba import njit

    def no_cache(**kw):  # exec'd text has no file for numba's cache
        return njit(**{k: v for k, v in kw.items() if k != "cache"})

    ns = {"njit": no_cache, "straight_line": irprint.straight_line, "sin": sin, "cos": cos,
          "tan": tan, "tanh": tanh, "sqrt": sqrt}
    exec(printed, ns)
    source = ns[f"_{name.upper()}_SOURCE"]  # the Python printer's function, as numba gets it
    plain = dict(ns)
    exec(ms.JIT_LINE + "\n" + source, plain)
    return ns[name], plain[name]


def _agree(ir_fn, py_fn, argsets, n_out):
    """Both functions write bitwise the same n_out floats for each argument tuple (the output
    array appended)."""
    for args in argsets:
        a, b = np.full(n_out, np.nan), np.full(n_out, np.nan)
        ir_fn(*args, a)
        py_fn(*args, b)
        assert np.array_equal(a.view(np.int64), b.view(np.int64))


def _inputs(rng, options, n_px):
    x = rng.normal(size=options.n_x) * 0.6
    x[options.n_q:] *= rng.choice([0.01, 0.3, 3.0])  # friction smoothing saturated or not
    T, Q = rng.normal(size=3), rng.normal(size=options.n_q) * 0.1
    p = rng.uniform(0.05, 2.0, size=n_px)
    return x, T, Q, p


@pytest.mark.parametrize("options", STRUCTURES, ids=lambda o: o.key()[:12])
def test_rhs_one_ir_is_bitwise_the_njit_function(options):
    rhs = _rhs(options)
    printed = ms.rhs_one_source(rhs)
    assert "straight_line(" in printed  # the exact mode's rhs_one is lowered to IR
    ir_fn, py_fn = _both(printed, "rhs_one")
    rng = np.random.default_rng(11)
    n_px = rhs.n_p + len(rhs.hoisted)
    _agree(ir_fn, py_fn, (_inputs(rng, options, n_px) for _ in range(300)), options.n_x)


@pytest.mark.slow  # numba compiles the 2600-statement Python step (~5 s) for the comparison
@pytest.mark.parametrize("options", STRUCTURES[:2], ids=lambda o: o.key()[:12])
def test_rk4_step_one_ir_is_bitwise_the_njit_function(options):
    rhs = _rhs(options)
    printed = rk4_step_source(rhs.stmts, rhs.outputs, rhs.unpack, options.n_x, ms.JIT_LINE)
    assert "straight_line(" in printed
    ir_fn, py_fn = _both(printed, "rk4_step_one")
    rng = np.random.default_rng(12)
    n_px = rhs.n_p + len(rhs.hoisted)

    def args():
        for _ in range(300):
            h = rng.uniform(1e-4, 2e-2)
            yield (*_inputs(rng, options, n_px), h, 0.5 * h, h / 6.0)

    _agree(ir_fn, py_fn, args(), options.n_x)


def test_the_fast_math_mode_keeps_the_python_printer():
    """sin_fast & co. are not lowered here: the plain njit function is printed."""
    printed = ms.rhs_one_source(_rhs(ModelOptions()), "fast")
    assert "straight_line(" not in printed and printed.startswith(ms.JIT_LINE)


@pytest.mark.parametrize("source", [
    "def f(x, y):\n    a = x[0] ** 2\n    y[0] = a\n",       # a power
    "def f(x, y):\n    a = 2 * 3\n    y[0] = a + x[0]\n",    # integer arithmetic
    "def f(x, y):\n    a = x[0]\n    y[a] = a\n",            # a computed index
    "def f(x, y):\n    y[0] = b\n",                          # an unknown name
    "def f(x, y):\n    a, b = x[0], x[1]\n    y[0] = a\n",   # a tuple
    "def f(x, y):\n    y[0] = exp(x[0])\n",                  # a call not in MATH
])
def test_constructs_outside_the_subset_are_refused(source):
    with pytest.raises(irprint.Unsupported):
        irprint.check(source, {"x", "y"})
    assert irprint.kernel_text(source, ("x", "y"), "@njit").startswith("@njit\ndef f")


def test_int_constants_and_unary_signs_are_numba_s():
    """An int constant is numba's int64 converted to float64; unary minus keeps -0.0."""
    ir_fn, py_fn = _both(irprint.kernel_text(
        "def g(x, y):\n    a = x[0]\n    b = -a\n    y[0] = 2 * b - 3 / a + (-1) * a\n"
        "    y[1] = +b\n    c = x[1]\n    y[2] = -c\n",
        ("x", "y"), ms.JIT_LINE), "g")
    _agree(ir_fn, py_fn, ((np.array([v, v]),) for v in (0.0, -0.0, 1.5, -7.25, np.inf, 1e-310)),
           3)
