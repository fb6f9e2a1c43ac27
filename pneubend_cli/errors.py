"""Errors a user can fix. The CLI prints them without a traceback and exits with code 2."""


class InputError(Exception):
    """Bad input: a config, a CSV or an option. The message names the file, field or line."""
