"""Hardware in the loop without hardware: a CAIO-compatible library and the twin behind it at real time.

`caio_emulator.c` is the library (built by `library.build_library` with the machine's C
compiler); `emulator.RigEmulator` is the process that keeps the twin running behind
it (`pneubend emulate-rig`). Together they let `--backend daq` run for real.
"""
