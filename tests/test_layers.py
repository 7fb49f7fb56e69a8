"""The import layers of docs/architecture.md, checked from the code itself (ast, no imports).

A module may import (at run time: ``if TYPE_CHECKING:`` blocks are annotations only) from its
own layer and the layers listed for it; sim/ and control/ share only ``interfaces``;
matplotlib is imported only in analysis/; importing ``fpfm_cli.config`` never loads numba.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "fpfm_cli"

# layer -> its modules, by dotted prefix under fpfm_cli ("" is the package itself)
MODULES_OF = {
    "base": ("", "errors", "io", "optional", "arithmetic", "interfaces", "data", "provenance",
             "kernels"),
    "kernel_build": ("kernel_build",),
    "config": ("config",),
    "catalog": ("catalog", "limits", "schema_doc"),
    "sim": ("sim",),
    "control": ("control",),
    "scene": ("scene",),
    "controllers": ("controllers",),
    "loading": ("loading",),
    "trace": ("trace",),
    "analysis": ("analysis",),
    "runner": ("runner",),
    "studies": ("stored_run", "replay", "sweep", "outputs", "store", "ros", "cluster", "tune"),
    "cli_core": ("cli_core",),
    "commands": ("cli", "study_cli", "fis_cli", "media_cli", "tune_cli", "__main__"),
}  # fmt: skip
# layer -> the layers it may import from (besides itself)
BELOW = {
    "base": (),
    "config": (),
    "catalog": ("base", "config"),
    "sim": ("base",),
    "control": ("base", "config"),
    "kernel_build": ("base", "sim", "control"),  # run as a program by kernels, never imported
    "scene": ("base", "config", "sim"),
    "controllers": ("base", "config", "control", "trace"),
    "loading": ("base", "config", "catalog", "sim", "scene", "controllers"),
    "trace": ("base",),
    "analysis": ("base", "config", "trace"),
    "runner": ("base", "config", "catalog", "sim", "control", "scene", "controllers", "loading",
               "trace", "analysis"),
    "studies": ("base", "config", "catalog", "sim", "control", "scene", "controllers", "loading",
                "trace", "analysis", "runner"),
    "cli_core": ("base", "config", "catalog", "controllers", "loading", "runner"),
    "commands": ("base", "config", "catalog", "sim", "control", "scene", "controllers",
                 "loading", "trace", "analysis", "runner", "studies", "cli_core"),
}  # fmt: skip
MOUNTS = {
    "cli": {"study_cli", "fis_cli", "media_cli", "tune_cli"},
    "__main__": {"cli"},
}  # the app's parts


def _module(path: Path) -> str:
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> str:
    """The layer of a module (``""`` is the package itself); longest prefix wins."""
    best, length = None, -1
    for name, prefixes in MODULES_OF.items():
        for prefix in prefixes:
            hit = module == prefix or (prefix != "" and module.startswith(prefix + "."))
            if hit and len(prefix) > length:
                best, length = name, len(prefix)
    assert best is not None, f"fpfm_cli.{module} is in no layer of tests/test_layers.py"
    return best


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


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down(module: str) -> None:
    layer = _layer(module)
    allowed = {layer, *BELOW[layer]}
    for name in GRAPH[module]:
        target = _internal(name)
        if target is None or target == module:
            continue
        target_layer = _layer(target)
        if layer == "commands" and target_layer == "commands":
            assert target in MOUNTS.get(module, set()), (
                f"{module} imports the command group {target}"
            )
            continue
        assert target_layer in allowed, (
            f"fpfm_cli.{module} ({layer}) imports fpfm_cli.{target} ({target_layer})"
        )


def test_matplotlib_only_in_analysis() -> None:
    for module, names in GRAPH.items():
        if any(n == "matplotlib" or n.startswith("matplotlib.") for n in names):
            assert _layer(module) == "analysis", f"fpfm_cli.{module} imports matplotlib"


def test_config_imports_nothing_else_of_fpfm() -> None:
    for module, names in GRAPH.items():
        if _layer(module) == "config":
            others = (
                {_internal(n) for n in names}
                - {None}
                - {m for m in MODULES if _layer(m) == "config"}
            )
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
