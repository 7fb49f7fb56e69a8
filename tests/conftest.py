"""Shared fixtures: a small valid experiment and a CLI runner."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml
from hypothesis import settings
from typer.testing import CliRunner

from fpfm_cli.runtime.kernels import configure_numba

# numba's environment as fpfm's first kernel call sets it, before a test module imports numba
configure_numba()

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
    from fpfm_cli.cli.app import app

    runner = CliRunner()

    def invoke(*args: str):
        return runner.invoke(app, [str(a) for a in args])

    return invoke


# -- the base seed of the seeded-run tests ------------------------------------------------
# Tests that run the paper's experiments draw their runs from this base seed (the
# experiments' own, 2020, by default): ``--fpfm-seed N`` or ``FPFM_TEST_SEED=N`` reruns the
# suite on another draw, and its conclusions must not change.
DEFAULT_BASE_SEED = 2020


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption(
        "--fpfm-seed", type=int, default=None, help="base seed of the seeded-run tests"
    )


def _base_seed(config: pytest.Config) -> int:
    option = config.getoption("--fpfm-seed")
    if option is not None:
        return int(option)
    return int(os.environ.get("FPFM_TEST_SEED", DEFAULT_BASE_SEED))


@pytest.fixture(scope="session")
def base_seed(request: pytest.FixtureRequest) -> int:
    """The base seed of every test that runs an experiment for its conclusions."""
    return _base_seed(request.config)


def pytest_report_header(config: pytest.Config) -> str:
    return f"fpfm base seed: {_base_seed(config)}"


ROS_TESTS = Path(__file__).parent / "ros"


@pytest.fixture(autouse=True)
def _loopback_dds(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every test under tests/ros keeps DDS on this machine: discovery on loopback only and a
    domain of this test process's own (tests/ros/test_live_dds.py sets one per test on top),
    even one that only builds messages or refuses a missing extra."""
    if ROS_TESTS in Path(request.node.path).parents:
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        monkeypatch.setenv("ROS_DOMAIN_ID", str(1 + os.getpid() % 101))
