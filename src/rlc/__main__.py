"""Entry point of the ``rlc`` command (``python -m rlc``): the CLI with Ctrl-C and usage errors as exit codes.

Ctrl-C that arrives before a command handles it (while Python imports the CLI, say) exits 130 with one line,
never a traceback; one that arrives after the command ended changes nothing; what a command does on Ctrl-C is
:mod:`rlc.cli`'s.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys

from rlc.startup import hold_collection

EXIT_INTERRUPTED = 130
SINGLE_THREADED_MATH = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""Set to 1 unless the user set them: rlc's matrices are tiny, and an idle OpenBLAS pool spins on every core after a
call. With the figures drawn by a worker process beside the simulation on two cores, the spinning pools of the two
processes cost the paper experiment's six cases 1.79 s of simulation instead of 0.94–1.27 s. The figure worker and
the sweep workers inherit the setting."""
WITHOUT_PYDANTIC_PLUGINS = ("PYDANTIC_DISABLE_PLUGINS", "__all__")
"""Set unless the user set it: pydantic looks for plugins (observability hooks on validation, which rlc's configs
do not use) in every installed package's entry points the first time it builds a validator — 0.02–0.04 s of
every command that reads a config. Like the BLAS setting, the processes the command starts (figure and sweep
workers) inherit it."""


def main() -> None:
    """Run the ``rlc`` command line and exit with its status."""
    for variable in SINGLE_THREADED_MATH:
        os.environ.setdefault(variable, "1")
    os.environ.setdefault(*WITHOUT_PYDANTIC_PLUGINS)
    hold_collection()  # released by each long command once its imports are done (rlc.startup)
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
    _exit(code if isinstance(code, int) else 0)


def _exit(code: int) -> None:
    """Exit once the command is done: flush, run the ``atexit`` handlers (they stop helper processes and remove
    what they leave), then end the process without tearing the interpreter down, which takes 0.2–0.3 s once the
    compiled kernels are loaded and serves nothing here (every file is already written and closed)."""
    sys.stdout.flush()
    sys.stderr.flush()
    atexit._run_exitfuncs()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    main()
