"""The installed package holds every subpackage of the source tree (a non-editable
``pip install .`` ships only the packages listed in pyproject.toml)."""

from __future__ import annotations

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject():
    listed = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]
    )
    found = {
        ".".join(init.parent.relative_to(ROOT).parts)
        for init in (ROOT / "fpfm_cli").rglob("__init__.py")
        if "__pycache__" not in init.parts
    }
    assert found <= listed, f"missing from [tool.setuptools] packages: {sorted(found - listed)}"


def test_runs_write_where_git_ignores_and_commit_nothing_there():
    """Following the README in a clone (fpfm run, fpfm report -> reports/) leaves git status
    clean: reports/ is ignored and holds no tracked file; the example results are docs/results/."""
    import shutil
    import subprocess

    import pytest

    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    git = ["git", "-C", str(ROOT)]
    for path in ("reports/narrow_passage/summary.json", "reports/index.md", "reports/x/runs/a.csv"):
        assert subprocess.run([*git, "check-ignore", "-q", path]).returncode == 0, path
    tracked = subprocess.run([*git, "ls-files", "reports"], capture_output=True, text=True)
    assert tracked.stdout == ""
    example = subprocess.run([*git, "ls-files", "docs/results"], capture_output=True, text=True)
    assert "docs/results/narrow_passage/report.md" in example.stdout.split()
