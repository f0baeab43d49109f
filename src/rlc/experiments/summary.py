"""``summary.json``: what a run was and what each case did, written last (its presence means the run ended).

Keys: ``rlc_version``, ``command`` (the command line, as a list), ``start_utc`` and ``end_utc`` (ISO 8601),
``config_sha256`` (of the run's ``config.toml``), ``source_revision`` (``git describe --always --dirty`` of
rlc's source when it is a git checkout, else null), ``status`` (``complete``, ``diverged`` or
``interrupted``) and ``cases``: per case ``status``, ``iterations`` (done, over the whole history),
``next_iteration``, ``final_error`` and ``best_error`` (the worst channel's max |e| in the last and in the best
iteration), ``error_unit``, ``max_abs_u_first`` and ``max_abs_u_last``, ``input_unit``, ``run_time_s`` and
``outcome`` (the report's verdict).
"""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np

from rlc import __version__
from rlc.atomic import write_text
from rlc.errors import RecordError


def utc_now() -> str:
    """The current time, UTC, ISO 8601 to the second."""
    return datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def source_revision() -> str | None:
    """``git describe --always --dirty`` of the folder rlc is imported from, or None outside a git checkout."""
    here = Path(__file__).resolve().parent
    if not any((parent / ".git").exists() for parent in (here, *here.parents)):
        return None
    try:
        done = subprocess.run(["git", "-C", str(here), "describe", "--always", "--dirty"], capture_output=True,
                              text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() or None if done.returncode == 0 else None


def case_summary(data: dict, outcome: str) -> dict:
    """The summary of one saved case (:func:`rlc.experiments.storage.read_case`)."""
    attrs, m = data["attrs"], data["metrics"]
    worst = m["max_abs_e"].max(axis=1) if len(m["iteration"]) else np.zeros(0)
    u = m["max_abs_u"]

    def number(values: np.ndarray, index: int | None) -> float | None:
        if index is None or not len(values):
            return None
        value = float(values[index])
        return value if math.isfinite(value) else None

    return {
        "status": attrs["status"],
        "iterations": int(attrs["completed"]),
        "next_iteration": int(attrs["next_iteration"]),
        "final_error": number(worst, -1),
        "best_error": float(worst.min()) if len(worst) else None,
        "error_unit": attrs.get("epsilon_unit", ""),
        "max_abs_u_first": number(u, 0),
        "max_abs_u_last": number(u, -1),
        "input_unit": (attrs.get("input_units") or [""])[0],
        "run_time_s": float(attrs.get("run_time_s", 0.0)),
        "outcome": outcome,
    }


def run_status(statuses: list[str]) -> str:
    """``interrupted`` if a case was, else ``diverged`` if a case did, else ``complete``."""
    if "interrupted" in statuses:
        return "interrupted"
    return "diverged" if "diverged" in statuses else "complete"


def write_summary(folder: Path, *, start_utc: str, cases: dict[str, dict], revision: str | None,
                  interrupted: bool = False, command: list[str] | None = None) -> Path:
    """Write ``folder/summary.json`` (atomically); ``interrupted`` when Ctrl-C stopped the cases."""
    config = (folder / "config.toml").read_bytes()
    summary = {
        "rlc_version": __version__,
        "command": list(sys.argv if command is None else command),
        "start_utc": start_utc,
        "end_utc": utc_now(),
        "config_sha256": hashlib.sha256(config).hexdigest(),
        "source_revision": revision,
        "status": "interrupted" if interrupted else run_status([case["status"] for case in cases.values()]),
        "cases": cases,
    }
    path = folder / "summary.json"
    write_text(path, json.dumps(summary, indent=2) + "\n")
    return path


def read_summary(folder: Path) -> dict | None:
    """``folder/summary.json``, or None if the run did not end; :class:`RecordError` if it is unreadable."""
    path = folder / "summary.json"
    if not path.exists():
        return None
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise RecordError(f"{path}: unreadable ({error})") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("cases"), dict) or "status" not in summary:
        raise RecordError(f"{path}: not an rlc summary")
    return summary
