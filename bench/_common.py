"""Shared helpers of the benchmark scripts: timing, medians, peak memory, tables, machine info.

Nothing here is a benchmark by itself. :func:`prepare_run` builds exactly what
``fpfm_cli.runs.runner.simulate`` builds for one run (scene, simulation, controller, noise streams,
jittered start poses), so the scripts can time ``Simulation.run`` alone, without the set-up
and the statistics ``simulate`` adds around it. :func:`time_split` times one such run with
the step's parts (LiDAR, perception, FIS, rest of the controller, clearance, logging) wrapped
in timers, for a rough breakdown of where a step goes.
"""

from __future__ import annotations

import contextlib
import os
import platform
import resource
import statistics
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any

import numpy as np

from fpfm_cli.config import Experiment
from fpfm_cli.experiment.controllers import build as build_controller
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.interfaces import Command, Observation
from fpfm_cli.results.trace import MemoryTrace
from fpfm_cli.runs.runner import build_simulation, run_noise, run_streams, start_poses
from fpfm_cli.sim.simulation import Noise, Simulation

# --------------------------------------------------------------------------------------------
# Machine and numbers


def package_version(name: str) -> str:
    """Installed version of ``name``, or "not installed"."""
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


def machine_lines(extra_packages: Sequence[str] = ()) -> list[str]:
    """What the numbers were measured on: platform, CPU, Python and package versions."""
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError), open("/proc/cpuinfo", encoding="utf-8") as fh:
        for line in fh:
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    affinity = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    packages = ", ".join(
        f"{name} {package_version(name)}" for name in ("fpfm", "numpy", *extra_packages)
    )
    return [
        f"machine: {platform.platform()}; {cpu}",
        f"CPUs: {os.cpu_count()} (usable {affinity}); Python {platform.python_version()}",
        f"packages: {packages}",
    ]


def median(values: Sequence[float]) -> float:
    """The median of a non-empty sequence."""
    return float(statistics.median(values))


def peak_rss_mib() -> float:
    """Peak resident set size of this process so far [MiB] (``ru_maxrss``)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def print_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    """Print a right-aligned plain-text table (first column left-aligned)."""
    cells = [[str(h) for h in headers], *[[str(c) for c in row] for row in rows]]
    widths = [max(len(row[k]) for row in cells) for k in range(len(headers))]

    def line(row: Sequence[str]) -> str:
        first = row[0].ljust(widths[0])
        rest = (cell.rjust(width) for cell, width in zip(row[1:], widths[1:], strict=True))
        return "  ".join([first, *rest])

    print(line(cells[0]))
    print("  ".join("-" * w for w in widths))
    for row in cells[1:]:
        print(line(row))


# --------------------------------------------------------------------------------------------
# One fpfm run, prepared as runner.simulate prepares it


@dataclass
class PreparedRun:
    """Everything ``Simulation.run`` needs for one seeded run of an experiment."""

    sim: Simulation
    controller: Callable[[Observation], Command]
    start: np.ndarray
    noise: Noise
    steps: int
    n_robots: int

    @property
    def iterations(self) -> int:
        """Sense-act-log iterations of one run: steps 0..steps are all logged."""
        return self.steps + 1


def prepare_run(exp: Experiment, controller: str = "fis", run: int = 1) -> PreparedRun:
    """What ``runner.simulate`` builds before it calls ``Simulation.run`` (same streams)."""
    scene = build_scene(exp)
    streams = run_streams(exp.seed, run)
    sim = build_simulation(exp, scene)
    ctrl = build_controller(exp, scene, controller)
    start = start_poses(scene, streams[0])
    return PreparedRun(sim, ctrl, start, run_noise(exp, streams), exp.steps, exp.n_robots)


def time_run(prepared: PreparedRun, sink: MemoryTrace | None = None) -> float:
    """Wall time [s] of one ``Simulation.run`` logging to ``sink`` (a new MemoryTrace)."""
    sink = MemoryTrace(prepared.n_robots) if sink is None else sink
    begin = time.perf_counter()
    prepared.sim.run(prepared.start, prepared.controller, prepared.steps, prepared.noise, sink)
    return time.perf_counter() - begin


# --------------------------------------------------------------------------------------------
# Where a step goes


@dataclass
class Split:
    """Accumulated wall time [s] per part of the step loop."""

    seconds: dict[str, float] = field(default_factory=dict)
    total: float = 0.0

    def add(self, part: str, seconds: float) -> None:
        self.seconds[part] = self.seconds.get(part, 0.0) + seconds

    def timed(self, part: str, call: Callable[..., Any]) -> Callable[..., Any]:
        """``call`` with its wall time added to ``part``."""

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            begin = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                self.add(part, time.perf_counter() - begin)

        return wrapper

    def fractions(self) -> dict[str, float]:
        """Share of the total per part, the controller's own remainder and the loop's."""
        parts = dict(self.seconds)
        inner = sum(parts.get(k, 0.0) for k in ("perception", "fis"))
        parts["controller (forces, rest)"] = parts.pop("controller", 0.0) - inner
        parts["loop (targets, comms, kinematics, rest)"] = self.total - sum(
            self.seconds.get(k, 0.0) for k in ("lidar", "controller", "clearance", "logging")
        )
        return {k: v / self.total for k, v in parts.items()}

    def describe(self) -> str:
        order = ("lidar", "perception", "fis", "controller (forces, rest)", "clearance",
                 "logging", "loop (targets, comms, kinematics, rest)")  # fmt: skip
        shares = self.fractions()
        return ", ".join(f"{k} {100 * shares[k]:.0f}%" for k in order if k in shares)


class _TimedLidar:
    """A LiDAR model whose ``scan`` is timed; everything else is the model's own."""

    def __init__(self, lidar: Any, split: Split) -> None:
        self._lidar = lidar
        self.scan = split.timed("lidar", lidar.scan)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._lidar, name)


@contextlib.contextmanager
def _patched(module: Any, name: str, value: Any) -> Iterator[None]:
    original = getattr(module, name)
    setattr(module, name, value)
    try:
        yield
    finally:
        setattr(module, name, original)


def time_split(prepared: PreparedRun) -> Split:
    """One ``Simulation.run`` with its parts timed (a little slower than :func:`time_run`).

    The perception call inside the controller is reached through a module global, which is
    swapped for a timed wrapper for the duration of the run and restored afterwards.
    """
    from fpfm_cli.control import controller as controller_module

    split = Split()
    sim, ctrl = prepared.sim, prepared.controller
    lidar = sim.lidar
    gains = getattr(ctrl, "gains", None)
    sink = MemoryTrace(prepared.n_robots)
    sim.lidar = _TimedLidar(lidar, split)  # type: ignore[assignment]
    sim.clearance = split.timed("clearance", sim.clearance)  # type: ignore[method-assign]
    if gains is not None:
        ctrl.gains = split.timed("fis", gains)  # type: ignore[attr-defined]
    perceive = split.timed("perception", controller_module.perceive)
    try:
        with _patched(controller_module, "perceive", perceive):
            begin = time.perf_counter()
            sim.run(
                prepared.start, split.timed("controller", ctrl), prepared.steps, prepared.noise,
                split.timed("logging", sink),
            )  # fmt: skip
            split.total = time.perf_counter() - begin
    finally:
        sim.lidar = lidar
        del sim.clearance
        if gains is not None:
            ctrl.gains = gains  # type: ignore[attr-defined]
    return split
