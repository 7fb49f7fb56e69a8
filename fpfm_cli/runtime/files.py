"""Atomic file output: a reader never sees a half-written file.

Every error while writing names the file (a full disk raises ``OSError`` without one), and
JSON is strict: a NaN or infinity is written as ``null`` and listed under ``non_finite``.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

from fpfm_cli.runtime.errors import FpfmError

FILE_MODE = 0o644  # mkstemp creates 0600; outputs are meant to be shared


KINDS = {stat.S_IFDIR: "a directory", stat.S_IFIFO: "a FIFO", stat.S_IFCHR: "a device"}


def read_text(path: Path, limit: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them: :class:`FpfmError`
    (one line) for a missing file, a directory, FIFO, device or socket (never opened to block
    or read without end), a larger file or one that cannot be read."""
    source = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_CLOEXEC)  # a FIFO: no wait
    except FileNotFoundError:
        raise FpfmError(f"{source}: file not found") from None
    except OSError as exc:
        raise FpfmError(f"{source}: cannot read file ({exc.strerror})") from None
    try:
        kind = stat.S_IFMT(os.fstat(fd).st_mode)
        if kind != stat.S_IFREG:
            found = KINDS.get(kind, "no regular file")
            raise FpfmError(f"{source}: expected a regular file, found {found}")
        with os.fdopen(os.dup(fd), "rb") as fh:
            data = fh.read(limit + 1)
    except OSError as exc:
        raise FpfmError(f"{source}: cannot read file ({exc.strerror})") from None
    finally:
        os.close(fd)
    if len(data) > limit:
        raise FpfmError(f"{source}: expected a file of at most {limit:,} bytes, found more")
    return data


@contextmanager
def naming(path: Path) -> Iterator[None]:
    """Re-raise an ``OSError`` that names no file as one naming ``path`` (and saying its
    errno's words, where a library's message wraps them)."""
    try:
        yield
    except OSError as exc:
        if exc.filename is None:
            why = os.strerror(exc.errno) if exc.errno else exc.strerror or str(exc)
            raise OSError(exc.errno, why, str(path)) from exc
        raise


@contextmanager
def replacing(path: Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, else vanishes."""
    path = Path(path)
    with naming(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
        try:
            yield Path(tmp)
            os.chmod(tmp, FILE_MODE)
            os.replace(tmp, path)
        finally:
            Path(tmp).unlink(missing_ok=True)


def atomic_write(path: Path, write: Callable[[IO[str]], Any]) -> Path:
    """Call ``write(fh)`` on a temporary file beside ``path``, then rename it over ``path``."""
    with replacing(path) as tmp, open(tmp, "w", newline="") as fh:
        write(fh)
    return Path(path)


def atomic_write_text(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda fh: fh.write(text))


def finite_json(data: Any, where: str = "", found: list[str] | None = None) -> Any:
    """``data`` with every NaN/±inf float replaced by None; their paths appended to ``found``."""
    if isinstance(data, float) and not math.isfinite(data):
        if found is not None:
            found.append(f"{where or '(top)'}: {data}")
        return None
    if isinstance(data, dict):
        return {
            k: finite_json(v, f"{where}.{k}" if where else str(k), found) for k, v in data.items()
        }
    if isinstance(data, list | tuple):
        return [finite_json(v, f"{where}[{i}]", found) for i, v in enumerate(data)]
    return data


def atomic_write_json(path: Path, data: Any) -> Path:
    """Write ``data`` as indented strict JSON to ``path`` atomically; non-finite numbers become
    null, and a mapping gets a ``non_finite`` list naming them."""
    replaced: list[str] = []
    clean = finite_json(data, found=replaced)
    if replaced and isinstance(clean, dict):
        clean["non_finite"] = [f"{p} written as null" for p in replaced]
    return atomic_write_text(path, json.dumps(clean, indent=2, allow_nan=False) + "\n")


def atomic_savefig(fig: Any, path: Path, **kwargs: Any) -> Path:
    """Save a matplotlib figure atomically (format from the suffix, PNG without one)."""
    path = Path(path)
    fmt = kwargs.pop("format", path.suffix.lstrip(".").lower() or "png")
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise FpfmError(
            f"{path}: expected a figure file ending in one of "
            f"{', '.join('.' + k for k in sorted(supported))}, found .{fmt}"
        )
    with replacing(path) as tmp:
        fig.savefig(tmp, format=fmt, **kwargs)
    return path
