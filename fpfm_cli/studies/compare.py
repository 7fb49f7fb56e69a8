"""``fpfm compare`` as a function: every controller on the same seeds, added to the results
folder, with compare.csv, compare_claims.csv, compare.md and its figure, and the overview of
every compared experiment beside the folder (:func:`compare`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from fpfm_cli.analysis.compare import claims_frame, compare_frame, compare_table
from fpfm_cli.config import Experiment, Gains
from fpfm_cli.experiment.controllers import Kind, name_of, resolve
from fpfm_cli.experiment.limits import check_command, check_counts
from fpfm_cli.report.compare_report import OVERVIEW, write_compare, write_overview
from fpfm_cli.results.folder import load_summary
from fpfm_cli.results.transaction import SHARED_WAIT, locked
from fpfm_cli.runs.engines import Engine, Progress, Silent
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.studies.run import Plan, Published, load, overridden, record

DEFAULT_CONTROLLERS = ("fis", "fixed")
DEFAULT_RUNS = 20


def names(kinds: str | Sequence[Kind]) -> list[str]:
    """The names ``kinds``' runs are stored under (:func:`.controllers.name_of`): each
    registered or importable, distinct, at least one; a text is comma-separated (``fis,fixed``)."""
    given = kinds if isinstance(kinds, str) else None
    if isinstance(kinds, str):
        kinds = [k.strip() for k in kinds.split(",")]
    for kind in kinds:
        resolve(kind, "--controllers")
    found = [name_of(kind) for kind in kinds]
    if len(set(found)) < len(found):
        written = given if given is not None else ",".join(found)
        raise FpfmError(f"--controllers: expected distinct controllers, found {written!r}")
    if not found:
        raise FpfmError("--controllers: expected at least one controller, found none")
    return found


def check_compared(kinds: Sequence[str], kept: list[dict[str, Any]], folder: Path) -> None:
    """:class:`FpfmError` unless the comparison will hold two controllers: ``kinds`` with
    those of the kept runs of the same settings and seed."""
    others = {run["controller"] for run in kept} - set(kinds)
    if len(kinds) < 2 and not others:
        raise FpfmError(
            f"--controllers: expected at least 2 controllers to compare, found {kinds[0]!r} and "
            f"no other controller's runs of these settings and seed in {folder} "
            f"(one controller alone: fpfm run --controller {kinds[0]})"
        )


@dataclass(frozen=True)
class Compared:
    """A published comparison: the folder (:class:`.run.Published`), the files written, the
    console's table (:func:`.analysis.compare.compare_table`: one row per controller) and
    compare.csv's frame of every measure's mean, interval and paired difference."""

    published: Published
    written: tuple[Path, ...]
    table: pd.DataFrame
    frame: pd.DataFrame

    @property
    def plan(self) -> Plan:
        return self.published.plan

    @property
    def folder(self) -> Path:
        return self.published.folder

    @property
    def verdicts(self) -> pd.DataFrame:
        """compare_claims.csv: the claim's verdict against each baseline."""
        return claims_frame(self.frame)


def plan(
    experiment: str | Path | Experiment,
    controllers: str | Sequence[Kind] = DEFAULT_CONTROLLERS,
    runs: int | None = DEFAULT_RUNS,
    seed: int | None = None,
    fixed_gains: Gains | None = None,
    out: Path = Path("reports"),
    source: str | None = None,
) -> Plan:
    """``fpfm compare``'s settings checked: the controllers (:func:`names`), the experiment
    with ``runs``, ``seed`` and the baseline's ``fixed_gains``
    applied, within the work limits."""
    check_counts(runs, None, seed)
    kinds = names(controllers)
    where, exp = load(experiment, source, kinds)
    exp = overridden(exp, runs, seed)
    if fixed_gains is not None:
        exp = exp.model_copy(
            update={"controller": exp.controller.model_copy(update={"gains": fixed_gains})}
        )
    check_command(f"--runs {exp.runs} × {len(kinds)} controllers", exp, exp.runs * len(kinds))
    return Plan(exp, where, tuple(kinds), Path(out) / exp.name)


def perform(
    chosen: Plan, engine: Engine | None = None, progress: Progress | None = None
) -> Compared:
    """Run ``chosen``'s controllers on the same seeds, publish the folder with the compare
    files, and rewrite the overview beside it."""
    kinds = [str(kind) for kind in chosen.controllers]
    published = record(
        chosen,
        "compare",
        engine,
        progress,
        first=kinds,
        check=lambda kept: check_compared(kinds, kept, chosen.folder),
        write=write_compare,
    )
    out = chosen.folder.parent
    with locked(out / OVERVIEW, wait=SHARED_WAIT):
        written = (
            published.summary,
            *(published.folder / name for name in published.written),
            write_overview(out),
        )
    summary = load_summary(published.summary)
    return Compared(published, written, compare_table(summary), compare_frame(summary))


def compare(
    experiment: str | Path | Experiment,
    controllers: str | Sequence[Kind] = DEFAULT_CONTROLLERS,
    runs: int | None = DEFAULT_RUNS,
    seed: int | None = None,
    fixed_gains: Gains | None = None,
    out: Path = Path("reports"),
    engine: Engine | None = None,
    progress: Progress | None = None,
    source: str | None = None,
) -> Compared:
    """``fpfm compare``: run every controller (the first is the one the claim is about) on
    the same ``runs`` seeds; add them to ``out/<name>``; write compare.md/.csv and the
    overview. ``fixed_gains``: the baseline's gains (default: the YAML's)."""
    chosen = plan(experiment, controllers, runs, seed, fixed_gains, out, source)
    (progress or Silent()).planned(chosen)
    return perform(chosen, engine, progress)
