"""Reading an experiment folder: summary.json against its schema, the traces it lists, and
the folder's results store (docs/results.md; written by :mod:`fpfm_cli.results.store`)."""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    create_model,
    field_validator,
    model_validator,
)

from fpfm_cli.config.experiment import MAX_SEED
from fpfm_cli.config.metrics import MetricSettings
from fpfm_cli.results import statistics
from fpfm_cli.results.trace import REQUIRED, file_sha256, trace_problems
from fpfm_cli.runtime.errors import FpfmError, problem, yaml_path

if TYPE_CHECKING:  # pandas is imported by the readers only: fpfm run writes with pyarrow
    import pandas as pd
    import pyarrow as pa

# --- the results store: where it lives and how a setting is keyed --------------------------

STORE = "store"  # <experiment>/store/: results.parquet, results.csv, settings/<hash>.yaml
PARQUET, CSV, SETTINGS = "results.parquet", "results.csv", "settings"
WORLDS, WORLDS_CSV = "worlds.parquet", "worlds.csv"  # store/: each hash's world descriptors
EARLIER = "earlier"  # <experiment>/earlier/<hash>-seed<S>/: an earlier setting's traces
KEY = ("controller", "settings", "seed", "run", "robot")  # one store row per key
# every store column, in order, with its kind: the experiment, KEY, the controller's label, the
# per-robot statistics (:func:`.statistics.per_robot`), then where the row came from
STATISTICS = tuple(s.name for s in statistics.per_robot())
ORIGIN = ("trace", "command", "sweep", "source", "written", "fpfm", "code", "libm")
KINDS: dict[str, str] = (
    dict.fromkeys(("experiment", "controller", "settings"), "text")
    | dict.fromkeys(("seed", "run", "robot"), "integer")
    | {"label": "text"}
    | {s.name: s.dtype for s in statistics.per_robot()}
    | dict.fromkeys(ORIGIN, "text")
)
COLUMNS = tuple(KINDS)
# the columns every row has a value in (a statistic may be null: undefined for a robot, or
# absent from the rows of a store written before fpfm added it)
NOT_NULL = ("experiment", *KEY, "label", "command", "source")
FORMAT_KEY, FORMAT = "fpfm_store_format", 1  # results.parquet's metadata: its columns' version
HASH = re.compile(r"^[0-9a-f]{12}$")  # settings_hash's 12 hex digits: a store's settings value
UNHASHED: tuple[tuple[str, ...], ...] = (
    ("runs",),
    ("seed",),
    ("description",),
    ("paper",),
    ("controller", "kind"),
)
# Settings added after runs were first stored, each at the value that reproduces the runs and
# statistics stored before it: hashed only when they differ from it, so those runs keep their
# settings hash. controller.fis.free_space is read only by a dropped rule group (the
# baseline's fis_free_space gains are hashed as controller.gains).
NEUTRAL: dict[tuple[str, ...], Any] = {
    ("metrics", "window"): "whole_run",
    ("metrics", "near_region"): None,
    ("metrics", "near_floor"): 0.1,
    ("metrics", "pose"): "truth",
    ("odometry",): None,
    ("controller", "fis", "drop"): "none",
}


def _pop(settings: dict[str, Any], path: tuple[str, ...], only: Any = ...) -> None:
    """Remove ``path`` from ``settings`` (where present; if ``only`` is given, where it holds
    that value)."""
    parent = settings
    for part in path[:-1]:
        parent = parent.get(part) or {}
    if path[-1] in parent and (only is ... or parent[path[-1]] == only):
        del parent[path[-1]]


def hashed_settings(settings: dict[str, Any]) -> dict[str, Any]:
    """The resolved settings without what is not a setting of the runs themselves
    (:data:`UNHASHED`: the run count, the seed and the controller are keys of their own) and
    without the later settings at their :data:`NEUTRAL` values."""
    out = copy.deepcopy(settings)
    for path in UNHASHED:
        _pop(out, path)
    for path, value in NEUTRAL.items():
        _pop(out, path, value)
    fis = (out.get("controller") or {}).get("fis") or {}
    if "drop" not in fis:
        fis.pop("free_space", None)
    return out


def settings_hash(settings: dict[str, Any]) -> str:
    """12 hex digits of SHA-256 over :func:`hashed_settings` as canonical JSON (sorted keys).

    ``settings`` has its derived sections written out (``controller.fis`` the FIS in force,
    ``controller.gains`` the baseline's gains: :func:`summary_settings`,
    ``loading.expanded``), so the same runs get one hash whether a YAML derives them or
    writes them out, and a change of what they derive from changes it."""
    text = json.dumps(hashed_settings(settings), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def summary_settings(summary: dict[str, Any]) -> dict[str, Any]:
    """summary.json's settings with its ``fis`` and ``fixed_gains`` (those the runs used) as
    ``controller.fis`` and ``controller.gains``: what :func:`settings_hash` hashes."""
    settings = copy.deepcopy(summary["settings"])
    for key, part in (("fis", "fis"), ("fixed_gains", "gains")):
        if summary.get(key) is not None:
            settings["controller"][part] = copy.deepcopy(summary[key])
    return settings


def group_name(settings: dict[str, Any]) -> str:
    """``<hash>-seed<S>``: the settings and base seed a set of runs shares."""
    return f"{settings_hash(settings)}-seed{settings['seed']}"


@dataclass(frozen=True)
class Store:
    """An experiment folder's results store: the rows, and the settings of each hash (read
    when asked for: a sweep's store holds thousands)."""

    rows: pd.DataFrame  # one row per KEY, in KEY order
    root: Path  # <experiment>/store

    def settings(self, name: str) -> dict[str, Any]:
        """The hashed_settings of hash ``name`` (``settings/<name>.yaml``); :class:`FpfmError`
        naming the file if it cannot be read."""
        if not HASH.match(name):
            raise FpfmError(problem(str(self.root), "settings", "a settings hash", name))
        source = self.root / SETTINGS / f"{name}.yaml"
        expected = "the settings of a stored hash"
        try:
            found = yaml.safe_load(source.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise FpfmError(problem(str(source), "", expected, "no such file")) from None
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            why = getattr(exc, "strerror", None) or str(exc).splitlines()[0]
            raise FpfmError(problem(str(source), "", expected, why)) from None
        if not isinstance(found, dict):
            raise FpfmError(problem(str(source), "", expected, f"a {type(found).__name__}"))
        return found


# what to do with a store another fpfm wrote: its runs are also in the folder's summary.json files
REBUILD = "; move store/ aside: the next fpfm run or compare there rebuilds it from summary.json"


def store_table(folder: Path) -> pa.Table | None:
    """``folder/store``'s rows as pyarrow reads them (None if the folder has none), checked: its
    format, every column, and that each hash has its settings file; :class:`FpfmError` naming
    a bad file."""
    import pyarrow.parquet as pq

    root = Path(folder) / STORE
    path = root / PARQUET
    if not path.exists():
        return None
    try:
        with pq.ParquetFile(path) as parquet:  # pq.read_table's datasets would import pandas
            table = parquet.read()
        metadata = table.schema.metadata or {}
        # an earlier writer recorded the format in pandas' metadata (DataFrame.attrs)
        old = json.loads(metadata.get(b"PANDAS_ATTRS", b"{}")).get(FORMAT_KEY, FORMAT)
        found = json.loads(metadata.get(FORMAT_KEY.encode(), str(old).encode()))
    except (OSError, ValueError) as exc:
        raise FpfmError(problem(str(path), "", "a Parquet results store", str(exc))) from None
    # unrecorded: the columns tell
    if found != FORMAT:
        raise FpfmError(
            problem(str(path), FORMAT_KEY, f"store format {FORMAT} (this fpfm's)", found) + REBUILD
        )
    wrong = _column_problems(table.schema)
    if wrong:
        expected = f"the columns of store format {FORMAT} (docs/results.md)"
        raise FpfmError(problem(str(path), "columns", expected, "; ".join(wrong)) + REBUILD)
    nulls = [
        f"{c} null in {table[c].null_count:,} of {len(table):,} rows"
        for c in NOT_NULL
        if c in table.column_names and table[c].null_count
    ]
    if nulls:
        expected = "a value in every row (docs/results.md)"
        raise FpfmError(f"{path}: {nulls[0]}: expected {expected}{REBUILD}")
    table = _with_every_statistic(table)
    for name in sorted(set(table["settings"].to_pylist()), key=str):
        if not isinstance(name, str) or not HASH.match(name):  # a value, never a path
            expected = "settings hashes of 12 hex digits (docs/results.md)"
            raise FpfmError(problem(str(path), "settings", expected, name) + REBUILD)
        source = root / SETTINGS / f"{name}.yaml"
        if not source.is_file():
            raise FpfmError(
                problem(str(source), "", "the settings of a stored hash", "no such file")
            )
    return table


def _column_problems(schema: pa.Schema) -> list[str]:
    """What keeps a store's columns from :data:`KINDS`: a missing column (but a statistic: a
    store written before it was added lacks it), an unknown one, one of another type."""
    import pyarrow as pa

    fits = {
        "text": lambda t: pa.types.is_string(t) or pa.types.is_large_string(t),
        "integer": pa.types.is_integer,
        "boolean": pa.types.is_boolean,
        "float": pa.types.is_floating,
    }
    missing = [c for c in COLUMNS if c not in schema.names and c not in STATISTICS]
    unknown = [c for c in schema.names if c not in KINDS and not c.startswith("__index_level_")]
    typed = [
        f"{field.name} of type {field.type} (expected {KINDS[field.name]})"
        for field in schema
        if field.name in KINDS
        and not (pa.types.is_null(field.type) or fits[KINDS[field.name]](field.type))
    ]
    return (
        ([f"no {', '.join(missing)}"] if missing else [])
        + ([f"unknown {', '.join(unknown)}"] if unknown else [])
        + typed
    )


def _with_every_statistic(table: pa.Table) -> pa.Table:
    """``table`` with a null column for each statistic it lacks, in :data:`COLUMNS` order."""
    import pyarrow as pa

    types = {"integer": pa.int64(), "boolean": pa.bool_(), "float": pa.float64()}
    for name in STATISTICS:
        if name not in table.column_names:
            table = table.append_column(
                pa.field(name, types[KINDS[name]]), pa.nulls(len(table), types[KINDS[name]])
            )
    return table.select(list(COLUMNS))


def load_store(folder: Path) -> Store | None:
    """``folder/store`` (None if the folder has none), checked (:func:`store_table`), its rows
    as pandas reads them (a statistic the file lacks as nulls), the booleans as pandas'
    nullable ``boolean``."""
    import pandas as pd
    import pyarrow as pa

    table = store_table(folder)
    if table is None:
        return None
    rows = table.to_pandas(types_mapper={pa.bool_(): pd.BooleanDtype()}.get)
    return Store(rows, Path(folder) / STORE)


# --- summary.json schema (what the report relies on; the runner may write more) --------------


class _Obstacles(BaseModel):
    circles: list[tuple[float, float, float]] = []
    polygons: list[list[tuple[float, float]]] = []
    segments: list[tuple[float, float, float, float]] = []


_RobotId = Annotated[int, Field(ge=1)]
_Distance = Annotated[float, Field(gt=0)]


class _Geometry(BaseModel):
    dt: float = Field(gt=0)
    duration: float = Field(gt=0)
    robot_radius: float = Field(gt=0)
    n_robots: int = Field(ge=1)
    path_length: float = Field(gt=0)
    reference_end_time: float
    r_form: float = Field(gt=0)
    r_obs: float = Field(gt=0)
    r_tar: float = Field(gt=0)
    formation_pairs: list[tuple[_RobotId, _RobotId, _Distance]]  # i, j, d*_ij > 0 (Eq. (3))
    reference_polyline: list[tuple[float, float]] = Field(min_length=1)
    obstacles: _Obstacles

    @model_validator(mode="after")
    def _steps(self) -> _Geometry:
        if not math.isfinite(self.duration / self.dt):  # a replay or report counts them
            raise ValueError(
                f"duration / dt: expected a finite number of steps, found {self.duration!r} / "
                f"{self.dt!r}"
            )
        return self


Number = float  # finite: strict JSON has no NaN/Infinity; an undefined statistic is null
_Strict = ConfigDict(strict=True)


class _Robot(BaseModel):
    """One robot of one run: ``robot``, then the fields :func:`_robot_fields` adds."""

    model_config = ConfigDict(strict=True, extra="allow")

    robot: int = Field(ge=1)

    @field_validator("*", mode="before")
    @classmethod
    def _int_is_a_number(cls, value: Any, info: Any) -> Any:
        # JSON writes 0.0 as 0.0 but hand-edited files may say 0; a bool is never a number
        if (
            isinstance(value, int)
            and not isinstance(value, bool)
            and KINDS.get(info.field_name) == "float"
        ):
            return float(value)
        return value


def _robot_fields() -> dict[str, Any]:
    """summary.json's field of each per-robot statistic (null = undefined; a statistic that
    older summaries lack may be absent: it reads as undefined)."""
    types: dict[str, type] = {"float": Number, "integer": int, "boolean": bool}
    fields: dict[str, Any] = {}
    for s in statistics.per_robot():
        kind: Any = types[s.dtype] | None if s.nullable else types[s.dtype]
        default: Any = ... if s.required else None
        fields[s.name] = (kind, Field(default, ge=s.minimum))
    return fields


if TYPE_CHECKING:
    _RobotStats = _Robot
else:
    _RobotStats = create_model("_RobotStats", __base__=_Robot, **_robot_fields())


class _TraceCheck(BaseModel):
    model_config = _Strict

    rows: int = Field(ge=1)
    t_first: Number | None
    t_last: Number | None
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")


class _Run(BaseModel):
    controller: str = Field(min_length=1)
    label: str | None = Field(None, min_length=1)  # absent in summaries written before labels
    about: str | None = None  # its registry entry's text of its settings
    diagnostics: list[str] | None = None  # the trace columns its controller declared
    run: int = Field(ge=1, strict=True)
    seed: int = Field(ge=0, strict=True)
    trace: str = Field(pattern=r"^runs/[A-Za-z0-9_.-]+\.csv$")
    trace_check: _TraceCheck | None = None  # absent in summaries of fpfm before 0.2
    robots: list[_RobotStats] = Field(min_length=1)

    @field_validator("robots")
    @classmethod
    def _distinct(cls, robots: list[_RobotStats]) -> list[_RobotStats]:
        ids = [r.robot for r in robots]
        if ids != list(range(1, len(ids) + 1)):
            raise ValueError(f"robots numbered 1..{len(ids)} in order, found {ids}")
        return robots


class _CellRun(_Run):
    """A run a sweep's cell keeps: summary.json's entry without a trace."""

    trace: None = None  # type: ignore[assignment]  # narrower than _Run's: a cell keeps no trace
    trace_check: None = None


_CELL_RUNS = TypeAdapter(list[_CellRun])


def cell_runs_problem(runs: Any, controller: str, seed: int, n_robots: int) -> str | None:
    """Why ``runs`` are not the run entries of a sweep's cell (each as summary.json checks it,
    without a trace, numbered 1..N in order, of ``controller``, base ``seed`` and
    ``n_robots`` robots), or None."""
    try:
        found = _CELL_RUNS.validate_python(runs)
    except ValidationError as exc:
        e = exc.errors()[0]
        return f"{yaml_path(('runs', *e['loc']))}: {e['msg'].removeprefix('Value error, ')}"
    numbers = [run.run for run in found]
    if numbers != list(range(1, len(found) + 1)):
        return f"runs numbered 1..{len(found)} in order, found {numbers}"
    other = sorted({(run.controller, run.seed) for run in found} - {(controller, seed)})
    if other:
        return f"runs of {controller} with seed {seed}, found {other[0][0]} with seed {other[0][1]}"
    robots = sorted({len(run.robots) for run in found})
    if robots != [n_robots]:
        return f"statistics of {n_robots} robots in every run, found {robots}"
    return None


class _Summary(BaseModel):
    experiment: str
    description: str = ""
    geometry: _Geometry
    settings: dict[str, Any]
    runs: list[_Run] = Field(min_length=1)

    @field_validator("settings")
    @classmethod
    def _seeded(cls, settings: dict[str, Any]) -> dict[str, Any]:
        seed = settings.get("seed", 0)  # absent in hand-made summaries, which need none
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed <= MAX_SEED:
            raise ValueError(f"seed: expected a whole number from 0 to {MAX_SEED}, found {seed!r}")
        return settings

    @model_validator(mode="after")
    def _consistent(self) -> _Summary:
        keys = [(run.controller, run.run) for run in self.runs]
        twice = sorted({key for key in keys if keys.count(key) > 1})
        if twice:
            raise ValueError(f"each (controller, run) once, found {twice[0]} twice")
        traces = [run.trace for run in self.runs]
        if len(set(traces)) < len(traces):
            raise ValueError("a distinct trace file per run")
        n = self.geometry.n_robots
        if any(len(run.robots) != n for run in self.runs):
            raise ValueError(f"statistics of {n} robots (geometry.n_robots) in every run")
        return self


def _invalid(source: Path, error: ValidationError) -> FpfmError:
    return FpfmError(
        [
            f"{source}: "
            + (f"{yaml_path(e['loc'])}: " if e["loc"] else "")
            + e["msg"].removeprefix("Value error, ")
            for e in error.errors()
        ]
    )


def load_summary(path: Path) -> dict[str, Any]:
    """``summary.json`` as a dict, checked; :class:`FpfmError` naming the file if it is not."""
    try:
        summary = json.loads(Path(path).read_text(encoding="utf-8"), parse_constant=_no_constant)
    except FileNotFoundError:
        raise FpfmError(f"{path}: no such file (run the experiment first)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise FpfmError(problem(str(path), "", "a JSON summary", str(exc))) from None
    except RecursionError:
        raise FpfmError(problem(str(path), "", "a JSON summary", "nesting too deep")) from None
    if not isinstance(summary, dict):
        raise FpfmError(problem(str(path), "", "a JSON object", type(summary).__name__))
    try:
        _Summary.model_validate(summary)
    except ValidationError as exc:
        raise _invalid(path, exc) from None
    return summary


def _no_constant(name: str) -> None:
    raise ValueError(f"{name} is not a number in strict JSON (write null)")


def metric_settings(summary: dict[str, Any], source: Path) -> MetricSettings:
    try:
        return MetricSettings.model_validate(summary["settings"].get("metrics", {}))
    except ValidationError as exc:
        raise _invalid(source, exc) from None


def load_trace(
    path: Path, run: dict[str, Any] | None = None, geometry: dict[str, Any] | None = None
) -> pd.DataFrame:
    """A trace CSV with every column numeric; :class:`FpfmError` naming the file if not.

    With the ``run`` entry of summary.json and its ``geometry``, also the trace summary.json
    describes: every step of every robot in order, and the checksum recorded at write time.
    """
    if not path.is_file():
        raise FpfmError(f"{path}: no such trace file (listed in summary.json)")
    import pandas as pd

    try:
        trace = pd.read_csv(path)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise FpfmError(problem(str(path), "", "a CSV trace", str(exc).strip())) from None
    missing = [name for name in REQUIRED if name not in trace.columns]
    if run is not None and run.get("diagnostics") is not None:
        missing += [name for name in run["diagnostics"] if name not in trace.columns]
    if missing:
        raise FpfmError(problem(str(path), "columns", "the trace columns", f"no {missing}"))
    text = [c for c in trace.columns if not pd.api.types.is_numeric_dtype(trace[c])]
    if text:
        raise FpfmError(problem(str(path), "columns", "numbers", f"non-numeric {text}"))
    if run is not None and geometry is not None:
        check = run.get("trace_check")
        steps = round(float(geometry["duration"]) / float(geometry["dt"]))
        why = trace_problems(trace, int(geometry["n_robots"]), steps, float(geometry["dt"]), check)
        if why:
            raise FpfmError(problem(str(path), "", "the trace summary.json describes: " + why[0]))
        check_trace_file(path, run)
    return trace


def check_trace_file(path: Path, run: dict[str, Any]) -> None:
    """:class:`FpfmError` unless ``path`` is the trace file ``run`` (its summary.json entry)
    records: the SHA-256 of its ``trace_check``. An entry without one is refused: its trace
    could be any file of the right shape."""
    if not path.is_file():
        raise FpfmError(f"{path}: no such trace file (listed in summary.json)")
    check = run.get("trace_check")
    if check is None:
        raise FpfmError(
            f"{path}: summary.json records no checksum of it (trace_check: written by an fpfm "
            "before trace checks, or edited), so it cannot be checked; make the run again"
        )
    if file_sha256(path) != check["sha256"]:
        raise FpfmError(
            f"{path}: expected the trace summary.json describes: the file recorded in "
            f"summary.json (sha256 {check['sha256'][:12]}…); it was changed after it was written"
        )
