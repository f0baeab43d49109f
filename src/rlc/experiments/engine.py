"""Run independent tasks on Dask (``dask.distributed``) or in this process, each result delivered exactly once.

* **Where**: ``workers = 0`` runs the tasks here, in order. Otherwise a ``LocalCluster`` of ``workers``
  single-threaded worker processes (default: one per core) on 127.0.0.1, or, with ``scheduler``, an existing
  cluster (``dask scheduler`` and ``dask worker`` started by the user, with this rlc installed on every machine,
  the scheduler's included: it unpickles the tasks).
* **Versions**: a worker whose rlc version differs from this one's is refused — named with its version and
  retired — when the run starts, and every task checks the version of the worker it lands on, so a worker that
  joins later is refused too (its task goes elsewhere).
* **Warming**: ``prepare`` runs once on every worker (those that join later included) before it takes tasks:
  the compiled kernels' caches are loaded there once, not in the first task.
* **Faults**: a task that raises is reported by ``on_failure`` with its message and the others go on; a task on a
  worker that dies is run again elsewhere by the scheduler (up to :data:`ALLOWED_FAILURES` deaths); each
  worker takes one task at a time (``worker-saturation`` 1.0), so a death costs only the task it ran. A task can
  *run* twice — a worker killed after finishing but before its result was fetched — so tasks have no side
  effects: their results come back here, the first delivery of each key is taken and the others dropped, and
  each future is released at once (a held future would be recomputed after a later worker death). Ctrl-C
  cancels what runs (the ``KeyboardInterrupt`` goes on to the caller, which keeps what was delivered).
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from rlc import __version__
from rlc.errors import RLCError

ALLOWED_FAILURES = 3
"""A task whose workers died this many times plus once is reported as failed (``KilledWorker``)."""
MAX_ATTEMPTS = 5
"""Submissions of one task that landed on a refused worker, before it is reported as failed."""
POLL_S = 0.05
"""How often the delivery loop looks for finished tasks and checks that workers remain, s."""
TASK_GROUP = "rlc-task"
"""The name of every task of a run on the cluster (the first element of its key)."""


class EngineError(RLCError):
    """The cluster cannot run the tasks (unreachable scheduler, no worker with this rlc, ...)."""


class VersionMismatch(RLCError):
    """A task landed on a worker whose rlc differs from the client's."""

    def __init__(self, worker: str, version: str, expected: str) -> None:
        super().__init__(f"worker {worker} runs rlc {version}, this client rlc {expected}")
        self.worker = worker
        self.version = version


@dataclass(frozen=True)
class EngineOptions:
    """Where tasks run.

    Attributes
    ----------
    workers : int, optional
        Local worker processes; None: one per core; 0: in this process, no Dask.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:port``); replaces ``workers``.
    no_worker_timeout_s : float
        With ``scheduler``: stop when no worker has been connected for this long, s.
    """

    workers: int | None = None
    scheduler: str | None = None
    no_worker_timeout_s: float = 60.0

    def __post_init__(self) -> None:
        if self.workers is not None and self.scheduler is not None:
            raise EngineError("give --workers or --scheduler, not both")
        if self.workers is not None and (isinstance(self.workers, bool) or self.workers < 0):
            raise EngineError(f"--workers must be >= 0, got {self.workers}")

    @property
    def local_workers(self) -> int:
        """The number of local worker processes (0: this process)."""
        return (os.cpu_count() or 1) if self.workers is None else self.workers

    def describe(self) -> str:
        """Where the tasks run, for messages and reports."""
        if self.scheduler is not None:
            return f"the Dask cluster at {self.scheduler}"
        n = self.local_workers
        return "this process" if n == 0 else f"{n} local worker process{'es' if n > 1 else ''}"


@dataclass(frozen=True)
class EngineStats:
    """What a run took: cluster start and warm-up, then submission to last delivery, s; the workers used."""

    start_s: float
    run_s: float
    workers: int


def worker_address() -> str:
    """The address of the Dask worker running the caller, or ``local``."""
    if "distributed" not in sys.modules:
        return "local"
    from distributed import get_worker

    try:
        return get_worker().address
    except ValueError:
        return "local"


def worker_version() -> str:
    """The rlc version of this process."""
    return __version__


@dataclass(frozen=True)
class Delivered:
    """A task's value, wrapped: what a finished task returns, told apart from an error or a cancellation without
    asking the future (whose status a later worker death can change)."""

    value: Any


def guarded(function: Callable[[Any], Any], payload: Any, expected: str) -> Delivered:
    """``function(payload)`` after checking that this worker runs rlc ``expected``."""
    if __version__ != expected:
        raise VersionMismatch(worker_address(), __version__, expected)
    return Delivered(function(payload))


def run_tasks(function: Callable[[Any], Any], payloads: Mapping[str, Any], *, options: EngineOptions,
              on_result: Callable[[str, Any], None], on_failure: Callable[[str, str], None],
              prepare: Callable[[], None] | None = None, notice: Callable[[str], None] = lambda text: None
              ) -> EngineStats:
    """Run ``function(payload)`` for every item of ``payloads``; deliver each result once.

    Parameters
    ----------
    function : callable
        Importable (module-level) and free of side effects; its argument and result picklable.
    payloads : mapping of str to object
        Task key → argument; each key is delivered once, to ``on_result(key, result)`` or
        ``on_failure(key, message)``.
    options : EngineOptions
    prepare : callable, optional
        Run once on every worker before its first task (warming caches).
    notice : callable, optional
        Called with a message when a worker is refused.

    Raises
    ------
    EngineError
        When the cluster cannot run the tasks.
    KeyboardInterrupt
        On Ctrl-C, after cancelling what runs; what was delivered stays delivered.
    """
    if options.scheduler is None and options.local_workers == 0:
        return _run_here(function, payloads, on_result, on_failure, prepare)
    return _run_on_dask(function, payloads, options, on_result, on_failure, prepare, notice)


def warm(prepare: Callable[[], None] | None) -> None:
    """Run ``prepare`` if given; its failure is logged, not raised: warming is an optimisation, and a task that
    meets the same problem reports it."""
    if prepare is None:
        return
    try:
        prepare()
    except Exception:  # noqa: BLE001 - see the docstring
        logging.getLogger(__name__).warning("warm-up failed", exc_info=True)


def _run_here(function, payloads, on_result, on_failure, prepare) -> EngineStats:
    started = time.perf_counter()
    warm(prepare)
    submitted = time.perf_counter()
    for key, payload in payloads.items():
        try:
            result = function(payload)
        except Exception as error:  # noqa: BLE001 - a task's error is reported, the others go on
            on_failure(key, f"{type(error).__name__}: {error}")
            continue
        on_result(key, result)
    return EngineStats(submitted - started, time.perf_counter() - submitted, 0)


def _local_cluster(n_workers: int):
    """A LocalCluster on 127.0.0.1 whose workers ignore SIGINT (Ctrl-C reaches this process alone)."""
    from distributed import LocalCluster

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address="127.0.0.1:0", silence_logs=logging.CRITICAL)
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)


def _connect(address: str, timeout_s: float):
    """A client of the scheduler at ``address``; a refused or unresolvable address fails at once."""
    from distributed import Client

    host, _, port = address.split("://", 1)[-1].rpartition(":")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=min(timeout_s, 10.0)).close()
    except (OSError, ValueError) as error:
        raise EngineError(f"--scheduler {address}: cannot reach a Dask scheduler there ({error})") from None
    try:
        return Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise EngineError(f"--scheduler {address}: cannot reach a Dask scheduler there ({error})") from None


def _check_versions(client, options: EngineOptions, notice) -> int:
    """Refuse (retire) the workers whose rlc differs; the number of workers left."""
    if options.scheduler is not None:
        try:
            scheduler = client.run_on_scheduler(worker_version)
        except Exception as error:  # noqa: BLE001 - whatever the remote side raised, the advice is the same
            raise EngineError(f"the scheduler at {options.scheduler} cannot run rlc's tasks ({type(error).__name__}: "
                              f"{error}); start `dask scheduler` where rlc {__version__} is installed") from None
        if scheduler != __version__:
            raise EngineError(f"the scheduler at {options.scheduler} runs rlc {scheduler}, this client rlc "
                              f"{__version__}: start it with the same rlc")
        try:
            client.wait_for_workers(1, timeout=options.no_worker_timeout_s)
        except TimeoutError:
            raise EngineError(f"no worker joined the scheduler at {options.scheduler} within "
                              f"{options.no_worker_timeout_s:g} s") from None
    versions = client.run(worker_version)
    refused = {address: version for address, version in versions.items() if version != __version__}
    for address, version in refused.items():
        notice(f"refused worker {address}: it runs rlc {version}, this client rlc {__version__}")
    if refused:
        client.retire_workers(list(refused), close_workers=True)
    if len(refused) == len(versions):
        raise EngineError(f"no worker runs rlc {__version__}: " +
                          ", ".join(f"{a} runs {v}" for a, v in refused.items()))
    return len(versions) - len(refused)


def _run_on_dask(function, payloads, options, on_result, on_failure, prepare, notice) -> EngineStats:
    import dask
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    from rlc.experiments.workersetup import WorkerSetup

    started = time.perf_counter()
    settings = {"distributed.scheduler.worker-saturation": 1.0,
                "distributed.scheduler.allowed-failures": ALLOWED_FAILURES}
    with dask.config.set(settings):
        cluster = None
        if options.scheduler is not None:
            client = _connect(options.scheduler, 30.0)
        else:
            cluster = _local_cluster(options.local_workers)
            from distributed import Client

            client = Client(cluster, set_as_default=False)
        setup = WorkerSetup(prepare, ignore_interrupt=cluster is not None)
        try:
            workers = _check_versions(client, options, notice)
            client.register_plugin(setup)
            submitted = time.perf_counter()
            _deliver(client, function, payloads, options, on_result, on_failure, notice, KilledWorker, as_completed)
            return EngineStats(submitted - started, time.perf_counter() - submitted, workers)
        finally:
            if cluster is None:
                _forget(client, setup.name)
            client.close()
            if cluster is not None:
                cluster.close()


def _forget(client, name: str) -> None:
    """Unregister this run's worker set-up from a cluster that outlives the run (workers joining later for
    another client must not warm up this run's case)."""
    try:
        client.unregister_worker_plugin(name)
    except Exception:  # noqa: BLE001 - a closed connection or an unknown plugin: nothing left to undo
        pass


def _deliver(client, function, payloads, options, on_result, on_failure, notice, killed_worker, as_completed):
    """Submit every task and deliver each key's first result; resubmit what landed on a refused worker."""
    ac = as_completed(loop=client.loop, with_results=True, raise_errors=False)
    pending: dict[str, tuple[str, int, Any]] = {}  # dask key -> (task key, attempt, future)
    delivered: set[str] = set()
    refused: set[str] = set()

    def submit(key: str, attempt: int) -> None:
        # One task group for the whole run (a tuple key's group is its first element): the scheduler then queues
        # the tasks itself and hands each to the next free worker (worker saturation 1.0), also to a worker that
        # joins later; a key of its own per task would be a group of one, assigned to a worker at submission.
        future = client.submit(guarded, function, payloads[key], __version__, key=(TASK_GROUP, key, attempt),
                               pure=False)
        pending[future.key] = (key, attempt, future)
        ac.add(future)

    for key in payloads:
        submit(key, 0)
    last_seen = time.monotonic()
    last_check = 0.0
    try:
        while pending:
            batch = ac.next_batch(block=False)
            if not batch:
                time.sleep(POLL_S)
                now = time.monotonic()
                if now - last_check > 1.0:
                    last_check = now
                    if client.nthreads():
                        last_seen = now
                    elif now - last_seen > options.no_worker_timeout_s:
                        raise EngineError(f"no worker connected for {options.no_worker_timeout_s:g} s: "
                                          f"{len(pending)} task(s) not run")
                continue
            for future, result in batch:
                key, attempt, _ = pending.pop(future.key, (None, 0, None))
                del future
                if key is None or key in delivered:
                    continue
                if isinstance(result, Delivered):
                    delivered.add(key)
                    on_result(key, result.value)
                    continue
                failed = isinstance(result, tuple) and len(result) == 3 and isinstance(result[1], BaseException)
                error = result[1] if failed else result  # else cancelled: a CancelledError
                if not failed and attempt + 1 < MAX_ATTEMPTS:
                    submit(key, attempt + 1)
                    continue
                if isinstance(error, VersionMismatch) and attempt + 1 < MAX_ATTEMPTS:
                    if error.worker not in refused:
                        refused.add(error.worker)
                        notice(f"refused worker {error.worker} (joined during the run): it runs rlc "
                               f"{error.version}, this client rlc {__version__}")
                        client.retire_workers([error.worker], close_workers=True)
                    submit(key, attempt + 1)
                    continue
                if isinstance(error, RuntimeError) and "deserializ" in str(error):
                    raise EngineError(f"the cluster could not read the task ({error}); start the scheduler and "
                                      f"workers where rlc {__version__} is installed")
                delivered.add(key)
                if isinstance(error, killed_worker):
                    on_failure(key, f"its worker died {ALLOWED_FAILURES + 1} times while running it ({error})")
                else:
                    on_failure(key, f"{type(error).__name__}: {error}")
            del batch
    except BaseException:
        client.cancel([future for _, _, future in pending.values()])
        ac.clear()
        raise
