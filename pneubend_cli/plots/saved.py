"""`pneubend plot`: redraw figures from run, compare and identify directories, from their files alone.

Tracking runs are grouped by reference: the runs of one reference share each figure,
one colour per method. Each identify directory is drawn on its own. A figure is
`<kind>.<format>` when a single run or identify directory is drawn, else
`<kind>_<reference or directory>.<format>`, as `run`, `compare` and `identify` name theirs.
"""

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Literal, NamedTuple

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from pydantic import AfterValidator, Field, TypeAdapter, ValidationError

from pneubend_cli.config.controller import Method
from pneubend_cli.core.csv_columns import read_numeric_table, read_table
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.limits import FIGURE_MAX_ABS
from pneubend_cli.core.output_dirs import output_directory
from pneubend_cli.core.rundir import is_run_name, read_manifest
from pneubend_cli.core.saved_logs import envelope, log_file, read_log
from pneubend_cli.identification.modelfile import load_model
from pneubend_cli.identification.outputs import TableColumns
from pneubend_cli.plots.hysteresis import model_loop_figure
from pneubend_cli.plots.kinds import (
    DEADZONE_TABLE_COLUMNS,
    FIT_TABLE_COLUMNS,
    HYSTERESIS_COLUMNS,
    TRACE_KINDS,
    Identification,
    identify_figure,
    missing_columns,
    write_identify_figures,
    write_trace_figures,
)
from pneubend_cli.plots.names import IDENTIFY_ONLY_KINDS, IDENTIFY_RUN_KINDS, TRACKING_RUN_KINDS
from pneubend_cli.plots.style import FORMATS, AxisLabels, Trace, save_figure, user_text
from pneubend_cli.plots.tracking import figure_title
from pneubend_cli.references.config import REFERENCE_NAME_PATTERN

LOOP_COLUMNS = ("pressure_kpa", "angle_deg")
# What `plot` reads, as its errors name it.
PLOTTED_DIRECTORIES = "a run, compare or identify directory"


class SavedRun(NamedTuple):
    """One tracking run directory."""

    directory: Path
    reference: str
    method: str | None  # the method's label
    log: pd.DataFrame
    log_path: Path


class SavedIdentify(NamedTuple):
    directory: Path
    log: pd.DataFrame  # in the backend's names, whatever its file's headers (`columns`)
    labels: AxisLabels
    log_path: Path
    columns: TableColumns


def regenerate_figures(
    directories: Sequence[Path], kinds: Sequence[str], out_dir: Path | None, fmt: str, model_file: Path | None = None
) -> list[Path]:
    """Draw `kinds` ("all": every kind each directory supports) into `out_dir` (default: the one
    directory given); with `model_file` (a hysteresis_model.json), the loop with that model over
    it. Everything is read and checked before the first figure is written."""
    model = None
    if model_file is not None:
        if list(kinds) != ["loop"]:
            raise InputError("--model FILE draws over the loop only: pass --kind loop")
        model, _ = load_model(model_file)
    if fmt not in FORMATS:
        raise InputError(f"format {fmt!r}: expected one of {', '.join(FORMATS)}")
    if not directories:
        raise InputError("no directory given: pass run, compare or identify directories")
    if out_dir is None:
        if len(directories) > 1:
            raise InputError("several directories given: pass --out DIR for the figures")
        out_dir = directories[0]
    runs: list[SavedRun] = []
    identifies: list[SavedIdentify] = []
    for directory in directories:
        found_runs, found_identify = _read_directory(directory)
        runs += found_runs
        identifies += [found_identify] if found_identify else []
    single = len(runs) + len(identifies) == 1
    plan = _plan(runs, identifies, kinds, single) if model is None else _model_plan(runs, identifies, model, single)
    output_directory(out_dir)
    return [path for draw in plan for path in draw(out_dir, fmt)]


def identification_figure(directory: Path, kind: str) -> Figure:
    """One identification kind ("hysteresis", "deadzones", "fit") of an identify directory, from its files."""
    saved = _read_directory(directory)[1]
    if saved is None:
        raise InputError(f"{directory}: not an identify directory")
    return identify_figure(_identification(saved, [kind]), kind)


def tracking_traces(directory: Path, kinds: Sequence[str], max_points: int | None = None) -> dict[str, list[Trace]]:
    """The tracking runs of a run or compare directory as traces, grouped by reference in the order they
    ran, each log checked for the columns of `kinds`; with `max_points`, each log's envelope (`envelope`:
    what a run or compare draws its figures from)."""
    runs, identify = _read_directory(directory)
    if identify is not None:
        raise InputError(f"{directory}: an identify directory has no tracking runs")
    groups = {}
    for reference, members in _by_reference(runs).items():
        for kind in kinds:
            for run in members:
                _require(run.log, TRACE_KINDS[kind].columns, run.log_path, kind)
        if max_points is not None:
            members = [run._replace(log=envelope(run.log, max_points)) for run in members]
        groups[reference] = _traces(members)
    return groups


def _by_reference(runs: list[SavedRun]) -> dict[str, list[SavedRun]]:
    groups: dict[str, list[SavedRun]] = {}
    for run in runs:
        groups.setdefault(run.reference, []).append(run)
    return groups


def _plan(runs: list[SavedRun], identifies: list[SavedIdentify], kinds: Sequence[str], single: bool) -> list:
    """One drawing step per figure group, every kind's inputs checked first."""
    everything = "all" in kinds
    plan = []
    for reference, members in _by_reference(runs).items():
        chosen = TRACKING_RUN_KINDS if everything else [k for k in kinds if k in TRACE_KINDS]
        for kind in (k for k in kinds if k in IDENTIFY_ONLY_KINDS):
            raise InputError(f"{members[0].directory}: --kind {kind} is drawn from identify directories only")
        for kind in chosen:
            for run in members:
                _require(run.log, TRACE_KINDS[kind].columns, run.log_path, kind)
        traces = _traces(members)
        suffix = "" if single else _file_suffix(reference, members[0].directory)

        def draw(out, fmt, traces=traces, chosen=chosen, suffix=suffix, reference=reference):
            return write_trace_figures(traces, chosen, out, suffix, fmt, title=figure_title(reference, traces))

        plan.append(draw)
    for saved in identifies:
        chosen = IDENTIFY_RUN_KINDS if everything else list(kinds)
        identification = _identification(saved, chosen)
        suffix = "" if single else f"_{saved.directory.name}"

        def draw(out, fmt, identification=identification, chosen=chosen, suffix=suffix):
            return write_identify_figures(identification, chosen, out, suffix, fmt)

        plan.append(draw)
    return plan


def _file_suffix(reference: str, directory: Path) -> str:
    """`_<reference>` for a figure file's name; a reference (a manifest's text) that could name a file elsewhere
    (`../x`, `/tmp/x`) is refused: a config's reference names are letters, digits, `_`, `.` and `-`."""
    if not re.fullmatch(REFERENCE_NAME_PATTERN, reference) or reference in (".", ".."):
        raise InputError(
            f"{directory / 'manifest.json'}: reference {reference!r} cannot name a figure file; "
            "a reference name has letters, digits, _ . and - only"
        )
    return f"_{reference}"


def _model_plan(runs: list[SavedRun], identifies: list[SavedIdentify], model, single: bool) -> list:
    """One loop figure per reference (tracking runs) or identify directory, the model drawn over it."""
    groups: dict[str, tuple[list[Trace], AxisLabels]] = {}
    for reference in dict.fromkeys(run.reference for run in runs):
        members = [run for run in runs if run.reference == reference]
        for run in members:
            _require(run.log, LOOP_COLUMNS, run.log_path, "loop")
        _file_suffix(reference, members[0].directory)  # the reference names the figure: checked as a name
        groups[reference] = (_traces(members), AxisLabels())
    for saved in identifies:
        _require(saved.log, LOOP_COLUMNS, saved.log_path, "loop")
        groups[saved.directory.name] = ([Trace("identification", None, saved.log)], saved.labels)
    plan = []
    for name, (traces, labels) in groups.items():
        suffix = "" if single else f"_{name}"

        def draw(out, fmt, traces=traces, labels=labels, suffix=suffix, name=name):
            return [save_figure(model_loop_figure(traces, model, name, labels), out / f"loop{suffix}.{fmt}")]

        plan.append(draw)
    return plan


def _traces(members: list[SavedRun]) -> list[Trace]:
    """Legend labels are the methods; a method drawn twice gets its directory's name too."""
    labels = [run.method or run.directory.name for run in members]
    return [
        Trace(user_text(f"{label} ({run.directory.name})" if labels.count(label) > 1 else label), run.method, run.log)
        for label, run in zip(labels, members)
    ]


def _identification(saved: SavedIdentify, kinds: Sequence[str]) -> Identification:
    log_path = saved.log_path
    for kind in kinds:
        if kind in TRACE_KINDS:
            _require(saved.log, TRACE_KINDS[kind].columns, log_path, kind)
        elif kind == "hysteresis":
            _require(saved.log, HYSTERESIS_COLUMNS, log_path, kind)
    columns = saved.columns
    dead_zones = (
        _read_table(saved.directory / "deadzones.csv", DEADZONE_TABLE_COLUMNS, "deadzones", columns, numeric=False)
        if "deadzones" in kinds
        else None
    )
    fits = (
        _read_table(saved.directory / "fit.csv", FIT_TABLE_COLUMNS, "fit", columns, numeric=True)
        if "fit" in kinds
        else None
    )
    return Identification(Trace("identification", None, saved.log), dead_zones, fits, saved.labels)


def _read_directory(directory: Path) -> tuple[list[SavedRun], SavedIdentify | None]:
    manifest = read_manifest(directory, PLOTTED_DIRECTORIES)
    if manifest.get("kind") == "identify":
        labels = AxisLabels(**_manifest_field(directory, manifest, "axis_labels", _AxisLabelsField, {}))
        columns = TableColumns(**_manifest_field(directory, manifest, "table_columns", _TableColumnsField, {}))
        path = log_file(directory)
        return [], SavedIdentify(directory, columns.from_files(_read_log(path)), labels, path, columns)
    if "method" in manifest:
        return [_saved_run(directory, manifest)], None
    if "methods" in manifest:  # a compare directory: its runs, in the order they ran
        runs = _manifest_field(directory, manifest, "runs", _RunNames, None)
        names = runs or _manifest_field(directory, manifest, "completed_runs", _RunNames, None) or []
        if not names:
            raise InputError(f"{directory}: this comparison finished no run; nothing to draw")
        return [
            _saved_run(directory / name, read_manifest(directory / name, PLOTTED_DIRECTORIES)) for name in names
        ], None
    raise InputError(f"{directory}/manifest.json: not a run, compare or identify manifest")


def _saved_run(directory: Path, manifest: dict) -> SavedRun:
    method = _manifest_field(directory, manifest, "method", str | None, None)
    label = Method(method).label if method in Method._value2member_map_ else method
    reference = _manifest_field(directory, manifest, "reference", str, directory.name)
    path = log_file(directory)
    return SavedRun(directory, reference, label, _read_log(path), path)


# What plot reads from a manifest, and of what type: a run directory's name is a plain name inside the directory.
_AxisLabelsField = dict[Literal[AxisLabels._fields], str]
_TableColumnsField = dict[Literal[TableColumns._fields], str]


def _inside(name: str) -> str:
    if not is_run_name(name):
        raise ValueError(f"{name!r} is not a directory inside this one")
    return name


_RunNames = list[Annotated[str, Field(pattern=r"^[^/\\]+$"), AfterValidator(_inside)]] | None


def _manifest_field(directory: Path, manifest: dict, key: str, kind, default):
    value = manifest.get(key, default)
    try:
        return TypeAdapter(kind).validate_python(value, strict=True)
    except ValidationError as exc:
        raise InputError(f"{directory / 'manifest.json'}: {key}: {exc.errors()[0]['msg']} (got {value!r})") from None


def _read_log(path: Path) -> pd.DataFrame:
    return _drawable(read_log(path), path)


def _drawable(table: pd.DataFrame, path: Path) -> pd.DataFrame:
    """`table`, refused at the first value past `FIGURE_MAX_ABS` (an edited file: no run logs one)."""
    values = table.to_numpy(dtype=float)
    beyond = np.abs(np.nan_to_num(values)) > FIGURE_MAX_ABS
    if beyond.any():
        row, column = np.argwhere(beyond)[0]
        raise InputError(
            f"{path}:{row + 2}: {table.columns[column]}={float(values[row, column])!r} is beyond {FIGURE_MAX_ABS:g} in "
            "magnitude, past any value a run logs; was the file edited?"
        )
    return table


def _read_table(path: Path, columns: Sequence[str], kind: str, headers: TableColumns, numeric: bool) -> pd.DataFrame:
    """A table an identification wrote, in the backend's names (its file headed with `headers`): fit.csv is
    numeric like a log; deadzones.csv has a text column."""
    if not path.is_file():
        raise InputError(f"{path}: not found (needed for --kind {kind}); was the identification interrupted?")
    if numeric:
        table = _drawable(read_numeric_table(path, f"{kind} table"), path)
    else:
        table = read_table(path, allow_empty=True)
    table = headers.from_files(table)
    _require(table, columns, path, kind)
    return table


def _require(frame: pd.DataFrame, columns: Sequence[str], path: Path, kind: str) -> None:
    missing = missing_columns(frame, columns)
    if missing:
        raise InputError(f"{path}: missing column(s) {', '.join(missing)}, needed for --kind {kind}")
