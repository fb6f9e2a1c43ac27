"""Command `check-backend`: the conformance check of the Backend contract, against the config's backend."""

import typer

from pneubend_cli.backends.factory import make_backend
from pneubend_cli.cli.app import (
    EXIT_FAULT,
    BackendOption,
    ConfigArgument,
    SetOption,
    app,
    load,
    reported_errors,
)
from pneubend_cli.core.plugins import BACKENDS_GROUP, registered


@app.command("check-backend")
def check_backend(config_path: ConfigArgument, backend: BackendOption = None, overrides: SetOption = None) -> None:
    """Check that the config's backend honours the Backend contract: reset at rest, valve held at vent,
    a short fill that the sensors see, a vent reached in time, timing, report, close.

    The fill is brief (1 V above the valve neutral for 0.1 s). Exits 0 when every check holds, 3 when one
    does not (the backend is vented and closed either way), 2 for a config or backend that cannot be opened.
    """
    from pneubend_cli.backends.conformance import check_backend as run_checks  # numpy: not for --help

    with reported_errors():
        config = load(config_path, overrides, backend=backend).config
        typer.echo(f"registered backends: {', '.join(registered(BACKENDS_GROUP))}")
        opened = make_backend(config)
    controller = config.controller
    report = run_checks(opened, controller.dt_s, controller.inner.valve_neutral_v, seed=config.seed)
    typer.echo(f"backend {config.backend!r} ({type(opened).__module__}.{type(opened).__qualname__})")
    for check in report.checks:
        typer.echo(f"  {'PASS' if check.passed else 'FAIL'}  {check.name:10s} {check.detail}")
    verdict = "conforms to the Backend contract" if report.passed else "does NOT conform to the Backend contract"
    typer.echo(f"verdict: {config.backend} {verdict}")
    if not report.passed:
        raise typer.Exit(EXIT_FAULT)
