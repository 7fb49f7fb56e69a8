"""Build the compiled kernel module: ``python -m fpfm_cli.runtime.kernel_build PATH PACKAGE`` (what
:func:`fpfm_cli.runtime.kernels.build` runs, with ``FPFM_KERNELS=jit``).

Imports every module of ``sim/`` and ``control/`` so that each :func:`.kernels.kernel`
declaration is registered, exports each with its signature through ``numba.pycc`` for this
CPU's model and features, as numba's JIT compiles (:func:`host_features`; a generic CPU of the
architecture where :func:`~fpfm_cli.runtime.kernels.cpu_identity` is ``"generic"``), and renames the
result to PATH.

numba.pycc's ``numba_unpickle`` runs ``pickle.loads`` on every call (numba's JIT memoizes
it), and the Python type of every array a kernel returns is unpickled so (~0.5 µs an array,
about 10 µs a step): :func:`unpickle_once` keeps each unpickled constant in a global of the
module instead. It touches only the boxing of results, never the arithmetic.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys
import tempfile
from pathlib import Path

from fpfm_cli import control, sim
from fpfm_cli.runtime.kernels import KERNELS, cpu_identity


def host_features() -> None:
    """Have pycc's code generator take this CPU's features as the JIT's does (LLVM's host
    features: those a hypervisor masks left out), not the CPU model's nominal ones, which
    could name instructions this machine lacks."""
    from numba.core.codegen import AOTCPUCodegen

    AOTCPUCodegen._customize_tm_features = AOTCPUCodegen._get_host_cpu_features  # type: ignore[method-assign]


def unpickle_once() -> None:
    """Memoize numba's ``PythonAPI.unserialize`` of a serialized constant (a global of the
    module) in a global of its own: the first call unpickles, later ones reuse the object."""
    from llvmlite import ir  # type: ignore[import-untyped]
    from numba.core import cgutils, pythonapi

    original = pythonapi.PythonAPI.unserialize

    def unserialize(self: pythonapi.PythonAPI, structptr: ir.Value) -> ir.Value:
        if not isinstance(structptr, ir.GlobalVariable):
            return original(self, structptr)
        module, builder = self.builder.module, self.builder
        name = f"fpfm.unpickled{structptr.name}"
        memo = module.globals.get(name)
        if memo is None:
            memo = ir.GlobalVariable(module, self.pyobj, name)
            memo.linkage = "internal"
            memo.initializer = ir.Constant(self.pyobj, None)
        with builder.if_then(cgutils.is_null(builder, builder.load(memo)), likely=False):
            builder.store(original(self, structptr), memo)
        obj = builder.load(memo)
        self.incref(obj)  # a new reference, as pickle.loads returns (Py_IncRef: NULL-safe)
        return obj

    pythonapi.PythonAPI.unserialize = unserialize  # type: ignore[method-assign]


def main(path: Path, tree: Path) -> None:
    if Path(sim.__file__).resolve().parent.parent != tree:  # PYTHONSAFEPATH, another install
        sys.exit(f"the build imported another fpfm_cli than {tree}")
    from numba.pycc import CC
    from numba.pycc.platform import external_compiler_works

    if not external_compiler_works():
        sys.exit("no working C compiler (numba.pycc links the module with one)")
    for package in (sim, control):
        for info in pkgutil.iter_modules(package.__path__, f"{package.__name__}."):
            importlib.import_module(info.name)
    unpickle_once()
    cc = CC(path.name.split(".")[0])
    if cpu_identity() == "generic":
        cc.target_cpu = ""  # a generic CPU of the architecture
    else:
        host_features()
        cc.target_cpu = "host"  # this CPU, as numba's JIT compiles: the module's name says which
    for symbol, signature, func in KERNELS:
        cc.export(symbol, signature)(func)
    with tempfile.TemporaryDirectory(prefix=f".{path.name}.build-", dir=path.parent) as tmp:
        cc.output_dir = tmp
        cc.compile()
        os.chmod(Path(tmp) / cc.output_file, 0o755)
        os.replace(Path(tmp) / cc.output_file, path)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))
