"""The package's import graph: no cycles, and lower layers never import higher ones.

Every ``import`` in every module counts, lazy ones (inside functions) included: a cycle closed
by a lazy import is still a tangle a reader must hold in mind. The graph is read with ``ast``
from the source, so the test needs nothing imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "ballbot"

# module prefix -> prefixes it must never import (its layer is below theirs)
FORBIDDEN = {
    "ballbot.core": ("ballbot.",),  # below everything: only the standard library and NumPy
    "ballbot.law": ("ballbot.controllers", "ballbot.models", "ballbot.simulation",
                    "ballbot.fastsim", "ballbot.scenarios", "ballbot.cli"),
    "ballbot.models": ("ballbot.controllers", "ballbot.analysis", "ballbot.simulation",
                       "ballbot.fastsim", "ballbot.sweep", "ballbot.scenarios",
                       "ballbot.report", "ballbot.plotting", "ballbot.cli"),
    "ballbot.controllers": ("ballbot.simulation", "ballbot.fastsim", "ballbot.sweep",
                            "ballbot.scenarios", "ballbot.report", "ballbot.plotting",
                            "ballbot.runner", "ballbot.cli"),
    "ballbot.simulation": ("ballbot.fastsim", "ballbot.sweep", "ballbot.scenarios",
                           "ballbot.report", "ballbot.plotting", "ballbot.runner",
                           "ballbot.cli"),
    "ballbot.simulation.result": ("ballbot.metrics", "ballbot.resultfiles"),
}


def _modules() -> dict[str, Path]:
    mods = {}
    for f in (SRC / PACKAGE).rglob("*.py"):
        parts = list(f.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = f
    return mods


def _graph() -> dict[str, set[str]]:
    mods = _modules()

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in mods}
    for m, f in mods.items():
        is_pkg = f.name == "__init__.py"
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"), str(f))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = m.split(".") if is_pkg else m.split(".")[:-1]
                    anchor = anchor[: len(anchor) - (node.level - 1)]
                    base = ".".join(anchor + ([base] if base else []))
                targets = [base] + [f"{base}.{a.name}" for a in node.names]
            for t in targets:
                if t.split(".")[0] != PACKAGE:
                    continue
                r = resolve(t)
                if r and r != m:
                    graph[m].add(r)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.append(x)
                    if x == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def test_no_import_cycles():
    cycles = _cycles(_graph())
    assert not cycles, "import cycles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_the_cycle_finder_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_lower_layers_never_import_higher_ones():
    graph = _graph()
    bad = []
    for module, imports in graph.items():
        for prefix, forbidden in FORBIDDEN.items():
            if module != prefix and not module.startswith(prefix + "."):
                continue
            for target in imports:
                if any(target == f.rstrip(".") or target.startswith(f if f.endswith(".")
                                                                     else f + ".")
                       or target == f for f in forbidden) and not target.startswith(prefix):
                    bad.append(f"{module} imports {target}")
    assert not bad, "; ".join(sorted(bad))
