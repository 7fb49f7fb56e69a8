"""Traces do not depend on the x86-64 CPU: a full run is byte-identical with the code paths an
AVX2 laptop takes (numpy without AVX-512, OpenBLAS's Haswell kernels, numba compiling for
Haswell) as with this machine's own.

The emulated run is a subprocess with its own numba cache (``FPFM_TEST_AVX2_CACHE``, set by
``.ci/run`` so that the compiled kernels are shared with its second reference-trace run).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

AVX2 = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
    "OPENBLAS_CORETYPE": "Haswell",
    "NUMBA_CPU_NAME": "haswell",
}
RUN = """
import sys
from pathlib import Path
from fpfm_cli.runs import runner
from fpfm_cli.experiment.loading import load_experiment
exp = load_experiment("narrow_passage")
for controller in ("fis", "fixed"):
    runner.simulate(runner.RunJob(exp, controller, 1, Path(sys.argv[1])))
"""


def _run(out: Path, env: dict[str, str]) -> dict[str, bytes]:
    subprocess.run([sys.executable, "-c", RUN, str(out)], env=env, check=True, timeout=600)
    return {p.name: p.read_bytes() for p in sorted((out / "runs").glob("*.csv"))}


def test_full_run_is_byte_identical_on_an_avx2_cpu(tmp_path):
    cache = os.environ.get("FPFM_TEST_AVX2_CACHE") or str(tmp_path / "numba-avx2")
    here = _run(tmp_path / "here", dict(os.environ))
    there = _run(tmp_path / "avx2", dict(os.environ) | AVX2 | {"NUMBA_CACHE_DIR": cache})
    assert list(here) == ["fis-seed1.csv", "fixed-seed1.csv"] and list(there) == list(here)
    # both runs use this machine's libm: a difference is the CPU's code path, never the platform
    for name in here:
        assert here[name] == there[name], f"{name} differs under {AVX2}"
