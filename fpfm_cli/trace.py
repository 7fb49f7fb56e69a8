"""Trace files: one CSV row per robot per step, streamed to disk and renamed when complete."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path
from types import TracebackType

import numpy as np
import pandas as pd

from fpfm_cli.analysis.metrics import TRACE_COLUMNS
from fpfm_cli.io import replacing

COLUMNS = TRACE_COLUMNS
INTEGER_COLUMNS = frozenset({"robot", "collided"})
FLOAT_FORMAT = "%.12g"
FLUSH_STEPS = 256


class TraceWriter:
    """Collects step rows and appends them to a temporary CSV; ``close`` renames it into place.

    Leaving the ``with`` block on an exception removes the temporary file: a trace on disk
    is always complete.
    """

    def __init__(self, path: Path, n_robots: int) -> None:
        self.path = Path(path)
        self._robot = np.arange(1, n_robots + 1, dtype=float)
        self._rows: list[np.ndarray] = []
        self._fmt = ",".join("%d" if c in INTEGER_COLUMNS else FLOAT_FORMAT for c in COLUMNS)
        self._stack = ExitStack()

    def __call__(self, t: float, row: dict[str, np.ndarray]) -> None:
        """Add one step (arrays of shape (N,) per column; missing columns are NaN)."""
        n = len(self._robot)
        values = {"t": np.full(n, t), "robot": self._robot, **row}
        nan = np.full(n, np.nan)
        self._rows.append(np.column_stack([np.asarray(values.get(c, nan), float) for c in COLUMNS]))
        if len(self._rows) >= FLUSH_STEPS:
            self._flush()

    def _flush(self) -> None:
        if self._rows:
            block = np.concatenate(self._rows)
            # one %-format of the whole block: the text of np.savetxt, ~1.5x faster
            self._fh.write((self._fmt + "\n") * len(block) % tuple(block.ravel().tolist()))
            self._rows.clear()

    def __enter__(self) -> TraceWriter:
        tmp = self._stack.enter_context(replacing(self.path))
        self._fh = self._stack.enter_context(open(tmp, "w", newline=""))
        self._fh.write(",".join(COLUMNS) + "\n")
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if kind is None:
            self._flush()
        self._stack.__exit__(kind, exc, tb)


class MemoryTrace:
    """Collects step rows in memory (for sweeps and benchmarks); ``frame()`` gives the trace."""

    def __init__(self, n_robots: int) -> None:
        self._robot = np.arange(1, n_robots + 1)
        self._rows: list[dict[str, np.ndarray]] = []
        self._t: list[float] = []

    def __call__(self, t: float, row: dict[str, np.ndarray]) -> None:
        self._t.append(t)
        self._rows.append(row)

    def frame(self) -> pd.DataFrame:
        """The trace as a DataFrame with the columns of a trace file."""
        n, steps = len(self._robot), len(self._t)
        data = {"t": np.repeat(self._t, n), "robot": np.tile(self._robot, steps)}
        for c in COLUMNS[2:]:
            data[c] = np.concatenate([np.asarray(r.get(c, np.full(n, np.nan))) for r in self._rows])
        data["collided"] = data["collided"].astype(int)
        return pd.DataFrame(data, columns=list(COLUMNS))


def read_trace(path: Path) -> pd.DataFrame:
    """Read a trace CSV written by :class:`TraceWriter`."""
    return pd.read_csv(path)
