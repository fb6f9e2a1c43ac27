"""Commands `check-daq` (pre-flight on the rig) and `emulate-rig` (the twin behind a rig's client library)."""

import signal
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from pneubend_cli.cli.app import (
    EXIT_FAULT,
    ConfigArgument,
    PlantOption,
    SeedOption,
    SetOption,
    app,
    checked_option,
    console,
    load,
    new_file_path,
    output_dir,
    reported_errors,
)
from pneubend_cli.core.errors import InputError, RigFault, only_with
from pneubend_cli.hil import faults


@app.command("check-daq")
def check_daq(config_path: ConfigArgument, overrides: SetOption = None) -> None:
    """Pre-flight: open the boards, read every configured channel, print volts and scaled values.

    The valve is driven nowhere but vent. Exits 3 if a sensor reads outside its electrical range.
    """
    from pneubend_cli.backends.daq import DaqBackend

    with reported_errors():
        config = load(config_path, overrides).config
        daq = config.daq
        backend = DaqBackend(daq, config.controller.dt_s, config.controller.inner.valve_neutral_v)
    try:
        channels = backend.read_channels()
    except RigFault as exc:
        typer.echo(f"fault: {exc}", err=True)
        raise typer.Exit(EXIT_FAULT) from None
    finally:
        backend.close()
    console.print(f"library  {daq.library_path}")
    console.print(f"input    {daq.input.device} (range {daq.input.range})")
    bad = []
    for c in channels:
        sensor = getattr(daq.input, c.sensor)
        verdict = "ok" if c.in_range else "OUTSIDE its electrical range"
        console.print(
            f"  ch {c.channel:2d}  {c.sensor:8s} {c.volts:8.4f} V  {c.value:9.2f} {c.unit:3s}  "
            f"{verdict} [{sensor.min_v:g}, {sensor.max_v:g}] V"
        )
        if not c.in_range:
            bad.append(c.sensor)
    console.print(
        f"output   {daq.output.device} (range {daq.output.range}): valve on ch {daq.output.valve_channel} "
        f"held at vent, {daq.output.vent_v:g} V"
    )
    if bad:
        typer.echo(f"fault: {', '.join(bad)} outside the electrical range: check wiring and channels", err=True)
        raise typer.Exit(EXIT_FAULT)


@app.command("emulate-rig")
def emulate_rig(
    config_path: ConfigArgument,
    shm: Annotated[
        Path | None,
        typer.Option(
            "--shm", help="Shared file the library reads (default: $PNEUBEND_RIG_SHM or /dev/shm/pneubend-rig)."
        ),
    ] = None,
    seed: SeedOption = None,
    kind: Annotated[
        faults.EmulatorKind,
        typer.Option(
            help="The rig to emulate: caio (the CAIO library), nidaqmx (NI-DAQmx's C library) or serial (a board on "
            "a pty)."
        ),
    ] = "caio",
    fault: Annotated[
        faults.AnyFaultKind,
        typer.Option(help="Inject a fault: of a sensor, or (--kind serial) of the link or the board."),
    ] = "none",
    fault_sensor: Annotated[
        faults.SensorName | None, typer.Option(help="With --fault: the sensor the fault hits (default: pressure).")
    ] = None,
    fault_after_s: Annotated[
        float | None,
        typer.Option(
            help="With --fault: seconds after the valve first leaves vent (the loop started) that the fault begins "
            "(default: 2)."
        ),
    ] = None,
    watchdog_s: Annotated[
        float,
        typer.Option(
            help="The output board's watchdog: while the host has written nothing for this long, the valve is "
            "driven at the vent voltage."
        ),
    ] = faults.DEFAULT_WATCHDOG_S,
    library_dir: Annotated[
        Path | None,
        typer.Option(
            parser=output_dir, help="Where to build the emulator's driver library (default: ~/.cache/pneubend)."
        ),
    ] = None,
    plant: PlantOption = None,
    overrides: SetOption = None,
) -> None:
    """Run the twin at real time behind a rig's real client library, to rehearse an experiment without the rig.

    --kind caio builds a CAIO-compatible library with the C compiler (backend daq); --kind nidaqmx builds an
    NI-DAQmx-compatible libnidaqmx.so that NI's nidaqmx package loads (backend nidaqmx); --kind serial opens a
    pseudo-terminal that speaks the serial board's protocol (backend serial). Runs until Ctrl-C; meanwhile,
    the printed command drives the twin.
    """
    from pneubend_cli.hil.emulator import RigEmulator
    from pneubend_cli.hil.library import (
        SHM_ENV,
        RigSharedMemory,
        build_library,
        build_nidaqmx_library,
        default_library_dir,
        shm_path,
    )

    with reported_errors():
        only_with("--fault KIND", fault != "none", {"--fault-sensor": fault_sensor, "--fault-after-s": fault_after_s})
        delay_s = checked_option("--fault-after-s", 2.0 if fault_after_s is None else fault_after_s, faults.FaultDelay)
        watchdog_s = checked_option("--watchdog-s", watchdog_s, faults.WatchdogTime)
        plan = faults.FaultPlan(fault, fault_sensor or "pressure", delay_s)
        if fault in faults.LINK_FAULTS and kind != "serial":
            raise InputError(f"--fault {fault}: a fault of the serial link; give it with --kind serial")
        if kind == "serial":
            only_with("--kind caio or nidaqmx", False, {"--shm": shm, "--library-dir": library_dir})
            config = load(config_path, overrides, plant, seed=seed).config
            return _emulate_serial(config, plan)
        path = new_file_path("--shm", shm or shm_path())
        config = load(config_path, overrides, plant, seed=seed).config
        if kind == "nidaqmx":
            library = build_nidaqmx_library(library_dir or default_library_dir())
            rig = config.backend_settings("nidaqmx")
            rehearse = f"LD_LIBRARY_PATH={library.parent} {SHM_ENV}={path} pneubend run CONFIG --backend nidaqmx"
        else:
            library = build_library(library_dir or default_library_dir())
            rig = config.daq
            rehearse = f"{SHM_ENV}={path} pneubend run CONFIG --backend daq --set daq.library_path={library}"
        emulator = RigEmulator(config, RigSharedMemory(library), config.seed, plan, watchdog_s, rig)
        emulator.open(path)
    boards = (
        f"input board {rig.input.device}"
        if rig.input.device == rig.output.device
        else f"input board {rig.input.device}, output board {rig.output.device}"
    )
    _serve(
        emulator,
        "rig emulator",
        f"at {config.controller.sample_rate_hz:g} Hz: {boards}, shared file {path}; watchdog vents after "
        f"{watchdog_s:g} s without a write"
        + ("" if plan.kind == "none" else f"; {plan.kind} fault on the {plan.sensor} sensor {plan.after_s:g} s in"),
        rehearse,
        lambda summary: f"the watchdog vented {_times(summary.watchdog_trips)}" if summary.watchdog_trips else "",
    )


def _emulate_serial(config, plan) -> None:
    """`emulate-rig --kind serial`: the board emulator on a pseudo-terminal until Ctrl-C."""
    from pneubend_cli.hil.serial_emulator import SerialBoardEmulator

    emulator = SerialBoardEmulator(config, config.backend_settings("serial"), config.seed, plan, typer.echo)
    port = emulator.open()
    _serve(
        emulator,
        "serial board emulator",
        f"at {config.controller.sample_rate_hz:g} Hz on {port}"
        + ("" if plan.kind == "none" else f"; {plan.kind} fault {plan.after_s:g} s in"),
        f"pneubend run CONFIG --backend serial --set serial.port={port}",
        lambda summary: f"{summary.late_commands} late commands, {summary.rx_errors} frames from the host dropped",
    )


def _serve(emulator, what: str, running: str, rehearse: str, details: Callable[[Any], str]) -> None:
    """Run an opened emulator until SIGINT or SIGTERM, saying how to rehearse against it, then how it ended."""
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    typer.echo(f"{what} running {running}")
    typer.echo(f"rehearse with:\n  {rehearse}")
    typer.echo("Ctrl-C stops the emulator.")
    try:
        summary = emulator.run(stop.is_set)
    finally:
        emulator.close()
    said = details(summary)
    typer.echo(
        f"{what} stopped after {summary.ticks} ticks ({summary.catch_up_ticks} caught up after stalls); "
        + (f"{said}; " if said else "")
        + f"valve at {summary.valve_v:.3f} V, chamber at {summary.pressure_kpa:.1f} kPa"
        + ("; the fault was injected" if summary.fault_injected else "")
    )


def _times(count: int) -> str:
    return "once" if count == 1 else f"{count} times"
