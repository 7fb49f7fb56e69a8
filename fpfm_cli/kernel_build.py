"""Build the compiled kernel module: ``python -m fpfm_cli.kernel_build PATH`` (what
:func:`fpfm_cli.kernels.build` runs, with ``FPFM_KERNELS=jit``).

Imports every module of ``sim/`` and ``control/`` so that each :func:`~fpfm_cli.kernels.kernel`
declaration is registered, exports each with its signature through ``numba.pycc`` for a
generic CPU of this architecture, and renames the result to PATH.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import sys
import tempfile
from pathlib import Path

from fpfm_cli import control, sim
from fpfm_cli.kernels import KERNELS


def main(path: Path) -> None:
    from numba.pycc import CC
    from numba.pycc.platform import external_compiler_works

    if not external_compiler_works():
        sys.exit("no working C compiler (numba.pycc links the module with one)")
    for package in (sim, control):
        for info in pkgutil.iter_modules(package.__path__, f"{package.__name__}."):
            importlib.import_module(info.name)
    cc = CC(path.name.split(".")[0])
    cc.target_cpu = ""  # generic: the same code on every CPU of the architecture
    for symbol, signature, func in KERNELS:
        cc.export(symbol, signature)(func)
    with tempfile.TemporaryDirectory(prefix=".fpfm-kernels-", dir=path.parent) as tmp:
        cc.output_dir = tmp
        cc.compile()
        os.chmod(Path(tmp) / cc.output_file, 0o755)
        os.replace(Path(tmp) / cc.output_file, path)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
