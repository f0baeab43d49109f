"""Which figures a run draws, drawn in a separate process while the next case simulates.

``--figures default`` draws the summary page and each case's maximum-error figure (the paper's Figures 1–4);
``--figures all`` adds the tracking, memory and evaluation figures; ``--figures none`` draws none (``rlc plot``
draws any of them later from the saved results). The figures of a case are drawn by one worker process as soon
as the case's record is saved, so on two cores drawing overlaps the simulation of the next case. Once the last
case is saved nothing simulates any more: the worker draws its figures and, in a process forked from it, the
summary page at the same time. The figures are built in a temporary folder and renamed onto ``figures/`` when
all are drawn.
"""

from __future__ import annotations

import concurrent.futures
import concurrent.futures.process
import ctypes
import multiprocessing
import os
import shutil
import signal
import sys
from pathlib import Path

from rlc.atomic import deferred_interrupts
from rlc.errors import FiguresFailed
from rlc.experiments.rundir import publish_folder, stage_folder

FIGURES = "figures"
"""The name under which :meth:`FigureDrawer.finish` reports its progress."""
FIGURE_SETS: dict[str, tuple[str, ...]] = {
    "none": (),
    "default": ("max_error",),
    "all": ("max_error", "tracking", "memory", "evaluation"),
}


_START_METHOD = "spawn"
"""How the worker starts: a fresh interpreter (never a fork of a process that may run a progress-bar thread);
started early (:meth:`FigureDrawer.start`), its imports overlap the run's own."""


def _draw_case(record: str, case: str, folder: str, kinds: tuple[str, ...]) -> list[str]:
    from rlc.experiments.plots import plot_case

    return [str(path) for path in plot_case(record, case, folder, kinds)]


def _draw_summary(out_dir: str, names: list[str], folder: str) -> str:
    from rlc.experiments.plots import plot_cases_summary

    return str(plot_cases_summary(out_dir, names, folder))


def _task_name(function, arguments) -> str:
    return "the summary page" if function is _draw_summary else f"the figures of {arguments[1]}"


def _draw_last_case_and_summary(case_arguments: tuple, summary_arguments: tuple) -> list[str]:
    """The last case's figures here and the summary page in a forked child, at the same time (the worker runs no
    other Python thread, so it forks safely; the child dies with it). The page is drawn here, after the case's
    figures, where ``fork`` is missing or the child died without saying why (killed)."""
    child = None
    if hasattr(os, "fork"):
        reader, writer = os.pipe()
        parent = os.getpid()
        child = os.fork()
        if child == 0:  # pragma: no cover - runs in the forked child, which leaves by os._exit
            os.close(reader)
            status = 1
            try:
                _die_with(parent)
                _draw_summary(*summary_arguments)
                status = 0
            except BaseException as error:  # noqa: BLE001 - the parent reports it
                os.write(writer, FiguresFailed.line("the summary page", error)[:4000].encode("utf-8", "replace"))
            finally:
                os._exit(status)
        os.close(writer)
    failures, drawn, told, status = [], [], "", 1
    try:
        drawn = _draw_case(*case_arguments)
    except Exception as error:  # noqa: BLE001 - said with the summary's, below
        failures.append(FiguresFailed.line(f"the figures of {case_arguments[1]}", error))
    finally:
        if child is not None:
            with os.fdopen(reader, "rb") as stream:
                told = stream.read().decode("utf-8", "replace").strip()
            _, status = os.waitpid(child, 0)
    if status != 0 and told:
        failures.append(told)
    elif status != 0:  # no child, or killed (out of memory, say) before it could tell: the page here
        try:
            _draw_summary(*summary_arguments)
        except Exception as error:  # noqa: BLE001 - said below
            failures.append(FiguresFailed.line("the summary page", error))
    if failures:
        raise FiguresFailed(failures)
    return drawn


def _die_with(parent: int) -> None:
    """Have the kernel kill this process when its parent dies (Linux): a run killed outright leaves no worker
    waiting for work forever, and a stopped worker no child that still draws into a removed figures folder."""
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG; the process's own symbols hold libc's
    if os.getppid() != parent:  # the parent died before the request took effect
        os._exit(1)


def _started() -> None:
    """A task that does nothing: submitted to start a worker."""


def _warm_up(run: int) -> None:
    """In a new worker: die with the run's process ``run`` (its pool starts workers from the thread that submits,
    the run's main thread), import matplotlib and the plotting module before the first case lands, and, as the
    worker serves one run, let the summary page reuse what it read of each case."""
    _die_with(run)
    import rlc.experiments.plots  # noqa: F401
    from rlc.experiments.storage import remember_records

    remember_records(True)


def _finished_by_worker(future: concurrent.futures.Future | None) -> bool:
    """Wait for ``future``; False if there is none or its worker broke (then the work is to be done here)."""
    if future is None:
        return False
    try:
        future.result()
    except concurrent.futures.process.BrokenProcessPool:
        return False
    return True


class FigureDrawer:
    """Draws the figures of a run's cases (:data:`FIGURE_SETS`), in a worker process if ``parallel``.

    :meth:`submit` each case as it is saved, then :meth:`finish` (waits, draws the summary, puts
    ``figures/`` in place) and :meth:`close`.
    """

    def __init__(self, which: str = "default", *, parallel: bool = True, workers: int | None = None) -> None:
        if which not in FIGURE_SETS:
            raise ValueError(f"unknown figure set {which!r}; choose one of {sorted(FIGURE_SETS)}")
        self.kinds = FIGURE_SETS[which]
        self.which = which
        self._parallel = parallel and which != "none"
        self._workers = workers if workers is not None else 1
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._futures: list[tuple] = []  # (function, arguments, future or None: run here)
        self._summarised: tuple[str, ...] | None = None  # the cases whose summary page is drawn or on its way
        self._staging: Path | None = None
        self._parent: Path | None = None

    def count(self, n_cases: int) -> int:
        """How many figures at most this set draws for ``n_cases`` cases."""
        return 0 if self.which == "none" else n_cases * len(self.kinds) + 1

    def _start(self) -> concurrent.futures.ProcessPoolExecutor:
        """The worker, started with Ctrl-C ignored (the run decides what an interrupt means, not a worker)."""
        if self._pool is None:
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                self._pool = concurrent.futures.ProcessPoolExecutor(
                    max_workers=self._workers, mp_context=multiprocessing.get_context(_START_METHOD),
                    initializer=_warm_up, initargs=(os.getpid(),))
                for _ in range(self._workers):  # start every worker now (they start on demand otherwise)
                    self._pool.submit(_started)
            finally:
                signal.signal(signal.SIGINT, previous)
        return self._pool

    def start(self) -> None:
        """Start the worker now (it imports matplotlib while the first case simulates)."""
        if self._parallel:
            self._start()

    def _folder(self, parent: Path) -> Path:
        if self._staging is None or self._parent != parent:
            self._staging, self._parent = stage_folder(parent, "figures"), parent
        return self._staging

    def submit(self, parent: Path, case: str, *, summary_of: list[str] | None = None) -> None:
        """Draw the figures of ``case`` (saved in ``parent/case``) in the worker, or later in :meth:`finish`.
        ``summary_of``: the run's cases, when ``case`` is the last of them — the worker draws the summary page
        beside the case's figures (this process would draw one after the other)."""
        if not self.kinds:
            return
        folder = self._folder(parent)
        arguments = (str(parent / case / "trials.h5"), case, str(folder), self.kinds)
        if summary_of is None or not self._parallel:
            self._futures.append((_draw_case, arguments, self._submit(_draw_case, arguments)))
            return
        summary = (str(parent), list(summary_of), str(folder))
        both = self._submit(_draw_last_case_and_summary, (arguments, summary))
        self._futures.append((_draw_case, arguments, both))
        self._futures.append((_draw_summary, summary, both))
        self._summarised = tuple(summary_of)

    def _submit(self, function, arguments):
        """``function(*arguments)`` in the worker (a future), or None to run it here (no worker, or it broke)."""
        if not self._parallel:
            return None
        try:
            return self._start().submit(function, *arguments)
        except concurrent.futures.process.BrokenProcessPool:
            self._parallel = False
            return None

    def finish(self, parent: Path, names: list[str], *, progress=None) -> None:
        """Draw what is missing, wait for the worker, draw the summary, and put ``figures/`` in place. What the
        worker could not draw (it could not start, say) is drawn in this process. ``progress(FIGURES, done,
        total, nan)`` is told as the cases' figures and the summary are done.

        Raises
        ------
        FiguresFailed
            After putting the others in place, if some figures could not be drawn (a bug in a figure: the results
            they are drawn from are complete, and ``rlc plot`` draws them again).
        """
        if self.which == "none":
            return
        folder = self._folder(parent)
        if not self._futures:
            for case in names:
                self.submit(parent, case)
        if self._summarised != tuple(names):
            summary = (str(parent), list(names), str(folder))
            self._futures.append((_draw_summary, summary, self._submit(_draw_summary, summary)))
        weights = [len(self.kinds) if function is _draw_case else 1 for function, _, _ in self._futures]
        total, done = sum(weights), 0  # counted in figures, as the run's "drawing N figure(s)" line says
        failures, said = [], set()  # said: the futures whose failures are told (a pair shares one)
        for weight, (function, arguments, future) in zip(weights, self._futures):
            try:
                if not _finished_by_worker(future):
                    self._parallel = False
                    function(*arguments)
            except FiguresFailed as error:
                if id(future) not in said:
                    failures += error.failures
                    said.add(id(future))
            except Exception as error:  # noqa: BLE001 - a figure is derived: the others and the results stand
                failures.append(FiguresFailed.line(_task_name(function, arguments), error))
            done += weight
            if progress is not None:
                progress(FIGURES, done, total, float("nan"))
        with deferred_interrupts():
            publish_folder(folder, parent / "figures")
        self._staging = None
        self._futures = []
        self._summarised = None
        if failures:
            raise FiguresFailed(failures)

    def close(self) -> None:
        """Stop the worker (cancelling what it has not drawn) and remove an unpublished figures folder."""
        if self._pool is not None:
            for _, _, future in self._futures:
                if future is not None:
                    future.cancel()
            # the worker is idle once finish() returned, and what it has not drawn nobody will see: stop it
            # rather than wait for its interpreter to wind down
            for process in list(getattr(self._pool, "_processes", {}).values()):
                process.terminate()
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        self._summarised = None
        if self._staging is not None and self._staging.exists():
            shutil.rmtree(self._staging, ignore_errors=True)
        self._staging = None
