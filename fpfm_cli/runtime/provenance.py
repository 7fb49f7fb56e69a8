"""What a result depends on beyond its YAML and seed: the code and the platform's arithmetic.

Recorded in summary.json and in a sweep cell's key, so that results computed by other code
(a behaviour change between commits of one version) or on a platform whose libm rounds
differently are never mixed with, or reused for, these.
"""

from __future__ import annotations

import hashlib
from functools import cache
from pathlib import Path

from fpfm_cli import __version__
from fpfm_cli.runtime.arithmetic import libm_fingerprint

PACKAGE = Path(__file__).resolve().parents[1]  # fpfm_cli


@cache
def code_digest() -> str:
    """16 hex digits hashing every Python source and data file of the installed package."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*")):
        if path.suffix in (".py", ".yaml") and "__pycache__" not in path.parts:
            digest.update(path.relative_to(PACKAGE).as_posix().encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def provenance() -> dict[str, str]:
    """fpfm's version, the digest of its code and the libm fingerprint."""
    return {"fpfm": __version__, "code": code_digest(), "libm": libm_fingerprint()}
