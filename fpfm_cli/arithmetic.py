"""Which arithmetic this machine does: a fingerprint of its libm, recorded with results.

fpfm's step is CPU-independent on x86-64 (IEEE arithmetic in a fixed order in the numba
kernels, no BLAS, no SIMD transcendental functions), but it calls the platform's libm for
sin, cos, atan2, asin and exp. glibc picks the same FMA code on every CPU with AVX2 + FMA;
a CPU without FMA, another libm or another platform rounds some of those calls
differently, and a chaotic run then drifts. The fingerprint tells such a platform apart:
traces from two machines with the same fingerprint are identical bit for bit.
"""

from __future__ import annotations

import hashlib
import math
import random
import struct
from functools import cache

# ~0.1 % of random arguments round differently between glibc's variants: 4,000 arguments × 5
# functions differ in ~20 values, so two such libms share a fingerprint with odds ~e^-20
SAMPLES = 4_000


@cache
def libm_fingerprint() -> str:
    """16 hex digits hashing libm's sin, cos, atan2, asin and exp on fixed arguments."""
    rng = random.Random(2020)
    digest = hashlib.sha256()
    for _ in range(SAMPLES):
        x, y = rng.uniform(-10.0, 10.0), rng.uniform(-10.0, 10.0)
        values = (math.sin(x), math.cos(x), math.atan2(y, x), math.asin(x / 10), math.exp(x))
        digest.update(struct.pack("<5d", *values))
    return digest.hexdigest()[:16]
