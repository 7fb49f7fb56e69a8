"""``fpfm tune``: tune the FIS's membership functions and, with the same budget, the fixed
gains over the four paper scenarios; re-score the winners on held-out seeds (:mod:`.studies.tune`).

Mounted on the main app by ``fpfm_cli.cli.app``.
"""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from fpfm_cli.cli.common import JobsOpt, SchedulerOpt, positive
from fpfm_cli.experiment.catalog import PAPER_EXPERIMENTS
from fpfm_cli.runtime.errors import FpfmError, markup, user_errors

LABELS = {"hand": "hand-made FIS", "fis": "tuned FIS", "fixed": "tuned fixed gains"}


@contextlib.contextmanager
def engine(jobs: int | None, scheduler: str | None, warm: Any) -> Iterator[Any]:
    """A function running a list of jobs: on the process pool, or on one Dask client."""
    from fpfm_cli.cli.common import workers_for
    from fpfm_cli.runs import runner

    if scheduler is None:
        yield lambda job_list: runner.execute(job_list, workers_for(jobs, job_list))
        return
    from fpfm_cli.runs import dask_engine as cluster

    with cluster.connect(scheduler, warm=warm) as client:
        yield lambda job_list: cluster.execute(client, job_list)


def tune(
    sampler: Annotated[
        str, typer.Option(help="nsga2 (E_t, E_f, stuck time) or cmaes (score)")
    ] = "nsga2",
    trials: Annotated[int, typer.Option(help="trials per controller (the same budget)")] = 40,
    runs: Annotated[int, typer.Option(help="tuning seeds per scenario (runs 1..N)")] = 3,
    heldout: Annotated[int, typer.Option(help="held-out seeds per scenario (base seed + 1)")] = 20,
    population: Annotated[int, typer.Option(help="trials evaluated together per batch")] = 8,
    seed: Annotated[int, typer.Option(help="base seed of the tuning runs and the sampler")] = 2020,
    scenarios: Annotated[
        str, typer.Option(help="comma-separated experiments", show_default="the paper's four")
    ] = ",".join(PAPER_EXPERIMENTS),
    duration: Annotated[
        float | None, typer.Option(help="simulated time [s] of every run [YAML: duration]")
    ] = None,
    jobs: JobsOpt = None,
    scheduler: SchedulerOpt = None,
    out: Annotated[Path, typer.Option("--out", help="output folder")] = Path("reports/tune"),
) -> None:
    """Tune FIS breakpoints and fixed gains; write tune.md, pareto.png and tuned YAMLs."""
    import yaml

    from fpfm_cli.cli.common import console
    from fpfm_cli.report import tune_report
    from fpfm_cli.runtime.files import atomic_write_text
    from fpfm_cli.runtime.optional import require
    from fpfm_cli.studies import tune as study

    with user_errors():
        if sampler not in study.SAMPLERS:
            raise FpfmError(f"--sampler: expected nsga2 or cmaes, found {sampler!r}")
        for name, value in (
            ("--trials", trials),
            ("--runs", runs),
            ("--heldout", heldout),
            ("--population", population),
        ):
            positive(name, value)
        if duration is not None and not duration > 0:
            raise FpfmError(f"--duration: expected a time > 0 s, found {duration}")
        require("optuna", "tune")
        chosen = study.load_scenarios(tuple(s.strip() for s in scenarios.split(",")), duration)
        out.mkdir(parents=True, exist_ok=True)
        storage = out / "study.journal"
        first = chosen[0].experiment("fis", None, seed, 1)
        console.print(
            f"tuning on {', '.join(s.name for s in chosen)}: {trials} trials × "
            f"{len(chosen)} scenarios × {runs} seeds per controller ({sampler}); "
            f"held out: {heldout} seeds (base seed {seed + 1}); study "
            f"{markup(storage)}"
        )
        winners, trials_of, fronts = {}, {}, {}
        from fpfm_cli.runs.runner import RunJob

        with engine(jobs, scheduler, RunJob(first, "fis", 1, None)) as run:
            for kind in study.KINDS:
                dims = len(study.space(first, kind))
                s = study.open_study(storage, kind, sampler, seed, population, dims)
                study.run_study(
                    s,
                    chosen,
                    kind,
                    sampler,
                    trials,
                    seed,
                    runs,
                    population,
                    run,
                    lambda line: console.print(line),
                )
                winners[kind] = study.winner(s).params
                trials_of[LABELS[kind]] = [t.user_attrs for t in study.complete(s)]
                fronts[LABELS[kind]] = [t.user_attrs for t in study.pareto(study.complete(s))]
            hand, tuned_fis = study.evaluate(
                chosen, "fis", [None, winners["fis"]], seed + 1, heldout, run
            )
            (tuned_fixed,) = study.evaluate(
                chosen, "fixed", [winners["fixed"]], seed + 1, heldout, run
            )
        results = {LABELS["fis"]: tuned_fis, LABELS["hand"]: hand, LABELS["fixed"]: tuned_fixed}
        written = []
        for kind in study.KINDS:
            for s in chosen:
                data = s.yaml(kind, winners[kind]) | {"name": f"{s.name}-tuned-{kind}"}
                written.append(
                    atomic_write_text(
                        out / f"tuned_{kind}" / f"{s.name}.yaml",
                        yaml.safe_dump(data, sort_keys=False),
                    )
                )
        gains = ", ".join(f"{k} = {v:.4f}" for k, v in winners["fixed"].items())
        header = [
            "# fpfm tune: tuned FIS against tuned fixed gains",
            "",
            f"Sampler {sampler}; budget {trials} trials per controller × {len(chosen)} scenarios"
            f" × {runs} seeds (base seed {seed}, runs 1–{runs}, common to every candidate) = "
            f"{trials * len(chosen) * runs} runs each; population {population}. Held out: "
            f"{heldout} seeds per scenario (base seed {seed + 1}).",
            "",
            f"Scenarios: {', '.join(s.name for s in chosen)}"
            + ("" if duration is None else f" (duration {duration:g} s)")
            + ".",
            "",
            "Objectives: avg E_t, avg E_f, stuck time, each ½ (mean over scenarios + worst "
            "scenario) of a run's worst robot; runs with a contact a constraint. Winner: the "
            "feasible Pareto trial with the least Σ objective / scale (scales "
            + ", ".join(f"{k} {v:g}" for k, v in study.SCALES.items())
            + ").",
            "",
            f"Tuned fixed gains: {gains}. Tuned FIS: `tuned_fis/<scenario>.yaml` "
            "(controller.fis), `fpfm run` accepts it.",
        ]
        table = tune_report.heldout_table(results)
        text = tune_report.tune_markdown(
            header,
            table,
            tune_report.difference_table(tuned_fis, tuned_fixed),
            tune_report.difference_table(tuned_fis, hand),
        )
        written += tune_report.write_tune(
            out, text, table, tune_report.plot_pareto(trials_of, fronts)
        )
    console.print(f"wrote: {markup(', '.join(map(str, written)))}")
