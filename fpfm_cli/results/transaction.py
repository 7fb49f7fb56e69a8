"""Transactional output folders: a command's results appear whole or not at all.

A command that writes the folder ``P/NAME`` first takes ``P/.NAME.lock`` (an exclusive
``flock`` on a file holding the owner's pid; a lock whose owner died is free again, so a
stale lock is taken over), removes the debris of earlier interrupted commands, builds its
results in ``P/.NAME.staging-PID`` and, when they are complete, publishes them: the
sub-folders of the previous ``P/NAME`` other than ``runs/``, ``store/`` and ``earlier/``
(which the staging folder rebuilds, :mod:`fpfm_cli.results.store`) move into the staging folder,
which is then exchanged with ``P/NAME`` in one ``renameat2`` call (two renames where the
system has none), and the previous version is deleted. SIGINT and
SIGTERM are held back during the publication. See docs/outputs.md.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import shutil
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fpfm_cli.runtime.errors import FpfmError, held_signals

# sub-folders a publication replaces (its staging folder builds them whole: fpfm_cli.results.store);
# the others (sweeps) are carried over
REPLACED = frozenset({"runs", "store", "earlier"})
SHARED_WAIT = 30.0  # s a writer of a file shared by all experiments (index.md) waits for it
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _debris(folder: Path, kind: str) -> list[Path]:
    return sorted(folder.parent.glob(f".{folder.name}.{kind}-*"))


class FolderLock:
    """An exclusive lock on an output folder, held from :meth:`acquire` to :meth:`release`."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder.parent / f".{self.folder.name}.lock"
        self._fd: int | None = None

    def acquire(self, wait: float = 0.0) -> None:
        """Take the lock (trying again for up to ``wait`` seconds while another process holds
        it), or raise :class:`FpfmError` naming the process that holds it."""
        deadline = time.monotonic() + wait
        try:
            self.folder.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except PermissionError:
            raise FpfmError(
                f"{self.folder.parent}: folder is not writable (choose another --out)"
            ) from None
        while True:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EACCES) and time.monotonic() < deadline:
                    time.sleep(0.05)
                    continue
                owner = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                os.close(fd)
                if exc.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                raise FpfmError(
                    f"{self.folder}: in use by another fpfm process (pid {owner}, lock "
                    f"{self.path}); wait for it to finish or choose another --out"
                ) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:  # its owner released (and unlinked) it meanwhile
                same = False
            if same:
                break
            os.close(fd)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd

    def release(self) -> None:
        """Remove the lock file and let go of the lock."""
        if self._fd is not None:
            self.path.unlink(missing_ok=True)
            os.close(self._fd)
            self._fd = None


@contextmanager
def locked(folder: Path, wait: float = 0.0) -> Iterator[Path]:
    """Hold the lock of ``folder`` (waiting up to ``wait`` s for it) and clean its debris
    first; yields ``folder``. A file of its own (``reports/index.md``) is locked the same way."""
    lock = FolderLock(folder)
    lock.acquire(wait)
    try:
        recover(Path(folder))
        yield Path(folder)
    finally:
        lock.release()


def recover(folder: Path) -> None:
    """Undo what an interrupted command left beside ``folder`` (call holding its lock).

    A previous version whose replacement never arrived is restored; sub-folders that were
    on their way into a new version go back into ``folder``; the rest is deleted.
    """
    for old in _debris(folder, "old"):
        if not folder.exists():
            os.rename(old, folder)
    for debris in _debris(folder, "old") + _debris(folder, "staging"):
        if folder.is_dir():
            _carry(debris, folder)
        shutil.rmtree(debris, ignore_errors=True)


def _carry(source: Path, destination: Path) -> None:
    """Move the sub-folders of ``source`` that a publication keeps into ``destination``."""
    for sub in source.iterdir():
        if sub.is_dir() and sub.name not in REPLACED and not (destination / sub.name).exists():
            os.rename(sub, destination / sub.name)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux renameat2); False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        call = libc.renameat2
    except (OSError, AttributeError):
        return False
    if call(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


class Staged:
    """A staging folder beside ``target``; :meth:`publish` makes it ``target``."""

    def __init__(self, target: Path) -> None:
        self.target = Path(target)
        self.path = self.target.parent / f".{self.target.name}.staging-{os.getpid()}"

    def publish(self) -> None:
        """Replace ``target`` by the staging folder, carrying over the kept sub-folders."""
        with held_signals():
            if not self.target.exists():
                os.rename(self.path, self.target)
                return
            _carry(self.target, self.path)
            if _exchange(self.path, self.target):
                previous = self.path
            else:
                previous = self.target.parent / f".{self.target.name}.old-{os.getpid()}"
                os.rename(self.target, previous)
                os.rename(self.path, self.target)
            shutil.rmtree(previous, ignore_errors=True)


@contextmanager
def transaction(target: Path) -> Iterator[Path]:
    """Lock ``target``, yield a fresh staging folder to fill; publish it if the block ends
    normally, delete it otherwise (the previous ``target`` is then untouched)."""
    with locked(target):
        staged = Staged(target)
        try:
            staged.path.mkdir()
            yield staged.path
            staged.publish()
        finally:
            if staged.path.exists():
                shutil.rmtree(staged.path, ignore_errors=True)
