"""Optional dependencies: import them by name, or fail with one line naming the extra."""

from __future__ import annotations

import importlib
from types import ModuleType

from fpfm_cli.runtime.errors import FpfmError


def require(module: str, extra: str) -> ModuleType:
    """Import ``module``; if it is missing, an :class:`FpfmError` naming ``fpfm[extra]``."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise FpfmError(
            f"{module}: not installed; this command needs the '{extra}' extra: "
            f"pip install 'fpfm[{extra}]'"
        ) from None
