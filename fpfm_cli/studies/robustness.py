"""``fpfm robustness EXPERIMENT``: the claim's verdict in each universe of the reconstruction's
free choices.

The free choices and their alternatives are ``fpfm_cli/data/robustness.yaml`` (:func:`choices`):
each is one or more ``--vary`` arguments, one value per alternative. A *universe* is the
experiment with some choices set to an alternative: the defaults; each alternative alone
(one choice at a time); and ``joint`` universes drawn with ``joint_seed`` from the product of
all choices (each at its default or an alternative, at least two not at their default). Each
universe is a sweep cell (:mod:`.sweep`: the YAML with its values set, validated like a
user's file); the FIS and the fixed-gain PFM run on the same ``runs`` seeds in each, on the
sweep's cells (batched engine, process pool or Dask; each finished universe × controller kept
in ``robustness/cells/``, so an interrupted study resumes). :func:`universe_verdicts` decides
the claim in each universe from its paired runs, as ``fpfm compare`` decides it.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from fpfm_cli.config import Experiment
from fpfm_cli.experiment.grid import Axis, Cell
from fpfm_cli.experiment.loading import read_yaml
from fpfm_cli.runs import engines
from fpfm_cli.runs.engines import Engine, Progress
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.text import number
from fpfm_cli.studies import sweep

if TYPE_CHECKING:
    import pandas as pd

    from fpfm_cli.report.robustness_report import Study
    from fpfm_cli.studies.suite import SuitePlan

CHOICES_FILE = "robustness.yaml"  # in fpfm_cli/data
FOLDER = "robustness"  # under the experiment's folder
CONTROLLERS = ("fis", "fixed")  # the claim's subject, then its baseline
DEFAULT_RUNS = 20
DEFAULT_JOINT = 8
DEFAULT_JOINT_SEED = 0
DEFAULTS, ONE_AT_A_TIME, JOINT = "defaults", "one at a time", "joint"


@dataclass(frozen=True)
class Alternative:
    """One alternative of a choice: its label and the one-valued axes that set it."""

    choice: str
    label: str
    axes: tuple[Axis, ...]

    @property
    def text(self) -> str:
        """``r_form = 0.4``."""
        return f"{self.choice} = {self.label}"


@dataclass(frozen=True)
class Choice:
    """A free choice of the reconstruction: why it is free, the paths it sets, the experiment's
    own values there, and its alternatives."""

    name: str
    reason: str
    paths: tuple[str, ...]
    default: str
    alternatives: tuple[Alternative, ...]


@dataclass(frozen=True)
class Universe:
    """A universe: its number (0: the defaults), how it was chosen, its alternatives (one per
    choice not at its default) and its sweep cell."""

    number: int
    kind: str
    alternatives: tuple[Alternative, ...]
    cell: Cell

    @property
    def text(self) -> str:
        """``defaults`` or ``r_form = 0.4; dt = 0.05``."""
        return universe_text(self.alternatives)


def universe_text(alternatives: Sequence[Alternative]) -> str:
    """``defaults`` or ``r_form = 0.4; dt = 0.05``."""
    return "; ".join(a.text for a in alternatives) or DEFAULTS


# --- the free choices -------------------------------------------------------------------------


def _entries(data: Any, where: str) -> list[dict[str, Any]]:
    """The file's ``choices``: a list of mappings with a name, a reason and --vary arguments."""
    found = data.get("choices") if isinstance(data, dict) else None
    if not isinstance(found, list) or not found:
        raise FpfmError(f"{where}: choices: expected a list of choices")
    for k, entry in enumerate(found):
        place = f"{where}: choices[{k}]"
        if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
            raise FpfmError(f"{place}: expected a mapping with a name, a reason and vary")
        if not isinstance(entry.get("reason"), str) or not entry["reason"].strip():
            raise FpfmError(f"{place} ({entry['name']}): reason: expected why the choice is free")
    return found


def _arguments(entry: dict[str, Any], experiment: str, place: str) -> list[str]:
    """The entry's --vary arguments for ``experiment`` (``by_experiment`` first)."""
    given = (entry.get("by_experiment") or {}).get(experiment, entry.get("vary"))
    if not isinstance(given, list) or not given or not all(isinstance(a, str) for a in given):
        raise FpfmError(f"{place}: vary: expected a list of --vary arguments (PATH=VALUES)")
    return given


def _same(value: Any, setting: Any) -> bool:
    """Whether an alternative's value is the experiment's own setting."""
    if isinstance(value, float) and isinstance(setting, int | float):
        return math.isclose(value, setting, rel_tol=1e-12, abs_tol=1e-15)
    return bool(value == setting)


def read_choices(path: Path | None = None) -> tuple[str, Any]:
    """(where, contents) of the choices file (default ``fpfm_cli/data/robustness.yaml``)."""
    if path is None:
        text = resources.files("fpfm_cli.data").joinpath(CHOICES_FILE).read_text("utf-8")
        return f"fpfm_cli/data/{CHOICES_FILE}", yaml.safe_load(text)
    return str(path), read_yaml(path)


def figure_measure(experiment: str, data: Any, where: str) -> str:
    """The measure of ``experiment``'s specification curve (the file's ``figure_measure``)."""
    from fpfm_cli.analysis.compare import ALL

    given = data.get("figure_measure") if isinstance(data, dict) else None
    found = given.get(experiment, given.get("default")) if isinstance(given, dict) else None
    if found not in ALL:
        raise FpfmError(
            f"{where}: figure_measure: expected one of {', '.join(ALL)} for {experiment} "
            f"(or a default), found {found!r}"
        )
    return str(found)


def _choice(entry: dict[str, Any], experiment: str, view: dict[str, Any], place: str) -> Choice:
    """One entry of the choices file as a :class:`Choice` of ``experiment`` (settings ``view``)."""
    try:
        axes = sweep.check_axes(
            [sweep.parse_vary(a) for a in _arguments(entry, experiment, place)], view
        )
    except FpfmError as exc:
        raise FpfmError(f"{place}: {exc}") from None
    columns = list(zip(*(a.values for a in axes), strict=False))  # one per alternative
    labels = entry.get("labels") or ["/".join(map(number, values)) for values in columns]
    if len({len(a.values) for a in axes}) > 1 or len(labels) != len(columns):
        raise FpfmError(f"{place}: expected as many values in each argument and labels as values")
    default = [sweep._lookup(view, a.targets[0].path) for a in axes]
    alternatives = tuple(
        Alternative(
            entry["name"],
            str(label),
            tuple(dataclasses.replace(a, values=(v,)) for a, v in zip(axes, values, strict=True)),
        )
        for label, values in zip(labels, columns, strict=True)
        if not all(_same(v, d) for v, d in zip(values, default, strict=True))
    )
    paths = tuple(t.text for a in axes for t in a.targets)
    default_text = "/".join(map(number, default))
    return Choice(entry["name"], entry["reason"].strip(), paths, default_text, alternatives)


def choices(base: Experiment, data: Any, where: str, name: str | None = None) -> list[Choice]:
    """The free choices of the choices file's ``data`` (:func:`read_choices`) for ``base``
    (its ``by_experiment`` entries those of ``name``, default ``base``'s): each choice's
    arguments checked and typed against its settings like ``--vary``
    (:func:`.sweep.check_axes`), zipped into alternatives; an alternative equal to ``base``'s
    own setting left out; no path in two choices."""
    view = sweep.setting_view(base)
    found: list[Choice] = []
    owner: dict[str, str] = {}
    for k, entry in enumerate(_entries(data, where)):
        place = f"{where}: choices[{k}] ({entry['name']})"
        choice = _choice(entry, name or base.name, view, place)
        for path in choice.paths:
            if path in owner:
                raise FpfmError(f"{place}: {path} is also set by {owner[path]!r}")
            owner[path] = choice.name
        found.append(choice)
    return found


# --- the universes ------------------------------------------------------------------------------


def joint_sample(found: Sequence[Choice], count: int, seed: int) -> list[tuple[Alternative, ...]]:
    """``count`` distinct combinations of two or more choices at an alternative (the others at
    their default), each choice uniformly at its default or one of its alternatives, drawn from
    ``numpy.random.default_rng(seed)``; all of them when there are no more than ``count``."""
    options = [(None, *c.alternatives) for c in found]
    possible = math.prod(len(o) for o in options) - 1 - sum(len(o) - 1 for o in options)
    if count >= possible:
        every = itertools.product(*options)
        return [tuple(a for a in combo if a is not None) for combo in every if _joint(combo)]
    rng, seen = np.random.default_rng(seed), set()
    drawn: list[tuple[Alternative, ...]] = []
    while len(drawn) < count:
        picks = tuple(int(rng.integers(len(o))) for o in options)
        combo = tuple(o[p] for o, p in zip(options, picks, strict=True))
        if _joint(combo) and picks not in seen:
            seen.add(picks)
            drawn.append(tuple(a for a in combo if a is not None))
    return drawn


def _joint(combo: Sequence[Alternative | None]) -> bool:
    return sum(a is not None for a in combo) >= 2


def universes(
    raw: dict[str, Any],
    where: str,
    found: Sequence[Choice],
    joint: int,
    joint_seed: int,
    kinds: Sequence[str] = CONTROLLERS,
) -> list[Universe]:
    """The defaults, each alternative alone, then ``joint`` sampled combinations
    (:func:`joint_sample`), each a cell of the YAML ``raw`` validated for ``kinds``; a
    universe with the settings of an earlier one is left out."""
    chosen: list[tuple[str, tuple[Alternative, ...]]] = [(DEFAULTS, ())]
    chosen += [(ONE_AT_A_TIME, (a,)) for c in found for a in c.alternatives]
    chosen += [(JOINT, combo) for combo in joint_sample(found, joint, joint_seed)]
    out: list[Universe] = []
    seen: set[str] = set()
    for kind, alternatives in chosen:
        cell = _universe_cell(raw, where, alternatives, kinds)
        if cell.settings not in seen:
            seen.add(cell.settings)
            out.append(Universe(len(out), kind, tuple(alternatives), cell))
    return out


def _universe_cell(
    raw: dict[str, Any], where: str, alternatives: Sequence[Alternative], kinds: Sequence[str]
) -> Cell:
    """The YAML ``raw`` with ``alternatives`` set, validated for ``kinds``: a universe's cell."""
    text = universe_text(alternatives)
    axes = [axis for a in alternatives for axis in a.axes]
    try:
        cell = sweep.build_cells(raw, axes, where, kinds)[0]
    except FpfmError as exc:
        raise FpfmError(f"robustness universe {text}: {exc}") from None
    return dataclasses.replace(cell, text=text)


def in_world(
    done: Sequence[Universe], raw: dict[str, Any], where: str, kinds: Sequence[str]
) -> list[Universe]:
    """The universes ``done`` (a first world's) in another world, the YAML ``raw``: the same
    alternatives, each a cell of ``raw``."""
    return [
        dataclasses.replace(u, cell=_universe_cell(raw, where, u.alternatives, kinds)) for u in done
    ]


# --- the verdicts ---------------------------------------------------------------------------


def universe_verdicts(experiment: str, runs: Sequence[list[dict[str, Any]]]) -> pd.DataFrame:
    """The claim's verdict in one universe from the runs of each controller (the claim's
    subject first, paired by run number): ``fpfm compare``'s paired-difference rows of
    ``compare.csv`` (:func:`.analysis.compare.difference_frame`), one per measure, each with
    the claim's verdict and whether it decides it."""
    from fpfm_cli.analysis.compare import difference_frame

    return difference_frame({"experiment": experiment, "runs": [r for rs in runs for r in rs]})


def verdict_frame(
    experiment: str,
    found: Sequence[Choice],
    done: Sequence[Universe],
    runs: dict[int, list[list[dict[str, Any]]]],
) -> pd.DataFrame:
    """``robustness.csv``: per universe × measure of :func:`universe_verdicts`, headed by the
    universe's number, kind, text and the alternative of each choice ("" at the default)."""
    import pandas as pd

    parts = []
    for universe in done:
        head = {"universe": universe.number, "kind": universe.kind, "universe_text": universe.text}
        picked = {a.choice: a.label for a in universe.alternatives}
        head |= {c.name: picked.get(c.name, "") for c in found}
        rows = universe_verdicts(experiment, runs[universe.number])
        parts.append(pd.concat([pd.DataFrame([head] * len(rows)), rows], axis=1))
    return pd.concat(parts, ignore_index=True)


# --- the use-case ---------------------------------------------------------------------------


@dataclass(frozen=True)
class RobustnessPlan:
    """What a robustness study is about to do: the base experiment (``runs`` and ``seed``
    applied) and where it came from, the choices and the file they came from, the universes,
    the controllers, the joint sample's seed, the figure's measure, the study's folder, and how
    many universes × controllers are kept from an earlier run (set once the folder is read)."""

    base: Experiment
    source: str
    choices: list[Choice]
    choices_file: str
    universes: list[Universe]
    controllers: tuple[str, ...]
    joint_seed: int
    measure: str
    folder: Path
    kept: int = 0
    suite: SuitePlan | None = None  # with --suite: its worlds, each running every universe
    every: tuple[Cell, ...] = ()  # with --suite: every world's universes, world-major

    @property
    def worlds(self) -> int:
        """The worlds each universe runs in: the suite's, else 1."""
        return 1 if self.suite is None else len(self.suite.worlds)

    @property
    def cells(self) -> list[Cell]:
        """The sweep cells to run: each universe's (in every world, world-major)."""
        return list(self.every) or [u.cell for u in self.universes]

    @property
    def claim(self) -> str:
        """The experiment whose claim is decided (a suite's: its family's)."""
        return self.base.name if self.suite is None else self.suite.spec.claim

    @property
    def runs(self) -> int:
        """All runs: universes × controllers × worlds × seeds."""
        return len(self.universes) * len(self.controllers) * self.worlds * self.base.runs

    def study(self) -> Study:
        """What the report says besides the verdicts."""
        from fpfm_cli.report.robustness_report import ChoiceRow, Study

        rows = tuple(
            ChoiceRow(c.name, c.paths, c.default, tuple(a.label for a in c.alternatives), c.reason)
            for c in self.choices
        )
        base, worlds = self.base, None if self.suite is None else self.suite.about()
        return Study(
            base.name if worlds is None else f"{worlds.family} worlds",
            self.source,
            base.runs * self.worlds,
            base.seed,
            self.joint_seed,
            rows,
            self.measure,
            self.choices_file,
            worlds,
        )


@dataclass(frozen=True)
class Robust:
    """A published robustness study: its plan, robustness.csv's frame, the files written, the
    runs it ran and their wall time [s]."""

    plan: RobustnessPlan
    frame: pd.DataFrame
    written: list[Path]
    ran: int
    seconds: float

    @property
    def folder(self) -> Path:
        return self.plan.folder

    @property
    def verdicts(self) -> pd.DataFrame:
        """One row per universe: number, kind, text, verdict."""
        from fpfm_cli.report.robustness_report import universe_rows

        return universe_rows(self.frame)


def plan(
    experiment: str | Path | Experiment | None,
    runs: int | None = None,
    joint: int = DEFAULT_JOINT,
    joint_seed: int = DEFAULT_JOINT_SEED,
    seed: int | None = None,
    out: Path = Path("reports"),
    source: str | None = None,
    choices_file: Path | None = None,
    suite: str | None = None,
) -> RobustnessPlan:
    """Everything checked before the study's folder is touched, within the work limits.
    ``choices_file``: the free choices (default ``fpfm_cli/data/robustness.yaml``). With
    ``suite`` (``SPEC[:N]``, ``experiment`` None), every universe runs in each of the family's
    first N worlds × ``runs`` seeds (default 1; for an experiment :data:`DEFAULT_RUNS`), the
    claim its family's."""
    from fpfm_cli.experiment.limits import check_command, check_counts, run_seconds

    check_counts(runs, None, seed)
    if joint < 0:
        raise FpfmError(f"--joint: expected a whole number >= 0, found {joint}")
    from fpfm_cli.studies import suite as suites

    chosen_suite = suites.instead_of_file(experiment, suite, CONTROLLERS, runs, seed)
    if chosen_suite is None:
        assert experiment is not None  # instead_of_file: a FILE without a suite
        where, raw, base = sweep.base_experiment(
            experiment, runs or DEFAULT_RUNS, seed, source, CONTROLLERS
        )
        bases = [(raw, where)]
    else:
        where, base = chosen_suite.spec.source, chosen_suite.experiments[0]
        bases = list(zip(chosen_suite.raws(), chosen_suite.sources(), strict=True))
    name = base.name if chosen_suite is None else chosen_suite.spec.claim
    data_file, data = read_choices(choices_file)
    found = choices(base, data, data_file, name)
    done = universes(*bases[0], found, joint, joint_seed)
    every = [done, *(in_world(done, raw, w, CONTROLLERS) for raw, w in bases[1:])]
    cells = tuple(u.cell for world in every for u in world) if chosen_suite else ()
    seconds = sum(run_seconds(u.cell.experiment) for w in every for u in w) * base.runs
    worlds = "" if chosen_suite is None else f" × {len(bases)} worlds"
    what = f"{len(done)} universes × {len(CONTROLLERS)} controllers{worlds} × {base.runs} runs"
    total = len(done) * len(CONTROLLERS) * len(bases) * base.runs
    check_command(what, base, total, seconds=seconds * len(CONTROLLERS))
    measure = figure_measure(name, data, data_file)
    if chosen_suite is None:
        folder = Path(out) / base.name / FOLDER
    else:
        folder = Path(out) / "worlds" / chosen_suite.spec.family.name / FOLDER
    return RobustnessPlan(
        base, where, found, data_file, done, CONTROLLERS, joint_seed, measure, folder,
        suite=chosen_suite, every=cells,
    )  # fmt: skip


def robustness(
    experiment: str | Path | Experiment | None,
    runs: int | None = None,
    joint: int = DEFAULT_JOINT,
    joint_seed: int = DEFAULT_JOINT_SEED,
    seed: int | None = None,
    out: Path = Path("reports"),
    engine: Engine | None = None,
    progress: Progress | None = None,
    source: str | None = None,
    choices_file: Path | None = None,
    suite: str | None = None,
) -> Robust:
    """``fpfm robustness``: run the FIS and the fixed gains on the same ``runs`` seeds in every
    universe (:func:`universes`: the defaults, each choice's alternatives alone, ``joint``
    sampled combinations); write robustness.md, robustness.csv and robustness.png in
    ``out/<name>/robustness``. Finished universes are kept in ``cells/``: the same study again
    resumes. ``choices_file``: the free choices (default ``fpfm_cli/data/robustness.yaml``).
    With ``suite`` (``SPEC[:N]``), each universe over the family's worlds (:func:`plan`), into
    ``out/worlds/<family>/robustness``."""
    from fpfm_cli.report.robustness_report import write_robustness
    from fpfm_cli.results.transaction import Staged, locked, recover

    chosen = plan(experiment, runs, joint, joint_seed, seed, out, source, choices_file, suite)
    told, folder, kinds = progress or engines.Silent(), chosen.folder, chosen.controllers
    with locked(folder.parent):
        recover(folder)
        store = sweep.cell_store(folder, chosen.cells, list(kinds), FOLDER)
        chosen = dataclasses.replace(chosen, kept=store.kept)
        told.planned(chosen)
        ran, wall = sweep.run_cells(store, engine, told, "robustness study")
        groups = store.runs() if chosen.suite is None else chosen.suite.pooled(store.runs())
        by_universe: dict[int, list[list[dict[str, Any]]]] = {}
        for k, (_, _, entries) in enumerate(groups):
            by_universe.setdefault(k // len(kinds), []).append(entries)
        frame = verdict_frame(chosen.claim, chosen.choices, chosen.universes, by_universe)
        staged = Staged(folder)
        try:
            staged.make()
            written = write_robustness(staged.path, chosen.study(), frame)
            staged.publish()
        finally:
            recover(folder)
    return Robust(chosen, frame, [folder / p.name for p in written], ran, wall)
