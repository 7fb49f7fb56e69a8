"""The libm fingerprint: the vectorised computation hashes what the plain loop hashes (the
pinned ``tests/data/reference_trace.libm`` names the platform the reference trace holds on)."""

from __future__ import annotations

import hashlib
import math
import random
import struct

from fpfm_cli.runtime.arithmetic import SAMPLES, libm_fingerprint


def test_the_fingerprint_is_the_plain_loops() -> None:
    rng, digest = random.Random(2020), hashlib.sha256()
    for _ in range(SAMPLES):
        x, y = rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0)
        values = (math.sin(x), math.cos(x), math.atan2(y, x), math.asin(x / 10), math.exp(x))
        digest.update(struct.pack("<5d", *values))
    assert libm_fingerprint() == digest.hexdigest()[:16]
