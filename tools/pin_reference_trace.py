"""Re-pin ``tests/data/reference_trace.csv``: the one trace the test suite compares bit for bit.

Run it only when behaviour changes on purpose, and say why in the commit::

    python tools/pin_reference_trace.py

The run: the bundled narrow_passage with ``duration: 60`` (the robots enter the passage at
~45 s), run 1 of the experiment's seed, the ``fis`` controller. ``reference_trace.libm``
records the libm fingerprint of the machine that pinned it (``fpfm_cli.runtime.arithmetic``), so
the test can tell a platform whose arithmetic differs from a regression.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from reference_run import REFERENCE, REFERENCE_LIBM, run_reference  # noqa: E402

from fpfm_cli.runtime.arithmetic import libm_fingerprint  # noqa: E402


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        trace = run_reference(Path(tmp))
        shutil.copyfile(trace, REFERENCE)
    REFERENCE_LIBM.write_text(libm_fingerprint() + "\n")
    print(f"pinned {REFERENCE.relative_to(REPO)} (libm fingerprint {libm_fingerprint()})")


if __name__ == "__main__":
    main()
