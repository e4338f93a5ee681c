"""Shared fixtures."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pytest

from ballbot.robotfile import builtin_robot_names, load_robot


@pytest.fixture(params=builtin_robot_names())
def builtin_robot(request):
    """Each built-in robot in turn."""
    return load_robot(request.param)


@pytest.fixture
def pham():
    """Pham et al.'s ball segway (Table 1)."""
    return load_robot("pham-ball-segway")


@pytest.fixture
def module_from_text(tmp_path) -> Callable[[str, str], ModuleType]:
    """Load Python text as a module: a printed law's text, or a law file with one line changed.

    Returns
    -------
    load : callable
        ``load(name, text)`` writes ``tmp_path / f"{name}.py"`` (utf-8) and returns it loaded as
        module ``name`` (not entered in ``sys.modules``).
    """

    def load(name: str, text: str) -> ModuleType:
        path = tmp_path / f"{name}.py"
        path.write_text(text, encoding="utf-8")
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module

    return load


@pytest.fixture
def changed_module(module_from_text) -> Callable[[ModuleType, str, str, str], ModuleType]:
    """A copy of a module with one piece of its source changed: a law file with one line changed,
    for a perturbation test (change the law's definition, see every target change).

    Returns
    -------
    change : callable
        ``change(module, old, new, name)``: the source file of ``module`` with ``old`` (which must
        occur exactly once) replaced by ``new``, loaded as module ``name``.
    """

    def change(module: ModuleType, old: str, new: str, name: str) -> ModuleType:
        text = Path(module.__file__).read_text(encoding="utf-8")
        assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times in {module.__file__}"
        return module_from_text(name, text.replace(old, new))

    return change
