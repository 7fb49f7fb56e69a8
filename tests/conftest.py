"""Shared fixtures: a small valid experiment and a CLI runner."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from hypothesis import settings
from typer.testing import CliRunner

# The first call of a numba kernel compiles it (seconds on a fresh install): no deadlines.
settings.register_profile("fpfm", deadline=None)
settings.load_profile("fpfm")

MINIMAL = {
    "name": "mini",
    "duration": 5.0,
    "runs": 2,
    "robots": 3,
    "world": {"obstacles": [{"type": "circle", "center": [1.5, 0.0], "radius": 0.1}]},
    "reference": {"path": {"type": "line", "start": [0, 0], "end": [2, 0]}, "speed": 0.1},
}


@pytest.fixture
def write_yaml(tmp_path: Path):
    """Write a mapping (or raw text) as a YAML file and return its path."""

    def write(data: dict | str, name: str = "exp.yaml") -> Path:
        path = tmp_path / name
        path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
        return path

    return write


@pytest.fixture
def cli():
    """Invoke the fpfm CLI in-process; returns the click Result."""
    from fpfm_cli.cli import app

    runner = CliRunner()

    def invoke(*args: str):
        return runner.invoke(app, [str(a) for a in args])

    return invoke
