"""fpfm: fuzzy-tuned potential-field formation control (Elkilany et al., Robotics 2020)."""

import os
import sys
import tempfile
from pathlib import Path

__version__ = "0.1.0"


def _writable(directory: Path) -> bool:
    """Whether files can be created in ``directory`` (made if missing), as numba will try."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            return True
    except OSError:
        return False


def _numba_cache_fallback() -> None:
    """numba caches the compiled kernels in ``__pycache__`` next to the sources, else in the
    user's cache directory, and refuses to import them if neither is writable (a read-only
    install and home): then use a directory under the system's temporary directory."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    here = Path(__file__).parent
    in_tree = [here / sub / "__pycache__" for sub in ("sim", "control")]  # where kernels are
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    if all(_writable(d) for d in in_tree) or _writable(user):
        return
    user_id = os.getuid() if hasattr(os, "getuid") else os.getpid()
    fallback = Path(tempfile.gettempdir()) / f"fpfm-numba-cache-{user_id}"
    os.environ["NUMBA_CACHE_DIR"] = str(fallback)
    if "numba" in sys.modules:  # imported before fpfm: its configuration is already read
        sys.modules["numba"].config.CACHE_DIR = str(fallback)


_numba_cache_fallback()


def _portable_kernels() -> None:
    """The same bits on any x86-64 CPU: numba may vectorise math calls with Intel's SVML
    (when ``icc_rt`` is installed), whose rounding differs from libm's; never let it."""
    os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")
    if "numba" in sys.modules:
        sys.modules["numba"].config.DISABLE_INTEL_SVML = True


_portable_kernels()
