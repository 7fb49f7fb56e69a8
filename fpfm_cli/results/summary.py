"""summary.json: what a results folder's runs are (settings, versions, geometry, per run ×
robot statistics), written atomically; read and checked by :mod:`fpfm_cli.results.folder`."""

from __future__ import annotations

import platform
from importlib import metadata
from pathlib import Path
from typing import Any

from fpfm_cli import __version__
from fpfm_cli.config import Experiment
from fpfm_cli.config.fis import spec_to_dict
from fpfm_cli.experiment.controllers import fixed_gains, uses_potential_field
from fpfm_cli.experiment.loading import resolved_dict
from fpfm_cli.experiment.scene import build_scene, geometry_record
from fpfm_cli.runtime.files import atomic_write_json
from fpfm_cli.runtime.provenance import provenance


def versions() -> dict[str, str]:
    """Versions of Python and the packages that shape the numbers, the digest of fpfm's code
    and the platform's libm fingerprint (:mod:`fpfm_cli.runtime.provenance`)."""
    out = {"python": platform.python_version()}
    out |= {k: v for k, v in provenance().items() if k != "fpfm"}
    for pkg in ("numpy", "numba", "scipy", "scikit-fuzzy", "pandas", "pydantic"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def summary_record(exp: Experiment, source: str, runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The content of summary.json: ``settings`` hold the controllers in force
    (:func:`.resolved_dict`), ``fis`` and ``fixed_gains`` (the FIS and the baseline's gains the
    runs used) are there when a potential-field controller is one of them."""
    scene = build_scene(exp)
    derived: dict[str, Any] = {}
    if uses_potential_field(exp.in_force):
        derived = {"fis": spec_to_dict(exp.fis), "fixed_gains": fixed_gains(exp).model_dump()}
    return {
        "fpfm_version": __version__,
        "versions": versions(),
        "experiment": exp.name,
        "source": source,
        "description": exp.description,
        "settings": resolved_dict(exp),
        **derived,
        "geometry": geometry_record(exp, scene),
        "runs": runs,
    }


def write_summary(out_dir: Path, record: dict[str, Any]) -> Path:
    """Write summary.json atomically."""
    return atomic_write_json(out_dir / "summary.json", record)
