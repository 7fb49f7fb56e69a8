"""``fpfm run`` as a function: an experiment's seeded runs added to its results folder.

:func:`run` loads and checks the settings (:func:`plan`), runs the controllers on seeds
1..runs and publishes the folder in one transaction (:func:`record`, which ``fpfm compare``
shares): the folder's runs of other settings or seeds are carried over, the new ones are added
to summary.json and the results store.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fpfm_cli.config import Experiment
from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.catalog import resolve_experiment
from fpfm_cli.experiment.controllers import Kind
from fpfm_cli.experiment.limits import check_command, check_counts
from fpfm_cli.experiment.loading import parse_experiment, read_yaml, with_controllers
from fpfm_cli.runs import engines
from fpfm_cli.runs.engines import Engine, Entry, Progress, Silent
from fpfm_cli.runs.runner import RunJob

if TYPE_CHECKING:
    import pandas as pd

FROM_PYTHON = "<python>"  # the source recorded for an Experiment given as an object


def load(
    experiment: str | Path | Experiment, source: str | None = None, kinds: Sequence[Kind] = ()
) -> tuple[str, Experiment]:
    """``experiment`` (a YAML path, a bundled name, or an :class:`Experiment`) and where it came
    from: the file, or ``source`` (default :data:`FROM_PYTHON`) for an object. ``kinds``: the
    controllers that will run (the settings of those given by name are valid under
    ``controller:``)."""
    named = [k for k in kinds if isinstance(k, str)]  # an entry or factory object brings none
    if isinstance(experiment, Experiment):
        return source or FROM_PYTHON, with_controllers(experiment, named) if named else experiment
    path = resolve_experiment(str(experiment))
    return str(path), parse_experiment(read_yaml(path), str(path), named)


def overridden(exp: Experiment, runs: int | None, seed: int | None) -> Experiment:
    """``exp`` with ``runs`` and ``seed`` set where given."""
    updates = {k: v for k, v in (("runs", runs), ("seed", seed)) if v is not None}
    return exp.model_copy(update=updates)


@dataclass(frozen=True)
class Plan:
    """What ``run`` or ``compare`` is about to do: the experiment (overrides applied), where it
    came from, the controllers (each on seeds 1..runs) and the results folder."""

    experiment: Experiment
    source: str
    controllers: tuple[Kind, ...]
    folder: Path

    def jobs(self, staging: Path) -> list[RunJob]:
        """Every controller's runs, their traces written under ``staging``."""
        runs = range(1, self.experiment.runs + 1)
        exp = self.experiment
        return [RunJob(exp, kind, k, staging) for kind in self.controllers for k in runs]


@dataclass(frozen=True)
class Published:
    """A published results folder: the plan, the summary entries of this call's runs (in the
    order they ran) and the names of the other files it wrote."""

    plan: Plan
    entries: list[Entry]
    written: tuple[str, ...] = ()

    @property
    def folder(self) -> Path:
        return self.plan.folder

    @property
    def summary(self) -> Path:
        """The folder's summary.json (every run of these settings and seed)."""
        return self.folder / "summary.json"

    @property
    def store(self) -> Path:
        """The folder's results store (every run any command wrote)."""
        return self.folder / "store"

    def robots(self) -> pd.DataFrame:
        """This call's statistics, one row per run × robot (controller, run, robot, ...)."""
        import pandas as pd

        return pd.DataFrame(
            [
                {"controller": e["controller"], "run": e["run"], **robot}
                for e in self.entries
                for robot in e["robots"]
            ]
        )


def record(
    plan: Plan,
    command: str,
    engine: Engine | None,
    progress: Progress | None,
    first: Sequence[str] = (),
    check: Callable[[list[dict[str, Any]]], None] | None = None,
    write: Callable[[Path], list[Path]] | None = None,
    reuse: bool = False,
) -> Published:
    """Run ``plan``'s jobs on ``engine`` (default :class:`.engines.Pool`) and publish its
    folder in one transaction: the runs of other settings or seeds carried over, the new ones
    added to summary.json and the store under ``command``. ``check(kept)`` may refuse before any
    run; ``write(staging)`` adds files from the staged summary. Controllers are stored in the
    order ``first``, then as they come (:func:`.store.record`). ``reuse``: a job whose
    controller and run number the folder keeps (same settings and seed) is not run again:
    its stored run is the one the same settings and seed would give."""
    from fpfm_cli.results import store
    from fpfm_cli.results.transaction import transaction

    with transaction(plan.folder) as staging:
        kept = store.carry_over(plan.folder, staging, plan.experiment)
        if check is not None:
            check(kept)
        jobs = plan.jobs(staging)
        if reuse:
            stored = {(run["controller"], run["run"]) for run in kept}
            jobs = [job for job in jobs if (job.name, job.run) not in stored]
        entries = engines.run(engine or engines.Pool(), jobs, progress)
        store.record(
            plan.folder, staging, plan.experiment, plan.source, kept, entries, command, first
        )
        names = tuple(p.name for p in write(staging)) if write is not None else ()
    return Published(plan, entries, names)


def plan(
    experiment: str | Path | Experiment,
    controller: Kind | None = None,
    runs: int | None = None,
    seed: int | None = None,
    out: Path = Path("reports"),
    source: str | None = None,
) -> Plan:
    """``fpfm run``'s settings checked: the experiment with ``runs`` and ``seed`` applied, its
    ``controller`` (default ``controller.kind``), within the work limits."""
    check_counts(runs, None, seed)
    if controller is not None:
        controllers.resolve(controller, "--controller")
    where, exp = load(experiment, source, () if controller is None else (controller,))
    exp = overridden(exp, runs, seed)
    check_command(f"--runs {exp.runs}", exp, exp.runs)
    return Plan(exp, where, (controller or exp.controller.kind,), Path(out) / exp.name)


def run(
    experiment: str | Path | Experiment,
    controller: Kind | None = None,
    runs: int | None = None,
    seed: int | None = None,
    out: Path = Path("reports"),
    engine: Engine | None = None,
    progress: Progress | None = None,
    source: str | None = None,
) -> Published:
    """``fpfm run``: simulate the experiment's seeded runs of ``controller``; add them to
    ``out/<name>``'s traces, summary.json and store. ``source`` names an :class:`Experiment`
    object's origin in the store."""
    chosen = plan(experiment, controller, runs, seed, out, source)
    told = progress or Silent()
    told.planned(chosen)
    return record(chosen, "run", engine, told)
