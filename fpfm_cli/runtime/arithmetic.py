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
from functools import cache

import numpy as np

SAMPLES = 20_000  # ~0.1 % of random arguments round differently between glibc's variants


@cache
def libm_fingerprint() -> str:
    """16 hex digits hashing libm's sin, cos, atan2, asin and exp on fixed arguments: for
    each of :data:`SAMPLES` pairs x, y = ``random.Random(2020).uniform(-10, 10)`` (drawn in
    turn) the five values ``struct.pack("<5d", ...)`` would pack. The draws are numpy's
    MT19937 continuing ``random``'s state (the same 53-bit doubles), libm is called through
    ``map`` over the builtin ``math`` functions, and the bytes are hashed at once: ~5× faster
    than the plain loop, the same digest."""
    state = random.Random(2020).getstate()[1]
    mt = np.random.RandomState()
    mt.set_state(("MT19937", np.array(state[:-1], dtype=np.uint32), state[-1], 0, 0.0))
    u = -10.0 + 20.0 * mt.random_sample(2 * SAMPLES)  # random.uniform's a + (b - a) * random()
    x, y = u[0::2].tolist(), u[1::2].tolist()
    columns = (
        list(map(math.sin, x)),
        list(map(math.cos, x)),
        list(map(math.atan2, y, x)),
        list(map(math.asin, (u[0::2] / 10).tolist())),
        list(map(math.exp, x)),
    )
    values = np.array(columns, dtype="<f8").T  # (SAMPLES, 5): one struct.pack("<5d") per row
    return hashlib.sha256(values.tobytes()).hexdigest()[:16]
