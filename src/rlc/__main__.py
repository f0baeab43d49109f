"""Entry point of the ``rlc`` command (``python -m rlc``): the CLI with Ctrl-C and usage errors as exit codes.

Ctrl-C that arrives before a command handles it (while Python imports the CLI, say) exits 130 with one line,
never a traceback; one that arrives after the command ended changes nothing; what a command does on Ctrl-C is
:mod:`rlc.cli`'s.
"""

from __future__ import annotations

import signal
import sys

EXIT_INTERRUPTED = 130


def main() -> None:
    """Run the ``rlc`` command line and exit with its status."""
    try:
        from rlc.cli import INTERRUPTED, app

        try:
            code = app(standalone_mode=False)
            if code == EXIT_INTERRUPTED and not INTERRUPTED["reported"]:
                sys.stderr.write("interrupted (Ctrl-C)\n")
        except Exception as error:  # the CLI library's usage errors: shown as it would show them
            if not (hasattr(error, "show") and hasattr(error, "exit_code")):
                raise
            error.show()
            code = error.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("interrupted (Ctrl-C)\n")
        code = EXIT_INTERRUPTED
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the work is done: a late Ctrl-C must not kill the exit
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
