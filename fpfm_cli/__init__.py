"""fpfm: fuzzy-tuned potential-field formation control (Elkilany et al., Robotics 2020)."""

import importlib.util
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


_BLAS_PROBE = "scipy.linalg.cython_blas"


class _NoBlasProbe:
    """numba's first kernel call imports ``numba.np.arraymath``, whose import imports
    ``scipy.linalg`` (0.2-0.3 s, more than the rest of the call) only to learn whether its
    ``np.convolve``/``np.correlate`` may call BLAS. fpfm's kernels never call BLAS (the step
    must not depend on the CPU), so let that one probe find no BLAS: scipy and numba's linear
    algebra import as usual afterwards (in jitted code ``np.dot``, ``np.linalg`` still use
    BLAS; only those two functions then loop in numba)."""

    @staticmethod
    def find_spec(name: str, path: object = None, target: object = None) -> object:
        if name != "numba.np.arraymath":
            return None
        sys.meta_path.remove(_NoBlasProbe)  # type: ignore[arg-type]
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None:
            return spec
        load = spec.loader.exec_module

        def exec_module(module: object) -> None:
            blocked = _BLAS_PROBE not in sys.modules
            if blocked:
                sys.modules[_BLAS_PROBE] = None  # type: ignore[assignment]  # ImportError
            try:
                load(module)  # type: ignore[arg-type]
            finally:
                if blocked:
                    del sys.modules[_BLAS_PROBE]

        spec.loader.exec_module = exec_module  # type: ignore[method-assign]
        return spec


if "numba.np.arraymath" not in sys.modules:
    sys.meta_path.insert(0, _NoBlasProbe)  # type: ignore[arg-type]
