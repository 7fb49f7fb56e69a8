"""Regenerate ``docs/experiments.md`` (every key of an experiment YAML, from the pydantic models)
and the formation pictures it shows (``docs/img/formation-<shape>.png``)::

    python tools/gen_experiments_doc.py

Run it after changing the schema (a field, its type, default or description) or a formation
shape; ``tests/config/test_schema.py`` fails while the committed file is out of date.
"""

from __future__ import annotations

from pathlib import Path

from fpfm_cli.config import Formation
from fpfm_cli.experiment import schema_doc
from fpfm_cli.report.scene_plot import plot_formation
from fpfm_cli.runtime.files import atomic_savefig, atomic_write_text
from fpfm_cli.sim.formation import formation_offsets, formation_pairs

DOCS = Path(__file__).resolve().parents[1] / "docs"
R_FORM = Formation.model_fields["r_form"].default  # the schema's default [m]


def main() -> None:
    for shape in schema_doc.FORMATION_SHAPES:
        n, custom = schema_doc.formation_example(shape)
        offsets = formation_offsets(shape, n, R_FORM, custom)
        pairs = formation_pairs(offsets, R_FORM, "formation")
        figure = plot_formation(offsets, pairs, R_FORM, f"{shape} ({n} robots)")
        path = DOCS / schema_doc.FORMATION_PICTURE.format(shape=shape)
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_savefig(figure, path, dpi=80, metadata={"Software": None})
    atomic_write_text(DOCS / "experiments.md", schema_doc.markdown())
    print(f"wrote {DOCS / 'experiments.md'} and {len(schema_doc.FORMATION_SHAPES)} pictures")


if __name__ == "__main__":
    main()
