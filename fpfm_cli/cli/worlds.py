"""``fpfm worlds``: generate the worlds of a scenario family, draw a sample sheet, and compare
controllers over a suite of them (docs/worlds.md).

Mounted on the main app by ``fpfm_cli.cli.app``.
"""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from fpfm_cli.cli.common import (
    JobsOpt,
    SchedulerOpt,
    SeedOpt,
    compare_suite,
    console,
    err_console,
)
from fpfm_cli.runtime.errors import FpfmError, markup, user_errors
from fpfm_cli.runtime.text import counted

if TYPE_CHECKING:
    from fpfm_cli.experiment.worlds import Spec, World

worlds_app = typer.Typer(
    help="Scenario families: seeded worlds of the paper's four kinds", no_args_is_help=True
)

SpecArg = Annotated[
    str, typer.Argument(help="a family spec YAML or a bundled family's name (fpfm worlds list)")
]


def _status(text: str) -> Any:
    """A spinner on stderr while worlds are drawn."""
    return err_console.status(text)


def _generated(spec: "Spec", n: int) -> "list[World]":
    from fpfm_cli.experiment.worlds import generate

    with _status(f"drawing {counted(n, 'world')} of {spec.family.name}") as status:
        return generate(spec, n, on_world=lambda w: status.update(f"drew {w.name} ({w.index}/{n})"))


@worlds_app.command("list")
def list_families() -> None:
    """The bundled families."""
    from fpfm_cli.experiment.worlds import bundled_families, load_family

    with user_errors():
        for name, path in bundled_families().items():
            family = load_family(path).family
            console.print(f"{markup(name)}: {markup(family.description)} (base {family.base})")


@worlds_app.command()
def generate(
    spec: SpecArg,
    n: Annotated[int, typer.Option("--n", help="how many worlds (world-001 .. world-N)")] = 50,
    out: Annotated[Path, typer.Option("--out", help="folder for the world YAMLs")] = Path("worlds"),
) -> None:
    """Write N worlds of the family as experiment YAMLs (each runs with fpfm run) and
    worlds.csv (their drawn values and difficulty descriptors)."""
    import yaml

    from fpfm_cli.experiment.worlds import load_family
    from fpfm_cli.runtime.files import atomic_write_text

    with user_errors():
        if n < 1:
            raise FpfmError(f"--n: expected a whole number >= 1, found {n}")
        family = load_family(spec)
        made = _generated(family, n)
        out.mkdir(parents=True, exist_ok=True)
        for w in made:
            header = (
                f"# World {w.index} of family {family.family.name} ({family.source}), seed"
                f" {family.family.seed}; base {family.base_source}.\n# descriptors: "
                + ", ".join(f"{k} = {v:g}" for k, v in w.descriptors.items())
                + "\n"
            )
            text = header + yaml.safe_dump(w.experiment, sort_keys=False, default_flow_style=None)
            atomic_write_text(out / w.file_name, text)
        atomic_write_text(out / "worlds.csv", worlds_csv(made))
    console.print(
        f"wrote {counted(len(made), 'world')} and worlds.csv to {markup(out)}; "
        f"e.g. fpfm run {markup(out / made[0].file_name)}"
    )


def worlds_csv(made: "list[World]") -> str:
    """One row per world: file, name, the draws it took, its descriptors, its drawn values."""
    import csv
    import io

    drawn = list(dict.fromkeys(k for w in made for k in w.drawn))
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    first = made[0].descriptors
    writer.writerow(["world", "file", "name", "draws", "designed", *first, *drawn])
    for w in made:
        writer.writerow(
            [w.index, w.file_name, w.name, w.draws, w.designed, *w.descriptors.values()]
            + [w.drawn.get(k, "") for k in drawn]
        )
    return buffer.getvalue()


@worlds_app.command()
def show(
    spec: SpecArg,
    n: Annotated[int, typer.Option("--n", help="how many worlds to draw")] = 12,
    out: Annotated[
        Path | None, typer.Option("--out", help="the PNG [reports/worlds/NAME-sheet.png]")
    ] = None,
) -> None:
    """Draw a sample sheet of the family's first N worlds (one PNG)."""
    from fpfm_cli.experiment.scene import build_scene, geometry_record
    from fpfm_cli.experiment.worlds import load_family
    from fpfm_cli.report.worlds_sheet import Sample, worlds_sheet
    from fpfm_cli.runtime.files import atomic_savefig

    with user_errors():
        if n < 1:
            raise FpfmError(f"--n: expected a whole number >= 1, found {n}")
        family = load_family(spec)
        samples = []
        for w in _generated(family, n):
            exp = w.parsed()
            scene = build_scene(exp)
            d = w.descriptors
            samples.append(
                Sample(
                    f"{w.name}: gap {d['narrowest_gap']:.2f} m, free {d['free_fraction']:.2f}",
                    geometry_record(exp, scene),
                    scene.starts,
                    exp.metrics.gates,
                )
            )
        title = f"{family.family.name}: worlds 1-{n} (seed {family.family.seed})"
        path = out or Path("reports") / "worlds" / f"{family.family.name}-sheet.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        atomic_savefig(worlds_sheet(samples, title), path, dpi=110)
    console.print(f"wrote {markup(path)}")


@worlds_app.command()
def compare(
    suite: Annotated[str, typer.Argument(help="SPEC[:N]: a family and its first N worlds [N: 50]")],
    controllers: Annotated[
        str, typer.Option(help="comma-separated controllers (the first is the claim's)")
    ] = "fis,fixed",
    runs: Annotated[int, typer.Option(help="seeds per world, paired by world and seed")] = 1,
    seed: SeedOpt = None,
    jobs: JobsOpt = None,
    scheduler: SchedulerOpt = None,
    by: Annotated[
        str, typer.Option(help="the difficulty descriptor of the figure's x axis")
    ] = "gap_ratio",
    out: Annotated[
        Path | None, typer.Option("--out", help="output folder [reports/worlds/NAME]")
    ] = None,
) -> None:
    """Run the controllers over the family's worlds × seeds in memory; print the verdict
    over worlds; write suite.csv (each world's result and descriptors), suite_compare.csv,
    suite_claims.csv and difficulty.png."""
    compare_suite(suite, controllers, runs, seed, jobs, scheduler, by, out)
