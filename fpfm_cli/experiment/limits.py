"""Bounded work: what a run or a command would cost, checked before it starts.

Each limit is an estimate of memory or CPU time against a budget; an error states the
estimate and the largest input the budget allows. The constants are rough upper bounds
measured on the narrow passage (3 robots, 360 beams: ~45 µs of CPU per robot-step with
its trace); see docs/outputs.md.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from fpfm_cli.runtime.errors import FpfmError

if TYPE_CHECKING:
    from fpfm_cli.config import Experiment

GIB = 2.0**30
MEMORY_BUDGET = 2 * GIB  # per run (one worker process)
CPU_HOURS_BUDGET = 24.0  # per command, summed over workers
TRACE_ROW_BYTES = 4 * 18 * 8  # 18 float columns, ~4 copies (file read, panel, statistics)
PAIR_BYTES = 2 * 8  # pairwise distances of every robot pair at every step, twice
SCAN_BEAM_BYTES = 8 * 8  # per robot and beam: ranges, angles, cos, sin and work arrays
SUMMARY_ROBOT_BYTES = 4096  # one robot-run's statistics in summary.json, in memory
PATH_POINT_BYTES = 6 * 16  # a sampled path point: points, differences, lengths, headings
FIS_TABLE_BYTES = 2 * 5 * 8  # per subset and grid point: a 4-column table and the sorted m
SECONDS_PER_ROBOT_STEP = 45e-6  # at 360 beams; grows with the beams
# fpfm report draws every robot pair's distance at every step (pairwise_distance.png): a
# 100-robot run of 1,201 steps took 86 s and 591 MB (issue 27), ~1.5e-5 s per pair-step
SECONDS_PER_PAIR_STEP = 1.5e-5
REPORT_SECONDS_BUDGET = 300.0  # one results folder's report
# fpfm animate: a GIF frame lasts whole hundredths of a second (and at most 655 s); drawing a
# frame took ~7 ms at 720 × 232 px and ~70 ms at 4000 × 1062 px (3 robots), peak memory grew
# ~19 bytes per pixel for a GIF and ~160 for an MP4 (x264 keeps frames to look ahead)
FPS_RANGE = (0.1, 100.0)
MAX_SPEED = 1e6  # × real time
WIDTH_RANGE = (160, 7680)  # [px]
SECONDS_PER_FRAME, SECONDS_PER_FRAME_PIXEL = 5e-3, 16e-9
FRAME_PIXEL_BYTES = {".gif": 24, ".mp4": 160}
ANIMATION_SECONDS_BUDGET = 600.0
MAX_AXIS_VALUES = 1000  # values of one --vary axis (each cell is validated, ~5 ms)
MAX_CELLS = 10_000  # cells of a sweep grid: ~1 min of validation alone


def gib(n_bytes: float) -> str:
    """Bytes as "2,053 MiB" below 10 GiB (so an estimate just over the budget shows it), else
    as "15 GiB" or "3e+20 GiB"."""
    if n_bytes < 10 * GIB:
        return f"{n_bytes / 2**20:,.0f} MiB"
    return f"{n_bytes / GIB:.3g} GiB"


def _refuse(where: str, need: str, most: str) -> FpfmError:
    return FpfmError(f"{where}: would need {need}; at most {most}")


def check_steps(source: str, duration: float, dt: float) -> None:
    """``duration / dt`` is a number of steps a run can hold (before anything counts them)."""
    steps = duration / dt
    if not math.isfinite(steps):
        raise FpfmError(
            f"{source}: duration / dt: expected a finite number of steps, found "
            f"{duration!r} / {dt!r}"
        )


def check_path_samples(source: str, samples: float) -> None:
    """A reference path sampled as ``samples`` points fits the memory budget."""
    need = samples * PATH_POINT_BYTES
    if need > MEMORY_BUDGET:
        most = int(MEMORY_BUDGET / PATH_POINT_BYTES)
        raise _refuse(
            f"{source}: reference.path",
            f"{gib(need)} for {samples:.3g} samples",
            f"{gib(MEMORY_BUDGET)} ({most:,} samples, 200 per metre of a sine)",
        )


def _steps(exp: Experiment) -> float:
    """duration / dt, unrounded (the duration is resolved before any limit is checked)."""
    assert exp.duration is not None
    return exp.duration / exp.dt


def run_memory(exp: Experiment) -> dict[str, float]:
    """Estimated peak bytes of one run, by what uses them."""
    n, steps = exp.n_robots, _steps(exp)
    sets = [len(exp.fis.outputs[o].sets) for o in exp.fis.outputs]
    subsets = sum(2**k - 1 for k in sets)
    return {
        "trace": (steps + 1) * n * TRACE_ROW_BYTES,
        "robot pairs": (steps + 1) * n * n * PAIR_BYTES,
        "scan": n * exp.lidar.beams * SCAN_BEAM_BYTES + n * n * 3 * 8,
        "FIS tables": subsets * (exp.fis.resolution + 1) * FIS_TABLE_BYTES,
    }


def run_seconds(exp: Experiment) -> float:
    """Estimated CPU seconds of one run."""
    steps = _steps(exp)
    beams = max(1.0, exp.lidar.beams / 360)
    return (steps + 1) * exp.n_robots * (beams + exp.n_robots / 100) * SECONDS_PER_ROBOT_STEP


def check_run(source: str, exp: Experiment) -> None:
    """One run of ``exp`` fits the memory budget (robots, steps, beams, FIS resolution × sets)."""
    parts = run_memory(exp)
    what, need = max(parts.items(), key=lambda item: item[1])
    if sum(parts.values()) > MEMORY_BUDGET:
        hint = {
            "trace": f"{exp.n_robots} robots × {_steps(exp):.3g} steps (duration/dt)",
            "robot pairs": f"{exp.n_robots}² robot pairs × {_steps(exp):.3g} steps",
            "scan": f"{exp.n_robots} robots × {exp.lidar.beams:,} beams (lidar.beams)",
            "FIS tables": f"controller.fis: resolution {exp.fis.resolution:,} × the subsets "
            "of each output's sets",
        }[what]
        raise _refuse(
            f"{source}: {hint}",
            f"{gib(sum(parts.values()))} per run ({what} {gib(need)})",
            f"{gib(MEMORY_BUDGET)} per run",
        )


def report_seconds(n_robots: int, steps: float) -> float:
    """Estimated seconds of a folder's report: its pairwise-distance figure, every pair of
    ``n_robots`` at each of ``steps + 1`` steps."""
    return n_robots * (n_robots - 1) / 2 * (steps + 1) * SECONDS_PER_PAIR_STEP


def check_report(source: str, n_robots: int, steps: float) -> None:
    """A report of a run of ``n_robots`` and ``steps`` fits :data:`REPORT_SECONDS_BUDGET` (and
    its pairs the memory budget), checked before anything is drawn."""
    seconds = report_seconds(n_robots, steps)
    need = (steps + 1) * n_robots * (n_robots * PAIR_BYTES + TRACE_ROW_BYTES)
    if seconds > REPORT_SECONDS_BUDGET or need > MEMORY_BUDGET:
        pairs = math.floor(REPORT_SECONDS_BUDGET / ((steps + 1) * SECONDS_PER_PAIR_STEP))
        most = math.floor((1 + math.sqrt(1 + 8 * max(pairs, 0))) / 2)
        raise _refuse(
            f"{source}: a report of {n_robots} robots × {steps + 1:.0f} steps",
            f"~{seconds:,.0f} s and {gib(need)} (every robot pair's distance drawn)",
            f"{REPORT_SECONDS_BUDGET:.0f} s and {gib(MEMORY_BUDGET)} ({most} robots at "
            f"{steps + 1:.0f} steps)",
        )


def check_video_options(fps: float, speed: float | None, width: int) -> None:
    """``--fps``, ``--speed`` and ``--width`` of ``fpfm animate`` within their ranges."""
    low, high = FPS_RANGE
    if not low <= fps <= high:  # NaN too
        raise FpfmError(
            f"--fps: expected a number from {low:g} to {high:g} (a GIF frame lasts whole "
            f"hundredths of a second), found {fps:g}"
        )
    if speed is not None and not 0 < speed <= MAX_SPEED:
        raise FpfmError(f"--speed: expected a number > 0 and <= {MAX_SPEED:g}, found {speed:g}")
    if not WIDTH_RANGE[0] <= width <= WIDTH_RANGE[1]:
        raise FpfmError(
            f"--width: expected {WIDTH_RANGE[0]} to {WIDTH_RANGE[1]} px, found {width:,}"
        )


def check_animation(what: str, frames: int, size: tuple[int, int], suffix: str) -> None:
    """A video of ``frames`` frames of ``size`` (width, height) px fits
    :data:`ANIMATION_SECONDS_BUDGET` and a frame (in a ``suffix`` file) the memory budget."""
    pixels = size[0] * size[1]
    seconds = frames * (SECONDS_PER_FRAME + pixels * SECONDS_PER_FRAME_PIXEL)
    need = pixels * FRAME_PIXEL_BYTES[suffix]
    if seconds > ANIMATION_SECONDS_BUDGET or need > MEMORY_BUDGET:
        raise _refuse(
            f"{what}: {frames:,} frames of {size[0]:,} × {size[1]:,} px",
            f"~{seconds:,.0f} s and {gib(need)} to draw",
            f"{ANIMATION_SECONDS_BUDGET:.0f} s and {gib(MEMORY_BUDGET)}: draw fewer frames "
            "(a larger --every or --speed) or smaller ones (--width)",
        )


def positive(name: str, value: int | None) -> None:
    """``name`` must be a whole number >= 1 (or not given)."""
    if value is not None and value < 1:
        raise FpfmError(f"{name}: expected a whole number >= 1, found {value}")


def check_counts(runs: int | None, jobs: int | None, seed: int | None) -> None:
    """--runs and --jobs >= 1, 0 <= --seed <= MAX_SEED (each when given)."""
    positive("--runs", runs)
    positive("--jobs", jobs)
    from fpfm_cli.config.experiment import MAX_SEED  # the schema's bound (pydantic: not at start)

    if seed is not None and not 0 <= seed <= MAX_SEED:
        raise FpfmError(f"--seed: expected a whole number in 0..{MAX_SEED}, found {seed}")


def check_command(what: str, exp: Experiment, runs: int, seconds: float | None = None) -> None:
    """``runs`` runs of ``exp`` fit the CPU-time budget and their statistics the memory;
    ``seconds`` is their total CPU time when the runs differ (a sweep's cells)."""
    hours = (runs * run_seconds(exp) if seconds is None else seconds) / 3600
    if hours > CPU_HOURS_BUDGET:
        most = max(1, int(CPU_HOURS_BUDGET * 3600 / run_seconds(exp)))
        raise _refuse(
            what,
            f"about {hours:.3g} CPU hours for {runs:,} runs of ~{run_seconds(exp):.2g} s",
            f"{CPU_HOURS_BUDGET:g} CPU hours ({most:,} such runs)",
        )
    need = runs * exp.n_robots * SUMMARY_ROBOT_BYTES
    if need > MEMORY_BUDGET:
        most = int(MEMORY_BUDGET / (exp.n_robots * SUMMARY_ROBOT_BYTES))
        raise _refuse(
            what,
            f"{gib(need)} of statistics for {runs:,} runs",
            f"{gib(MEMORY_BUDGET)} ({most:,} runs)",
        )


def check_grid(argument: str, counts: list[int]) -> None:
    """A sweep grid of ``counts`` values per axis stays within the cell limits."""
    for count in counts:
        if count > MAX_AXIS_VALUES:
            raise FpfmError(
                f"{argument}: {count:,} values on one axis; at most "
                f"{MAX_AXIS_VALUES:,} (each cell is validated, ~5 ms each)"
            )
    cells = math.prod(counts)
    if cells > MAX_CELLS:
        raise FpfmError(
            f"{argument}: {cells:,} cells would need ~{cells * 0.005:.3g} s to "
            f"validate before any run; at most {MAX_CELLS:,} cells"
        )
