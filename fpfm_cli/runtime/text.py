"""Numbers and counts as fpfm writes them in messages, tables and file names."""

from __future__ import annotations

from typing import Any


def number(value: Any) -> str:
    """A setting as it was meant and as short as it is exact: 12 significant digits at most,
    so floating-point noise reads 0.5, 120 (not 0.49999999999999994, 120.0); 1e-05; YAML's
    true/false; a name as it is."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return f"{value:.12g}"
    return str(value)


def counted(n: int, noun: str) -> str:
    """``1 run``, ``2 runs``."""
    return f"{n:,} {noun}{'' if n == 1 else 's'}"


def escape(text: str) -> str:
    """``text`` as a Markdown table cell (its pipes escaped)."""
    return text.replace("|", "\\|")
