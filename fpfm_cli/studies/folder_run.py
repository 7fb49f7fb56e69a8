"""One stored run of a results folder: its summary entry, trace file and experiment."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from fpfm_cli.analysis.tables import analysed_controller
from fpfm_cli.config import Experiment
from fpfm_cli.experiment.controllers import CHOICES, CONTROLLERS, SPEC
from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.results.folder import check_trace_file, load_summary
from fpfm_cli.results.trace import COLUMNS, columns
from fpfm_cli.runtime.errors import FpfmError


@dataclass(frozen=True)
class StoredRun:
    """Run ``entry`` of the results folder ``folder`` (``summary.json`` + ``runs/*.csv``)."""

    folder: Path
    summary: dict[str, Any]
    entry: dict[str, Any]
    named: bool = False  # its controller named by the user (--controller, --vs): importable

    @property
    def n_robots(self) -> int:
        return int(self.summary["geometry"]["n_robots"])

    @property
    def dt(self) -> float:
        return float(self.summary["geometry"]["dt"])

    @property
    def trace_path(self) -> Path:
        return self.folder / self.entry["trace"]

    @property
    def columns(self) -> tuple[str, ...]:
        """The trace's columns: those of the diagnostics its controller declared (all the
        potential-field columns in summaries written before runs recorded them), and the
        pose estimate's if the experiment had odometry."""
        declared = self.entry.get("diagnostics")
        if declared is None:
            return COLUMNS
        return columns(tuple(declared), self.summary["settings"].get("odometry") is not None)

    @property
    def label(self) -> str:
        """``<experiment> <controller> run <k>``."""
        return f"{self.summary['experiment']} {self.entry['controller']} run {self.entry['run']}"

    def check_trace(self) -> None:
        """An :class:`FpfmError` unless the trace file is the one summary.json records
        (:func:`.folder.check_trace_file`)."""
        check_trace_file(self.trace_path, self.entry)

    def check_simulated(self) -> None:
        """An :class:`FpfmError` unless the run came from fpfm's simulator (a scored recording
        cannot be simulated again)."""
        name = self.entry["controller"]
        if "bag" in self.entry:  # fpfm score's, whatever its label (--label fis)
            raise FpfmError(
                f"{self.trace_path}: {self.label} is a recording scored from "
                f"{self.entry['bag']}, not a simulated run: there is nothing to simulate again"
            )
        if name not in CONTROLLERS and not SPEC.match(name):
            raise FpfmError(
                f"{self.trace_path}: {self.label} is not a simulated run (controllers "
                f"{CHOICES}): there is nothing to simulate again"
            )
        if name not in CONTROLLERS and not self.named:
            raise FpfmError(
                f"{self.trace_path}: {self.label} ran {name}, code the results folder names; "
                f"simulating it again imports that code: name it yourself with --controller "
                f"{name} (--vs {name}) if you trust it"
            )

    @cached_property
    def experiment(self) -> Experiment:
        """The experiment as it was run (the summary's resolved settings for the built-in
        controllers it holds and the run's own if the user named it, the run's seed). Nothing
        the folder names is imported otherwise (:func:`parse_experiment`'s ``trusted``)."""
        names = dict.fromkeys(run["controller"] for run in self.summary["runs"])
        kinds = [n for n in names if n in CONTROLLERS]
        if self.named and SPEC.match(self.entry["controller"]):
            kinds.append(self.entry["controller"])
        source = str(self.folder / "summary.json")
        exp = parse_experiment(self.summary["settings"], source, kinds, trusted=False)
        return exp.model_copy(update={"seed": int(self.entry["seed"])})


def find_run(
    target: str, controller: str | None = None, run: int | None = None, option: str = "--controller"
) -> StoredRun:
    """``target`` is a results folder (then ``controller`` [the analysed one] and ``run``
    [the first]) or a trace CSV inside one (``runs/<controller>-seed<k>.csv``); ``option``
    names the command-line option that gave ``controller`` in an error."""
    path = Path(target)
    if path.is_file() and path.suffix == ".csv":
        folder = path.parent.parent
        summary = load_summary(folder / "summary.json")
        for entry in summary["runs"]:
            if entry.get("trace") and (folder / entry["trace"]).resolve() == path.resolve():
                return StoredRun(folder, summary, entry, entry["controller"] == controller)
        raise FpfmError(f"{path}: not listed in {folder / 'summary.json'}")
    if not (path / "summary.json").is_file():
        raise FpfmError(f"{target}: expected a results folder with summary.json or a trace CSV")
    summary = load_summary(path / "summary.json")
    kind = controller or analysed_controller(summary)
    runs = sorted(
        (e for e in summary["runs"] if e["controller"] == kind and e.get("trace")),
        key=lambda e: e["run"],
    )
    if not runs:
        present = sorted({e["controller"] for e in summary["runs"]})
        raise FpfmError(f"{option}: expected one of {', '.join(present)}, found {kind!r}")
    chosen = runs[0] if run is None else next((e for e in runs if e["run"] == run), None)
    if chosen is None:
        raise FpfmError(
            f"--run: expected one of {', '.join(str(e['run']) for e in runs)}, found {run}"
        )
    return StoredRun(path, summary, chosen, controller is not None)
