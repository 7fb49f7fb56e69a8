"""Trace files: one CSV row per robot per step, streamed to disk and renamed when complete.

The writer records the file's row count, time range and SHA-256 (:attr:`TraceWriter.record`,
stored in summary.json as ``trace_check``); :func:`trace_problems` checks a file against it.
"""

from __future__ import annotations

import functools
import hashlib
from contextlib import ExitStack
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING

import numpy as np

from fpfm_cli.control.diagnostics import POTENTIAL_FIELD
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.files import replacing
from fpfm_cli.sim.row import ESTIMATE_COLUMNS, STATE_COLUMNS, WORLD_COLUMNS

if TYPE_CHECKING:
    import pandas as pd


def columns(diagnostics: tuple[str, ...], estimate: bool = False) -> tuple[str, ...]:
    """The columns of a trace whose controller declares ``diagnostics``; with ``estimate`` (the
    experiment has odometry) the pose estimate's after the state."""
    return (*STATE_COLUMNS, *(ESTIMATE_COLUMNS if estimate else ()), *diagnostics, *WORLD_COLUMNS)


COLUMNS = columns(POTENTIAL_FIELD)
REQUIRED = STATE_COLUMNS + WORLD_COLUMNS  # in every trace, whatever its controller
INTEGER_COLUMNS = frozenset({"robot", "collided"})
FLOAT_FORMAT = "%.12g"
FLUSH_STEPS = 256


class TraceWriter:
    """Collects step rows and appends them to a temporary CSV; ``close`` renames it into place.

    Leaving the ``with`` block on an exception removes the temporary file: a trace on disk
    is always complete.
    """

    def __init__(self, path: Path, n_robots: int, columns: tuple[str, ...] = COLUMNS) -> None:
        self.path = Path(path)
        self.columns = columns
        self._robot = np.arange(1, n_robots + 1, dtype=float)
        self._rows: list[np.ndarray] = []
        self._fmt = ",".join("%d" if c in INTEGER_COLUMNS else FLOAT_FORMAT for c in columns)
        self._stack = ExitStack()
        self._hash = hashlib.sha256()
        self._count = 0
        self._first: float | None = None
        self._last: float | None = None
        self.record: dict[str, object] | None = None  # set when the file is complete

    def __call__(self, t: float, row: dict[str, np.ndarray]) -> None:
        """Add one step (arrays of shape (N,) per column; missing columns are NaN)."""
        n = len(self._robot)
        check_declared(row, self.columns)
        if self._first is None:
            self._first = t
        self._last = t
        values = {"t": np.full(n, t), "robot": self._robot, **row}
        nan = np.full(n, np.nan)
        self._rows.append(
            np.column_stack([np.asarray(values.get(c, nan), float) for c in self.columns])
        )
        if len(self._rows) >= FLUSH_STEPS:
            self._flush()

    def _flush(self) -> None:
        if self._rows:
            block = np.concatenate(self._rows)
            # one %-format of the whole block: the text of np.savetxt, ~1.5x faster
            self._write((self._fmt + "\n") * len(block) % tuple(block.ravel().tolist()))
            self._count += len(block)
            self._rows.clear()

    def _write(self, text: str) -> None:
        self._fh.write(text)
        self._hash.update(text.encode())

    def __enter__(self) -> TraceWriter:
        tmp = self._stack.enter_context(replacing(self.path))
        self._fh = self._stack.enter_context(open(tmp, "w", newline=""))
        self._write(",".join(self.columns) + "\n")
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if kind is not None:  # the run failed: the temporary file goes
            self._stack.__exit__(kind, exc, tb)
            return
        with self._stack:  # an error of the last write also removes it
            self._flush()
        self.record = {
            "rows": self._count,
            "t_first": self._first,
            "t_last": self._last,
            "sha256": self._hash.hexdigest(),
        }


class MemoryTraces:
    """Collects the step rows of R runs advanced together ((R, N) arrays per column), in
    memory; ``frame(r)`` gives run r's trace. No CSV text is made."""

    def __init__(self, n_runs: int, n_robots: int, columns: tuple[str, ...] = COLUMNS) -> None:
        self._shape = (n_runs, n_robots)
        self.columns = columns
        self._rows: list[dict[str, np.ndarray]] = []
        self._t: list[float] = []
        self._stacked: dict[str, np.ndarray] | None = None

    def __call__(self, t: float, row: dict[str, np.ndarray]) -> None:
        check_declared(row, self.columns)
        self._t.append(t)
        self._rows.append(row)
        self._stacked = None

    def arrays(self, run: int, steps: int | None = None) -> dict[str, np.ndarray]:
        """Run ``run``'s trace as arrays, one per column of a trace file (no pandas): its
        rows of steps 0..``steps`` (default every row logged)."""
        if self._stacked is None:  # (steps, R, N) per column, once for all runs
            nan = np.full(self._shape, np.nan)
            self._stacked = {
                c: np.stack([np.asarray(r.get(c, nan)) for r in self._rows])
                for c in self.columns[2:]
            }
        n, rows = self._shape[1], len(self._t) if steps is None else steps + 1
        t = self._t[:rows]
        data = {"t": np.repeat(t, n), "robot": np.tile(np.arange(1, n + 1), len(t))}
        for c in self.columns[2:]:
            data[c] = self._stacked[c][: len(t), run].ravel()
        data["collided"] = data["collided"].astype(int)
        return data

    def frame(self, run: int, steps: int | None = None) -> pd.DataFrame:
        """Run ``run``'s trace as a DataFrame with the columns of a trace file (its rows of
        steps 0..``steps``, default every row logged)."""
        import pandas as pd

        return pd.DataFrame(self.arrays(run, steps), columns=list(self.columns))


class MemoryTrace(MemoryTraces):
    """Collects one run's step rows ((N,) arrays per column) in memory (for replays and
    benchmarks); ``frame()`` gives the trace."""

    def __init__(self, n_robots: int, columns: tuple[str, ...] = COLUMNS) -> None:
        super().__init__(1, n_robots, columns)

    def __call__(self, t: float, row: dict[str, np.ndarray]) -> None:
        super().__call__(t, {k: np.asarray(v)[None] for k, v in row.items()})

    def frame(self, run: int = 0, steps: int | None = None) -> pd.DataFrame:
        """The trace as a DataFrame with the columns of a trace file."""
        return super().frame(run, steps)


class UndeclaredDiagnostics(FpfmError):
    """A step logged a column its trace does not have (a diagnostic the controller did not
    declare)."""


@functools.cache
def _allowed(columns: tuple[str, ...]) -> frozenset[str]:
    return frozenset(columns)


def check_declared(row: dict[str, np.ndarray], columns: tuple[str, ...]) -> None:
    """:class:`UndeclaredDiagnostics` if ``row`` has keys that are not ``columns`` (checked at
    every step: a controller may add a key late)."""
    if row.keys() <= _allowed(columns):
        return
    extra = [key for key in row if key not in columns]
    declared = [c for c in columns if c not in REQUIRED]
    raise UndeclaredDiagnostics(
        f"Command.diagnostics has {extra}, not among the diagnostics it declares "
        f"({declared or 'none'}): declare them in its ControllerEntry"
    )


def trace_columns(path: Path) -> dict[str, np.ndarray]:
    """A trace file's columns as float arrays, without pandas: the numbers ``read_trace``
    gives (Python's correctly rounded parsing of the ``%.12g`` text)."""
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().rstrip("\n").split(",")
        body = fh.read().rstrip("\n")
    values = np.array(body.replace("\n", ",").split(",") if body else [], dtype=float)
    table = values.reshape(-1, len(header))
    return {c: table[:, k] for k, c in enumerate(header)}


def read_trace(path: Path) -> pd.DataFrame:
    """Read a trace CSV written by :class:`TraceWriter`."""
    import pandas as pd

    return pd.read_csv(path)


def file_sha256(path: Path) -> str:
    """SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def trace_problems(
    trace: pd.DataFrame, n_robots: int, steps: int, dt: float, record: dict | None = None
) -> list[str]:
    """What is wrong with a trace of ``steps`` steps of ``n_robots`` robots (empty if nothing):
    rows in step order with robots 1..N each step, t = k dt, and (if given) the row count and
    time range recorded at write time. The checksum is compared by the caller."""
    rows = (steps + 1) * n_robots
    problems = []
    if len(trace) != rows:
        problems.append(
            f"one row per robot per step: {rows} rows ({steps + 1} steps × "
            f"{n_robots} robots), found {len(trace)}"
        )
    elif not np.array_equal(
        trace["robot"].to_numpy(), np.tile(np.arange(1, n_robots + 1), steps + 1)
    ):
        problems.append(f"robots 1..{n_robots} in order at every step")
    else:
        t = trace["t"].to_numpy()[::n_robots]
        if not np.allclose(t, np.arange(steps + 1) * dt, rtol=1e-9, atol=1e-9 * dt):
            problems.append(f"t = 0, {dt:g}, ..., {steps * dt:g} s in order")
    if record is not None and not problems and record.get("rows") != rows:
        problems.append(f"the {record.get('rows')} rows recorded in summary.json")
    if trace[["t", "robot", "x", "y", "theta"]].isna().any().any():
        problems.append("no missing values in t, robot, x, y, theta (a row cut short?)")
    return problems
