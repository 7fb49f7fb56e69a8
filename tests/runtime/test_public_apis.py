"""fpfm uses only the public parts of numba, pandas, pyarrow, click (as typer ships it) and
multiprocessing: no module of fpfm_cli reaches an underscored attribute of a name imported
from them, nor names their private modules or the internals fpfm once patched (checked in
the source, ast and text)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "fpfm_cli"
LIBRARIES = ("numba", "llvmlite", "pandas", "pyarrow", "click", "typer", "multiprocessing")
# names of private parts that fpfm patched or read before: never again, however reached
FORBIDDEN = re.compile(
    r"_textwrap|_processes|_customize_tm_features|_get_host_cpu_features|unserialize"
    r"|\bpycc\b|typer\._click|numba\.core|\bconfig\.[A-Z][A-Z_]*\s*=[^=]"
)
SOURCES = sorted(PACKAGE.rglob("*.py"))


def _library_names(tree: ast.Module) -> set[str]:
    """The local names bound to a module of LIBRARIES or to anything imported from one."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in LIBRARIES:
                    names.add(alias.asname or alias.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in LIBRARIES:
            for alias in node.names:
                assert not alias.name.startswith("_"), f"imports {node.module}.{alias.name}"
                names.add(alias.asname or alias.name)
            assert not any(p.startswith("_") for p in node.module.split(".")), node.module
    return names


def _root(node: ast.expr) -> str | None:
    while isinstance(node, ast.Attribute | ast.Call | ast.Subscript):
        node = node.func if isinstance(node, ast.Call) else node.value
    return node.id if isinstance(node, ast.Name) else None


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_private_attribute_of_a_library(path: Path) -> None:
    source = path.read_text(encoding="utf-8")
    tree = ast.parse(source)
    names = _library_names(tree)
    for node in ast.walk(tree):
        underscored = isinstance(node, ast.Attribute) and re.match("_(?!_)", node.attr)
        if underscored and _root(node) in names:
            pytest.fail(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
        if isinstance(node, ast.Call) and ast.unparse(node.func) in ("getattr", "setattr"):
            args = node.args
            private = len(args) > 1 and isinstance(args[1], ast.Constant)
            private = private and str(args[1].value).startswith("_")
            if private and _root(args[0]) in names:
                pytest.fail(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    found = [(k + 1, line) for k, line in enumerate(source.splitlines()) if FORBIDDEN.search(line)]
    assert not found, f"{path.name}: {found}"


def test_the_check_sees_what_it_forbids() -> None:
    """The checks above, on the lines fpfm had: each is caught."""
    tree = ast.parse("import numba\nfrom concurrent.futures import ProcessPoolExecutor\n")
    assert _library_names(tree) == {"numba"}  # concurrent.futures: stdlib, not watched
    tree = ast.parse("from numba.core.codegen import AOTCPUCodegen\nAOTCPUCodegen._x = 1\n")
    (attribute,) = [n for n in ast.walk(tree) if isinstance(n, ast.Attribute)]
    assert _root(attribute) in _library_names(tree)
    for line in (
        "processes = list((pool._processes or {}).values())",
        'module = importlib.import_module(base + "._textwrap")',
        "pythonapi.PythonAPI.unserialize = unserialize",
        "from numba.pycc import CC",
        'sys.modules["numba"].config.CACHE_DIR = str(directory)',
    ):
        assert FORBIDDEN.search(line), line
