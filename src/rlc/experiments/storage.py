"""Saved results of one case: ``metrics.csv`` and ``trials.h5``, each written whole or not at all.

``trials.h5`` layout ``rlc-case-2`` (K kept iterations, N samples per period, n channels, m n states, p learned
entries; what does not change from iteration to iteration is stored once)::

    /                 attrs: rlc_version, layout, case, mode, status, controller, sample_period_s, period_s,
                             n_samples, completed, first_iteration, next_iteration, planned_iterations,
                             trajectory_fingerprint, epsilon, epsilon_unit, run_time_s, output/input names and
                             units, parameter_names, memory_learns_gamma, case_config (JSON)
    /iteration        (K,)          int64   iteration index of each kept trial
    /period_start     (K,)          s       start time of each kept trial (absolute in repetitive mode)
    /sample_times     (N+1,)        s       sample times within a period
    /reference        (N+1, (m+1)n)         the period's reference [x̄_d, x_d^(m)] (x_desired is its first m n columns)
    /x                (K, N+1, mn)  rad, rad/s   actual state [q, q̇]
    /sigma            (K, N+1, n)   rad/s   sliding variable σ
    /u                (K, N, n)     N·m     input held over [t_k, t_k+1)
    /memory           (K, ...)      the law's memory used in each kept trial ((N, p) for RLC)
    /memory_final     (...)         memory after the last completed iteration (what --resume loads)
    /final_state      (mn,)         state at the end of the last completed iteration
    /gamma_true       (N, p)        the simulated plant's γ(t) at the samples (when known)
    /metrics/<name>   (I,) or (I, n)  per-iteration metrics of every iteration of the case's history

γ(t) is compressed (gzip level 1 with byte shuffling, which any HDF5 reader, MATLAB's included, reads
transparently); the rest shrinks too little to pay for it. Every dataset has a ``units`` attribute (ASCII: ``N*m``, ``rad/s``). MATLAB's
``h5read`` returns the arrays with the axes reversed (``x`` as mn × (N+1) × K), as it does for any row-major
HDF5 file. The file is assembled in memory and written with one ordinary write, so a full disk is an
``OSError`` naming the file, never a crash inside the HDF5 library.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import io
import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from rlc import __version__
from rlc.atomic import write_bytes, write_text
from rlc.errors import RecordError
from rlc.signals import Signals, ascii_unit
from rlc.sim.results import RunResult

LAYOUT = "rlc-case-2"
COMPRESSED = ("gamma_true",)
"""The datasets compressed: where it pays. γ(t) shrinks 2.8× for 2 ms; the signals x, σ, u and the learned
memories shrink by only 10–25 % for 5–20 times their writing time, so they are stored plain."""
PER_TRIAL = ("x", "sigma", "u", "memory")
"""Datasets with one entry per kept trial (besides ``iteration`` and ``period_start``)."""
REQUIRED_ATTRS = ("case", "mode", "status", "sample_period_s", "n_samples", "completed", "next_iteration",
                  "trajectory_fingerprint", "epsilon", "output_names", "output_units", "input_names", "input_units")
REQUIRED = ("iteration", "period_start", "sample_times", "reference", *PER_TRIAL, "memory_final", "final_state")


def dataset_units(signals: Signals) -> dict[str, str]:
    """Units of each dataset of a plant with these signals (ASCII, so that every HDF5 reader, MATLAB's
    ``h5readatt`` included, shows them as written)."""
    state = _joined(signals.state_units())
    return {"iteration": "1", "period_start": "s", "sample_times": "s", "reference": state + " and d^m/dt^m",
            "x": state, "final_state": state, "sigma": _joined(signals.sigma_units()),
            "u": _joined(signals.input_units), "memory": "units of gamma", "memory_final": "units of gamma",
            "gamma_true": "units of gamma"}


def _joined(units: tuple[str, ...]) -> str:
    """The distinct units of a dataset's entries, in order, ASCII: ``rad, rad/s`` for ``[q1, q2, q̇1, q̇2]``."""
    return ", ".join(dict.fromkeys(ascii_unit(u) for u in units))


def metric_units(signals: Signals) -> dict[str, str]:
    """Units of each per-iteration metric (ASCII)."""
    return {"iteration": "1", "max_abs_e": _joined(signals.output_units),
            "rms_sigma": ascii_unit(signals.sigma_unit()), "max_abs_u": ascii_unit(signals.input_unit()),
            "E": "(units of gamma)^2*s", "dE": "(units of gamma)^2*s", "dE_bound": "(units of gamma)^2*s",
            "chattering": ascii_unit(signals.input_unit()) + "/s", "memory_rms": "units of gamma"}


def metrics_csv(metrics: dict[str, np.ndarray]) -> str:
    """``iteration,max_abs_e1..N,rms_sigma,max_abs_u[,E,dE,dE_bound],chattering,memory_rms`` as CSV text."""
    m = metrics
    count = len(m["iteration"]) if "iteration" in m else 0
    n = m["max_abs_e"].shape[1] if count and m["max_abs_e"].ndim == 2 else 0
    header = ["iteration", *(f"max_abs_e{j + 1}" for j in range(n)), "rms_sigma", "max_abs_u"]
    has_truth = "E" in m
    if has_truth:
        header += ["E", "dE", "dE_bound"]
    header += ["chattering", "memory_rms"]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for i in range(count):
        row = [int(m["iteration"][i]), *(repr(float(v)) for v in m["max_abs_e"][i]),
               repr(float(m["rms_sigma"][i])), repr(float(m["max_abs_u"][i]))]
        if has_truth:
            row += [repr(float(m[key][i])) for key in ("E", "dE", "dE_bound")]
        row += [repr(float(m["chattering"][i])), repr(float(m["memory_rms"][i]))]
        writer.writerow(row)
    return buffer.getvalue()


def read_metrics(path: str | Path) -> dict[str, np.ndarray]:
    """Read ``metrics.csv`` back: ``max_abs_e`` as (I, n), the other columns as (I,)."""
    with open(path, newline="", encoding="utf-8") as stream:
        rows = list(csv.DictReader(stream))
    if not rows:
        return {}
    columns = rows[0].keys()
    error_columns = sorted((c for c in columns if c.startswith("max_abs_e")), key=lambda c: int(c[9:]))
    out = {"max_abs_e": np.array([[float(r[c]) for c in error_columns] for r in rows])}
    for c in columns:
        if c not in error_columns:
            out[c] = np.array([float(r[c]) for r in rows])
    out["iteration"] = out["iteration"].astype(int)
    return out


@dataclass(frozen=True)
class CaseMeta:
    """Attributes stored with a case.

    Attributes
    ----------
    case, mode, status : str
        Case name, run mode and ``completed`` / ``diverged`` / ``interrupted``.
    period_s : float
        ``T_f``, s.
    fingerprint : str
        Of the trajectory, sampling and memory width (:func:`rlc.trajectory.fingerprint`).
    signals : Signals
        Names and units of the plant's channels.
    epsilon : float
        The case's accuracy ε, in the output's unit.
    run_time_s : float
        Simulation time of this run of the case, s (added to the saved history's on resume).
    parameter_names : tuple of str
        A name per entry of γ (empty when the memory is not a learned γ(t)).
    learns_gamma : bool
        Whether the memory has the partition's shape (N, p): a learned ``v(t)`` to compare with γ.
    first_iteration : int
        Index of the first iteration of this run (the record's next iteration if none completed).
    planned_iterations : int
        The iteration index this run aims at: ``next_iteration`` once it has completed.
    controller : str
        The law's kind (``rlc``, ``ilc``, ...).
    case_config : str
        The case's resolved config as JSON (what ``--resume`` compares against).
    """

    case: str
    mode: str
    status: str
    period_s: float
    fingerprint: str
    signals: Signals
    epsilon: float
    run_time_s: float
    parameter_names: tuple[str, ...] = ()
    learns_gamma: bool = False
    first_iteration: int = 0
    planned_iterations: int = 0
    controller: str = ""
    case_config: str = "{}"


def trial_arrays(result: RunResult, n_samples: int) -> dict[str, np.ndarray]:
    """The kept trials and the metrics of ``result`` as arrays (what a record stores per trial and iteration)."""
    nx = result.final_state.size
    n = result.reference.shape[1] - nx  # the reference holds x̄_d (m n) and x_d^(m) (n)
    memory_shape = tuple(np.shape(result.memory))
    sample_times = np.arange(n_samples + 1) * result.sample_period
    return {
        "iteration": np.array(result.kept, dtype=np.int64),
        "period_start": np.array([t.time[0] for t in result.trials], dtype=float),
        "x": _stack([t.x for t in result.trials], (0, n_samples + 1, nx)),
        "sigma": _stack([t.sigma for t in result.trials], (0, n_samples + 1, n)),
        "u": _stack([t.u for t in result.trials], (0, n_samples, n)),
        "memory": _stack([t.memory for t in result.trials], (0, *memory_shape)),
        "sample_times": sample_times,
        "metrics": dict(result.metrics),
    }


def _stack(arrays: list[np.ndarray], empty_shape: tuple[int, ...]) -> np.ndarray:
    return np.stack(arrays) if arrays else np.zeros(empty_shape)


def merged(history: dict[str, object] | None, new: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``new`` (from :func:`trial_arrays`) appended to a saved record's trials and metrics (``history``)."""
    if history is None:
        return new
    out = dict(new)
    for name in ("iteration", "period_start", *PER_TRIAL):
        out[name] = np.concatenate([np.asarray(history[name]), new[name]], axis=0)
    old, fresh = history["metrics"], new["metrics"]
    if not fresh:
        out["metrics"] = dict(old)
    elif not old:
        out["metrics"] = dict(fresh)
    else:
        out["metrics"] = {key: np.concatenate([old[key], fresh[key]], axis=0) for key in fresh if key in old}
    return out


def write_case(folder: str | Path, result: RunResult, meta: CaseMeta, *, gamma_true: np.ndarray | None,
               history: dict[str, object] | None = None) -> None:
    """Write ``metrics.csv`` and ``trials.h5`` of one case into ``folder`` (each whole or not at all).

    ``history`` is the saved record this run continues (:func:`read_case`): its iterations are kept and the
    new ones appended, so the record always holds the case's whole history.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    n_samples = result.reference.shape[0] - 1
    arrays = merged(history, trial_arrays(result, n_samples))
    metrics = arrays["metrics"]
    completed = len(metrics.get("iteration", ()))
    previous = history["attrs"] if history is not None else {}
    first = int(previous.get("first_iteration", meta.first_iteration)) if history is not None else meta.first_iteration
    next_iteration = meta.first_iteration + result.iterations
    attrs = dict(
        rlc_version=__version__, layout=LAYOUT, case=meta.case, mode=meta.mode, status=meta.status,
        controller=meta.controller, sample_period_s=result.sample_period, period_s=meta.period_s,
        n_samples=n_samples, completed=completed, first_iteration=first, next_iteration=next_iteration,
        planned_iterations=meta.planned_iterations, trajectory_fingerprint=meta.fingerprint,
        n_channels=meta.signals.n_channels, order=meta.signals.order, epsilon=meta.epsilon,
        epsilon_unit=meta.signals.error_unit(),
        run_time_s=meta.run_time_s + float(previous.get("run_time_s", 0.0)),
        output_names=list(meta.signals.outputs), output_units=list(meta.signals.output_units),
        input_names=list(meta.signals.inputs), input_units=list(meta.signals.input_units),
        parameter_names=list(meta.parameter_names), memory_learns_gamma=meta.learns_gamma,
        case_config=meta.case_config,
    )
    datasets = {name: arrays[name] for name in ("iteration", "period_start", "sample_times", *PER_TRIAL)}
    datasets.update(reference=result.reference, memory_final=result.memory, final_state=result.final_state)
    if gamma_true is not None:
        datasets["gamma_true"] = gamma_true
    image = hdf5_image(attrs, datasets, metrics, dataset_units(meta.signals), metric_units(meta.signals))
    write_text(folder / "metrics.csv", metrics_csv(metrics))
    write_bytes(folder / "trials.h5", image)


def hdf5_image(attrs: dict, datasets: dict[str, np.ndarray], metrics: dict[str, np.ndarray],
               units: dict[str, str], metric_unit: dict[str, str]) -> bytes:
    """The bytes of an HDF5 file with these root attributes, datasets and ``/metrics`` group (built in memory)."""
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        f.attrs.update(attrs)
        for name, data in datasets.items():
            data = np.asarray(data)
            options = {}
            if name in COMPRESSED and data.size and data.ndim:
                chunks = (1, *data.shape[1:]) if data.ndim == 3 else True
                options = {"chunks": chunks, "compression": "gzip", "compression_opts": 1, "shuffle": True}
            f.create_dataset(name, data=data, **options).attrs["units"] = units.get(name, "")
        group = f.create_group("metrics")
        for name, values in metrics.items():
            group.create_dataset(name, data=values).attrs["units"] = metric_unit.get(name, "")
    return buffer.getvalue()


LIGHT = ("iteration", "metrics", "attrs")
"""What :func:`read_case` returns with ``signals=False``."""
_REMEMBERED: dict[tuple, dict[str, object]] = {}
_REMEMBERING = {"on": False}


def remember_records(on: bool) -> None:
    """While on, :func:`read_case` reads the ``signals=False`` part of each record once: for a process or a stretch
    of work that reads the same records again (a figure worker, which serves one run; the end of a run, whose
    records are all written). A record is known by its path and its file's identity (inode, size, modification
    time), so one replaced or changed since is read anew. Turning it off forgets them."""
    _REMEMBERING["on"] = on
    _REMEMBERED.clear()


@contextlib.contextmanager
def records_remembered() -> Iterator[None]:
    """:func:`remember_records` on for the block, and as it was after it."""
    already = _REMEMBERING["on"]
    if not already:
        remember_records(True)
    try:
        yield
    finally:
        if not already:
            remember_records(False)


def read_case(path: str | Path, *, signals: bool = True) -> dict[str, object]:
    """Read ``trials.h5``: every dataset as an array, ``metrics`` as a dict, ``attrs`` as a dict, and the
    per-trial ``time`` (K, N+1) and ``x_desired`` (K, N+1, m n) rebuilt from what is stored once. With
    ``signals=False`` only ``attrs``, ``metrics`` and ``iteration`` (what a report or a summary needs).

    Raises
    ------
    RecordError
        If the file is missing, is not an HDF5 file, is truncated or misses what rlc writes, naming the file.

    Notes
    -----
    While :func:`remember_records` is on, the ``signals=False`` part of a record read before is not read again
    (a copy is returned: changing it changes nothing remembered).
    """
    if not _REMEMBERING["on"]:
        return _read_case(path, signals=signals)
    try:
        found = os.stat(path)
    except OSError:
        return _read_case(path, signals=signals)  # says what is wrong with the path
    key = (str(Path(path)), found.st_ino, found.st_size, found.st_mtime_ns)
    if not signals and key in _REMEMBERED:
        return copy.deepcopy(_REMEMBERED[key])
    data = _read_case(path, signals=signals)
    _REMEMBERED[key] = copy.deepcopy({name: data[name] for name in LIGHT})
    return data


def _read_case(path: str | Path, *, signals: bool = True) -> dict[str, object]:
    """The record itself, read from the file."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            present = set(f)
            names = present if signals else present & {"iteration"}  # opening each object costs: only these
            out: dict[str, object] = {name: f[name][()] for name in names if isinstance(f[name], h5py.Dataset)}
            metrics = f.get("metrics")
            out["metrics"] = {name: metrics[name][()] for name in metrics} if isinstance(metrics, h5py.Group) else None
            out["attrs"] = {key: _attribute(value) for key, value in f.attrs.items()}
    except FileNotFoundError:
        raise RecordError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordError(f"{path}: is a folder, not a trials.h5 file") from None
    except (OSError, KeyError, ValueError, RuntimeError) as error:
        raise RecordError(f"{path}: not a readable rlc record ({_reason(error)})") from None
    _check_record(path, out, present, signals=signals)
    attrs = out["attrs"]
    if not out["metrics"]:
        out["metrics"] = _empty_metrics(int(attrs.get("n_channels", 0)))
    if signals:
        nx = out["x"].shape[2]
        desired = out["reference"][:, :nx]
        out["time"] = out["period_start"][:, None] + out["sample_times"][None, :]
        out["x_desired"] = np.broadcast_to(desired, (len(out["iteration"]), *desired.shape))
    return out


def _reason(error: Exception) -> str:
    text = str(error).strip() or type(error).__name__
    return text.splitlines()[0][:200]


def _check_record(path: Path, data: dict[str, object], present: set[str], *, signals: bool) -> None:
    """Raise :class:`RecordError` unless ``data`` holds a complete, consistent record."""
    attrs = data["attrs"]
    if attrs.get("layout") != LAYOUT:
        raise RecordError(f"{path}: not an rlc {LAYOUT} record (layout {attrs.get('layout')!r}); "
                          "it was written by another program or an older rlc")
    missing = [name for name in REQUIRED_ATTRS if name not in attrs] + [name for name in REQUIRED if name not in present]
    if missing or data["metrics"] is None:
        raise RecordError(f"{path}: incomplete rlc record (missing {', '.join(missing) or 'metrics'})")
    lengths = {name: len(values) for name, values in data["metrics"].items()}
    if len(set(lengths.values())) > 1 or (lengths and next(iter(lengths.values())) != int(attrs["completed"])):
        raise RecordError(f"{path}: inconsistent record: metric lengths {lengths} for {attrs['completed']} "
                          "completed iterations")
    if not signals:
        return
    kept = len(data["iteration"])
    for name in ("period_start", *PER_TRIAL):
        if np.shape(data[name])[:1] != (kept,):
            raise RecordError(f"{path}: inconsistent record: {name} has {np.shape(data[name])[:1]} trials, "
                              f"iteration has {kept}")
    n_samples = int(attrs["n_samples"])
    if np.shape(data["reference"])[0] != n_samples + 1 or np.shape(data["x"])[1:2] != (n_samples + 1,):
        raise RecordError(f"{path}: inconsistent record: sample counts differ from n_samples = {n_samples}")


def _empty_metrics(n: int) -> dict[str, np.ndarray]:
    return {"iteration": np.zeros(0, dtype=np.int64), "max_abs_e": np.zeros((0, n)), "rms_sigma": np.zeros(0),
            "max_abs_u": np.zeros(0), "chattering": np.zeros(0), "memory_rms": np.zeros(0)}


def case_config_of(data: dict[str, object]) -> dict:
    """The resolved case config saved with a record (``{}`` if none)."""
    try:
        return json.loads(str(data["attrs"].get("case_config", "{}")))
    except json.JSONDecodeError:
        return {}


def _attribute(value: object) -> object:
    """An HDF5 attribute as a Python value: scalars as scalars, string arrays as lists of str."""
    if isinstance(value, np.ndarray):
        return [v.decode() if isinstance(v, bytes) else str(v) for v in value.tolist()] if value.dtype.kind in "OSU" \
            else value.tolist()
    if isinstance(value, bytes):
        return value.decode()
    return value.item() if hasattr(value, "item") else value
