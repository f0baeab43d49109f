"""A progress bar over points (or cases): done of total, the rate, the time left, and how many diverged or
failed. On a terminal it is a live bar; otherwise (a log, a pipe) it prints a line at each tenth."""

from __future__ import annotations

import contextlib
import time
from collections import Counter
from collections.abc import Callable, Iterator

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn


def _duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "—"
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


@contextlib.contextmanager
def progress_bar(console: Console, *, label: str, quiet: bool) -> Iterator[Callable[[int, int, str], None]]:
    """Yield ``update(done, total, status)``: call it with ``done = 0`` first, then after each item with the
    item's status (``ok``, ``completed``, ``diverged``, ``error``, ...)."""
    live = console.is_terminal and not quiet
    columns = (TextColumn(label), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
               TextColumn("ETA {task.fields[eta]}"), TextColumn("{task.fields[tally]}"))
    with Progress(*columns, console=console, disable=not live, transient=False) as bar:
        state: dict = {"task": None, "first": None, "shown": -1}
        tally: Counter = Counter()

        def update(done: int, total: int, status: str) -> None:
            now = time.perf_counter()
            if state["task"] is None:
                state["task"] = bar.add_task(label, total=total, rate="", eta="—", tally="")
            if done and status:
                tally[status] += 1
            if done == 1:
                state["first"] = now  # the rate counts from the first delivery: start-up and warm-up excluded
            elapsed = now - state["first"] if state["first"] is not None else 0.0
            rate = (done - 1) / elapsed if done > 1 and elapsed > 0 else float("nan")
            eta = (total - done) / rate if rate == rate else float("nan")
            counts = ", ".join(f"{tally[s]} {s}" for s in ("diverged", "error") if tally[s])
            rate_text = f"{rate:.2f}/s" if rate == rate else ""
            bar.update(state["task"], completed=done, rate=rate_text, eta=_duration(eta), tally=counts)
            if not live and not quiet:
                tenth = 10 * done // max(total, 1)
                if tenth != state["shown"]:
                    state["shown"] = tenth
                    console.print(f"{label}: {done}/{total}" + (f", {rate_text}, ETA {_duration(eta)}" if rate_text
                                                                else "") + (f", {counts}" if counts else ""),
                                  highlight=False, markup=False)

        yield update
