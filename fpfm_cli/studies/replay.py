"""A run step by step, for replays: read back from its trace, or simulated again with what
the trace does not hold (each robot's held scan and the weighted forces of Eqs. (1)-(3)).

Both sources are iterators that hold one step at a time (the trace is read in chunks, the
simulation runs in a worker thread one step ahead), so a replay's memory does not grow with
the length of the run.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fpfm_cli.control.controller import PotentialFieldController
from fpfm_cli.control.forces import formation_force, obstacle_force, target_force
from fpfm_cli.interfaces import Command, Controller, Observation
from fpfm_cli.runs.runner import run_into
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.studies.folder_run import StoredRun

CHUNK_STEPS = 512  # steps read from a trace at a time


@dataclass(frozen=True)
class Step:
    """One step of a run (one row per robot)."""

    t: float
    pose: np.ndarray  # (N, 3) x, y, theta
    target: np.ndarray  # (N, 2)
    collided: np.ndarray  # (N,) bool
    scan: np.ndarray | None = None  # (N, B) the held scan (REP 117), in the robot frame
    scan_pose: np.ndarray | None = None  # (N, 3) where it was taken
    scan_angles: np.ndarray | None = None  # (B,)
    forces: np.ndarray | None = None  # (N, 3, 2) k_tar f^T, k_obs sum f^O, k_form sum f^F


def trace_steps(path: Path, n_robots: int) -> Iterator[Step]:
    """The steps of a trace CSV (one row per robot per step, robots in order)."""
    columns = ["t", "x", "y", "theta", "target_x", "target_y", "collided"]
    try:
        chunks = pd.read_csv(path, usecols=columns, chunksize=CHUNK_STEPS * n_robots)
        for chunk in chunks:
            values = chunk[columns].to_numpy(dtype=float)
            if len(values) % n_robots:
                raise FpfmError(f"{path}: expected {n_robots} rows per step")
            for block in values.reshape(-1, n_robots, len(columns)):
                if np.ptp(block[:, 0]) > 1e-9:
                    raise FpfmError(f"{path}: expected {n_robots} rows per step")
                yield Step(
                    float(block[0, 0]), block[:, 1:4].copy(), block[:, 4:6].copy(), block[:, 6] > 0
                )
    except (ValueError, pd.errors.ParserError) as exc:
        raise FpfmError(f"{path}: expected a trace CSV ({exc})") from None


def weighted_forces(
    controller: PotentialFieldController, obs: Observation, cmd: Command
) -> np.ndarray:
    """(N, 3, 2): the three terms of Eq. (4) as the controller applied them at ``obs``."""
    p = controller.params
    pos = np.ascontiguousarray(obs.pose[:, :2])
    seen = controller.obstacles(obs)
    forces = np.stack(
        [
            target_force(pos, np.ascontiguousarray(obs.target), p.r_tar, p.epsilon),
            obstacle_force(
                len(pos), seen.robot, seen.distance, seen.away, p.r_obs, p.epsilon, p.force_clip
            ),
            formation_force(
                pos, np.ascontiguousarray(obs.neighbours), p.pairs, p.epsilon, p.force_clip, p.blend
            ),
        ],
        axis=1,
    )
    gains = np.column_stack([cmd.diagnostics[k] for k in ("k_tar", "k_obs", "k_form")])
    return forces * gains[:, :, None]


class _Stop(Exception):
    """The consumer went away: end the simulation."""


_DONE = object()


def simulated_steps(stored: StoredRun) -> Iterator[Step]:
    """The run simulated again, with scans and forces; checked step by step against its trace
    (:class:`FpfmError` at the first step that differs)."""
    stored.check_simulated()
    exp, entry = stored.experiment, stored.entry
    out: queue.Queue = queue.Queue(maxsize=2)
    stop = threading.Event()
    seen: dict[str, Any] = {}

    def put(item: object) -> None:
        while not stop.is_set():
            try:
                out.put(item, timeout=0.1)
                return
            except queue.Full:
                continue
        raise _Stop

    def watch(controller: Controller) -> Controller:
        def observe(obs: Observation) -> Command:
            cmd = controller(obs)
            forces = None  # Eq. (4)'s forces exist for the potential-field controllers only
            if isinstance(controller, PotentialFieldController):
                forces = weighted_forces(controller, obs, cmd)
            seen.update(obs=obs, forces=forces)
            return cmd

        return observe

    def sink(t: float, row: dict[str, np.ndarray]) -> None:
        obs = seen["obs"]
        assert isinstance(obs, Observation)
        put(
            Step(
                t,
                np.column_stack([row["x"], row["y"], row["theta"]]),
                np.column_stack([row["target_x"], row["target_y"]]),
                row["collided"],
                obs.scan,
                obs.scan_pose,
                obs.scan_angles,
                seen["forces"],
            )
        )

    def work() -> None:
        try:
            run_into(exp, entry["controller"], int(entry["run"]), sink, watch=watch)
            put(_DONE)
        except _Stop:
            pass
        except BaseException as exc:  # handed to the consumer
            put(exc)

    worker = threading.Thread(target=work, daemon=True)
    worker.start()
    try:
        stored_steps = trace_steps(stored.trace_path, exp.n_robots)
        while (item := out.get()) is not _DONE:
            if isinstance(item, BaseException):
                raise item
            assert isinstance(item, Step)
            recorded = next(stored_steps, None)
            if recorded is None or not np.allclose(recorded.pose, item.pose, rtol=1e-9, atol=1e-9):
                raise FpfmError(
                    f"{stored.trace_path}: simulating {stored.label} again gives another trace "
                    f"at t = {item.t:g} s (made by another fpfm version, or edited): scans and "
                    "forces cannot be shown"
                )
            yield item
    finally:
        stop.set()
        worker.join()
