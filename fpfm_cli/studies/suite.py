"""A suite: the worlds of a family × seeds × controllers, in memory, paired by world and seed
(``fpfm worlds compare``, docs/worlds.md).

Every controller runs world w's seeds 1..runs with the same noise streams, so the pairs are
(world, seed). The verdict over worlds is :mod:`.analysis.compare`'s, on the claim of the
family's paper experiment, its pairs the suite's (world, seed) pairs: with one seed per world
(the default), one pair per world. The runs of one controller are batched together across
worlds (:func:`.runs.runner.batch_keys`: each run in its own world, the worlds' experiments
otherwise alike).
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from fpfm_cli.analysis.compare import ALL, claims_frame, compare_frame, per_run
from fpfm_cli.config import Experiment
from fpfm_cli.experiment.controllers import Kind
from fpfm_cli.experiment.difficulty import NAMES
from fpfm_cli.experiment.grid import Cell
from fpfm_cli.experiment.limits import check_command, check_counts
from fpfm_cli.experiment.worlds import Spec, World, generate, load_family
from fpfm_cli.runs import engines
from fpfm_cli.runs.engines import Engine, Progress, Silent
from fpfm_cli.runs.runner import RunJob
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.studies.compare import DEFAULT_CONTROLLERS, names

if TYPE_CHECKING:
    from fpfm_cli.report.sweep_report import Worlds

DEFAULT_WORLDS = 50
DEFAULT_RUNS = 1
Group = tuple[Cell, str, list[dict[str, Any]]]  # a grid cell, a controller, its runs' entries


def world_source(spec: Spec, world: World) -> str:
    """Where a world came from, as its errors name it: ``SPEC (world 7)``."""
    return f"{spec.source} (world {world.index})"


@dataclass(frozen=True)
class SuitePlan:
    """What a suite is about to run: the family, its worlds (each validated) and their
    experiments, the controllers and the seeds per world."""

    spec: Spec
    worlds: tuple[World, ...]
    experiments: tuple[Experiment, ...]
    controllers: tuple[str, ...]
    runs: int

    def sources(self) -> list[str]:
        """Where each world came from, as its errors name it: ``SPEC (world 7)``."""
        return [world_source(self.spec, w) for w in self.worlds]

    def raws(self) -> list[dict[str, Any]]:
        """Each world's YAML mapping, its runs and seed the suite's (a sweep's base)."""
        return [
            w.experiment | {"runs": self.runs, "seed": exp.seed}
            for w, exp in zip(self.worlds, self.experiments, strict=True)
        ]

    def pooled(self, groups: Sequence[Group]) -> list[Group]:
        """A grid run in every world as one grid over the suite. ``groups`` are world-major
        (world 1's cells × controllers, then world 2's, …); per cell × controller the runs of
        every world, numbered as (world, seed) pairs as :func:`perform` numbers them and
        tagged with their ``world``; the cell world 1's, its settings hash one of all the
        worlds' cells."""
        per_world = len(groups) // len(self.worlds)
        out: list[Group] = []
        for j in range(per_world):
            parts = groups[j::per_world]
            runs = [
                entry | {"run": i * self.runs + entry["run"], "world": self.worlds[i].name}
                for i, (_, _, entries) in enumerate(parts)
                for entry in entries
            ]
            digest = hashlib.sha256(" ".join(c.settings for c, _, _ in parts).encode())
            cell = dataclasses.replace(parts[0][0], settings=digest.hexdigest()[:12])
            out.append((cell, parts[0][1], runs))
        return out

    def about(self) -> Worlds:
        """What a report says of the suite's worlds."""
        from fpfm_cli.report.sweep_report import Worlds

        return Worlds(self.spec.family.name, len(self.worlds), self.spec.claim)

    def jobs(self) -> list[RunJob]:
        """Every world × controller × seed, in memory."""
        return [
            RunJob(exp, kind, k, None)
            for exp in self.experiments
            for kind in self.controllers
            for k in range(1, self.runs + 1)
        ]


@dataclass(frozen=True)
class Suite:
    """A suite's results: ``frame`` one row per world × controller × seed (every measure of
    :data:`.analysis.compare.ALL` and the world's descriptors); ``compared`` compare.csv's
    frame over the (world, seed) pairs; ``verdicts`` the claim against each baseline."""

    plan: SuitePlan
    frame: pd.DataFrame
    compared: pd.DataFrame

    @property
    def verdicts(self) -> pd.DataFrame:
        return claims_frame(self.compared)

    def per_world(self) -> pd.DataFrame:
        """Each world's result: per controller the mean over its seeds of success, stuck
        time and collisions, beside the world's descriptors."""
        keys = ["world", "controller"]
        means = self.frame.groupby(keys, sort=False)[["success", "stuck_time", "collision"]].mean()
        worlds = self.frame.groupby("world", sort=False)[list(NAMES)].first()
        return means.reset_index().merge(worlds.reset_index(), on="world")

    def write(self, folder: Path) -> list[Path]:
        """suite.csv (the frame), suite_compare.csv and suite_claims.csv into ``folder``."""
        from fpfm_cli.runtime.files import atomic_write_text

        folder.mkdir(parents=True, exist_ok=True)
        files = {
            "suite.csv": self.frame,
            "suite_compare.csv": self.compared,
            "suite_claims.csv": self.verdicts,
        }
        return [
            atomic_write_text(folder / name, frame.to_csv(index=False))
            for name, frame in files.items()
        ]


def plan(
    spec: str | Path | Spec,
    worlds: int | None = DEFAULT_WORLDS,
    controllers: str | Sequence[Kind] = DEFAULT_CONTROLLERS,
    runs: int | None = DEFAULT_RUNS,
    seed: int | None = None,
    on_world: Callable[[World], None] | None = None,
) -> SuitePlan:
    """A suite's settings checked: the family (a spec file, a bundled family's name or a
    loaded :class:`Spec`), its first ``worlds`` worlds generated and validated for the
    ``controllers``, ``runs`` seeds each from ``seed`` (default: the base's), within the work
    limits (``on_world`` hears each world as it is made)."""
    check_counts(runs, None, seed)
    kinds = tuple(names(controllers))
    family = spec if isinstance(spec, Spec) else load_family(spec)
    made = generate(family, worlds or DEFAULT_WORLDS, on_world=on_world)
    runs = runs or DEFAULT_RUNS
    updates: dict[str, Any] = {"runs": runs} | ({} if seed is None else {"seed": seed})
    experiments = tuple(w.parsed(world_source(family, w)).model_copy(update=updates) for w in made)
    from fpfm_cli.experiment.loading import with_controllers

    experiments = tuple(with_controllers(exp, kinds) for exp in experiments)
    total = len(experiments) * len(kinds) * runs
    check_command(
        f"{len(made)} worlds × {len(kinds)} controllers × --runs {runs}", experiments[0], total
    )
    return SuitePlan(family, tuple(made), experiments, kinds, runs)


def instead_of_file(
    experiment: object | None,
    suite: str | None,
    controllers: str | Sequence[Kind],
    runs: int | None,
    seed: int | None,
) -> SuitePlan | None:
    """The suite ``SPEC[:N]`` a study (sweep, robustness) runs in place of its experiment FILE
    (:func:`plan`); None without ``suite``. One of the two, not both."""
    from fpfm_cli.experiment.worlds import parse_suite

    if suite is None:
        if experiment is None:
            raise FpfmError("expected an experiment FILE or --suite SPEC[:N]")
        return None
    if experiment is not None:
        raise FpfmError("--suite: the worlds are the suite's; drop the experiment FILE")
    name, n = parse_suite(suite)
    return plan(name, n, controllers, runs, seed)


def perform(
    chosen: SuitePlan, engine: Engine | None = None, progress: Progress | None = None
) -> Suite:
    """Run the suite's jobs on ``engine`` (default :class:`.engines.Pool`) and compare."""
    jobs = chosen.jobs()
    entries = engines.run(engine or engines.Pool(), jobs, progress)
    rows, runs = [], []
    for job, entry in zip(jobs, entries, strict=True):
        index = chosen.experiments.index(job.experiment)
        world = chosen.worlds[index]
        pair = index * chosen.runs + job.run  # one run number per (world, seed)
        runs.append(entry | {"run": pair})
        rows.append(
            {"world": world.name, "index": world.index, "controller": entry["controller"]}
            | {"run": job.run, "seed": job.experiment.seed, "pair": pair}
            | {m: per_run(entry, m) for m in ALL}
            | world.descriptors
        )
    summary = {"experiment": chosen.spec.claim, "runs": runs}
    return Suite(chosen, pd.DataFrame(rows), compare_frame(summary))


def suite(
    spec: str | Path | Spec,
    worlds: int | None = DEFAULT_WORLDS,
    controllers: str | Sequence[Kind] = DEFAULT_CONTROLLERS,
    runs: int | None = DEFAULT_RUNS,
    seed: int | None = None,
    engine: Engine | None = None,
    progress: Progress | None = None,
) -> Suite:
    """A suite: the family's first ``worlds`` worlds × ``runs`` seeds × ``controllers`` (the
    first is the one the claim is about), in memory, compared over (world, seed) pairs."""
    chosen = plan(spec, worlds, controllers, runs, seed)
    (progress or Silent()).planned(chosen)
    return perform(chosen, engine, progress)
