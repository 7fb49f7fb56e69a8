"""How fpfm's numba kernels are compiled: ``numba.njit(cache=True)``, numba imported on first call.

A kernel of ``sim/`` or ``control/`` is declared with :func:`kernel`. Declaring one imports
no numba, so the commands that only read settings and build scenes (``fpfm validate``,
``schema``, ``scene``, ``list``) never load it. The first call of any kernel configures numba
through its documented environment variables (:func:`configure_numba`), imports it, makes
every kernel declared so far a numba dispatcher (``njit(cache=True)``: no fastmath, libm's
math) and binds it in place of the declaration in fpfm's modules, so that kernels call each
other as numba functions and later calls go to the dispatcher directly. numba compiles each
kernel for the argument types of its first call, caches the machine code on disk per CPU and
loads it from there in later processes. Within :func:`interpreted`, kernels not compiled yet
run as the Python they are written in instead.
"""

from __future__ import annotations

import functools
import hashlib
import os
import stat
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Literal, TypeVar, cast

F = TypeVar("F", bound=Callable[..., Any])

PACKAGE = Path(__file__).resolve().parents[1]  # fpfm_cli
KERNEL_PACKAGES = ("sim", "control")


class Kernel:
    """A kernel declared before numba was imported; its first call makes every such one a
    numba dispatcher (:func:`_compile_declared`)."""

    def __init__(self, func: Callable[..., Any], inline: Literal["never", "always"]) -> None:
        functools.update_wrapper(self, func)
        self.py_func, self.inline = func, inline
        self.dispatcher: Callable[..., Any] | None = None

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if self.dispatcher is None:
            if _interpreting:
                return self.py_func(*args, **kwargs)
            _compile_declared()
        assert self.dispatcher is not None
        return self.dispatcher(*args, **kwargs)


_DECLARED: list[Kernel] = []
_njit: Callable[..., Any] | None = None  # numba.njit once numba is imported
_interpreting = False
_configured = False  # configure_numba ran


@contextmanager
def interpreted() -> Iterator[None]:
    """Within, a kernel not compiled yet runs as Python (the same code and IEEE arithmetic,
    Python's libm): for a few values that are not worth importing numba and compiling, as
    the start checks of ``fpfm validate``. Compiled kernels stay compiled."""
    global _interpreting
    before, _interpreting = _interpreting, True
    try:
        yield
    finally:
        _interpreting = before


def kernel(*, inline: Literal["never", "always"] = "never") -> Callable[[F], F]:
    """Declare a numba kernel (``inline="always"``: a helper inlined into the kernels that
    call it)."""

    def decorate(func: F) -> F:
        if _njit is not None:
            return cast(F, _njit(cache=True, inline=inline)(func))
        declared = Kernel(func, inline)
        _DECLARED.append(declared)
        return cast(F, declared)

    return decorate


def _compile_declared() -> None:
    """Import numba and make every declared kernel a dispatcher, bound in fpfm's modules."""
    global _njit
    configure_numba()
    from numba import njit

    _njit = njit
    for declared in _DECLARED:
        declared.dispatcher = njit(cache=True, inline=declared.inline)(declared.py_func)
    for name, module in list(sys.modules.items()):
        if name.startswith("fpfm_cli.") and module is not None:
            found = [(n, v) for n, v in vars(module).items() if isinstance(v, Kernel)]
            for attr, declared in found:
                setattr(module, attr, declared.dispatcher)


def _writable(directory: Path) -> bool:
    """Whether files can be created in ``directory`` (made if missing), as numba will try."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=directory):
            return True
    except OSError:
        return False


def private(directory: Path) -> bool:
    """Whether ``directory`` is ours alone: made with mode 0700 if missing, else owned by this
    user, writable by nobody else and no symbolic link (numba's cache is pickled: a planted
    one runs code)."""
    try:
        directory.mkdir(mode=0o700, parents=True, exist_ok=True)
        info = os.lstat(directory)
    except OSError:
        return False
    mine = not hasattr(os, "getuid") or info.st_uid == os.getuid()
    return stat.S_ISDIR(info.st_mode) and mine and not info.st_mode & 0o022 and _writable(directory)


def _cache_root() -> Path:
    """Where fpfm's kernel caches live: ``NUMBA_CACHE_DIR``, else ``__pycache__`` in the
    package, else the user's cache (``~/.cache/numba``), the first that is this user's alone
    (:func:`private`: a folder another user can write could hold planted machine code); else
    ``fpfm-numba-cache-<uid>`` in the temporary directory if it is private to this user, else
    a fresh private one. A ``NUMBA_CACHE_DIR`` that is not private falls back the same way,
    with one warning."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given and private(Path(given)):
        return Path(given)
    if not given:
        for candidate in (
            PACKAGE / "__pycache__",
            Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba",
        ):
            if private(candidate):
                return candidate
    user_id = os.getuid() if hasattr(os, "getuid") else os.getpid()
    fallback = Path(tempfile.gettempdir()) / f"fpfm-numba-cache-{user_id}"
    if not private(fallback):
        fallback = Path(tempfile.mkdtemp(prefix=f"fpfm-numba-cache-{user_id}-"))
    if given:
        print(
            f"fpfm: warning: NUMBA_CACHE_DIR={given} is not writable, or not this user's "
            f"alone (owned by another user, writable by others, or a link); caching compiled "
            f"kernels in {fallback}",
            file=sys.stderr,
        )
    return fallback


def sources_digest() -> str:
    """16 hex digits naming the kernels' code: every source of ``sim/`` and ``control/``, this
    module, numba's version and the SVML setting. numba's cache checks only a kernel's own
    file, while a kernel carries the machine code of the kernels it calls from other files:
    keying the cache folder by all of them never loads a kernel built from other sources."""
    from importlib.metadata import version

    digest = hashlib.sha256()
    sources = [PACKAGE / "runtime" / "kernels.py"]
    sources += sorted(p for sub in KERNEL_PACKAGES for p in (PACKAGE / sub).glob("*.py"))
    for path in sources:
        digest.update(path.relative_to(PACKAGE).as_posix().encode() + b"\0" + path.read_bytes())
    for part in (version("numba"), os.environ.get("NUMBA_DISABLE_INTEL_SVML", "")):
        digest.update(b"\0" + part.encode())
    return digest.hexdigest()[:16]


def configure_numba() -> None:
    """numba's environment for fpfm's kernels, set before numba is imported (numba reads it
    then): the same bits on any x86-64 CPU, numba never vectorising math calls with Intel's
    SVML (when ``icc_rt`` is installed), whose rounding differs from libm's; and the cache in
    a folder of its own for these sources (:func:`sources_digest`) under :func:`_cache_root`.
    numba imported before (by a notebook or another library) keeps the settings it read; then
    one warning says so. Called once, by the first kernel call (or earlier by a program that
    imports numba itself, as the tests do)."""
    global _configured
    if _configured:
        return
    _configured = True
    os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")
    if "numba" in sys.modules:
        print(
            "fpfm: warning: numba was imported before fpfm's kernels: its cache folder and "
            "SVML setting are numba's own (import fpfm_cli first, or set "
            "NUMBA_DISABLE_INTEL_SVML=1 before numba, for the CLI's bits)",
            file=sys.stderr,
        )
        return
    os.environ["NUMBA_CACHE_DIR"] = str(_cache_root() / f"fpfm-kernels-{sources_digest()}")
