"""fpfm: fuzzy-tuned potential-field formation control (Elkilany et al., Robotics 2020)."""

import os
import stat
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


def _private(directory: Path) -> bool:
    """Whether ``directory`` is ours alone: made with mode 0700 if missing, else owned by this
    user and writable by nobody else (numba's cache is pickled: a planted one runs code)."""
    try:
        directory.mkdir(mode=0o700, exist_ok=True)
        info = os.lstat(directory)
    except OSError:
        return False
    mine = not hasattr(os, "getuid") or info.st_uid == os.getuid()
    return stat.S_ISDIR(info.st_mode) and mine and not info.st_mode & 0o022 and _writable(directory)


def _use(directory: Path) -> None:
    os.environ["NUMBA_CACHE_DIR"] = str(directory)
    if "numba" in sys.modules:  # imported before fpfm: its configuration is already read
        sys.modules["numba"].config.CACHE_DIR = str(directory)


def _numba_cache_fallback() -> None:
    """numba caches the compiled kernels in ``__pycache__`` next to the sources, else in the
    user's cache directory, and refuses to import them if neither is writable (a read-only
    install and home): then use ``fpfm-numba-cache-<uid>`` in the temporary directory if it is
    private to this user, else a fresh private one. A ``NUMBA_CACHE_DIR`` that cannot be
    written falls back the same way, with one warning."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given and _writable(Path(given)):
        return
    here = Path(__file__).parent
    in_tree = [here / sub / "__pycache__" for sub in ("sim", "control")]  # where kernels are
    user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    if not given and (all(_writable(d) for d in in_tree) or _writable(user)):
        return
    user_id = os.getuid() if hasattr(os, "getuid") else os.getpid()
    fallback = Path(tempfile.gettempdir()) / f"fpfm-numba-cache-{user_id}"
    if not _private(fallback):
        fallback = Path(tempfile.mkdtemp(prefix=f"fpfm-numba-cache-{user_id}-"))
    if given:
        print(
            f"fpfm: warning: NUMBA_CACHE_DIR={given} is not writable; caching compiled "
            f"kernels in {fallback}",
            file=sys.stderr,
        )
    _use(fallback)


_numba_cache_fallback()


def _portable_kernels() -> None:
    """The same bits on any x86-64 CPU: numba may vectorise math calls with Intel's SVML
    (when ``icc_rt`` is installed), whose rounding differs from libm's; never let it."""
    os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")
    if "numba" in sys.modules:
        sys.modules["numba"].config.DISABLE_INTEL_SVML = True


_portable_kernels()
