"""The pinned reference run, shared by the test and ``tools/pin_reference_trace.py``."""

from __future__ import annotations

from pathlib import Path

from fpfm_cli.experiment.catalog import resolve_experiment
from fpfm_cli.experiment.loading import parse_experiment, read_yaml
from fpfm_cli.runs import runner
from fpfm_cli.runtime.arithmetic import libm_fingerprint

REFERENCE = Path(__file__).parent / "data" / "reference_trace.csv"
REFERENCE_LIBM = REFERENCE.with_suffix(".libm")  # the libm fingerprint of the pinning machine
DURATION = 60.0  # [s] the robots enter the passage at ~45 s


def run_reference(out_dir: Path) -> Path:
    """Run narrow_passage (duration 60 s, run 1, fis) into ``out_dir``; the trace's path."""
    data = read_yaml(resolve_experiment("narrow_passage"))
    data["duration"] = DURATION
    exp = parse_experiment(data, "reference")
    runner.simulate(runner.RunJob(exp, "fis", 1, out_dir))
    return out_dir / "runs" / "fis-seed1.csv"


def same_arithmetic() -> tuple[bool, str]:
    """Whether this machine's libm rounds as the pinning machine's did, and a message."""
    pinned, here = REFERENCE_LIBM.read_text().strip(), libm_fingerprint()
    if pinned == here:
        return True, f"libm fingerprint {here} as pinned"
    return False, (
        f"this platform's arithmetic differs from the reference's (libm fingerprint {here},"
        f" pinned {pinned}: another libm, or a CPU without FMA), so chaotic traces are not"
        " comparable bit for bit; every conclusion-level test still applies"
    )
