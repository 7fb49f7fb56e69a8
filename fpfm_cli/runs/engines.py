"""Where seeded runs execute: one protocol (:class:`Engine`), three engines (:class:`Inline`,
the process pool :class:`Pool`, :class:`Dask`), and the one place that chooses among them
(:func:`chosen`: ``--jobs``, ``--scheduler``, the in-process rule for small work).

A run's result depends only on its job, so every engine gives the same results in job order;
they differ in where the runs go and in how finely they report progress. :class:`Progress` is
what a study tells as it goes (the CLI passes one that prints its header and draws a bar).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any, Protocol

from fpfm_cli.runs import runner
from fpfm_cli.runs.runner import RunJob
from fpfm_cli.runtime.errors import standing

Entry = dict[str, Any]  # a run's summary entry (runner.simulate)
OnDone = Callable[[int, Entry], None]
OnSteps = Callable[[int], None]
OnStart = Callable[[int], None]


class Engine(Protocol):
    """Runs a list of jobs; results in job order. ``on_start(workers)`` once before the first
    run, ``on_done(k, entry)`` as job k finishes, ``on_steps(n)`` as steps complete."""

    def map(
        self,
        jobs: list[RunJob],
        on_done: OnDone | None = None,
        on_steps: OnSteps | None = None,
        on_start: OnStart | None = None,
    ) -> list[Entry]: ...


def steps_of(jobs: list[RunJob]) -> int:
    """The steps ``jobs`` report in all (each run's steps and its initial row)."""
    return sum(job.experiment.steps + 1 for job in jobs)


def capped(n: int, option: str, note: Callable[[str], None] | None = None) -> int:
    """``n`` worker processes on this machine (asked for by ``option``, e.g. ``--jobs 8``), at
    most its CPU count (``note`` says so)."""
    cpus = runner.cpu_count()
    if n > cpus and note is not None:
        note(f"note: {option} capped at {cpus} (the CPU count)")
    return min(n, cpus)


class Pool:
    """This machine's worker processes (:func:`.runner.execute`): ``jobs`` of them (None: the
    CPUs, and work of at most :data:`.runner.IN_PROCESS_STEPS` steps in this process, which a
    pool would slow down), capped at the CPU count (``note`` says so) and the job count."""

    def __init__(self, jobs: int | None = None, note: Callable[[str], None] | None = None):
        self.jobs, self.note = jobs, note

    def workers(self, job_list: list[RunJob]) -> int:
        """The worker processes ``job_list`` gets."""
        if self.jobs is None and steps_of(job_list) <= runner.IN_PROCESS_STEPS:
            return 1
        wanted = (
            capped(self.jobs, f"--jobs {self.jobs}", self.note) if self.jobs else runner.cpu_count()
        )
        return max(1, min(wanted, len(job_list)))

    def map(
        self,
        jobs: list[RunJob],
        on_done: OnDone | None = None,
        on_steps: OnSteps | None = None,
        on_start: OnStart | None = None,
    ) -> list[Entry]:
        workers = self.workers(jobs)
        if on_start is not None:
            on_start(workers)
        return runner.execute(jobs, workers, on_done=on_done, on_steps=on_steps)


class Inline(Pool):
    """Every job in this process, one batch after another (:func:`.runner.execute` on 1)."""

    def __init__(self) -> None:
        super().__init__(1)


class Dask:
    """A Dask cluster (:mod:`.dask_engine`): ``tcp://HOST:PORT`` or ``local:N``. It connects at
    the first jobs (its workers warmed up on the first of them), and a job's steps count when
    its task's results arrive; ``note`` hears where it connected; :meth:`close` disconnects."""

    def __init__(self, scheduler: str, note: Callable[[str], None] | None = None) -> None:
        from fpfm_cli.runs.dask_engine import parse_scheduler

        target = parse_scheduler(scheduler)  # a bad address fails before anything runs
        if isinstance(target, int):  # local:N starts N processes here: no more than the CPUs
            scheduler = f"local:{capped(target, f'--scheduler {scheduler}', note)}"
        self.scheduler, self.note = scheduler, note
        self._client: contextlib.ExitStack | None = None
        self.client: Any = None

    def map(
        self,
        jobs: list[RunJob],
        on_done: OnDone | None = None,
        on_steps: OnSteps | None = None,
        on_start: OnStart | None = None,
    ) -> list[Entry]:
        from fpfm_cli.runs import dask_engine

        if not jobs:
            return []
        if self.client is None:
            self._client = contextlib.ExitStack()
            self.client = self._client.enter_context(
                dask_engine.connect(self.scheduler, warm=jobs[0], note=self.note)
            )
        if on_start is not None:
            on_start(max(1, len(self.client.scheduler_info().get("workers", {}))))

        def done(k: int, entry: Entry) -> None:
            if on_steps is not None:
                on_steps(jobs[k].experiment.steps + 1)
            if on_done is not None:
                on_done(k, entry)

        return dask_engine.execute(self.client, jobs, on_done=done)

    def close(self) -> None:
        """Disconnect (and stop a local cluster)."""
        if self._client is not None:
            self._client.close()
            self._client = self.client = None


@contextlib.contextmanager
def chosen(
    jobs: int | None = None,
    scheduler: str | None = None,
    note: Callable[[str], None] | None = None,
) -> Iterator[Engine]:
    """The engine of ``--jobs`` and ``--scheduler``: Dask with a scheduler, else the process
    pool (:class:`Pool`: inline for small work without ``--jobs``, and for ``--jobs 1``)."""
    if scheduler is None:
        yield Pool(jobs, note)
        return
    engine = Dask(scheduler, note)
    try:
        yield engine
    finally:
        engine.close()


class Progress(Protocol):
    """What a study tells as it goes (a subclass inherits a method that does nothing for each
    it leaves out; :class:`Silent` shows nothing). ``planned(plan)`` once everything is
    checked and nothing has run; then, around the runs (none if there are none),
    ``started(runs, workers, steps)``, ``stepped(n)`` and ``finished(k, entry)`` as they go,
    ``stopped()`` at the end (also on an error)."""

    def planned(self, plan: Any) -> None:
        """Everything is checked; nothing has run yet."""
        return None

    def started(self, runs: int, workers: int, steps: int) -> None:
        """``runs`` jobs of ``steps`` steps in all start on ``workers`` workers."""
        return None

    def stepped(self, n: int) -> None:
        """``n`` more steps are done."""
        return None

    def finished(self, k: int, entry: Entry) -> None:
        """Job ``k`` is done."""
        return None

    def stopped(self) -> None:
        """The runs are over (done, failed or interrupted)."""
        return None


class Silent(Progress):
    """Progress that shows nothing."""


def run(
    engine: Engine,
    jobs: list[RunJob],
    progress: Progress | None = None,
    on_done: OnDone | None = None,
) -> list[Entry]:
    """``jobs`` on ``engine``, told to ``progress``; ``on_done(k, entry)`` after progress is
    told. No jobs: nothing starts."""
    if not jobs:
        return []
    standing()  # an interruption during these runs reports their counts, not an earlier state
    told = progress or Silent()
    total = steps_of(jobs)

    def done(k: int, entry: Entry) -> None:
        told.finished(k, entry)
        if on_done is not None:
            on_done(k, entry)

    try:
        return engine.map(
            jobs,
            on_done=done,
            on_steps=told.stepped,
            on_start=lambda workers: told.started(len(jobs), workers, total),
        )
    finally:
        told.stopped()
