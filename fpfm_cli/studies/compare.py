"""``fpfm compare`` as a function: every controller on the same seeds, added to the results
folder block by block of a design fixed before any result (:class:`.design.Design`), with
compare.csv, compare_claims.csv, compare.md and its figure, design.json, and the overview of
every compared experiment beside the folder (:func:`compare`)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import pandas as pd

from fpfm_cli.analysis.compare import claims_frame, compare_frame, compare_table, decisions
from fpfm_cli.analysis.design import Design
from fpfm_cli.config import Experiment, Gains
from fpfm_cli.experiment.controllers import Kind, name_of, resolve
from fpfm_cli.experiment.limits import check_command, check_counts
from fpfm_cli.experiment.loading import expanded
from fpfm_cli.report.compare_report import (
    OVERVIEW,
    check_design,
    write_compare,
    write_design,
    write_overview,
)
from fpfm_cli.results.folder import group_name, load_summary
from fpfm_cli.results.transaction import SHARED_WAIT, locked
from fpfm_cli.runs.engines import Engine, Progress, Silent
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.studies.run import Plan, Published, load, overridden, record

DEFAULT_CONTROLLERS = ("fis", "fixed")
DEFAULT_BLOCK = 20  # pairs per look (docs/statistics.md, "The design")
DEFAULT_MAX_PAIRS = 80  # the cap: four looks


def design_of(runs: int | None, block: int | None, max_pairs: int | None) -> Design:
    """The design ``fpfm compare`` runs: fixed n (one look) with ``runs``, else blocks of
    ``block`` pairs up to ``max_pairs`` (:data:`DEFAULT_BLOCK`; without ``max_pairs``, the
    multiple of ``block`` nearest :data:`DEFAULT_MAX_PAIRS`)."""
    if runs is not None and (block is not None or max_pairs is not None):
        raise FpfmError(
            "--runs: expected either --runs N (a fixed n) or --block/--max-pairs (blocks up "
            "to a cap), found both"
        )
    for option, value in (("--runs", runs), ("--block", block), ("--max-pairs", max_pairs)):
        if value is not None and value < 1:
            raise FpfmError(f"{option}: expected a whole number >= 1, found {value}")
    if runs is not None:
        return Design.fixed(runs)
    block = DEFAULT_BLOCK if block is None else block
    # without --max-pairs: the whole blocks nearest the default cap (--block 30: 90 pairs)
    cap = block * max(1, round(DEFAULT_MAX_PAIRS / block)) if max_pairs is None else max_pairs
    if cap < block or cap % block:
        raise FpfmError(f"--max-pairs: expected a multiple of --block {block}, found {cap}")
    return Design(block, cap)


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
class ComparePlan(Plan):
    """:class:`.run.Plan` with the design whose blocks will run (``experiment.runs`` is the
    design's cap)."""

    design: Design

    def block(self, k: int) -> Plan:
        """The plan of runs 1..k·block (look ``k``)."""
        exp = self.experiment.model_copy(update={"runs": self.design.pairs(k)})
        return replace(self, experiment=exp)


@dataclass(frozen=True)
class Compared:
    """A published comparison: the folder (:class:`.run.Published`), the files written, the
    console's table (:func:`.analysis.compare.compare_table`: one row per controller) and
    compare.csv's frame of every measure's mean, interval and paired difference, and the
    looks run (the pairs of the last one are in the folder)."""

    published: Published
    written: tuple[Path, ...]
    table: pd.DataFrame
    frame: pd.DataFrame
    design: Design
    looks: int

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
    runs: int | None = None,
    seed: int | None = None,
    fixed_gains: Gains | None = None,
    out: Path = Path("reports"),
    source: str | None = None,
    block: int | None = None,
    max_pairs: int | None = None,
) -> ComparePlan:
    """``fpfm compare``'s settings checked: the controllers (:func:`names`), the design
    (:func:`design_of`), the experiment with ``seed`` and the baseline's ``fixed_gains``
    applied, within the work limits at the design's cap, and the same design as the folder's
    earlier comparison of these settings and seed, if any (``design.json``)."""
    check_counts(runs, None, seed)
    design = design_of(runs, block, max_pairs)
    kinds = names(controllers)
    where, exp = load(experiment, source, kinds)
    exp = overridden(exp, design.max_pairs, seed)
    if fixed_gains is not None:
        exp = exp.model_copy(
            update={"controller": exp.controller.model_copy(update={"gains": fixed_gains})}
        )
    check_command(f"--runs {exp.runs} × {len(kinds)} controllers", exp, exp.runs * len(kinds))
    folder = Path(out) / exp.name
    check_design(folder, group_name(expanded(exp)), design)
    return ComparePlan(exp, where, tuple(kinds), folder, design)


def perform(
    chosen: ComparePlan, engine: Engine | None = None, progress: Progress | None = None
) -> Compared:
    """Run ``chosen``'s design: look k adds runs k·block (the controllers on the same seeds,
    runs the folder keeps not run again) and publishes the folder with the compare files and
    design.json; the looks stop once every claim is decided (each claim keeps the verdict of
    its first decision) or at the cap. Then rewrite the overview beside the folder."""
    kinds = [str(kind) for kind in chosen.controllers]
    group = group_name(expanded(chosen.experiment))

    def write(staging: Path) -> list[Path]:
        design = write_design(staging, group, chosen.design, chosen.folder)
        return [design, *write_compare(staging)]

    for k in range(1, chosen.design.looks + 1):
        published = record(
            chosen.block(k),
            "compare",
            engine,
            progress,
            first=kinds,
            check=lambda kept: check_compared(kinds, kept, chosen.folder),
            write=write,
            reuse=True,
        )
        summary = load_summary(published.summary)
        if all(d.verdict != "inconclusive" for d in decisions(summary, chosen.design).values()):
            break
    out = chosen.folder.parent
    with locked(out / OVERVIEW, wait=SHARED_WAIT):
        written = (
            published.summary,
            *(published.folder / name for name in published.written),
            write_overview(out),
        )
    frame = compare_frame(summary, chosen.design)
    return Compared(published, written, compare_table(summary), frame, chosen.design, k)


def compare(
    experiment: str | Path | Experiment,
    controllers: str | Sequence[Kind] = DEFAULT_CONTROLLERS,
    runs: int | None = None,
    seed: int | None = None,
    fixed_gains: Gains | None = None,
    out: Path = Path("reports"),
    engine: Engine | None = None,
    progress: Progress | None = None,
    source: str | None = None,
    block: int | None = None,
    max_pairs: int | None = None,
) -> Compared:
    """``fpfm compare``: run every controller (the first is the one the claim is about) on
    the same seeds, block by block of the design (``runs``: a fixed n, one look; else blocks
    of ``block`` pairs up to ``max_pairs``, :func:`design_of`), until every claim is decided;
    add them to ``out/<name>``; write compare.md/.csv, design.json and the overview.
    ``fixed_gains``: the baseline's gains (default: the YAML's)."""
    chosen = plan(experiment, controllers, runs, seed, fixed_gains, out, source, block, max_pairs)
    (progress or Silent()).planned(chosen)
    return perform(chosen, engine, progress)
