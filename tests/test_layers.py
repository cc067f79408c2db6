"""The package's layers: no import points upward, and the module graph has no cycle.

Every ``import`` of a ``cpartnr`` module counts, wherever it stands: at module level,
inside a function (a lazy import) or under ``if TYPE_CHECKING``; so does a string literal
that names one (``importlib.import_module("cpartnr.x")``, a lazy ``"cpartnr.x:attr"``).
docs/architecture.md says why the layers are in this order.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Iterator
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "cpartnr"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("jsontypes",),
    ("errors",),
    ("paths", "io", "plugins"),
    ("scene",),
    ("tasks",),
    ("protocol",),
    ("rules",),
    ("llm",),
    ("planning",),
    ("sim",),
    ("agents",),
    ("runner",),
    ("testing",),
    ("view",),
    ("report", "web"),
    ("env", "bench", "api"),
    ("cli",),
    ("__init__", "__main__"),
)
"""Lowest first. A module may import its own package and any package of a lower layer;
packages that share a layer do not import each other."""

_NAMED = re.compile(r"cpartnr(?:\.\w+)+(?::\w+)?")

RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def module_name(path: Path) -> str:
    """``cpartnr/sim/engine.py`` -> ``cpartnr.sim.engine`` (a package is its ``__init__``)."""
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def top(module: str) -> str:
    """The first-level name under ``cpartnr`` (``cpartnr`` itself is ``__init__``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def imports(path: Path, module: str | None = None) -> Iterator[str]:
    """Every ``cpartnr`` module the file imports, lazily or not (``module``: its name)."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = (module or module_name(path)).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            if _NAMED.fullmatch(node.value):
                yield node.value.split(":")[0]
        elif isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names if alias.name.startswith("cpartnr"))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package[: len(package) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            if not base.startswith("cpartnr"):
                continue
            yield base
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                if _is_module(candidate):
                    yield candidate


def _is_module(name: str) -> bool:
    rel = Path(*name.split(".")[1:])
    return (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file()


def graph() -> dict[str, set[str]]:
    """Module -> the modules it imports."""
    out: dict[str, set[str]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name = module_name(path)
        out[name] = {m for m in imports(path) if _is_module(m) and m != name}
    return out


def test_every_package_has_a_layer() -> None:
    names = {top(module) for module in graph()}
    assert names - RANK.keys() == set(), "add the new package to LAYERS"


PLUGINS = {("cpartnr.agents.registry", "cpartnr.web.agent")}
"""Kinds the registry names by string above its layer, imported only when one is made (like
an installed package's entry point): the ``browser`` kind needs the web server."""


def test_no_import_points_upward() -> None:
    upward = []
    for module, targets in graph().items():
        for target in targets:
            a, b = top(module), top(target)
            if (module, target) in PLUGINS:
                continue
            if a != b and RANK.get(b, -1) >= RANK.get(a, -1):
                upward.append(f"{module} -> {target}")
    assert upward == []


def test_the_module_graph_has_no_cycle() -> None:
    edges = graph()
    # A package's __init__ re-exporting its own submodules is not a dependency of theirs.
    for module, targets in edges.items():
        edges[module] = {
            t for t in targets if not module.startswith(t + ".") and (module, t) not in PLUGINS
        }
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                cycles.append([*stack[stack.index(nxt) :], nxt])
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for module in sorted(edges):
        if module not in state:
            visit(module, [])
    assert cycles == []


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from cpartnr.sim import engine\n", {"cpartnr.sim", "cpartnr.sim.engine"}),
        ("def f():\n    import cpartnr.report\n", {"cpartnr.report"}),
        ("if TYPE_CHECKING:\n    from cpartnr.llm.client import X\n", {"cpartnr.llm.client"}),
        ("from . import channel\n", {"cpartnr.sim", "cpartnr.sim.channel"}),
        ("importlib.import_module('cpartnr.planning')\n", {"cpartnr.planning"}),
        ("register('x', 'cpartnr.agents.llm.agent:make')\n", {"cpartnr.agents.llm.agent"}),
    ],
)
def test_the_walker_sees_every_kind_of_import(
    source: str, expected: set[str], tmp_path: Path
) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(source, encoding="utf-8")
    assert set(imports(probe, "cpartnr.sim.probe")) == expected
