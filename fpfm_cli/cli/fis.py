"""``fpfm fis``: show, evaluate and plot the fuzzy inference system of Section 3.2."""

# No `from __future__ import annotations`: typer reads every command's annotations at each
# start, and evaluating them from strings re-runs each typer.Option (0.01 s of a start).

import csv
import io
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from fpfm_cli.cli.common import console, load_file
from fpfm_cli.runtime.errors import FpfmError, problem, user_errors

if TYPE_CHECKING:  # imported by the commands that use them: fpfm --help needs none
    import numpy as np

    from fpfm_cli.config.fis import FisSpec

fis_app = typer.Typer(help="Inspect and evaluate the fuzzy inference system", no_args_is_help=True)

FileArg = Annotated[
    str | None,
    typer.Argument(help="experiment YAML (or a bundled experiment's name) [default FIS]"),
]


def _load(file: str | None) -> "tuple[FisSpec, str]":
    """The FIS in force and a one-line description of where it comes from."""
    from fpfm_cli.config import PotentialField

    if file is None:
        from fpfm_cli.config import Formation
        from fpfm_cli.config.fis import default_fis

        r_form = Formation.model_fields["r_form"].default  # the experiment schema's defaults
        r_tar = PotentialField.model_fields["r_tar"].default
        r_obs = PotentialField.model_fields["r_obs"].default
        return default_fis(r_form, r_tar, r_obs), (
            f"default FIS (fpfm's breakpoints, r_form = {r_form} m, "
            f"r_tar = {r_tar} m, r_obs = {r_obs} m)"
        )
    _, experiment = load_file(file)
    c = experiment.controller.settings(PotentialField)
    return experiment.fis, (
        f"FIS of {file} (r_form = {experiment.formation.r_form} m, r_tar = {c.r_tar} m, "
        f"r_obs = {c.r_obs} m)"
    )


def _params(values: list[float]) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


@fis_app.command()
def show(
    file: FileArg = None,
    as_json: Annotated[bool, typer.Option("--json", help="the FIS as JSON")] = False,
) -> None:
    """Membership functions and rules in force (Section 3.2, Figure 4)."""
    from fpfm_cli.config.fis import INPUT_NAMES, OUTPUT_NAMES, spec_to_dict

    with user_errors():
        spec, origin = _load(file)
        if as_json:
            typer.echo(json.dumps(spec_to_dict(spec), indent=2))
            return
        from rich.table import Table

        console.print(f"{origin}, resolution {spec.resolution} points per universe")
        table = Table("variable", "universe", "set", "mf", "params")
        for section in (spec.inputs, spec.outputs):
            for name in INPUT_NAMES if section is spec.inputs else OUTPUT_NAMES:
                var = section[name]
                for i, (set_name, mf) in enumerate(var.sets.items()):
                    first = i == 0
                    table.add_row(
                        name if first else "",
                        _params(list(var.universe)) if first else "",
                        set_name,
                        mf.mf,
                        _params(mf.params),
                    )
            table.add_section()
        console.print(table)
        console.print("Rules:")
        for number, rule in enumerate(spec.rules, start=1):
            console.print(rule.showrule(number), markup=False, highlight=False)


DistanceOpt = Annotated[float | None, typer.Option(help="distance [m]; inf allowed")]


@fis_app.command("eval")
def evaluate(
    file: FileArg = None,
    d_tar: DistanceOpt = None,
    d_obs: DistanceOpt = None,
    d_neb1: DistanceOpt = None,
    d_neb2: DistanceOpt = None,
    input_csv: Annotated[
        Path | None,
        typer.Option("--input", help="CSV with columns d_tar,d_obs,d_neb1,d_neb2"),
    ] = None,
    reference: Annotated[
        bool, typer.Option("--reference", help="evaluate with scikit-fuzzy (slow)")
    ] = False,
) -> None:
    """Gains k_tar, k_obs, k_form for given distances (inputs clipped to their universes)."""
    from fpfm_cli.config.fis import OUTPUT_NAMES

    with user_errors():
        given = {"d_tar": d_tar, "d_obs": d_obs, "d_neb1": d_neb1, "d_neb2": d_neb2}
        if input_csv is not None and any(v is not None for v in given.values()):
            raise FpfmError("give either --input CSV or the four distances, not both")
        x = _read_inputs(input_csv) if input_csv is not None else _single_input(given)
        spec, _ = _load(file)
        if reference:
            from importlib.metadata import version

            from fpfm_cli.control.fis_skfuzzy import ReferenceFis

            gains = ReferenceFis(spec).evaluate(x)
            evaluator = f"scikit-fuzzy {version('scikit-fuzzy')} (ControlSystemSimulation)"
        else:
            from fpfm_cli.control.fis import FastFis

            gains = FastFis(spec).evaluate(x)
            evaluator = "fpfm's compiled evaluator (FastFis; --reference: scikit-fuzzy)"
        typer.echo(f"evaluated with {evaluator}", err=True)
        if input_csv is None:
            for name, value in zip(OUTPUT_NAMES, gains[0], strict=True):
                typer.echo(f"{name} = {value:.10g}")
        else:
            typer.echo(_csv_text(x, gains), nl=False)


def _single_input(given: dict[str, float | None]) -> "np.ndarray":
    import numpy as np

    from fpfm_cli.config.fis import INPUT_NAMES

    missing = [f"--{name.replace('_', '-')}" for name, v in given.items() if v is None]
    if missing:
        raise FpfmError(f"missing {', '.join(missing)} (or give --input CSV)")
    for name in INPUT_NAMES:
        value = given[name]
        if value is None or math.isnan(value) or value < 0:
            option = f"--{name.replace('_', '-')}"
            raise FpfmError(f"{option}: expected a distance >= 0 in m (or inf), found {value:g}")
    return np.array([[given[name] for name in INPUT_NAMES]], dtype=float)


def _read_inputs(path: Path) -> "np.ndarray":
    """Rows of d_tar, d_obs, d_neb1, d_neb2 from a CSV with that header (any column order)."""
    import numpy as np

    from fpfm_cli.config.fis import INPUT_NAMES

    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FpfmError(f"{source}: cannot read file ({exc.__class__.__name__})") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise FpfmError(problem(source, "", "a header d_tar,d_obs,d_neb1,d_neb2", "an empty file"))
    header = [h.strip() for h in rows[0]]
    expected = ",".join(INPUT_NAMES)
    unknown = [h for h in header if h not in INPUT_NAMES]
    if unknown:
        raise FpfmError(problem(source, "header", f"only the columns {expected}", unknown[0]))
    if sorted(header) != sorted(INPUT_NAMES):
        raise FpfmError(problem(source, "header", f"the columns {expected}", ",".join(header)))
    order = [header.index(name) for name in INPUT_NAMES]
    x = np.empty((len(rows) - 1, len(INPUT_NAMES)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise FpfmError(
                problem(source, f"line {r}", f"{len(header)} values", f"{len(row)} values")
            )
        for c, column in enumerate(order):
            x[r - 2, c] = _number(row[column], source, f"line {r}, {INPUT_NAMES[c]}")
    return x


def _number(text: str, source: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise FpfmError(problem(source, where, "a distance >= 0 in m (or inf)", text)) from None
    if math.isnan(value) or value < 0:
        raise FpfmError(problem(source, where, "a distance >= 0 in m (or inf)", text))
    return value


def _csv_text(x: "np.ndarray", gains: "np.ndarray") -> str:
    import numpy as np

    from fpfm_cli.config.fis import INPUT_NAMES, OUTPUT_NAMES

    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow([*INPUT_NAMES, *OUTPUT_NAMES])
    for row in np.hstack([x, gains]).tolist():
        writer.writerow([repr(v) for v in row])
    return out.getvalue()


@fis_app.command()
def plot(
    file: FileArg = None,
    out: Annotated[Path, typer.Option("--out", help="PNG to write")] = Path("fis_membership.png"),
) -> None:
    """Membership functions of the 4 inputs and 3 outputs (the paper's Figures 2-3)."""
    from fpfm_cli.report.plots import plot_membership
    from fpfm_cli.runtime.files import atomic_savefig

    with user_errors():
        spec, origin = _load(file)
        fig = plot_membership(spec, f"Membership functions: {origin}")
        atomic_savefig(fig, out, dpi=100)
        typer.echo(str(out))


@fis_app.command()
def rules(
    folder: Annotated[Path, typer.Argument(help="a results folder (summary.json and runs/)")],
    controller: Annotated[
        str | None, typer.Option(help="only this controller's runs [each in turn]")
    ] = None,
) -> None:
    """How strongly each rule of Figure 4 fired in a folder's runs: mean firing strength and
    share of steps above 0.1, overall and while d_obs < r_obs (from the traces' FIS inputs)."""
    from fpfm_cli.analysis.rule_activity import folder_activity
    from fpfm_cli.report.rule_activity_table import rule_activity_table
    from fpfm_cli.runtime.text import counted

    with user_errors():
        found = folder_activity(folder)
        chosen = found.controllers if controller is None else [controller]
        if controller is not None and controller not in found.controllers:
            expected = f"one of {', '.join(found.controllers)}"
            raise FpfmError(f"--controller: expected {expected}, found {controller!r}")
        for name in chosen:
            item = found.of(name)
            runs = {run for c, run, _ in found.robots if c == name}
            typer.echo(
                f"\n{name}: {counted(len(runs), 'run')}, {counted(item.steps, 'robot-step')}, "
                f"{item.near_steps:,} of them near obstacles (d_obs < r_obs = {found.r_obs:g} m)\n"
            )
            typer.echo(rule_activity_table(found.spec, item))
