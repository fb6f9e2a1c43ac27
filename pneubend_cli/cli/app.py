"""The `pneubend` Typer app, the options its commands share, and how errors reach the user.

Each command (in the sibling modules) gathers options and calls one library function. Every ending prints
one line on stderr and exits with its code (core/endings.py): bad input `error: ...` naming the file,
field, line or option; a bug with the path of its saved traceback, never the traceback; on the rig, how
venting went, and a warning to check the rig by hand when the vent was not confirmed.
"""

import os
import sys
import tempfile
import traceback
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from pydantic import TypeAdapter, ValidationError
from rich.console import Console
from typer.core import TyperCommand, TyperGroup, TyperOption

from pneubend_cli.api.configs import LoadedConfig, loaded_config
from pneubend_cli.backends.base import Backend
from pneubend_cli.config.controller import Method
from pneubend_cli.config.loading import OptionValue
from pneubend_cli.config.shipped import DEFAULT_CONFIG_NAME, config_file
from pneubend_cli.core.endings import EXIT_CODES, EXIT_VENT_UNCONFIRMED, ending_of, save_traceback
from pneubend_cli.core.errors import InputError
from pneubend_cli.core.limits import CONFIRM_STUDY_RUNS, MAX_STUDY_RUNS
from pneubend_cli.core.number_text import holds_numbers, number_problem
from pneubend_cli.core.output_dirs import output_parent
from pneubend_cli.core.progress import Progress
from pneubend_cli.core.sizes import check_study_runs
from pneubend_cli.core.stop_signals import exit_on_late_signals


class _Command(TyperCommand):
    """Every command's parsing: an option that takes one value may be given once (click would keep the
    last silently), and a number is read as everywhere else (number_text: no `1_0` for 10)."""

    def parse_args(self, ctx: Any, args: list[str]) -> list[str]:
        if args:
            values, _, order = self.make_parser(ctx).parse_args(args=list(args))
            seen = set()
            for param in order:
                single = isinstance(param, TyperOption) and not (param.multiple or param.count or param.is_flag)
                if single and param.name in seen:
                    ctx.fail(f"option {'/'.join(param.opts)} given more than once; it takes one value")
                seen.add(param.name)
                if holds_numbers(param.type_descriptor.annotation):
                    given = values.get(param.name)
                    for text in given if isinstance(given, list | tuple) else [given]:
                        problem = number_problem(text) if isinstance(text, str) else None
                        if problem:
                            ctx.fail(f"{'/'.join(param.opts)} {problem}")
        return super().parse_args(ctx, args)

    def get_params(self, ctx: Any) -> list[Any]:
        return _flags_shown_as_flags(super().get_params(ctx))


class _Group(TyperGroup):
    """The app's own options (`--help`) shown as `_Command` shows a command's."""

    def get_params(self, ctx: Any) -> list[Any]:
        return _flags_shown_as_flags(super().get_params(ctx))


def _flags_shown_as_flags(params: list[Any]) -> list[Any]:
    """`params` with every flag (`--yes`, `--allow-rig`, `--help`) shown in help as the bare option: it takes no
    value, so typer's type column (`<bool>`) would read as if it took one."""
    for param in params:
        if isinstance(param, TyperOption) and param.is_flag and param.metavar is None:
            param.metavar = ""
    return params


class _Typer(typer.Typer):
    """The app, its commands parsed by `_Command`."""

    def command(self, *args: Any, **kwargs: Any):
        return super().command(*args, cls=_Command, **kwargs)


app = _Typer(
    name="pneubend",
    cls=_Group,
    help="Run, compare and identify hysteresis-compensating control of a pneumatic bending actuator.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console(highlight=False)

EXIT_INPUT_ERROR = EXIT_CODES["bad_input"]
EXIT_FAULT = EXIT_CODES["fault"]
VENT_UNCONFIRMED_WARNING = (
    "warning: the vent was NOT confirmed: the chamber may still be under pressure. Check the rig by hand "
    "(valve at exhaust, supply shut off, pressure gauge at zero) before anyone goes near the actuator."
)


def _parser(parse: Callable[[Any], Path]) -> Callable[[Any], Path]:
    """`parse` as a typer parser: what it refuses (an InputError) is a usage error, refused at once."""

    def parsed(text: Any) -> Path:
        try:
            return parse(text)
        except InputError as exc:
            raise typer.BadParameter(str(exc)) from None

    return parsed


# A CONFIG argument: a YAML file, or a shipped config by name (`paper`); `--out` and other output directories.
config_argument, output_dir = _parser(config_file), _parser(output_parent)
_CONFIG_HELP = "Experiment config: a YAML file, or a shipped config by name (paper, rig_example)."
ConfigArgument = Annotated[Path, typer.Argument(parser=config_argument, help=_CONFIG_HELP, show_default=False)]
OptionalConfigArgument = Annotated[
    Path | None,
    typer.Argument(parser=config_argument, help=f"{_CONFIG_HELP} Default: {DEFAULT_CONFIG_NAME}.", show_default=False),
]
ReferencesOption = Annotated[
    list[str] | None,
    typer.Option(
        "--reference", "--trajectory", "-t",
        help="A reference name from the config, or a CSV file (t_s,angle_deg); --trajectory is the former name.",
    ),
]  # fmt: skip


MethodsOption = Annotated[
    list[Method] | None,
    typer.Option("--method", "-m", help="A control method; repeat the option for several (default: the paper's five)."),
]
SchedulerOption = Annotated[
    str | None,
    typer.Option(
        "--scheduler",
        help="Address of a Dask scheduler (tcp://HOST:8786) whose workers run the tasks (default: this machine).",
    ),
]
ThreadsOption = Annotated[
    int | None,
    typer.Option("--jobs", "-j", help="Threads, 1 up to the cores (default: the cores; one on the rig)."),
]
SeedOption = Annotated[int | None, typer.Option("--seed", help="Noise seed (default: the config's seed).")]
YesOption = Annotated[
    bool,
    typer.Option(
        "--yes",
        "-y",
        help=f"Run a study of more than {CONFIRM_STUDY_RUNS} runs (the limit is {MAX_STUDY_RUNS}).",
    ),
]
OutOption = Annotated[
    Path, typer.Option("--out", "-o", parser=output_dir, help="Parent directory of the new run directory.")
]
BackendOption = Annotated[
    str | None,
    typer.Option(
        "--backend",
        help="Backend to drive: sim (the twin), daq (CAIO), or an installed one (`pneubend check-backend` lists "
        "them) (default: the config's).",
    ),
]
PlantOption = Annotated[
    list[Path] | None,
    typer.Option("--plant", help="A YAML file with a 'plant:' section (e.g. a fitted twin) merged over the config's."),
]
ParamsOption = Annotated[
    list[Path] | None,
    typer.Option(
        "--params",
        help="A YAML file of settings (nested, or dotted paths as keys), e.g. a best_<method>.yaml of tune; "
        "applied before --set.",
    ),
]
SetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--set", help="Override a config value before validation: PATH=VALUE, e.g. plant.mechanics.damping_ratio=0.6."
    ),
]


@contextmanager
def reported_errors() -> Iterator[None]:
    try:
        yield
    except InputError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(EXIT_INPUT_ERROR) from None


class CommandProgress(Progress):
    """What a command shows of its work: bars and notes on stderr, trials on stdout; and where the work went,
    for `reported`."""

    def __init__(self, yes: bool = False) -> None:
        super().__init__(bars=True)
        self.yes = yes
        self.directory: Path | None = None
        self.backend: Backend | None = None
        self.kept: str | Callable[[], str] | None = None

    def started(
        self, directory: Path, backend: Backend | None = None, kept: str | Callable[[], str] | None = None
    ) -> None:
        self.directory, self.backend, self.kept = directory, backend, kept

    def note(self, text: str) -> None:
        typer.echo(text, err=True)

    def planned(self, what: str, runs: int) -> None:
        check_study_runs(runs, self.yes, what)

    def trial(self, method: Method, repeat: int | None, objective: str, trial, best) -> None:
        value = trial.state.name.lower() if trial.value is None else f"= {trial.value:.4g}"
        so_far = "none completed" if best is None else f"{best.value:.4g} (trial {best.number})"
        where = f"{method.label} r{repeat}" if repeat is not None else method.label
        console.print(f"  {where:15s} trial {trial.number:4d}: {objective} {value}; best {so_far}", highlight=False,
                      markup=False, soft_wrap=True)  # fmt: skip


@contextmanager
def reported(progress: CommandProgress) -> Iterator[None]:
    """A command's work, whatever its ending other than completed: bad input before it has a directory
    (`progress.started`) as `reported_errors` reports it; once it has one, one line (how it ended, how venting
    went, what is kept: by default the log so far) and the ending's exit code."""
    with reported_errors():
        try:
            yield
        except typer.Exit:
            raise
        except BaseException as exc:
            if progress.directory is None:
                raise
            ending = ending_of(exc)
            kept = progress.kept() if callable(progress.kept) else progress.kept
            where = kept or f"the log so far is kept in {progress.directory}"
            if ending.failed:
                where = f"traceback saved in {save_traceback(progress.directory, exc)}; {where}"
            vented = _vented(progress.backend) if progress.backend is not None else ""
            typer.echo(f"{ending.message}{vented}; {where}", err=True)
            if ending.exit_code == EXIT_VENT_UNCONFIRMED:
                typer.echo(VENT_UNCONFIRMED_WARNING, err=True)
            raise typer.Exit(ending.exit_code) from None


def _vented(backend: Backend) -> str:
    vent = backend.run_report().get("vent")
    if not vent:
        return ""
    if vent["reached"]:
        return f"; valve vented, pressure {vent['pressure_kpa']:.1f} kPa after {vent['waited_s']:.2f} s"
    return f"; venting not confirmed: {vent['note']}"


def load(
    config_path: Path,
    overrides: list[str] | None,
    plant_fragments: list[Path] | None = None,
    backend: str | None = None,
    seed: int | None = None,
    params_files: list[Path] | None = None,
    methods: list[Method] | list[str] | None = None,
    options: list[OptionValue] | None = None,
) -> LoadedConfig:
    """The config as the API loads it (`loaded_config`) with the command line's plant fragments, --params
    files, --set overrides, then --backend, --seed and the command's own `options` applied, in that order;
    each option is validated as the config field it sets, so `--seed -3` fails as `seed: -3` would, and is
    named in the error.

    `methods` (`-m`) name the method in place of `controller.method`: one a --params file or --set sets
    too is refused, naming both (`-m` would win silently); the command runs the methods it names."""
    given = [OptionValue(f, field, v) for f, field, v in (("--backend", "backend", backend), ("--seed", "seed", seed))
             if v is not None] + (options or [])  # fmt: skip
    if methods:
        named = ", ".join(dict.fromkeys(getattr(m, "value", m) for m in methods))
        given.append(OptionValue("--method", "controller.method", named, sets=False))
    return loaded_config(config_path, overrides, plant_fragments, params_files, given)


def checked_option(flag: str, value: Any, constraint: Any) -> Any:
    """`value` of an option that sets no config field, validated against `constraint` (a type, or an
    `Annotated` type with pydantic `Field` limits); an InputError naming the option if it fails."""
    if value is None:
        return None
    try:
        return TypeAdapter(constraint).validate_python(value)
    except ValidationError as exc:
        problems = "; ".join(error["msg"] for error in exc.errors())
        raise InputError(f"{flag} {value!r}: {problems}") from None


def new_file_path(flag: str, path: Path) -> Path:
    """`path` for a file an option makes (or replaces): refused at once if it is a directory or another
    non-file, or if its directory is missing or not writable."""
    if path.exists() and not path.is_file():
        raise InputError(f"{flag} {path}: exists and is not a regular file (a directory?); give a file path")
    parent = path.parent
    if not parent.is_dir():
        raise InputError(f"{flag} {path}: its directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{flag} {path}: its directory {parent} is not writable")
    return path


def main() -> None:
    """Run the command line. An ending that escapes every command (a signal or a bug outside a run
    directory) still prints one line and exits with its code."""
    warnings.formatwarning = _format_warning
    sys.stdout = _StdoutWhoseReaderMayLeave(sys.stdout)
    exit_on_late_signals()
    os.environ.setdefault("MPLBACKEND", "Agg")  # the command line writes figures to files, never a window
    try:
        code = app(standalone_mode=False, prog_name="pneubend")  # typer.Exit's code, Ctrl-C's 130; None when done
    except typer.TyperException as exc:  # a usage error: the one `error:` line every bad input gets, exit 2
        if problem := _usage_problem(exc):
            typer.echo(problem, err=True)
        sys.exit(getattr(exc, "exit_code", EXIT_INPUT_ERROR))
    except typer.Abort:
        typer.echo("aborted", err=True)
        sys.exit(EXIT_CODES["failed"])
    except SystemExit:
        raise
    except BaseException as exc:
        ending = ending_of(exc)
        if ending.failed:
            with tempfile.NamedTemporaryFile("w", prefix="pneubend-traceback-", suffix=".txt", delete=False) as f:
                f.write("".join(traceback.format_exception(exc)))
            typer.echo(f"{ending.message}; traceback saved in {f.name}", err=True)
        else:
            typer.echo(ending.message, err=True)
        sys.exit(ending.exit_code)
    sys.exit(code if isinstance(code, int) else 0)


def _usage_problem(exc: typer.TyperException) -> str:
    """A usage error as one line: the command, what is wrong, where the options are listed ("" for a
    command given no arguments at all, whose help stands for the error)."""
    if type(exc).__name__ == "NoArgsIsHelpError":  # its help is printed as the error is made
        return ""
    context = getattr(exc, "ctx", None)
    message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
    command = context.command_path if context is not None else "pneubend"
    return f"error: {command}: {message} (see {command} --help)"


class _StdoutWhoseReaderMayLeave:
    """Standard output whose reader may go away (`pneubend compare | head -1`): what is printed after is
    dropped, with one warning on stderr, and the command ends as its work did (its manifest's status and
    exit code), never with a broken-pipe error after a recorded ending."""

    def __init__(self, stream: Any):
        self._stream = stream
        self._reader_left = False

    def write(self, text: str) -> int:
        if not self._reader_left:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._drop_the_rest()
        return len(text)

    def flush(self) -> None:
        if not self._reader_left:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._drop_the_rest()

    def _drop_the_rest(self) -> None:
        self._reader_left = True
        devnull = os.open(os.devnull, os.O_WRONLY)  # what is still buffered, and the flush at exit, go there
        os.dup2(devnull, self._stream.fileno())
        os.close(devnull)
        sys.stderr.write("warning: standard output was closed by its reader; the rest of the summary is not shown\n")

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _format_warning(message, category, filename, lineno, line=None) -> str:
    return f"warning: {message}\n"
