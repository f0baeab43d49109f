"""Saved results of one case: ``metrics.csv`` and ``trials.h5``, both written atomically.

``trials.h5`` layout (K kept iterations, N samples per period, n channels, m n states, p learned entries)::

    /                 attrs: rlc_version, case, mode, sample_period_s, period_s, n_samples, next_iteration,
                             completed, status, trajectory_fingerprint, layout
    /iteration        (K,)          int64   iteration index of each kept trial
    /time             (K, N+1)      s       sample times (absolute in repetitive mode)
    /x, /x_desired    (K, N+1, mn)  rad, rad/s   actual and desired state [q, q̇]
    /sigma            (K, N+1, n)   rad/s   sliding variable σ
    /u                (K, N, n)     N·m     input held over [t_k, t_k+1)
    /memory           (K, N, p)     learning memory v_i used in each kept trial
    /memory_final     (N, p)        memory after the last completed iteration (what --resume loads)
    /final_state      (mn,)         state at the end of the last completed iteration
    /gamma_true       (N, p)        the simulated plant's γ(t) at the samples (when known)
    /metrics/<name>   (I,) or (I, n)  per-iteration metrics, as in metrics.csv

Every dataset has a ``units`` attribute (ASCII: ``N*m``, ``rad/s``). MATLAB's ``h5read`` returns the arrays with the axes reversed
(``x`` as mn × (N+1) × K), as it does for any row-major HDF5 file.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from rlc import __version__
from rlc.atomic import atomic_path, write_text
from rlc.signals import Signals, ascii_unit
from rlc.sim.results import RunResult

def dataset_units(signals: Signals) -> dict[str, str]:
    """Units of each dataset of a plant with these signals (ASCII, so that every HDF5 reader, MATLAB's
    ``h5readatt`` included, shows them as written)."""
    state = _joined(signals.state_units())
    return {"iteration": "1", "time": "s", "x": state, "x_desired": state, "final_state": state,
            "sigma": _joined(signals.sigma_units()), "u": _joined(signals.input_units),
            "memory": "units of gamma", "memory_final": "units of gamma", "gamma_true": "units of gamma"}


def _joined(units: tuple[str, ...]) -> str:
    """The distinct units of a dataset's entries, in order, ASCII: ``rad, rad/s`` for ``[q1, q2, q̇1, q̇2]``."""
    return ", ".join(dict.fromkeys(ascii_unit(u) for u in units))


def metric_units(signals: Signals) -> dict[str, str]:
    """Units of each per-iteration metric (ASCII)."""
    return {"iteration": "1", "max_abs_e": _joined(signals.output_units),
            "rms_sigma": ascii_unit(signals.sigma_unit()), "max_abs_u": ascii_unit(signals.input_unit()),
            "E": "(units of gamma)^2*s", "dE": "(units of gamma)^2*s", "dE_bound": "(units of gamma)^2*s",
            "chattering": ascii_unit(signals.input_unit()) + "/s", "memory_rms": "units of gamma"}


def metrics_csv(result: RunResult) -> str:
    """``iteration,max_abs_e1..N,rms_sigma,max_abs_u[,E,dE,dE_bound],chattering,memory_rms`` as CSV text."""
    m = result.metrics
    n = m["max_abs_e"].shape[1] if m["max_abs_e"].ndim == 2 else 0
    header = ["iteration", *(f"max_abs_e{j + 1}" for j in range(n)), "rms_sigma", "max_abs_u"]
    has_truth = "E" in m
    if has_truth:
        header += ["E", "dE", "dE_bound"]
    header += ["chattering", "memory_rms"]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for i in range(result.iterations):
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
    """Attributes stored with a case."""

    case: str
    mode: str
    status: str
    period_s: float
    fingerprint: str
    signals: Signals
    epsilon: float
    run_time_s: float
    parameter_names: tuple[str, ...] = ()


def write_case(folder: str | Path, result: RunResult, meta: CaseMeta, *, gamma_true: np.ndarray | None) -> None:
    """Write ``metrics.csv`` and ``trials.h5`` of one case into ``folder`` (atomically, each)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_text(folder / "metrics.csv", metrics_csv(result))
    with atomic_path(folder / "trials.h5") as temporary, h5py.File(temporary, "w") as f:
        n_samples = result.reference.shape[0] - 1
        f.attrs.update(
            rlc_version=__version__, case=meta.case, mode=meta.mode, status=meta.status,
            sample_period_s=result.sample_period, period_s=meta.period_s, n_samples=n_samples,
            completed=result.iterations,
            next_iteration=int(result.metrics["iteration"][-1]) + 1 if result.iterations else _first(result),
            trajectory_fingerprint=meta.fingerprint, layout="see rlc.experiments.storage",
            n_channels=meta.signals.n_channels, order=meta.signals.order, epsilon=meta.epsilon,
            epsilon_unit=meta.signals.error_unit(), run_time_s=meta.run_time_s,
            output_names=list(meta.signals.outputs), output_units=list(meta.signals.output_units),
            input_names=list(meta.signals.inputs), input_units=list(meta.signals.input_units),
            parameter_names=list(meta.parameter_names),
        )
        nx, n = result.final_state.size, meta.signals.n_channels
        units = dataset_units(meta.signals)
        signals = {
            "iteration": np.array(result.kept, dtype=np.int64),
            "time": _stack([t.time for t in result.trials], (0, n_samples + 1)),
            "x": _stack([t.x for t in result.trials], (0, n_samples + 1, nx)),
            "x_desired": _stack([t.x_desired for t in result.trials], (0, n_samples + 1, nx)),
            "sigma": _stack([t.sigma for t in result.trials], (0, n_samples + 1, n)),
            "u": _stack([t.u for t in result.trials], (0, n_samples, n)),
            "memory": _stack([t.memory for t in result.trials], (0, *result.memory.shape)),
            "memory_final": result.memory,
            "final_state": result.final_state,
        }
        if gamma_true is not None:
            signals["gamma_true"] = gamma_true
        for name, data in signals.items():
            chunks = (1, *data.shape[1:]) if data.ndim == 3 and data.shape[0] else None
            dataset = f.create_dataset(name, data=data, chunks=chunks)
            dataset.attrs["units"] = units[name]
        group = f.create_group("metrics")
        metrics = metric_units(meta.signals)
        for name, values in result.metrics.items():
            group.create_dataset(name, data=values).attrs["units"] = metrics[name]


def _first(result: RunResult) -> int:
    return result.kept[0] if result.kept else 0


def _stack(arrays: list[np.ndarray], empty_shape: tuple[int, ...]) -> np.ndarray:
    return np.stack(arrays) if arrays else np.zeros(empty_shape)


def read_case(path: str | Path) -> dict[str, object]:
    """Read ``trials.h5``: every dataset as an array, ``metrics`` as a dict, ``attrs`` as a dict."""
    with h5py.File(path, "r") as f:
        out: dict[str, object] = {name: f[name][()] for name in f if isinstance(f[name], h5py.Dataset)}
        out["metrics"] = {name: f["metrics"][name][()] for name in f["metrics"]}
        out["attrs"] = {key: _attribute(value) for key, value in f.attrs.items()}
    return out


def _attribute(value: object) -> object:
    """An HDF5 attribute as a Python value: scalars as scalars, string arrays as lists of str."""
    if isinstance(value, np.ndarray):
        return [v.decode() if isinstance(v, bytes) else str(v) for v in value.tolist()] if value.dtype.kind in "OSU" \
            else value.tolist()
    return value.item() if hasattr(value, "item") else value
