"""`python -m pneubend_cli` and the `pneubend` script.

A signal that arrives while the command line is still importing (Ctrl-C during a slow
start) ends quietly with its exit code, never with a traceback.
"""

import sys


def main() -> None:
    from pneubend_cli.core.stop_signals import Terminated, raise_on_termination

    raise_on_termination()
    try:
        from pneubend_cli.cli import main as cli_main
    except (KeyboardInterrupt, Terminated) as exc:
        from pneubend_cli.core.endings import ending_of

        sys.exit(ending_of(exc).exit_code)
    cli_main()


if __name__ == "__main__":
    main()
