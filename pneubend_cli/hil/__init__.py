"""Hardware in the loop without hardware: the rig's driver libraries and its serial board, emulated, with the twin
behind them at real time (`pneubend emulate-rig`).

`library` builds the CAIO and NI-DAQmx libraries from the shipped C sources and is the
emulator's end of their shared file; `emulator.RigEmulator` keeps the twin running behind
it, `serial_emulator.SerialBoardEmulator` behind a pseudo-terminal. Together they let
`--backend daq`, `nidaqmx` and `serial` run for real.
"""
