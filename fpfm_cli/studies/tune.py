"""``fpfm tune``'s study: Optuna searches the FIS's input membership functions, and with the
same budget the fixed-gain baseline's three gains, over the paper's four scenarios.

**Search space of the FIS.** Each input variable's distinct breakpoints strictly inside its
universe, ``lo < p_1 < … < p_m < hi``, move together: a candidate gives ``m + 1`` positive
increments ``u_j`` (:data:`INCREMENT`), their cumulative sums normalised to fractions
``f_j = (u_1 + … + u_j) / Σu`` of the way from ``lo`` to ``hi``, and the fractions are mapped
through the hand-made FIS's breakpoints (piecewise linear, knots at ``j / (m + 1)``). So the
sets stay ordered and inside their universes whatever the sampler proposes, a parameter that
coincides in two sets stays shared, equal increments *are* the hand-made FIS (in every scenario,
whatever its r_tar, r_obs), and one candidate adapts to each scenario's universes. d_neb2 takes
d_neb1's sets (the rules treat the two neighbours alike); outputs and rules stay the paper's.

**Fixed gains.** ``k_tar``, ``k_obs``, ``k_form`` ∈ :data:`GAIN_RANGE`.

**Score.** Every candidate runs on each scenario with the same seeds (base seed, runs 1..K).
A run's value of a measure is its worst robot's; per scenario the mean over runs; an objective
is ``½ (mean over scenarios + worst scenario)`` of avg E_t, avg E_f and stuck time
(:func:`objectives`). Runs with a contact are a constraint (NSGA-II: feasible at 0; CMA-ES and
the winner's choice: a penalty of :data:`COLLISION_PENALTY` each). The single score, and the
winner among the feasible Pareto front, is ``Σ objective / scale`` (:data:`SCALES`).
"""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fpfm_cli.analysis.compare import ALL, per_run
from fpfm_cli.config import Experiment
from fpfm_cli.config.fis import FuzzyVariable
from fpfm_cli.experiment.catalog import PAPER_EXPERIMENTS, resolve_experiment
from fpfm_cli.experiment.controllers import free_space_gains
from fpfm_cli.experiment.limits import positive
from fpfm_cli.experiment.loading import expanded, parse_experiment, read_yaml
from fpfm_cli.results.transaction import locked
from fpfm_cli.runs.engines import Engine, Progress
from fpfm_cli.runs.runner import RunJob
from fpfm_cli.runtime.errors import FpfmError, Interrupted
from fpfm_cli.runtime.optional import require
from fpfm_cli.runtime.text import counted

TUNED_INPUTS = ("d_tar", "d_obs", "d_neb1")  # d_neb2 takes d_neb1's sets
INCREMENT = (0.1, 1.0)  # range of each increment; equal increments = the hand-made FIS
GAIN_RANGE = (0.0, 1.0)
OBJECTIVES = ("avg_E_t", "avg_E_f", "stuck_time")
SCALES = {"avg_E_t": 0.1, "avg_E_f": 0.05, "stuck_time": 10.0}  # m, m, s: typical values
COLLISION_PENALTY = 10.0
KINDS = ("fis", "fixed")
SAMPLERS = ("nsga2", "cmaes")
SUITE_WORLDS = 10  # worlds of a family a suite tunes on unless SPEC:N says


def interior(var: FuzzyVariable) -> list[float]:
    """The variable's distinct breakpoints strictly inside its universe, ascending."""
    lo, hi = var.universe
    return sorted({p for mf in var.sets.values() for p in mf.params if lo < p < hi})


def placed(var: FuzzyVariable, increments: list[float]) -> FuzzyVariable:
    """``var`` with its interior breakpoints moved by ``increments`` (module docstring)."""
    lo, hi = var.universe
    old = interior(var)
    if len(increments) != len(old) + 1:
        raise ValueError(f"{len(old) + 1} increments expected, found {len(increments)}")
    u = np.asarray(increments, dtype=float)
    fractions = np.cumsum(u)[:-1] / u.sum()
    knots = np.arange(len(old) + 2) / (len(old) + 1)  # u_j all equal: exactly these
    new = np.interp(fractions, knots, [lo, *old, hi]).tolist()
    where = dict(zip(old, new, strict=True))
    sets = {
        name: mf.model_copy(update={"params": [where.get(p, p) for p in mf.params]})
        for name, mf in var.sets.items()
    }
    return var.model_copy(update={"sets": sets})


def fis_override(exp: Experiment, params: dict[str, float]) -> dict[str, Any]:
    """``controller.fis`` of a candidate (``params``: ``"<var>.u<j>"`` → increment) for ``exp``."""
    inputs = {}
    for name in TUNED_INPUTS:
        var = exp.fis.inputs[name]
        u = [params[f"{name}.u{j}"] for j in range(len(interior(var)) + 1)]
        inputs[name] = placed(var, u).model_dump(mode="json")
    inputs["d_neb2"] = copy.deepcopy(inputs["d_neb1"])
    return {"inputs": inputs}


def space(exp: Experiment, kind: str) -> dict[str, tuple[float, float]]:
    """The parameters of ``kind``'s candidates and their ranges."""
    if kind == "fixed":
        return {g: GAIN_RANGE for g in ("k_tar", "k_obs", "k_form")}
    return {
        f"{name}.u{j}": INCREMENT
        for name in TUNED_INPUTS
        for j in range(len(interior(exp.fis.inputs[name])) + 1)
    }


def hand_made(exp: Experiment, kind: str) -> dict[str, float]:
    """The untuned candidate: equal increments (the hand-made FIS), or the free-space gains."""
    if kind == "fixed":
        return free_space_gains(exp).model_dump()
    return dict.fromkeys(space(exp, kind), 1.0)


@dataclass(frozen=True)
class Scenario:
    """One scenario's raw YAML, where it came from, the experiment it parses to (whose FIS a
    candidate's breakpoints override), and the study's duration override."""

    raw: dict[str, Any]
    source: str
    base: Experiment
    duration: float | None = None

    @property
    def name(self) -> str:
        return self.base.name

    def experiment(
        self, kind: str, params: dict[str, float] | None, seed: int, runs: int
    ) -> Experiment:
        """The scenario with a candidate's settings, base seed ``seed`` and ``runs`` runs."""
        data = self.yaml(kind, params) | {"seed": seed, "runs": runs}
        if self.duration is not None:
            data["duration"] = self.duration
        return parse_experiment(data, self.source)

    def yaml(self, kind: str, params: dict[str, float] | None) -> dict[str, Any]:
        """The raw YAML with a candidate's controller settings (``None``: as shipped)."""
        data = copy.deepcopy(self.raw)
        controller = data.setdefault("controller", {})
        controller["kind"] = kind
        if params is not None and kind == "fixed":
            controller["gains"] = {k: float(v) for k, v in params.items()}
        elif params is not None:
            controller["fis"] = fis_override(self.base, params)
        return data


def load_scenarios(names: tuple[str, ...], duration: float | None) -> list[Scenario]:
    """The bundled (or given) experiments, with ``duration`` [s] instead of theirs if set."""
    out = []
    for name in names:
        path = resolve_experiment(name)
        raw = read_yaml(path)
        base = parse_experiment(copy.deepcopy(raw), str(path))
        out.append(Scenario(raw, str(path), base, duration))
    return out


def world_scenarios(
    families: Sequence[str], count: int, duration: float | None, skip: int = 0
) -> dict[str, list[Scenario]]:
    """Family name → its worlds ``skip`` + 1 .. ``skip`` + ``count`` (``fpfm worlds list``: a
    family of each paper scenario, or a spec file) as scenarios: the worlds a suite tunes on,
    or worlds no trial saw that the winners are re-scored on."""
    from fpfm_cli.experiment.worlds import generate, load_family, resolve_family
    from fpfm_cli.studies.suite import world_source

    out = {}
    for name in families:
        try:
            resolve_family(name)
        except FpfmError:
            raise FpfmError(
                f"--heldout-worlds: no family of worlds named {name!r} (fpfm worlds list); "
                "expected scenarios that have one"
            ) from None
        family = load_family(name)
        made = []
        for w in generate(family, count, first=skip + 1):
            where = world_source(family, w)
            made.append(Scenario(copy.deepcopy(w.experiment), where, w.parsed(where), duration))
        out[family.family.name] = made
    return out


def suite_scenarios(
    suite: str, duration: float | None
) -> tuple[dict[str, list[Scenario]], list[Scenario]]:
    """``--suite SPEC[:N][,SPEC[:N]...]``: family name → its worlds 1..N (default
    :data:`SUITE_WORLDS`) to tune on, and each family's base experiment as a scenario (what
    the tuned YAMLs are written for)."""
    from fpfm_cli.experiment.worlds import load_family, parse_suite

    trained: dict[str, list[Scenario]] = {}
    bases = []
    for part in suite.split(","):
        name, n = parse_suite(part.strip())
        family = load_family(name)
        if family.family.name in trained:
            raise FpfmError(f"--suite: family {family.family.name} named twice")
        trained |= world_scenarios([name], n or SUITE_WORLDS, duration)
        raw = copy.deepcopy(family.base)
        bases.append(Scenario(raw, family.source, parse_experiment(raw, family.source), duration))
    return trained, bases


def by_family(
    runs: dict[str, list[dict[str, Any]]], worlds: dict[str, list[Scenario]]
) -> dict[str, list[dict[str, Any]]]:
    """World name → runs, regrouped as family (scenario) name → the runs of all its worlds."""
    return {name: [r for w in made for r in runs[w.name]] for name, made in worlds.items()}


def objectives(runs_by_scenario: dict[str, list[dict[str, Any]]]) -> dict[str, float]:
    """Each of :data:`OBJECTIVES` as ½ (mean over scenarios + worst scenario) of the scenario's
    mean over runs (a run's worst robot; a family's scenario the runs of all its worlds);
    ``collision_runs``; ``score``."""
    out: dict[str, float] = {}
    for measure in OBJECTIVES:
        means = []
        for runs in runs_by_scenario.values():
            values = [v for run in runs if (v := per_run(run, measure)) is not None]
            means.append(float(np.mean(values)) if values else math.inf)
        out[measure] = 0.5 * (float(np.mean(means)) + max(means))
    out["collision_runs"] = float(
        sum(per_run(run, "collision") or 0.0 for runs in runs_by_scenario.values() for run in runs)
    )
    out["score"] = score(out)
    return out


def score_definition(families: bool = False) -> str:
    """What :func:`score` is, in words (lower is better); over ``families`` of worlds, or
    scenarios."""
    terms = " + ".join(f"{ALL[m].label} / {v:g}{_unit(m)}" for m, v in SCALES.items())
    over = "families + worst family" if families else "scenarios + worst scenario"
    return (
        f"score = {terms} + {COLLISION_PENALTY:g} per run with a contact (lower is better; "
        f"each objective ½ (mean over {over}) of a run's worst robot)"
    )


def _unit(measure: str) -> str:
    return f" {ALL[measure].unit}" if ALL[measure].unit else ""


def trial_text(values: dict[str, Any]) -> str:
    """A trial's key numbers: its score, objectives and runs with a contact."""
    objectives = ", ".join(
        f"{ALL[m].label} {values[m]:.{ALL[m].decimals}f}{_unit(m)}" for m in OBJECTIVES
    )
    contacts = counted(round(values["collision_runs"]), "run")
    return f"score {values['score']:.3f} ({objectives}; {contacts} with a contact)"


def score(values: dict[str, float]) -> float:
    """``Σ objective / scale`` plus :data:`COLLISION_PENALTY` per run with a contact."""
    return (
        sum(values[m] / SCALES[m] for m in OBJECTIVES)
        + COLLISION_PENALTY * values["collision_runs"]
    )


def evaluate(
    scenarios: list[Scenario],
    kind: str,
    candidates: list[dict[str, float] | None],
    seed: int,
    runs: int,
    engine: Engine,
    families: dict[str, list[Scenario]] | None = None,
) -> list[dict[str, list[dict[str, Any]]]]:
    """Run every candidate on every scenario (common seeds) in one batch; per candidate the
    runs of each scenario (with ``families``, of each family: the runs of all its worlds)."""
    jobs, where = [], []
    for c, params in enumerate(candidates):
        for s in scenarios:
            exp = s.experiment(kind, params, seed, runs)
            for k in range(1, runs + 1):
                jobs.append(RunJob(exp, kind, k, None))
                where.append((c, s.name))
    results = engine.map(jobs)
    out: list[dict[str, list[dict[str, Any]]]] = [
        {s.name: [] for s in scenarios} for _ in candidates
    ]
    for (c, name), result in zip(where, results, strict=True):
        out[c][name].append(result)
    return out if families is None else [by_family(runs, families) for runs in out]


def study_key(
    scenarios: Sequence[Scenario], kind: str, sampler: str, runs: int, seed: int, population: int
) -> str:
    """8 hex digits over what a study's trials depend on: each scenario's settings as tuned
    (its settings hash with ``kind`` at its defaults, ``runs`` runs of base seed ``seed``,
    the duration override), the search space, the sampler and its population."""
    import hashlib
    import json

    from fpfm_cli.results.folder import settings_hash

    first = scenarios[0].experiment(kind, None, seed, runs)
    record = [
        kind,
        sampler,
        population,
        runs,
        seed,
        [
            (s.name, settings_hash(expanded(s.experiment(kind, None, seed, runs))))
            for s in scenarios
        ],
        sorted(space(first, kind).items()),
    ]
    return hashlib.sha256(json.dumps(record).encode()).hexdigest()[:8]


def _journal(storage: Path) -> Any:
    """The Optuna journal storage in the file ``storage``, for the tune that holds its folder's
    lock (:func:`tune`), so no other process writes it: Optuna's own lock of the file, which a
    killed tune leaves behind, is released, and a line a killed or failed append cut short is
    removed. An append that fails (a full disk) names the file and leaves it whole."""
    optuna = require("optuna", "tune")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock

    path = Path(storage).resolve()
    lock = JournalFileOpenLock(str(path))
    with contextlib.suppress(RuntimeError):  # no lock left behind
        lock.release()
    _whole_lines(path)

    class Journal(JournalFileBackend):
        def append_logs(self, logs: list[dict[str, Any]]) -> None:
            try:
                super().append_logs(logs)
            except OSError as exc:
                _whole_lines(path)
                raise FpfmError(
                    f"{storage}: {exc.strerror or exc}; the trials it held are kept, the same "
                    "tune resumes them"
                ) from None

    return JournalStorage(Journal(str(path), lock_obj=lock))


def _whole_lines(path: Path) -> None:
    """Cut the file ``path`` after its last newline: an append cut short leaves a partial
    JSON line, which Optuna would read with the next line appended to it."""
    with contextlib.suppress(FileNotFoundError), open(path, "rb+") as fh:
        data = fh.read()
        if not data.endswith(b"\n"):
            fh.truncate(data.rfind(b"\n") + 1)


def fail_dead_trials(study: Any) -> int:
    """Trials left RUNNING by a tune that was killed (the folder's lock admits one tune, so
    none is running) are failed, their parameters queued to run first: the study goes on as
    if they had not started. Returns how many."""
    from optuna.trial import TrialState

    dead = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for trial in dead:
        study.enqueue_trial(trial.params, skip_if_exists=False)
        study.tell(trial.number, state=TrialState.FAIL)
    return len(dead)


def study_name(kind: str, sampler: str, dims: int, key: str) -> str:
    """The name of ``kind``'s study in the journal: its sampler, dimensions and settings key."""
    return f"fpfm-{kind}-{sampler}-d{dims}-{key}"


def refuse_other_studies(storage: Path, names: dict[str, str]) -> None:
    """One line if the journal ``storage`` holds a study of a kind in ``names`` (kind → this
    tune's study name) under another name: other settings, or an fpfm before studies were keyed;
    its trials answer another question."""
    if not storage.exists():
        return
    held = require("optuna", "tune").get_all_study_names(storage=_journal(storage))
    for kind, name in names.items():
        others = [n for n in held if n.startswith(f"fpfm-{kind}-") and n != name]
        if others and name not in held:
            raise FpfmError(
                f"{storage}: holds the {kind} study {others[0]}, of other settings (scenarios, "
                f"runs, seed, duration, sampler or population) or of an earlier fpfm; expected "
                f"{name} to resume: tune into another --out"
            )


def open_study(storage: Path, name: str, sampler: str, seed: int, population: int) -> Any:
    """The persistent study ``name`` (:func:`study_name`) in the journal file ``storage``,
    created or resumed (call :func:`refuse_other_studies` first)."""
    optuna = require("optuna", "tune")
    backend = _journal(storage)
    if sampler == "nsga2":
        chosen = optuna.samplers.NSGAIISampler(population_size=population, seed=seed)
        directions = ["minimize"] * len(OBJECTIVES)
    else:
        chosen = optuna.samplers.CmaEsSampler(
            seed=seed,
            popsize=max(4, population),
            n_startup_trials=0,
            warn_independent_sampling=False,
        )
        directions = ["minimize"]
    try:
        return optuna.create_study(
            study_name=name,
            storage=backend,
            sampler=chosen,
            directions=directions,
            load_if_exists=True,
        )
    except ValueError as exc:
        raise FpfmError(f"{storage}: study {name}: {exc}") from None


def complete(study: Any) -> list[Any]:
    """The study's finished trials."""
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def run_study(
    study: Any,
    scenarios: list[Scenario],
    kind: str,
    sampler: str,
    trials: int,
    seed: int,
    runs: int,
    population: int,
    engine: Engine,
    report: Callable[[str], None],
    families: dict[str, list[Scenario]] | None = None,
) -> None:
    """Ask, evaluate in batches of ``population`` and tell until ``trials`` are complete
    (a resumed study continues: finished trials count). The first trial is the untuned one.
    With ``families``, the objectives are over them (:func:`evaluate`)."""
    import optuna
    from optuna.trial import TrialState

    base = scenarios[0].experiment(kind, None, seed, 1)
    ranges = space(base, kind)
    distributions = {k: optuna.distributions.FloatDistribution(*r) for k, r in ranges.items()}
    if not study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.WAITING)):
        study.enqueue_trial(hand_made(base, kind))
    while (left := trials - len(complete(study))) > 0:
        batch = [study.ask(distributions) for _ in range(min(population, left))]
        params = [t.params for t in batch]
        results = evaluate(scenarios, kind, params, seed, runs, engine, families)
        for trial, runs_by_scenario in zip(batch, results, strict=True):
            values = objectives(runs_by_scenario)
            for key, value in values.items():
                trial.set_user_attr(key, value)
            if sampler == "nsga2":
                trial.set_constraint("collision_runs", values["collision_runs"])
            study.tell(
                trial, [values[m] for m in OBJECTIVES] if sampler == "nsga2" else values["score"]
            )
        best = min(complete(study), key=lambda t: t.user_attrs["score"])
        report(
            f"{kind}: {len(complete(study))}/{trials} trials; best so far trial {best.number}: "
            + trial_text(best.user_attrs)
        )


def pareto(trials: list[Any]) -> list[Any]:
    """The trials no other feasible trial dominates on :data:`OBJECTIVES` (feasible only)."""
    ok = [t for t in trials if t.user_attrs["collision_runs"] == 0] or trials
    points = [[t.user_attrs[m] for m in OBJECTIVES] for t in ok]

    def dominated(p: list[float]) -> bool:
        return any(all(a <= b for a, b in zip(q, p, strict=True)) and q != p for q in points)

    return [t for t, p in zip(ok, points, strict=True) if not dominated(p)]


def winner(study: Any) -> Any:
    """The Pareto trial with the lowest :func:`score`."""
    return min(pareto(complete(study)), key=lambda t: t.user_attrs["score"])


# --- the use-case ---------------------------------------------------------------------------

LABELS = {"hand": "hand-made FIS", "fis": "tuned FIS", "fixed": "tuned fixed gains"}


@dataclass(frozen=True)
class TunePlan:
    """What a tuning is about to do: the scenarios, the sampler and budget, the study's journal."""

    scenarios: list[Scenario]
    sampler: str
    trials: int
    runs: int
    heldout: int
    population: int
    seed: int
    duration: float | None
    storage: Path
    heldout_worlds: int = 0  # worlds of each scenario's family the winners are re-scored on
    # with --suite: family → its worlds tuned on (``scenarios`` all of them), and each
    # family's base experiment (the tuned YAMLs are written for it)
    families: dict[str, list[Scenario]] | None = None
    bases: list[Scenario] | None = None


@dataclass(frozen=True)
class Tuned:
    """A finished tuning: its plan, the winners' parameters per controller kind (the FIS's
    increments, the fixed gains) and their values (objectives, ``collision_runs``, ``score``),
    the held-out runs per label (:data:`LABELS`: controller → scenario → runs), every
    complete trial's and the Pareto front's values per label, and the files written (tuned
    YAMLs, tune.md, tune.csv, pareto.png)."""

    plan: TunePlan
    winners: dict[str, dict[str, float]]
    best: dict[str, dict[str, float]]
    heldout: dict[str, dict[str, list[dict[str, Any]]]]
    trials: dict[str, list[dict[str, Any]]]
    fronts: dict[str, list[dict[str, Any]]]
    written: list[Path]
    worlds: dict[str, dict[str, list[dict[str, Any]]]] | None = None  # as heldout, per family


def _header(plan: TunePlan, winners: dict[str, dict[str, float]]) -> list[str]:
    """tune.md's opening: the budget, the scenarios, the objectives, the winners."""
    chosen, trials, runs = plan.scenarios, plan.trials, plan.runs
    gains = ", ".join(f"{k} = {v:.4f}" for k, v in winners["fixed"].items())
    k, suite = plan.heldout_worlds, plan.families is not None
    unseen = (
        f"the {counted(k, 'world')} of each family after those tuned on"
        if suite
        else f"worlds 1–{k} of each scenario's family"
    )
    scenarios = f"Scenarios: {', '.join(s.name for s in chosen)}"
    if plan.families is not None:
        scenarios = "Scenarios: the generated worlds of " + ", ".join(
            f"{family} (worlds 1–{len(made)})" for family, made in plan.families.items()
        )
    return [
        "# fpfm tune: tuned FIS against tuned fixed gains",
        "",
        f"Sampler {plan.sampler}; budget {counted(trials, 'trial')} per controller × "
        f"{counted(len(chosen), 'world' if suite else 'scenario')} × {counted(runs, 'seed')} "
        f"(base seed {plan.seed}, runs 1–{runs}, common to every candidate) = "
        f"{counted(trials * len(chosen) * runs, 'run')} each; population {plan.population}. "
        f"Held out: {counted(plan.heldout, 'seed')} per "
        f"{'world tuned on' if suite else 'scenario'} (base seed {plan.seed + 1})"
        + (f", and {unseen} (`fpfm worlds`), one seed each, that no trial saw." if k else "."),
        "",
        scenarios + ("" if plan.duration is None else f" (duration {plan.duration:g} s)") + ".",
        "",
        f"Objectives: avg E_t, avg E_f, stuck time, each ½ (mean over {_over(plan)} + worst "
        f"{_over(plan, 1)}) of a run's worst robot; runs with a contact a constraint. Winner: the "
        "feasible Pareto trial with the least Σ objective / scale (scales "
        + ", ".join(f"{k} {v:g}" for k, v in SCALES.items())
        + ").",
        "",
        f"Tuned fixed gains: {gains}. Tuned FIS: `tuned_fis/<scenario>.yaml` "
        + ("" if plan.families is None else "(a family's: its base experiment's) ")
        + "(controller.fis), `fpfm run` accepts it.",
    ]


def _over(plan: TunePlan, count: int = 2) -> str:
    """What the objectives are over, in words: scenarios, or a suite's families."""
    word = "scenario" if plan.families is None else "family (the runs of its worlds)"
    return word if count == 1 else ("scenarios" if plan.families is None else "families")


def tune(
    scenarios: Sequence[str] = PAPER_EXPERIMENTS,
    *,
    sampler: str = "nsga2",
    trials: int = 40,
    runs: int = 3,
    heldout: int = 20,
    population: int = 8,
    seed: int = 2020,
    duration: float | None = None,
    out: Path = Path("reports/tune"),
    engine: Engine | None = None,
    progress: Progress | None = None,
    say: Callable[[str], None] | None = None,
    heldout_worlds: int = 0,
    suite: str | None = None,
) -> Tuned:
    """``fpfm tune``: tune the FIS's breakpoints and, with the same budget, the fixed gains on
    ``scenarios`` (seeds 1..``runs`` of ``seed``); re-score the winners and the hand-made FIS
    on ``heldout`` seeds of ``seed + 1``; write the tuned YAMLs, tune.md, tune.csv and
    pareto.png under ``out`` (the study's journal there resumes); with ``heldout_worlds`` K
    also on worlds 1..K of each scenario's family (one seed each, base seed ``seed + 1``).
    ``say(line)`` after each batch of trials.

    With ``suite`` (``SPEC[:N][,SPEC[:N]...]``, in place of ``scenarios``) the candidates are
    tuned on each family's worlds 1..N (default :data:`SUITE_WORLDS`), the objectives over
    the families (a family's runs those of all its worlds), and ``heldout_worlds`` K re-scores
    the winners on each family's worlds N+1..N+K: worlds of the same kind no trial saw."""
    from fpfm_cli.runs import engines

    if sampler not in SAMPLERS:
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
    if heldout_worlds < 0:
        raise FpfmError(f"--heldout-worlds: expected a whole number >= 0, found {heldout_worlds}")
    require("optuna", "tune")
    families = bases = None
    if suite is None:
        chosen = load_scenarios(tuple(scenarios), duration)
    else:
        families, bases = suite_scenarios(suite, duration)
        chosen = [w for made in families.values() for w in made]
    _check_budget(chosen, families, trials, runs, heldout, heldout_worlds, duration)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plan = TunePlan(
        chosen,
        sampler,
        trials,
        runs,
        heldout,
        population,
        seed,
        duration,
        out / "study.journal",
        heldout_worlds,
        families,
        bases,
    )
    worlds = _heldout_worlds(plan) if heldout_worlds else None
    (progress or engines.Silent()).planned(plan)
    with locked(out):  # one tune at a time on a journal
        try:
            return _tune(plan, worlds, engine or engines.Pool(), say or (lambda _line: None))
        except Interrupted as exc:  # the journal keeps every finished trial
            exc.kept = f"the finished trials are kept in {plan.storage}; the same tune resumes them"
            raise


def _check_budget(
    chosen: list[Scenario],
    families: dict[str, list[Scenario]] | None,
    trials: int,
    runs: int,
    heldout: int,
    heldout_worlds: int,
    duration: float | None,
) -> None:
    """The study fits the CPU-time budget (:func:`.limits.check_command`): both controllers'
    trials on every scenario (or world) and seed, then the winners and the hand-made FIS on the
    held-out seeds and worlds — before any world is generated for those."""
    from fpfm_cli.experiment.limits import check_command, run_seconds
    from fpfm_cli.experiment.worlds import MAX_WORLDS

    if heldout_worlds > MAX_WORLDS:
        most = f"at most {MAX_WORLDS:,}"
        raise FpfmError(f"--heldout-worlds: expected {most}, found {heldout_worlds}")

    def seconds(s: Scenario) -> float:
        scale = 1.0 if duration is None else duration / (s.base.steps * s.base.dt)
        return run_seconds(s.base) * scale

    one_pass = sum(seconds(s) for s in chosen)  # every scenario (world) once
    groups = len(chosen) if families is None else len(families)
    scored = 3  # the winners of both controllers and the hand-made FIS
    total = (2 * trials * runs + scored * heldout) * one_pass
    total += scored * heldout_worlds * groups * one_pass / len(chosen)
    n = (2 * trials * runs + scored * heldout) * len(chosen) + scored * heldout_worlds * groups
    what = f"--trials {trials} × 2 controllers × {counted(len(chosen), 'scenario')} × --runs {runs}"
    check_command(what, chosen[0].base, n, seconds=total)


def _heldout_worlds(plan: TunePlan) -> dict[str, list[Scenario]]:
    """Family → the worlds the winners are re-scored on: worlds 1..K of each scenario's family,
    or with a suite the K worlds of each family after those tuned on."""
    k, duration = plan.heldout_worlds, plan.duration
    if plan.families is None or plan.bases is None:
        return world_scenarios([s.name for s in plan.scenarios], k, duration)
    out: dict[str, list[Scenario]] = {}
    for base, tuned in zip(plan.bases, plan.families.values(), strict=True):
        out |= world_scenarios([base.source], k, duration, skip=len(tuned))
    return out


def _tune(
    plan: TunePlan,
    worlds: dict[str, list[Scenario]] | None,
    run: Engine,
    report: Callable[[str], None],
) -> Tuned:
    """:func:`tune` holding its folder's lock."""
    import yaml

    from fpfm_cli.report import tune_report
    from fpfm_cli.runtime.files import atomic_write_text

    chosen, sampler, trials, runs = plan.scenarios, plan.sampler, plan.trials, plan.runs
    heldout, population, seed, out = plan.heldout, plan.population, plan.seed, plan.storage.parent
    first = chosen[0].experiment("fis", None, seed, 1)
    winners, best, trials_of, fronts = {}, {}, {}, {}
    names = {
        kind: study_name(
            kind,
            sampler,
            len(space(first, kind)),
            study_key(chosen, kind, sampler, runs, seed, population),
        )
        for kind in KINDS
    }
    refuse_other_studies(plan.storage, names)  # before any study is created or trial runs
    studies = {
        kind: open_study(plan.storage, name, sampler, seed, population)
        for kind, name in names.items()
    }
    for kind, study in studies.items():
        dead = fail_dead_trials(study)
        if finished := len(complete(study)):
            report(
                f"{kind}: resuming study {study.study_name} ({plan.storage}) with "
                f"{counted(finished, 'finished trial')}"
                + (
                    f"; {counted(dead, 'trial')} a killed tune left unfinished run again"
                    if dead
                    else ""
                )
            )
        run_study(
            study, chosen, kind, sampler, trials, seed, runs, population, run, report,
            plan.families,
        )  # fmt: skip
        found = winner(study)
        winners[kind], best[kind] = found.params, found.user_attrs
        trials_of[LABELS[kind]] = [t.user_attrs for t in complete(study)]
        fronts[LABELS[kind]] = [t.user_attrs for t in pareto(complete(study))]

    def rescore(
        scenarios: list[Scenario], runs: int, families: dict[str, list[Scenario]] | None
    ) -> dict[str, dict[str, list[Any]]]:
        """Label → scenario (of ``families``: family) → runs of the winners and the hand-made
        FIS on base seed + 1, in the order heldout_sections reads: tuned FIS, hand-made FIS,
        tuned fixed gains."""
        fis, fixed = [None, winners["fis"]], [winners["fixed"]]
        hand, tuned = evaluate(scenarios, "fis", fis, seed + 1, runs, run, families)
        (fixed_runs,) = evaluate(scenarios, "fixed", fixed, seed + 1, runs, run, families)
        return {LABELS["fis"]: tuned, LABELS["hand"]: hand, LABELS["fixed"]: fixed_runs}

    results = rescore(chosen, heldout, plan.families)
    written = [
        atomic_write_text(
            out / f"tuned_{kind}" / f"{s.name}.yaml",
            yaml.safe_dump(
                s.yaml(kind, winners[kind]) | {"name": f"{s.name}-tuned-{kind}"}, sort_keys=False
            ),
        )
        for kind in KINDS
        for s in plan.bases or chosen
    ]
    table = tune_report.heldout_table(results)
    sections = tune_report.heldout_sections("seeds", "scenario and seed", results)
    on_worlds = None
    if worlds is not None:
        every = [w for made in worlds.values() for w in made]
        on_worlds = rescore(every, 1, worlds)
        sections += tune_report.heldout_sections("worlds", "world (one seed each)", on_worlds)
    text = tune_report.tune_markdown(_header(plan, winners), sections)
    written += tune_report.write_tune(out, text, table, tune_report.plot_pareto(trials_of, fronts))
    if on_worlds is not None:
        worlds_table = tune_report.heldout_table(on_worlds)
        written.append(tune_report.write_table(out / "heldout_worlds.csv", worlds_table))
    return Tuned(plan, winners, best, results, trials_of, fronts, written, on_worlds)
