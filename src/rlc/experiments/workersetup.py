"""The set-up every Dask worker of a run gets before its first task (imports ``distributed``: load it lazily).

Registered as a worker plugin, it runs on the workers present and on every worker that joins later (a nanny's
restart after a death included): it makes a local cluster's workers ignore SIGINT, so that Ctrl-C in the
terminal reaches the client alone, which cancels the tasks and closes the cluster, and it runs the warm-up.
"""

from __future__ import annotations

import signal
from collections.abc import Callable

from distributed import WorkerPlugin

from rlc.experiments.engine import warm


class WorkerSetup(WorkerPlugin):
    """Ignore SIGINT (``ignore_interrupt``) and run ``prepare`` once per worker."""

    name = "rlc-worker-setup"

    def __init__(self, prepare: Callable[[], None] | None, *, ignore_interrupt: bool) -> None:
        self.prepare = prepare
        self.ignore_interrupt = ignore_interrupt

    def setup(self, worker) -> None:
        if self.ignore_interrupt:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        warm(self.prepare)
