"""The house in layers (issue 19): no import cycle between the packages of openral_cfg,
and the safety kernel's decision readable with a handful of modules."""

from __future__ import annotations

import grimp
import pytest

ROOT = "openral_cfg"


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return grimp.build_graph(ROOT)


def _package(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2])


def _cycles(edges: dict[str, set[str]]) -> list[str]:
    """Every pair of packages that reach each other through imports (any chain length)."""
    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for nxt in edges.get(todo.pop(), ()):
                if nxt not in seen:
                    seen.add(nxt)
                    todo.append(nxt)
        return seen

    closure = {a: reach(a) for a in edges}
    return sorted(f"{a} <-> {b}" for a in edges for b in closure[a]
                  if a < b and a in closure.get(b, set()))


def test_cycle_finder_finds_a_cycle_of_three() -> None:
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [
        "a <-> b", "a <-> c", "b <-> c"]


def test_no_import_cycle_between_packages(graph: grimp.ImportGraph) -> None:
    edges: dict[str, set[str]] = {}
    for module in graph.modules:
        for imported in graph.find_modules_directly_imported_by(module):
            a, b = _package(module), _package(imported)
            if a != b and ROOT not in (a, b):
                edges.setdefault(a, set()).add(b)
    assert _cycles(edges) == []


def test_the_kernels_decision_imports_at_most_ten_project_modules(
        graph: grimp.ImportGraph) -> None:
    upstream = graph.find_upstream_modules("openral_cfg.safety.decide")
    assert len(upstream) <= 10, sorted(upstream)
    assert not {m for m in upstream
                if m.startswith(("openral_cfg.runtime", "openral_cfg.sim",
                                 "openral_cfg.transport", "openral_cfg.compiler"))}


def test_ports_do_not_load_the_compiler_front_end(graph: grimp.ImportGraph) -> None:
    # runtime.ports once pulled in yaml, the description loader and compiler.overrides.
    upstream = graph.find_upstream_modules("openral_cfg.runtime.ports")
    assert not {"openral_cfg.description.loader", "openral_cfg.compiler.overrides",
                "openral_cfg.compiler.graph"} & upstream
