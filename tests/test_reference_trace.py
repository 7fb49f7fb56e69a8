"""Behaviour is pinned: one short run must reproduce the stored reference trace byte for byte.

Re-pin ``tests/data/reference_trace.csv`` with ``python tools/pin_reference_trace.py`` only
when behaviour changes on purpose, and say why in the commit. The run: narrow_passage with
``duration: 60`` (the robots enter the passage at ~45 s), run 1, controller fis. On a
platform whose libm rounds differently (its fingerprint differs from the pinned one) a
mismatch is reported as a skip that says so, not as a regression.
"""

import pytest
from reference_run import REFERENCE, run_reference, same_arithmetic


def first_difference(a: bytes, b: bytes) -> str:
    """The first line where two trace texts differ, for the failure message."""
    for number, (x, y) in enumerate(zip(a.splitlines(), b.splitlines(), strict=False), 1):
        if x != y:
            return f"line {number}: {x.decode()!r} != {y.decode()!r}"
    return f"lengths {len(a.splitlines())} != {len(b.splitlines())} lines"


def test_short_run_matches_the_stored_reference(tmp_path):
    now, ref = run_reference(tmp_path).read_bytes(), REFERENCE.read_bytes()
    if now != ref:
        same, message = same_arithmetic()
        if not same:
            pytest.skip(message)
        pytest.fail(f"trace differs from {REFERENCE.name}: {first_difference(now, ref)}")
