"""The grid of a sweep: its axes (one ``--vary`` argument each: the YAML paths it sets and
their values) and its cells (one experiment per grid point). Parsing and building them:
:mod:`fpfm_cli.studies.sweep`."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from fpfm_cli.config import Experiment
from fpfm_cli.runtime.text import number

KeyPath = tuple[str | int, ...]
Value = float | bool | str


@dataclass(frozen=True)
class Target:
    """One YAML path an axis sets, negated or not."""

    path: KeyPath
    text: str  # the path as written, without the sign
    negate: bool = False


@dataclass(frozen=True)
class Axis:
    """One --vary argument: a label, the paths it sets and its values."""

    argument: str
    label: str
    targets: tuple[Target, ...]
    values: tuple[Value, ...]

    def describe(self) -> str:
        """``label`` = path = −path ∈ {values}."""
        paths = " = ".join(("−" if t.negate else "") + t.text for t in self.targets)
        name = f"`{self.label}` = {paths}" if paths != self.label else f"`{paths}`"
        return f"{name} ∈ {{{', '.join(map(number, self.values))}}}"


@dataclass(frozen=True)
class Cell:
    """One grid point: its axis values, its validated experiment, its description, settings
    hash, and what it wrote out that the YAML did not give."""

    values: tuple[Value, ...]
    experiment: Experiment
    text: str  # "gap = 0.3, formation.shape = wedge"
    settings: str  # hash of the resolved experiment and FIS (cells/<settings>.yaml)
    notes: tuple[str, ...] = ()


def cell_text(axes: list[Axis], values: Iterable[Value]) -> str:
    """``gap = 0.3, lidar.sigma = 0``."""
    return ", ".join(f"{a.label} = {number(v)}" for a, v in zip(axes, values, strict=True))


KIND = ("controller", "kind")


def kind_axis(axes: list[Axis]) -> bool:
    """Whether an axis varies ``controller.kind`` (each cell then runs its own controller)."""
    return any(t.path == KIND for a in axes for t in a.targets)
