"""User-facing errors: one line per problem, exit code 2, no traceback.

Exit codes of every command: 0 done; 1 a run failed for a reason that is not the input (a
worker process killed, a bug); 2 bad input, or an output folder in use or not writable;
128 + N stopped by signal N (130 Ctrl-C, 143 SIGTERM).
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

from rich.markup import escape


class FpfmError(Exception):
    """An error caused by the user's input; the CLI prints it and exits with code 2."""

    code = 2

    def __init__(self, lines: str | list[str]):
        self.lines = [lines] if isinstance(lines, str) else list(lines)
        super().__init__("\n".join(self.lines))


class RunFailed(FpfmError):
    """A run failed for a reason that is not the input (e.g. a worker process was killed)."""

    code = 1


class Interrupted(Exception):
    """SIGINT or SIGTERM arrived; ``done`` of ``total`` work items had finished, ``kept`` says
    what was written; ``after``, if given, what had finished (in place of the counts). Fields
    a command declared with :func:`standing` replace the defaults."""

    def __init__(
        self,
        signum: int,
        done: int = 0,
        total: int = 0,
        unit: str = "runs",
        kept: str = "nothing written",
        after: str | None = None,
    ) -> None:
        self.signum, self.done, self.total, self.unit, self.kept = signum, done, total, unit, kept
        self.after = after
        for name, value in _standing.items():
            setattr(self, name, value)
        super().__init__(signum)

    def __str__(self) -> str:  # the counts are filled in as the exception travels up
        return self.line()

    @property
    def code(self) -> int:
        return 128 + self.signum

    def line(self) -> str:
        if self.after is not None:
            return f"interrupted after {self.after}; {self.kept}"
        if not self.total:
            return f"interrupted before any of the {self.unit} started; {self.kept}"
        return f"interrupted: {self.done} of {self.total} {self.unit} finished; {self.kept}"


def problem(source: str, where: str, expected: str, found: object | None = None) -> str:
    """Format one problem as ``file: field: expected …, found …``."""
    text = f"{source}: {where}: expected {expected}" if where else f"{source}: expected {expected}"
    if isinstance(found, bool):  # spelled as YAML spells it
        text += f", found {'true' if found else 'false'}"
    elif found is not None:
        text += f", found {found!r}"
    return text


WATCHED = frozenset({signal.SIGINT, signal.SIGTERM})
_received: list[int] = []
_holding = [0]  # depth of held_signals blocks
_standing: dict[str, object] = {}  # what an interruption now leaves (:func:`standing`)


def standing(**fields: object) -> None:
    """Declare what an :class:`Interrupted` raised from now on reports (its ``done``,
    ``total``, ``unit``, ``kept``, ``after``): a command's state past the work its own
    handlers count, e.g. a sweep whose cells have all run. Until the next call, or the end of
    :func:`interruptible`."""
    _standing.clear()
    _standing.update(fields)


def _raise_interrupted(signum: int, _frame: object) -> None:
    _received.append(signum)
    if not _holding[0]:
        raise Interrupted(signum)


def check_interrupted() -> None:
    """Raise :class:`Interrupted` if a signal arrived where its exception was swallowed (a
    handler runs between any two bytecodes, e.g. in an at-fork callback that ignores errors)."""
    if _received:
        raise Interrupted(_received[-1])


@contextmanager
def interruptible() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread while inside."""
    _received.clear()
    _standing.clear()
    try:
        previous = {s: signal.signal(s, _raise_interrupted) for s in WATCHED}
    except ValueError:  # not the main thread: leave the handlers alone
        yield
        return
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _received.clear()
        _standing.clear()


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn an :class:`FpfmError` into its lines on stderr and its exit code, an
    :class:`Interrupted` into one line and 128 + the signal (for CLI commands)."""
    import typer

    try:
        with interruptible():
            yield
    except FpfmError as exc:
        for line in exc.lines:
            typer.echo(f"error: {line}", err=True)
        raise typer.Exit(code=exc.code) from None
    except Interrupted as exc:
        typer.echo(exc.line(), err=True)
        raise typer.Exit(code=exc.code) from None
    except OSError as exc:  # an output folder that cannot be written, a vanished file
        typer.echo(f"error: {exc.filename or '?'}: {exc.strerror or exc}", err=True)
        raise typer.Exit(code=2) from None


@contextmanager
def held_signals() -> Iterator[None]:
    """Defer SIGINT and SIGTERM until the block is done (a publication is never cut; a
    process forked inside starts with them blocked): one that arrived meanwhile raises
    :class:`Interrupted` when the outermost such block ends normally."""
    _holding[0] += 1  # a signal that arrived just before runs its handler inside: no raise
    arrived = len(_received)
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, WATCHED)
    try:
        yield
    finally:
        try:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)  # its handler may run here
        finally:  # (outside interruptible(), Python's own KeyboardInterrupt raises here)
            _holding[0] -= 1
    if not _holding[0] and len(_received) > arrived:
        raise Interrupted(_received[-1])


def markup(value: object) -> str:
    """``value`` as text that rich prints literally (a path may contain ``[/]``)."""
    return escape(str(value))


def yaml_path(loc: tuple[str | int, ...]) -> str:
    """``('world', 'obstacles', 0, 'center')`` -> ``world.obstacles[0].center``."""
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")
