"""The controller registry: a name → how to build the team's controller and what it logs.

A controller is any object that maps an :class:`~fpfm_cli.interfaces.Observation` to a
:class:`~fpfm_cli.interfaces.Command` (the :class:`~fpfm_cli.interfaces.Controller`
protocol). A :class:`ControllerEntry` says how to build one from an experiment and its scene,
how reports label it and which ``Command.diagnostics`` it logs as trace columns.
:data:`CONTROLLERS` holds the built-in ones; :func:`resolve` also accepts
``package.module:attr`` (any importable :class:`ControllerEntry` or factory; the current
directory is searched first, like uvicorn's ``--app-dir .``) and, from Python, a factory or
entry itself. The choices of ``controller.kind``, ``--controller`` and ``--controllers`` are
these. docs/controllers.md has the reference and a complete example.
"""

from __future__ import annotations

import importlib
import os
import pickle
import re
import sys
import traceback
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
from pydantic import BaseModel, ConfigDict, create_model

from fpfm_cli.config import Gains, PotentialField
from fpfm_cli.config.experiment import NAME, SPEC
from fpfm_cli.config.fis import NO_DROP, RULE_GROUPS, dropping
from fpfm_cli.control.controller import (
    ControllerParams,
    FisGains,
    FixedGains,
    GainSchedule,
    PotentialFieldController,
)
from fpfm_cli.control.diagnostics import POTENTIAL_FIELD
from fpfm_cli.control.fis import FastFis
from fpfm_cli.interfaces import Command, Controller, Observation
from fpfm_cli.runtime.errors import FpfmError, Interrupted
from fpfm_cli.sim.row import ESTIMATE_COLUMNS, STATE_COLUMNS, WORLD_COLUMNS

if TYPE_CHECKING:
    from fpfm_cli.config import Experiment
    from fpfm_cli.experiment.scene import Scene

Factory: TypeAlias = Callable[["Experiment", "Scene"], Controller]
# trace columns the simulator writes
RESERVED = frozenset(STATE_COLUMNS + ESTIMATE_COLUMNS + WORLD_COLUMNS)
RESERVED_SETTINGS = ("kind",)  # controller.kind picks the controller: no setting of one


@dataclass(frozen=True)
class ControllerEntry:
    """How to build a controller, how reports label it, what it logs.

    ``factory(experiment, scene)`` returns the controller of the whole team (called once per
    run, in the worker process that runs it). ``diagnostics`` are the keys of
    ``Command.diagnostics`` it returns, each an (N,) array per step, written as trace columns
    in this order; a key it returns but does not declare stops the run with an error. A
    diagnostic named ``k_tar``, ``k_obs`` or ``k_form`` is drawn in the gains figure.
    ``about(experiment)`` is a short text of its settings that reports print beside the label.
    ``name`` is the ``package.module:attr`` its runs are stored under however it is given
    (:func:`name_of` finds one when it is empty). ``settings`` are the keys it reads under
    ``controller:`` in the YAML: a pydantic model, or a mapping of names to defaults (each
    value then of its default's type); the factory reads them with :func:`settings_of`.
    """

    factory: Factory
    label: str = ""  # reports' name for it (default: its registry name or module:attr)
    diagnostics: tuple[str, ...] = ()
    about: Callable[[Experiment], str] | None = None
    name: str = ""  # the package.module:attr it is stored under (default: found, name_of)
    settings: type[BaseModel] | Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.name and not SPEC.match(self.name):
            raise ValueError(f"name: expected package.module:attr, found {self.name!r}")
        names = list(settings_model(self).model_fields)
        taken = [n for n in names if n in RESERVED_SETTINGS or not NAME.match(n)]
        if taken:
            raise ValueError(
                f"settings: expected identifiers other than {', '.join(RESERVED_SETTINGS)}, "
                f"found {taken}"
            )
        bad = [d for d in self.diagnostics if not NAME.match(d) or d in RESERVED]
        if bad or len(set(self.diagnostics)) < len(self.diagnostics):
            raise ValueError(
                f"diagnostics: expected distinct identifiers other than the simulator's columns "
                f"({', '.join(sorted(RESERVED))}), found {list(self.diagnostics)}"
            )


Kind: TypeAlias = "str | ControllerEntry | Factory"


class _Settings(BaseModel):
    """A controller's settings given as a mapping of defaults: strict, like the schema."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


def settings_model(entry: ControllerEntry) -> type[BaseModel]:
    """The model of ``entry``'s settings (one without fields if it declares none; for a
    mapping of defaults, each value of its default's type)."""
    declared = entry.settings
    if declared is None:
        return _Settings
    if isinstance(declared, Mapping):
        fields: dict[str, Any] = {name: (type(value), value) for name, value in declared.items()}
        return create_model("Settings", __base__=_Settings, **fields)
    return declared


def settings_of(exp: Experiment, kind: Kind) -> Any:
    """The settings of controller ``kind`` from ``exp``'s ``controller:`` keys, its defaults
    for the keys the YAML leaves out (validated when the experiment was loaded)."""
    return exp.controller.settings(settings_model(resolve(kind)))


def pfm(exp: Experiment) -> PotentialField:
    """The potential-field controllers' settings (``fis`` and ``fixed``): every experiment has
    them, since fpfm compare may run those controllers against any YAML."""
    return exp.controller.settings(PotentialField)


def uses_potential_field(kinds: tuple[str, ...] | list[str]) -> bool:
    """Whether one of ``kinds`` is a potential-field controller (its settings the PFM's)."""
    return any(issubclass(settings_model(resolve(kind)), PotentialField) for kind in kinds)


# --- the built-in controllers: Eq. (4) with FIS-tuned or constant gains ---------------------


def free_space_gains(exp: Experiment) -> Gains:
    """The FIS's output in formation in free space (``controller.fis.free_space``: on target,
    no obstacle, neighbours at r_form).

    That is the state the robots spend most of a run in (free-space E_t is ~0.02 m), so the
    baseline pulls as hard as the FIS does there. Dropping rule groups leaves it unchanged:
    they are held at the same point.
    """
    assert exp.fis.free_space is not None  # derived when the experiment was loaded
    out = FastFis(exp.fis).evaluate_one(**exp.fis.free_space)
    return Gains(k_tar=out["k_tar"], k_obs=out["k_obs"], k_form=out["k_form"])


def fixed_gains(exp: Experiment) -> Gains:
    """The baseline's gains: the YAML's, or the FIS free-space output."""
    gains = pfm(exp).gains
    return free_space_gains(exp) if gains == "fis_free_space" else gains


def potential_field(exp: Experiment, scene: Scene, gains: GainSchedule) -> PotentialFieldController:
    """The controller of Eq. (4) with the experiment's settings and the gain schedule ``gains``."""
    c = pfm(exp)
    rows = scene.pairs.copy()
    rows[:, :2] -= 1  # robot numbers -> observation rows
    params = ControllerParams(
        r_tar=c.r_tar,
        r_obs=c.r_obs,
        pairs=rows,
        k_v=c.k_v,
        k_omega=c.k_omega,
        v_max=exp.robot.v_max,
        omega_max=exp.robot.omega_max,
        epsilon=c.epsilon,
        force_clip=c.force_clip,
        blend=c.blend,
        perception=c.perception.model,
        jump=c.perception.jump,
        neighbour_reach=exp.robot.radius + c.perception.neighbour_margin,
    )
    return PotentialFieldController(params, gains)


def _fis(exp: Experiment, scene: Scene) -> PotentialFieldController:
    return potential_field(exp, scene, FisGains(FastFis(exp.fis)))


def _fixed(exp: Experiment, scene: Scene) -> PotentialFieldController:
    g = fixed_gains(exp)
    return potential_field(exp, scene, FixedGains(g.k_tar, g.k_obs, g.k_form))


@dataclass(frozen=True)
class FisDropping:
    """The factory of the FIS controller with rule group ``group`` dropped as well as the
    YAML's ``controller.fis.drop`` (:func:`fpfm_cli.config.fis.dropping`): the group's inputs
    held at free space (docs/reconstruction.md, "Rule ablation")."""

    group: str

    def __call__(self, exp: Experiment, scene: Scene) -> PotentialFieldController:
        return potential_field(exp, scene, FisGains(FastFis(dropping(exp.fis, self.group))))

    def about(self, exp: Experiment) -> str:
        return _fis_about(exp, dropping(exp.fis, self.group).drop)


def _fis_about(exp: Experiment, drop: str | None = None) -> str:
    drop = exp.fis.drop if drop is None else drop
    held = "" if drop == NO_DROP else f", {drop.replace('+', ' and ')} rules held at free space"
    return f"FIS-tuned{held}"


def _fixed_about(exp: Experiment) -> str:
    gains = ", ".join(f"{name}={value:.4g}" for name, value in fixed_gains(exp))
    free = pfm(exp).gains == "fis_free_space"
    return f"{gains} ({'the FIS output in free space' if free else 'controller.gains'})"


# The built-in controllers by name. A new one is one entry here.
CONTROLLERS: dict[str, ControllerEntry] = {
    "fis": ControllerEntry(_fis, "FIS", POTENTIAL_FIELD, _fis_about, settings=PotentialField),
    "fixed": ControllerEntry(
        _fixed, "fixed gains", POTENTIAL_FIELD, _fixed_about, settings=PotentialField
    ),
} | {  # rule ablation: fis_no_target, fis_no_obstacle, fis_no_neighbour
    f"fis_no_{group}": ControllerEntry(
        FisDropping(group),
        f"FIS without {group} rules",
        POTENTIAL_FIELD,
        FisDropping(group).about,
        settings=PotentialField,
    )
    for group in RULE_GROUPS
}
CHOICES = f"{', '.join(CONTROLLERS)} or package.module:attr"  # for help and error texts


def is_builtin(kind: Kind) -> bool:
    """Whether ``kind`` is (an equal copy of) one of :data:`CONTROLLERS`: its controller is
    trusted with a whole batch of runs and needs no :class:`Guarded` wrapper."""
    return name_of(kind) in CONTROLLERS


# --- resolution -------------------------------------------------------------------------------


def name_of(kind: Kind) -> str:
    """The one name runs of ``kind`` are stored under, however it was given.

    A registry name is itself. Otherwise the entry's ``name`` if it has one, else the
    ``module:attr`` it was given as (a string), else the ``module:attr`` its factory's module
    holds it under (an entry or factory from Python: ``examples.my_controller:make`` whether
    the CLI or ``RunJob(exp, make, …)`` names it), else ``module:qualname`` of its factory.
    """
    for registered, entry in CONTROLLERS.items():
        if kind in (registered, entry):  # an entry equal to a built-in one: a worker's copy
            return registered
    if isinstance(kind, str):
        found = resolve(kind) if SPEC.match(kind) else None
        return found.name if found is not None and found.name else kind
    if isinstance(kind, ControllerEntry) and kind.name:
        return kind.name
    return _importable_as(kind)


def _importable_as(kind: ControllerEntry | Factory) -> str:
    """``module:attr`` of the module-level name that holds ``kind`` in its factory's module (a
    public name first; an entry also when equal, as a copy a worker process unpickled is),
    else ``module:qualname`` of its factory."""
    factory = kind.factory if isinstance(kind, ControllerEntry) else kind
    module = getattr(factory, "__module__", None) or "?"
    holder = sys.modules.get(module)
    held = [
        attr
        for attr, value in (vars(holder).items() if holder is not None else ())
        if value is kind or (isinstance(value, ControllerEntry) and value == kind)
    ]
    if held:
        return f"{module}:{min(held, key=lambda attr: attr.startswith('_'))}"
    return f"{module}:{getattr(factory, '__qualname__', type(factory).__name__)}"


def file_stem(name: str) -> str:
    """``name`` as a file-name part: ``pkg.mod:make`` → ``pkg.mod.make``."""
    return re.sub(r"[^A-Za-z0-9_.-]", ".", name)


def resolve(kind: Kind, where: str = "controller") -> ControllerEntry:
    """The entry of a registry name, a ``package.module:attr`` string, a factory or an entry;
    :class:`FpfmError` starting with ``where`` (the field or option) if there is none."""
    if isinstance(kind, ControllerEntry):
        return kind
    if not isinstance(kind, str):
        if not callable(kind):
            raise FpfmError(f"{where}: expected a controller factory, found {kind!r}")
        return ControllerEntry(kind)
    if kind in CONTROLLERS:
        return CONTROLLERS[kind]
    if not SPEC.match(kind):
        raise FpfmError(f"{where}: expected {CHOICES}, found {kind!r}")
    found = _imported(kind, where)
    for registered, entry in CONTROLLERS.items():  # fpfm's own, under another name
        if found is entry.factory:
            raise FpfmError(
                f"{where}: {kind} is the factory of the built-in controller {registered!r}: "
                f"name it {registered}"
            )
    if isinstance(found, ControllerEntry):
        return found
    if not callable(found):
        raise FpfmError(
            f"{where}: {kind} is a {type(found).__name__}, expected a ControllerEntry or a "
            "factory (experiment, scene) -> controller"
        )
    return ControllerEntry(found)


def _imported(spec: str, where: str) -> Any:
    """The object ``module:attr`` names, the current directory first on ``sys.path``."""
    module_name, _, attr = spec.partition(":")
    here = os.getcwd()
    if here not in sys.path:
        sys.path.insert(0, here)
    try:
        found: Any = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and module_name.startswith(exc.name):
            raise FpfmError(
                f"{where}: no module {exc.name!r} in {here} or the installed packages (for {spec})"
            ) from None
        raise FpfmError(f"{where}: importing {module_name} failed: {exc}") from None
    except Exception as exc:  # the user's module itself fails
        raise FpfmError(
            f"{where}: importing {module_name} failed: {type(exc).__name__}: {exc}"
        ) from None
    for part in attr.split("."):
        if not hasattr(found, part):
            raise FpfmError(f"{where}: {module_name} has no attribute {attr!r} (for {spec})")
        found = getattr(found, part)
    return found


def check_picklable(kinds: list[Kind]) -> None:
    """:class:`FpfmError` unless every factory or entry from Python can be sent to a worker
    process (pickle imports it by name: a module-level function, not a lambda or closure)."""
    for kind in kinds:
        if isinstance(kind, str):
            continue
        try:
            pickle.dumps(kind)
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            raise FpfmError(
                f"controller {name_of(kind)}: runs in worker processes need a factory pickle can "
                f"import by name (a module-level function, not a lambda or closure; {exc}); "
                "define it at module level, or run with one job"
            ) from None


def build(exp: Experiment, scene: Scene, kind: Kind) -> Controller:
    """The controller of ``kind`` for one run; :class:`FpfmError` naming it if its factory
    raises or returns something that is not a controller. A controller of your own (not a
    built-in entry) is :class:`Guarded`: an exception it raises is one line too."""
    entry, name = resolve(kind), name_of(kind)
    try:
        controller = entry.factory(exp, scene)
    except FpfmError:
        raise
    except Exception as exc:
        raise FpfmError(f"controller {name}: its factory raised {_where(exc)}") from None
    if not callable(controller):
        raise FpfmError(
            f"controller {name}: its factory returned a {type(controller).__name__}, "
            "expected a controller (a callable Observation -> Command)"
        )
    return controller if is_builtin(kind) else Guarded(controller, name)


def command_problem(cmd: object, n: int) -> str | None:
    """What keeps ``cmd`` from being a command of ``n`` robots (Command of finite (n,) ``v``
    and ``omega``, a mapping of (n,) numeric diagnostics), None if nothing."""
    if not isinstance(cmd, Command):
        return f"a {type(cmd).__name__}, expected a Command(v, omega, diagnostics)"
    values = {"v": cmd.v, "omega": cmd.omega}
    if not isinstance(cmd.diagnostics, Mapping):
        return f"diagnostics of type {type(cmd.diagnostics).__name__}, expected a dict"
    values |= {f"diagnostics[{k!r}]": d for k, d in cmd.diagnostics.items()}
    for name, value in values.items():
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            return f"{name} of type {type(value).__name__}, expected an array of {n} numbers"
        if array.shape != (n,):
            return f"{name} of shape {array.shape}, expected ({n},): one value per robot"
        if name in ("v", "omega") and not np.isfinite(array).all():
            bad = int(np.flatnonzero(~np.isfinite(array))[0])
            return f"{name}[{bad}] = {array[bad]}, expected finite numbers"
    return None


def _where(exc: Exception) -> str:
    """``Type: message (file.py:line)``, the line the exception was raised at."""
    frames = traceback.extract_tb(exc.__traceback__)
    at = f" ({Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(exc).__name__}: {exc}{at}"


class Guarded:
    """A controller of your own: whatever goes wrong in it is one line naming it and the time:
    an exception it raises (with its line), ``sys.exit`` or KeyboardInterrupt from it, and a
    return that is not a :class:`Command` of finite (N,) ``v`` and ``omega`` and (N,)
    diagnostics (:func:`command_problem`). It is called run by run (no ``batch``, even one it
    inherits from a built-in controller: its own ``__call__`` is what runs); every other
    attribute is the controller's. fpfm's own signals (:class:`.errors.Interrupted`) pass."""

    def __init__(self, controller: Controller, name: str) -> None:
        self.controller, self.name = controller, name

    def __call__(self, obs: Observation) -> Command:
        at = f"controller {self.name} at t = {obs.t:g} s"
        try:
            cmd = self.controller(obs)
        except (FpfmError, Interrupted):
            raise
        except SystemExit as exc:
            raise FpfmError(f"{at}: called sys.exit({exc.code!r}); return a Command") from None
        except KeyboardInterrupt:
            raise FpfmError(f"{at}: raised KeyboardInterrupt; return a Command") from None
        except Exception as exc:
            raise FpfmError(
                f"controller {self.name} raised at t = {obs.t:g} s: {_where(exc)}"
            ) from None
        wrong = command_problem(cmd, len(obs.pose))
        if wrong:
            raise FpfmError(f"{at}: returned {wrong}")
        return cmd

    def __getattr__(self, attr: str) -> Any:
        if attr in ("controller", "batch"):  # not set yet (a copy being made); run by run
            raise AttributeError(attr)
        return getattr(self.controller, attr)
