"""How fpfm's numba kernels are compiled: ahead of time once per install, else numba's JIT.

A kernel of ``sim/`` or ``control/`` is declared with :func:`kernel` and the numba types of
its arguments; a helper that only other kernels call has no signature. On first use after an
install (or an edit of those packages) the kernels are compiled ahead of time with
``numba.pycc`` into one extension module, ``fpfm_kernels_<digest>`` in the kernel cache (the
folder numba's cache uses), once, under a lock, published by an atomic rename. Later
processes, pool and Dask workers included, load that module and never import numba. The
digest covers the sources of ``sim/`` and ``control/``, this file and the build's,
numba's and numpy's versions, the interpreter and the CPU (:func:`cpu_identity`), so a stale
module, or one built on another kind of CPU sharing the cache folder, is never loaded.

If the module cannot be built (no C compiler, no setuptools, a numba without pycc) the
kernels are numba's ``njit(cache=True)`` functions as before, silently but for one line in
``fpfm --version``. ``FPFM_KERNELS=jit`` forces numba's JIT, ``FPFM_KERNELS=aot`` the
compiled module (an error when it cannot be built); by default (``auto``) the compiled
module is used unless ``NUMBA_CPU_NAME``, ``NUMBA_CPU_FEATURES`` or ``NUMBA_DISABLE_JIT``
asks numba itself for something. Both give the same bits: pycc compiles for this CPU's model
and features as numba's JIT does (a generic CPU of the architecture where ``/proc/cpuinfo``
cannot be read), and the kernels' arithmetic does not depend on the CPU (docs/architecture.md).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import importlib.machinery
import importlib.metadata
import importlib.util
import os
import platform
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from types import ModuleType
from typing import Any, Literal, TypeVar

import numpy as np

F = TypeVar("F", bound=Callable[..., Any])

PACKAGE = Path(__file__).resolve().parents[1]  # fpfm_cli
KERNEL_PACKAGES = ("sim", "control")
MODES = ("auto", "aot", "jit")
BUILD_SECONDS = 30  # about what the build takes on an idle core (the message's estimate)
# numba settings that only its JIT honours: with any of them set, auto mode uses the JIT
JIT_SETTINGS = ("NUMBA_CPU_NAME", "NUMBA_CPU_FEATURES", "NUMBA_DISABLE_JIT")
_DTYPES = {"f8": np.dtype(np.float64), "i8": np.dtype(np.int64), "b1": np.dtype(np.bool_)}

# every kernel with a signature, as declared: (symbol in the compiled module, signature,
# function); the build exports them all
KERNELS: list[tuple[str, str, Callable[..., Any]]] = []


class KernelBuildError(RuntimeError):
    """The compiled module could not be built; the message says why in one line.
    ``transient``: the build was killed (a signal, the OOM killer), so a later process tries
    again instead of keeping to the JIT."""

    def __init__(self, message: str, transient: bool = False) -> None:
        super().__init__(message)
        self.transient = transient


def kernel(
    signature: str | None = None, *, inline: Literal["never", "always"] = "never"
) -> Callable[[F], F]:
    """Declare a kernel: ``signature`` is the numba types of its arguments,
    e.g. ``"(f8[:, :], f8[:], f8, i8)"`` (arrays ``f8``/``i8``/``b1`` of any layout), or
    None for a helper that only other kernels call (``inline="always"`` inlines it there).
    """

    def decorate(func: F) -> F:
        compiled = state.module()
        if signature is not None:
            KERNELS.append((_symbol(func), signature, func))
        if compiled is not None:
            if signature is None:
                return func  # inlined or called only inside the compiled kernels
            return _checked(getattr(compiled, _symbol(func)), func, signature)
        from numba import njit

        return njit(cache=True, inline=inline)(func)  # type: ignore[return-value]

    return decorate


def _symbol(func: Callable[..., Any]) -> str:
    """``fpfm_cli.sim.geometry._ray_cast`` -> ``sim_geometry___ray_cast``."""
    module = func.__module__.removeprefix("fpfm_cli.").replace(".", "_")
    return f"{module}__{func.__name__}"


def _array_args(signature: str) -> list[tuple[int, np.dtype[Any], int]]:
    """(position, dtype, ndim) of each array argument of a signature like ``"(f8[:, :], i8)"``."""
    inner, args, depth, start = signature.strip()[1:-1], [], 0, 0
    for k, char in enumerate(inner + ","):
        depth += (char == "[") - (char == "]")
        if char == "," and depth == 0:
            args.append(inner[start:k].strip())
            start = k + 1
    found = []
    for position, arg in enumerate(a for a in args if a):
        name, _, dims = arg.partition("[")
        if dims:
            found.append((position, _DTYPES[name.strip()], dims.count(",") + 1))
    return found


def _checked(compiled: Callable[..., Any], func: Callable[..., Any], signature: str) -> Any:
    """``compiled`` behind a check of its array arguments' dtype and dimensions (the compiled
    module trusts its caller: a wrong array would be read as the declared type), with
    ``func``'s parameters and defaults. The check is generated code (as in ``dataclasses``):
    one inline test per array, a fraction of a microsecond, the kernels' hot path."""
    arrays = _array_args(signature)
    code = func.__code__
    names = code.co_varnames[: code.co_argcount]
    defaults = func.__defaults__ or ()
    first_default = len(names) - len(defaults)
    params = ", ".join(
        name if k < first_default else f"{name}=_defaults[{k - first_default}]"
        for k, name in enumerate(names)
    )
    suspect = " or ".join(
        f"type({names[p]}) is not _ndarray or {names[p]}.ndim != {ndim} "
        f"or {names[p]}.dtype != _dtype{p}"
        for p, _, ndim in arrays
    )
    args = ", ".join(names)
    source = f"def {func.__name__}({params}):\n"
    if suspect:
        source += f"    if {suspect}:\n        _check(({args},))\n"
    source += f"    return _compiled({args})\n"

    def check(given: tuple[Any, ...]) -> None:
        for position, dtype, ndim in arrays:
            value = given[position]
            if not (isinstance(value, np.ndarray) and value.ndim == ndim and value.dtype == dtype):
                raise TypeError(
                    f"{func.__qualname__}: {names[position]} must be a {ndim}-d {dtype} array, "
                    f"not {getattr(value, 'ndim', '?')}-d {getattr(value, 'dtype', type(value))}"
                )

    namespace: dict[str, Any] = {
        "_compiled": compiled,
        "_defaults": defaults,
        "_ndarray": np.ndarray,
    }
    namespace |= {"_check": check} | {f"_dtype{p}": dtype for p, dtype, _ in arrays}
    exec(source, namespace)
    call = namespace[func.__name__]
    call.__doc__, call.__qualname__, call.__module__ = (
        func.__doc__,
        func.__qualname__,
        func.__module__,
    )
    call.__wrapped__ = func
    return call


def cache_dir() -> Path:
    """Where the compiled module lives: numba's cache folder for fpfm (``NUMBA_CACHE_DIR``
    when set, which :mod:`fpfm_cli` falls back to a private temporary folder when nothing
    else is writable; else ``__pycache__`` in the package; else the user's cache)."""
    given = os.environ.get("NUMBA_CACHE_DIR")
    if given:
        return Path(given)
    from fpfm_cli import _writable

    in_tree = PACKAGE / "__pycache__"
    if _writable(in_tree):
        return in_tree
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"


def cpu_identity() -> str:
    """16 hex digits naming this CPU as the kernel reports it (vendor, family, model and the
    flags left to this machine, from ``/proc/cpuinfo``: two CPUs alike in these compile
    alike), or ``"generic"`` where it cannot be read (the module is then built for a generic
    CPU of the architecture)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as info:
            first = info.read(65536).split("\n\n", 1)[0]  # the first processor's block
    except OSError:
        return "generic"
    fields = ("vendor_id", "cpu family", "model", "flags")
    kept = [line for line in first.splitlines() if line.split(":")[0].strip() in fields]
    if len(kept) < len(fields):
        return "generic"
    return hashlib.sha256("\n".join(kept).encode()).hexdigest()[:16]


def digest() -> str:
    """16 hex digits naming the compiled module of these sources, numba, numpy and Python."""
    h = hashlib.sha256()
    sources = [Path(__file__).resolve(), PACKAGE / "runtime" / "kernel_build.py"]
    sources += sorted(p for sub in KERNEL_PACKAGES for p in (PACKAGE / sub).glob("*.py"))
    for path in sources:
        h.update(path.relative_to(PACKAGE).as_posix().encode() + b"\0" + path.read_bytes())
    for part in (
        importlib.metadata.version("numba"),
        np.__version__,
        sys.implementation.cache_tag,
        platform.machine(),
        cpu_identity(),
    ):
        h.update(b"\0" + part.encode())
    return h.hexdigest()[:16]


def module_path() -> Path:
    """The compiled module's file for the sources in this tree."""
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    return cache_dir() / f"fpfm_kernels_{digest()}{suffix}"


def _load(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(path.name.split(".")[0], path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def build(path: Path) -> None:
    """Compile the kernels into ``path`` in a subprocess (numba's JIT mode there), under a lock
    beside it, unless another process built it meanwhile; raise :class:`KernelBuildError`."""
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = os.open(path.parent / f".{path.name}.lock", os.O_RDWR | os.O_CREAT, 0o600)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)  # a concurrent build finishes first
        if path.exists():
            return
        for debris in path.parent.glob(f".{path.name}.build-*"):  # a killed build's folder
            shutil.rmtree(debris, ignore_errors=True)
        print(
            f"fpfm: compiling fpfm's kernels once for this install (~{BUILD_SECONDS} s) ...",
            file=sys.stderr,
            flush=True,
        )
        done = subprocess.run(
            [sys.executable, "-m", "fpfm_cli.runtime.kernel_build", str(path), str(PACKAGE)],
            env=os.environ | {"FPFM_KERNELS": "jit"},
            cwd=PACKAGE.parent,  # this tree's fpfm_cli, whatever the caller's directory holds
            capture_output=True,
            text=True,
        )
        if done.returncode < 0:
            raise KernelBuildError(f"the build was killed (signal {-done.returncode})", True)
        if done.returncode != 0 or not path.exists():
            lines = (done.stderr or done.stdout).strip().splitlines() or ["no output"]
            raise KernelBuildError(lines[-1])
    finally:
        os.close(lock)


class _State:
    """The mode this process settled on, decided at the first kernel's declaration."""

    def __init__(self) -> None:
        self.decided = False
        self.compiled: ModuleType | None = None
        self.reason = ""  # why building the compiled module failed

    def module(self) -> ModuleType | None:
        """The compiled module, or None for numba's JIT."""
        if not self.decided:
            try:
                self.compiled, self.reason = _decide()
            except KernelBuildError as exc:  # a bad FPFM_KERNELS: one line, exit code 2
                print(f"fpfm: {exc}", file=sys.stderr)
                raise SystemExit(2) from None
            self.decided = True
        return self.compiled


def _decide() -> tuple[ModuleType | None, str]:
    mode = os.environ.get("FPFM_KERNELS", "auto").strip().lower() or "auto"
    if mode not in MODES:
        raise KernelBuildError(f"FPFM_KERNELS={mode}: expected one of {', '.join(MODES)}")
    if mode == "jit":
        return None, ""
    asked = [name for name in JIT_SETTINGS if os.environ.get(name)]
    if mode == "auto" and asked:
        return None, ""
    path = module_path()
    failed = path.with_name(f"{path.name}.failed")  # an earlier build's error: not again
    try:
        if mode == "auto" and failed.exists():
            return None, failed.read_text(encoding="utf-8").strip()
        if not path.exists():
            build(path)
        return _load(path), ""
    except (OSError, ImportError, KernelBuildError) as exc:
        cause = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if mode == "aot":
            raise KernelBuildError(
                f"FPFM_KERNELS=aot: compiling the kernels failed: {cause}"
            ) from None
        if isinstance(exc, KernelBuildError) and exc.transient:
            return None, cause  # not recorded: the next process builds again
        reason = f"{cause} (remove {failed} to try again)"
        with contextlib.suppress(OSError):
            failed.write_text(reason + "\n", encoding="utf-8")
        return None, reason


state = _State()


def fallback_note() -> str:
    """The line ``fpfm --version`` adds when the compiled module could not be built and the
    kernels fell back to numba's JIT (empty otherwise, and when ``FPFM_KERNELS`` or a numba
    setting chose the JIT)."""
    path = module_path()
    if (
        not state.decided
        and os.environ.get("FPFM_KERNELS", "auto").strip().lower() in ("", "auto", "aot")
        and not path.exists()
        and not path.with_name(f"{path.name}.failed").exists()
    ):  # nothing built yet: --version does not compile
        return f"kernels: not compiled yet (the first run compiles them, ~{BUILD_SECONDS} s)"
    state.module()
    if not state.reason:
        return ""
    return f"kernels: numba's JIT (compiling them ahead of time failed: {state.reason})"
