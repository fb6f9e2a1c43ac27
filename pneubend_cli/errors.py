"""Errors a user meets. The CLI prints them without a traceback.

InputError: bad input, fixed by editing a config, CSV or option (exit code 2).
RigFault: the rig stopped a run for safety: an interlock, a sensor that makes no
sense, too many missed deadlines, a driver error mid-run (exit code 3). The valve
was vented and the log so far kept before it reaches the user.
"""


class InputError(Exception):
    """Bad input: a config, a CSV or an option. The message names the file, field or line."""


class RigFault(Exception):
    """A run stopped by the rig's safety logic; `kind` names the cause for the manifest."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind
