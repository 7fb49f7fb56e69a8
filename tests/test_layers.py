"""The import layers of docs/architecture.md, checked from the code itself (ast, no imports).

Each folder of ``fpfm_cli`` is one layer; a module may import (at run time: ``if
TYPE_CHECKING:`` blocks are annotations only) from its own folder and the folders below it in
``LAYERS``; ``sim/`` and ``control/`` never import each other and share only
``interfaces.py``; matplotlib is imported only in ``report/``; importing ``fpfm_cli.config``
never loads numba.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fpfm_cli"

# bottom to top: a layer imports only from the layers before it (and itself)
LAYERS = (
    "runtime",  # kernels, files, errors and signals, provenance, optional extras
    "interfaces",  # Observation and Command: the seam between sim/ and control/
    "config",  # the schema: pydantic models only
    "sim",  # the world: geometry, LiDAR, unicycle, contact, comms, the step loop
    "control",  # perception, Eqs. (1)-(4), the FIS
    "experiment",  # names -> files, loading, checks, limits, the scene, the controller registry
    "results",  # the results folder's format: traces, statistics, summary.json, store
    "runs",  # seeded runs: jobs, simulation, engines (inline, pool, Dask)
    "analysis",  # numbers over runs: intervals, tests, Tables 1-2, compare's measures
    "report",  # rendering: markdown, report.md, figures, animation
    "studies",  # use-cases: run, compare, sweep, tune, replay (they publish what report/ renders)
    "ros",  # ROS 2 bags: export and scoring
    "cli",  # the typer app and fpfm_cli.api: parse, call, print
)
RANK = {name: rank for rank, name in enumerate(LAYERS)}
APART = {frozenset({"sim", "control"})}  # same rank in spirit: never import each other
TOP_LEVEL = {
    "": "runtime",
    "interfaces": "interfaces",
    "data": "runtime",
    "__main__": "cli",
    "api": "cli",
}
MOUNTS = {  # the app mounts the command groups
    "app": {"study", "fis", "media", "robustness", "tune", "ros2", "worlds", "common"},
    "__main__": {"app"},
}


def _module(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> str:
    """The layer of a module: its folder, or TOP_LEVEL's entry for the package's own modules."""
    if module in TOP_LEVEL:
        return TOP_LEVEL[module]
    folder = module.split(".")[0]
    assert folder in RANK, f"fpfm_cli.{module} is in no layer of tests/test_layers.py"
    return folder


def _type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(tree: ast.AST) -> list[str]:
    """Every module imported at run time (top level or inside functions)."""
    found: list[str] = []
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _type_checking(node):
            stack.extend(node.orelse)
            continue
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append(node.module)
            found += [f"{node.module}.{alias.name}" for alias in node.names]
        stack.extend(ast.iter_child_nodes(node))
    return found


def _graph() -> dict[str, set[str]]:
    graph = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        graph[_module(path)] = set(_imports(ast.parse(path.read_text(encoding="utf-8"))))
    return graph


GRAPH = _graph()
MODULES = set(GRAPH)


def _internal(name: str) -> str | None:
    """``fpfm_cli.a.b.NAME`` -> the module ``a.b`` it comes from (None outside fpfm_cli)."""
    if name != "fpfm_cli" and not name.startswith("fpfm_cli."):
        return None
    dotted = name.removeprefix("fpfm_cli").removeprefix(".")
    while dotted and dotted not in MODULES:
        dotted = dotted.rpartition(".")[0]
    return dotted


def test_every_module_has_a_layer() -> None:
    for module in MODULES:
        _layer(module)


def test_every_folder_is_a_layer() -> None:
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != "__pycache__"}
    assert folders - {"data"} == set(LAYERS) - {"interfaces"}


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module: str) -> None:
    layer = _layer(module)
    for name in GRAPH[module]:
        target = _internal(name)
        if target is None or target == module or target == "":
            continue
        target_layer = _layer(target)
        if layer == "cli" and target_layer == "cli":
            if target == "cli":  # the folder itself (``from fpfm_cli.cli import media``)
                continue
            mounted = MOUNTS.get(module.removeprefix("cli."), {"common"})
            assert target.removeprefix("cli.") in mounted, f"{module} imports {target}"
            continue
        where = f"fpfm_cli.{module} ({layer}) imports fpfm_cli.{target} ({target_layer})"
        assert frozenset({layer, target_layer}) not in APART, where
        assert RANK[target_layer] <= RANK[layer], where


def test_matplotlib_only_in_report() -> None:
    for module, names in GRAPH.items():
        if any(n == "matplotlib" or n.startswith("matplotlib.") for n in names):
            assert _layer(module) == "report", f"fpfm_cli.{module} imports matplotlib"


def test_config_imports_nothing_else_of_fpfm() -> None:
    for module, names in GRAPH.items():
        if _layer(module) == "config":
            others = {_internal(n) for n in names} - {None, ""}
            others = {m for m in others if m is not None and _layer(m) != "config"}
            assert not others, f"fpfm_cli.{module} imports {others}"


def test_import_config_loads_no_numba() -> None:
    code = (
        "import sys, fpfm_cli.config; "
        "print(sorted(m for m in sys.modules if m.startswith(('numba', 'fpfm_cli.'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = ast.literal_eval(out.stdout)
    assert not [m for m in loaded if m.startswith("numba")]
    assert all(m.startswith("fpfm_cli.config") for m in loaded), loaded


def test_the_tests_mirror_the_layers() -> None:
    tests = Path(__file__).resolve().parent
    folders = {
        p.name for p in tests.iterdir() if p.is_dir() and p.name not in ("data", "__pycache__")
    }
    assert folders <= set(LAYERS) - {"interfaces"}, folders - set(LAYERS)
    top = {p.name for p in tests.glob("test_*.py")}
    assert top == {"test_layers.py", "test_packaging.py", "test_reference_trace.py"}, top
