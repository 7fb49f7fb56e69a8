"""User-facing errors: one line per problem, exit code 2, no traceback."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


class FpfmError(Exception):
    """An error caused by the user's input; the CLI prints it and exits with code 2."""

    def __init__(self, lines: str | list[str]):
        self.lines = [lines] if isinstance(lines, str) else list(lines)
        super().__init__("\n".join(self.lines))


def problem(source: str, where: str, expected: str, found: object | None = None) -> str:
    """Format one problem as ``file: field: expected …, found …``."""
    text = f"{source}: {where}: expected {expected}" if where else f"{source}: expected {expected}"
    if found is not None:
        text += f", found {found!r}"
    return text


@contextmanager
def user_errors() -> Iterator[None]:
    """Turn an :class:`FpfmError` into its lines on stderr and exit code 2 (for CLI commands)."""
    import typer

    try:
        yield
    except FpfmError as exc:
        for line in exc.lines:
            typer.echo(f"error: {line}", err=True)
        raise typer.Exit(code=2) from None
    except OSError as exc:  # an output folder that cannot be written, a vanished file
        typer.echo(f"error: {exc.filename or ''}: {exc.strerror or exc}", err=True)
        raise typer.Exit(code=2) from None
