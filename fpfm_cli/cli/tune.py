"""``fpfm tune``: tune the FIS's membership functions and, with the same budget, the fixed
gains over the four paper scenarios; re-score the winners on held-out seeds (:mod:`.studies.tune`).

Mounted on the main app by ``fpfm_cli.cli.app``.
"""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

from pathlib import Path
from typing import Annotated, Any

import typer

from fpfm_cli.cli.common import JobsOpt, SchedulerOpt
from fpfm_cli.experiment.catalog import PAPER_EXPERIMENTS
from fpfm_cli.runtime.errors import FpfmError, markup, user_errors


def tune(
    sampler: Annotated[
        str, typer.Option(help="nsga2 (E_t, E_f, stuck time) or cmaes (score)")
    ] = "nsga2",
    trials: Annotated[int, typer.Option(help="trials per controller (the same budget)")] = 40,
    runs: Annotated[int, typer.Option(help="tuning seeds per scenario (runs 1..N)")] = 3,
    heldout: Annotated[int, typer.Option(help="held-out seeds per scenario (base seed + 1)")] = 20,
    heldout_worlds: Annotated[
        int,
        typer.Option(help="re-score the winners on worlds 1..K of each scenario's family too"),
    ] = 0,
    population: Annotated[int, typer.Option(help="trials evaluated together per batch")] = 8,
    seed: Annotated[int, typer.Option(help="base seed of the tuning runs and the sampler")] = 2020,
    scenarios: Annotated[
        str | None,
        typer.Option(help="comma-separated experiments", show_default="the paper's four"),
    ] = None,
    suite: Annotated[
        str | None,
        typer.Option(
            help="SPEC[:N][,SPEC[:N]...]: tune on each family's worlds 1..N (default 10) "
            "instead of --scenarios; --heldout-worlds K then re-scores on worlds N+1..N+K"
        ),
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="simulated time [s] of every run [YAML: duration]")
    ] = None,
    jobs: JobsOpt = None,
    scheduler: SchedulerOpt = None,
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("reports/tune"),
) -> None:
    """Tune FIS breakpoints and fixed gains; write tune.md, pareto.png and tuned YAMLs."""
    from fpfm_cli.cli.common import Shown, console, note
    from fpfm_cli.runs.engines import chosen
    from fpfm_cli.runtime.text import counted
    from fpfm_cli.studies.tune import LABELS, score_definition, trial_text
    from fpfm_cli.studies.tune import tune as tune_study

    def header(plan: Any) -> None:
        names = ", ".join(s.name for s in plan.scenarios)
        if plan.families is not None:
            names = ", ".join(
                f"{counted(len(w), 'world')} of {f}" for f, w in plan.families.items()
            )
        console.print(
            f"tuning on {markup(names)}: {counted(plan.trials, 'trial')} × "
            f"{counted(len(plan.scenarios), 'scenario' if plan.families is None else 'world')}"
            f" × {counted(plan.runs, 'seed')} per "
            f"controller ({plan.sampler}); held out: {counted(plan.heldout, 'seed')} (base seed "
            f"{plan.seed + 1})"
            + (
                f" and {counted(plan.heldout_worlds, 'world')} per "
                + ("scenario" if plan.families is None else "family, unseen")
                if plan.heldout_worlds
                else ""
            )
            + f"; study {markup(plan.storage)}"
        )
        console.print(markup(score_definition(plan.families is not None)))

    with user_errors(), chosen(jobs, scheduler, note=note) as engine:
        if suite is not None and scenarios is not None:
            raise FpfmError("--suite: the scenarios are the suite's worlds; drop --scenarios")
        done = tune_study(
            tuple(s.strip() for s in (scenarios or ",".join(PAPER_EXPERIMENTS)).split(",")),
            sampler=sampler,
            trials=trials,
            runs=runs,
            heldout=heldout,
            population=population,
            seed=seed,
            duration=duration,
            out=out,
            engine=engine,
            progress=Shown(header),
            say=lambda line: console.print(markup(line)),
            heldout_worlds=heldout_worlds,
            suite=suite,
        )
    for kind, values in done.best.items():
        console.print(f"winner, {LABELS[kind]}: {markup(trial_text(values))}")
    console.print(f"wrote: {markup(', '.join(map(str, done.written)))}")
