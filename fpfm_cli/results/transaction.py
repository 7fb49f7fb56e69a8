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

No link is followed and nothing of another user is touched: the folder, its lock and its
debris must be the user's own and no symbolic link (:func:`own`, else one line); the lock is
opened with ``O_NOFOLLOW``; every folder a transaction leaves beside ``P/NAME`` holds
:data:`MARK` (a staging folder from its creation, a previous version from just before the
exchange; the published folder loses it), and recovery moves or deletes only debris that
holds it (an empty folder of the user's is removed too: a staging folder cut before its mark
was written).
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import os
import shutil
import stat
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from fpfm_cli.runtime.errors import FpfmError, held_signals, standing

# sub-folders a publication replaces (its staging folder builds them whole: fpfm_cli.results.store);
# the others (sweeps) are carried over
REPLACED = frozenset({"runs", "store", "earlier"})
SHARED_WAIT = 30.0  # s a writer of a file shared by all experiments (index.md) waits for it
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
MARK = ".fpfm-folder"  # in each folder a transaction leaves beside its target: recovery's
MARK_TEXT = "made by fpfm's folder transaction (docs/outputs.md); recovery moves only these\n"


def own(path: Path, what: str) -> os.stat_result | None:
    """``path``'s lstat if it exists, is no symbolic link and is the user's own, None if it
    does not exist; else :class:`FpfmError` saying which (fpfm never follows, moves or writes
    another user's entry)."""
    try:
        found = os.lstat(path)
    except (FileNotFoundError, NotADirectoryError):  # its parent is a file: said when made
        return None
    if stat.S_ISLNK(found.st_mode):
        raise FpfmError(
            f"{path}: {what} is a symbolic link; fpfm follows none where it writes "
            "(remove it or choose another --out)"
        )
    if found.st_uid != os.geteuid():
        raise FpfmError(
            f"{path}: {what} belongs to user id {found.st_uid}, not to you; fpfm writes only "
            "entries of its own (remove it or choose another --out)"
        )
    return found


def _debris(folder: Path, kind: str) -> list[Path]:
    """The entries ``.NAME.<kind>-*`` beside ``folder``, each checked by :func:`own`."""
    found = sorted(folder.parent.glob(f".{folder.name}.{kind}-*"))
    for path in found:
        entry = own(path, "the debris of an interrupted fpfm command")
        if entry is not None and not stat.S_ISDIR(entry.st_mode):
            raise FpfmError(
                f"{path}: expected the debris folder of an interrupted fpfm command, found a "
                "file (remove it)"
            )
    return found


def marked(folder: Path) -> bool:
    """Whether ``folder`` holds :data:`MARK` as a file of the user's own (fpfm made it)."""
    try:
        found = os.lstat(folder / MARK)
    except (FileNotFoundError, NotADirectoryError):
        return False
    return stat.S_ISREG(found.st_mode) and found.st_uid == os.geteuid()


def mark(folder: Path) -> None:
    """Write :data:`MARK` into ``folder`` (exclusively: no link followed) unless it holds it."""
    if marked(folder):
        return
    fd = os.open(folder / MARK, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644)
    try:
        os.write(fd, MARK_TEXT.encode())
    finally:
        os.close(fd)


_TOLD: set[Path] = set()  # debris this process has warned of (a command recovers twice)


def discard(folder: Path, warn: bool = True) -> None:
    """Delete a folder fpfm made, its :data:`MARK` last (so a folder it cannot delete whole
    stays known as fpfm's debris, for :func:`recover`); if something cannot be deleted (a
    folder of it made read-only), one warning (``warn``) saying what is left and why."""
    failed: list[OSError] = []

    def note(_function: object, path: str, error: object) -> None:
        exc = error[1] if isinstance(error, tuple) else error
        failed.append(OSError(exc.errno, exc.strerror, path))  # type: ignore[union-attr]

    handler = {"onexc": note} if sys.version_info >= (3, 12) else {"onerror": note}
    try:
        entries = [e for e in os.scandir(folder) if e.name != MARK]
    except FileNotFoundError:
        return
    for entry in entries:
        try:
            if entry.is_dir(follow_symlinks=False):
                shutil.rmtree(entry.path, **handler)  # type: ignore[arg-type]
            else:
                os.unlink(entry.path)
        except OSError as exc:
            failed.append(exc)
    if not failed:
        try:
            (folder / MARK).unlink(missing_ok=True)
            os.rmdir(folder)
        except OSError as exc:
            failed.append(exc)
    if failed and warn and folder not in _TOLD:
        _TOLD.add(folder)
        first = failed[0]
        print(
            f"warning: {folder}: left behind: {first.filename or folder} could not be deleted "
            f"({first.strerror or first}); make it writable and the next fpfm command here deletes "
            "it",
            file=sys.stderr,
        )


def _unmark(folder: Path) -> None:
    """Remove :data:`MARK` from a published folder (a crash may leave it: harmless)."""
    (folder / MARK).unlink(missing_ok=True)


def _open_lock(path: Path) -> int:
    """The lock file, opened without following a link; :class:`FpfmError` for another
    user's file, a link or anything but a regular file."""
    own(path, "the lock file")
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            own(path, "the lock file")  # a link planted meanwhile: refused in its words
        raise
    found = os.fstat(fd)
    if not stat.S_ISREG(found.st_mode) or found.st_uid != os.geteuid():
        os.close(fd)
        raise FpfmError(f"{path}: expected a lock file of your own, found another kind of file")
    return fd


class FolderLock:
    """An exclusive lock on an output folder, held from :meth:`acquire` to :meth:`release`."""

    def __init__(self, folder: Path, option: str = "--out") -> None:
        self.option = option  # the command's option that chose the folder
        self.folder = Path(folder)
        self.path = self.folder.parent / f".{self.folder.name}.lock"
        self._fd: int | None = None

    def acquire(self, wait: float = 0.0) -> None:
        """Take the lock (trying again for up to ``wait`` seconds while another process holds
        it), or raise :class:`FpfmError` naming the process that holds it."""
        deadline = time.monotonic() + wait
        own(self.folder, "the output")
        try:
            self.folder.parent.mkdir(parents=True, exist_ok=True)
            fd = _open_lock(self.path)
        except (FileExistsError, NotADirectoryError):  # a file where a folder must be
            file = next(p for p in (self.folder, *self.folder.parents) if p.exists())
            raise FpfmError(f"{file}: expected a folder for {self.option}, found a file") from None
        except OSError as exc:
            if exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS):
                raise
            raise FpfmError(
                f"{self.folder.parent}: folder is not writable ({exc.strerror}; choose another "
                f"{self.option})"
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
                    f"{self.path}); wait for it to finish or choose another {self.option}"
                ) from None
            try:
                same = os.fstat(fd).st_ino == os.lstat(self.path).st_ino
            except FileNotFoundError:  # its owner released (and unlinked) it meanwhile
                same = False
            if same:
                break
            os.close(fd)
            fd = _open_lock(self.path)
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
def locked(folder: Path, wait: float = 0.0, option: str = "--out") -> Iterator[Path]:
    """Hold the lock of ``folder`` (waiting up to ``wait`` s for it) and clean its debris
    first; yields ``folder``. A file of its own (``reports/index.md``) is locked the same way.
    ``option``: the command's option that chose the folder, for its errors."""
    lock = FolderLock(folder, option)
    lock.acquire(wait)
    try:
        recover(Path(folder))
        yield Path(folder)
    finally:
        lock.release()


def recover(folder: Path) -> None:
    """Undo what an interrupted command left beside ``folder`` (call holding its lock).

    A previous version whose replacement never arrived is restored; sub-folders that were
    on their way into a new version go back into ``folder``; the rest is deleted. Only debris
    fpfm made (:func:`marked`) is moved or deleted; an empty folder is removed; any other
    entry is refused in one line (:func:`own`, or here).
    """
    own(folder, "the output")
    for debris in _debris(folder, "old") + _debris(folder, "staging"):
        if not marked(debris):
            try:
                os.rmdir(debris)  # cut before its mark was written: empty
            except OSError:
                raise FpfmError(
                    f"{debris}: expected the debris of an fpfm command (holding {MARK}), found "
                    "a folder fpfm did not make; move it away"
                ) from None
    for old in _debris(folder, "old"):
        if not os.path.lexists(folder):
            os.rename(old, folder)
            _unmark(folder)
    for debris in _debris(folder, "old") + _debris(folder, "staging"):
        if folder.is_dir():
            _carry(debris, folder)
        discard(debris)


def _carry(source: Path, destination: Path) -> None:
    """Move the sub-folders of ``source`` that a publication keeps into ``destination`` (real
    folders only: a link is left to be deleted with ``source``)."""
    for sub in source.iterdir():
        if (
            stat.S_ISDIR(sub.lstat().st_mode)
            and sub.name not in REPLACED
            and not os.path.lexists(destination / sub.name)
        ):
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
        self.published = False  # after it, ``path`` holds the previous version (if undeletable)

    def make(self) -> Path:
        """Create the staging folder (exclusively) with its :data:`MARK`; returns its path."""
        self.path.mkdir(parents=True)
        mark(self.path)
        return self.path

    def renamed(self, exc: OSError) -> OSError | None:
        """``exc`` naming its file where it would be in ``target``, if it names one in the
        staging folder (else None)."""
        name = Path(str(exc.filename or ""))
        if not name.is_relative_to(self.path):
            return None
        return OSError(exc.errno, exc.strerror, str(self.target / name.relative_to(self.path)))

    def publish(self, left: str = "the command stopped there") -> None:
        """Replace ``target`` by the staging folder, carrying over the kept sub-folders; a
        signal meanwhile, or later, is :class:`.Interrupted` saying it is published and
        what is ``left`` undone."""
        with held_signals():
            if own(self.target, "the output") is not None:
                mark(self.target)  # about to become debris: recovery may then move it
                _carry(self.target, self.path)
            replace_folder(self.path, self.target)
            self.published = True
            _unmark(self.target)
            standing(after=f"publishing {self.target} (whole)", kept=left)


def replace_folder(source: Path, target: Path) -> None:
    """Put the folder ``source`` at ``target`` in one exchange (two renames where the system
    has none; :func:`recover` repairs a crash between them) and delete the previous
    ``target``; SIGINT and SIGTERM held meanwhile."""
    with held_signals():
        if own(target, "the output") is None:
            os.rename(source, target)
            return
        if _exchange(source, target):
            previous = Path(source)
        else:
            previous = target.parent / f".{target.name}.old-{os.getpid()}"
            os.rename(target, previous)
            os.rename(source, target)
        discard(previous, warn=False)  # what is left: said by the recovery that follows


def _link_files(source: Path, destination: Path) -> None:
    """Hard-link (copy where the file system cannot) the files of ``source`` into
    ``destination``: its own files and the sub-folders a publication replaces (the others
    are carried over when it publishes); no link followed, the :data:`MARK` left out."""
    for top in [source, *(source / name for name in sorted(REPLACED))]:
        found = own(top, "a results folder")
        if found is None or not stat.S_ISDIR(found.st_mode):
            continue
        for root, dirs, files in os.walk(top):
            here = Path(root)
            into = destination / here.relative_to(source)
            into.mkdir(parents=True, exist_ok=True)
            if here == source:
                dirs.clear()  # the sub-folders: REPLACED ones walked themselves, others carried
            for name in files:
                if here == source and name == MARK:
                    continue
                try:
                    os.link(here / name, into / name, follow_symlinks=False)
                except OSError:
                    shutil.copy2(here / name, into / name, follow_symlinks=False)


@contextmanager
def transaction(
    target: Path, wait: float = 0.0, keep: bool = False, option: str = "--out"
) -> Iterator[Path]:
    """Lock ``target`` (waiting up to ``wait`` s), yield a fresh staging folder to fill;
    publish it if the block ends normally, delete it otherwise (the previous ``target`` is
    then untouched). ``keep``: the staging folder starts with every file of ``target``
    (hard links: a writer replaces files, never edits one), for a writer that changes a few
    (``fpfm score``, ``fpfm report``); its errors then name ``target``'s files. ``option``:
    the command's option that chose ``target``."""
    with locked(target, wait, option):
        staged = Staged(target)
        try:
            staged.make()
            if keep and own(target, "the output") is not None:
                _link_files(target, staged.path)
            try:
                yield staged.path
            except FpfmError as exc:  # about a kept file: named where the user has it
                if not keep:
                    raise
                lines = [line.replace(str(staged.path), str(target)) for line in exc.lines]
                raise type(exc)(lines) from None
            except OSError as exc:  # writing the staging folder: a full disk
                named = staged.renamed(exc)
                if named is None:
                    raise
                raise FpfmError(
                    f"{named.filename}: {exc.strerror or exc}; nothing written, {target} left "
                    "as it was"
                ) from None
            staged.publish()
        finally:
            if not staged.published:
                discard(staged.path)
        recover(target)  # the previous version, if it could not be deleted: one warning
