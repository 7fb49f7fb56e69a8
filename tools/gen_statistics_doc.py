"""Rewrite the statistics tables of ``docs/results.md`` and ``docs/sweeps.md`` from the
statistics' records (``fpfm_cli/results/statistics.py``)::

    python tools/gen_statistics_doc.py

Run it after adding or changing a statistic; ``tests/results/test_statistics.py`` fails while a
committed table is out of date.
"""

from __future__ import annotations

from pathlib import Path

from fpfm_cli.results.statistics_doc import TABLES, spliced
from fpfm_cli.runtime.files import atomic_write_text

DOCS = Path(__file__).resolve().parents[1] / "docs"


def main() -> None:
    for name, table in TABLES.items():
        path = DOCS / name
        atomic_write_text(path, spliced(path.read_text(encoding="utf-8"), table()))
        print(f"wrote the statistics table of {path}")


if __name__ == "__main__":
    main()
