"""Desired trajectories with analytic derivatives, and their classification (paper §2.2).

Categories (for a system of order m, state ``x̄_d = [x_d, ẋ_d, ..., x_d^{(m-1)}]``):

* **I** — defined on ``[0, T_f]`` with derivatives up to order m available there (eq. 3).
* **II** — category I plus the alignment condition ``x̄_d(0) = x̄_d(T_f)`` (eq. 4).
* **III** — periodic with period ``T_f`` on ``[0, ∞)`` and at least ``C^m`` (m-th derivative continuous).

Reset mode (Theorem 1) needs category I, alignment mode (Theorem 2) category II and repetitive mode
(Theorem 3) category III; :func:`require_category` refuses a trajectory that does not fit, naming the
condition that fails.
"""

from __future__ import annotations

import abc
import hashlib
from dataclasses import dataclass, field

import numpy as np

from rlc.errors import InvalidParameterError, ShapeError, TrajectoryCategoryError
from rlc.memo import by_value
from rlc.validation import finite_array, positive_scalar

MODE_CATEGORY = {"reset": 1, "align": 2, "repetitive": 3}
"""Category each run mode needs (Theorems 1, 2 and 3)."""


class Trajectory(abc.ABC):
    """A desired joint-space (or output) trajectory ``x_d(t)`` of ``n`` channels.

    Subclasses implement :meth:`derivatives`. ``duration`` is the task period ``T_f`` in seconds.
    """

    n_channels: int
    duration: float

    @abc.abstractmethod
    def derivatives(self, t: np.ndarray, order: int) -> np.ndarray:
        """Derivatives ``0..order`` of the trajectory.

        Parameters
        ----------
        t : ndarray, shape (T,)
            Times in seconds (any value in ``[0, ∞)``).
        order : int
            Highest derivative wanted.

        Returns
        -------
        ndarray, shape (order + 1, T, n)
            ``out[j]`` is the j-th time derivative, in rad/s^j (or the channel's unit per s^j).
        """


def _sine_cubed_derivatives(s: np.ndarray, c: np.ndarray, w: float, order: int) -> list[np.ndarray]:
    """Derivatives 0..order (≤ 4) of ``sin³(w t)`` from ``s = sin(w t)``, ``c = cos(w t)``."""
    terms = [
        s**3,
        3.0 * w * s**2 * c,
        w**2 * (6.0 * s - 9.0 * s**3),
        w**3 * c * (6.0 - 27.0 * s**2),
        w**4 * (81.0 * s**3 - 60.0 * s),
    ]
    if order >= len(terms):
        raise InvalidParameterError(f"sin³ trajectory provides derivatives up to order 4, asked for {order}")
    return terms[: order + 1]


@dataclass(frozen=True)
class SineCubedTrajectory(Trajectory):
    """The paper's profile ``x_d,j(t) = amplitude_j · sin³(π t / T_f) + offset_j`` (Section 6).

    Parameters
    ----------
    amplitude : tuple of float
        ``θ0`` per channel, rad (paper: 10° for both joints).
    offset : tuple of float
        Constant offset per channel, rad (paper: ``(−π/2, 0)``).
    duration : float
        ``T_f`` in seconds.
    periodic_extension : bool
        If False (default), the literal formula for all ``t`` — it has period ``2 T_f`` (sin³ changes sign),
        so it is category II but not III. If True, the profile on ``[0, T_f]`` repeated with period ``T_f``
        (``θ0 |sin(π t/T_f)|³``), which is ``C²`` and category III for a second-order system.
    """

    amplitude: tuple[float, ...]
    offset: tuple[float, ...]
    duration: float = 1.0
    periodic_extension: bool = False
    n_channels: int = field(init=False)

    def __post_init__(self) -> None:
        amplitude = finite_array("amplitude", self.amplitude, shape=(None,))
        offset = finite_array("offset", self.offset, shape=(amplitude.shape[0],))
        object.__setattr__(self, "amplitude", tuple(amplitude))
        object.__setattr__(self, "offset", tuple(offset))
        object.__setattr__(self, "duration", positive_scalar("duration", self.duration))
        object.__setattr__(self, "n_channels", amplitude.shape[0])

    @classmethod
    def paper(cls, *, periodic_extension: bool = False) -> "SineCubedTrajectory":
        """The Section 6 trajectory: θ0 = 10°, T_f = 1 s, offsets (−π/2, 0)."""
        theta0 = np.deg2rad(10.0)
        return cls((theta0, theta0), (-np.pi / 2.0, 0.0), 1.0, periodic_extension)

    def derivatives(self, t: np.ndarray, order: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.periodic_extension:
            t = np.mod(t, self.duration)
        w = np.pi / self.duration
        terms = _sine_cubed_derivatives(np.sin(w * t), np.cos(w * t), w, order)
        amplitude = np.asarray(self.amplitude)
        out = np.stack([term[:, None] * amplitude[None, :] for term in terms])
        out[0] += np.asarray(self.offset)[None, :]
        return out


@dataclass(frozen=True)
class FourierTrajectory(Trajectory):
    """A smooth periodic trajectory ``x_d,j(t) = offset_j + Σ_k a_jk cos(k ω t) + b_jk sin(k ω t)``.

    ``ω = 2π / T_f``, ``k = 1..K``. Infinitely differentiable and periodic: category III.

    Parameters
    ----------
    cosine, sine : tuple of tuple of float
        Coefficient arrays of shape ``(n, K)``, rad.
    offset : tuple of float
        Shape ``(n,)``, rad.
    duration : float
        Period ``T_f`` in seconds.
    """

    cosine: tuple[tuple[float, ...], ...]
    sine: tuple[tuple[float, ...], ...]
    offset: tuple[float, ...]
    duration: float = 1.0
    n_channels: int = field(init=False)

    def __post_init__(self) -> None:
        cosine = finite_array("cosine", self.cosine, shape=(None, None))
        sine = finite_array("sine", self.sine, shape=cosine.shape)
        offset = finite_array("offset", self.offset, shape=(cosine.shape[0],))
        object.__setattr__(self, "cosine", tuple(map(tuple, cosine)))
        object.__setattr__(self, "sine", tuple(map(tuple, sine)))
        object.__setattr__(self, "offset", tuple(offset))
        object.__setattr__(self, "duration", positive_scalar("duration", self.duration))
        object.__setattr__(self, "n_channels", cosine.shape[0])

    def derivatives(self, t: np.ndarray, order: int) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        cosine, sine = np.asarray(self.cosine), np.asarray(self.sine)
        k = np.arange(1, cosine.shape[1] + 1, dtype=float)
        w = 2.0 * np.pi / self.duration * k  # (K,)
        phase = t[:, None] * w[None, :]  # (T, K)
        out = np.empty((order + 1, t.shape[0], cosine.shape[0]))
        for j in range(order + 1):
            # d^j/dt^j cos(wt) = w^j cos(wt + jπ/2), same for sin.
            cos_j = np.cos(phase + j * np.pi / 2.0) * w**j
            sin_j = np.sin(phase + j * np.pi / 2.0) * w**j
            out[j] = cos_j @ cosine.T + sin_j @ sine.T
        out[0] += np.asarray(self.offset)[None, :]
        return out


@dataclass(frozen=True)
class TrajectoryClass:
    """Result of :func:`classify`.

    Attributes
    ----------
    category : int
        Highest category satisfied (1, 2 or 3), or 0 if not even category I.
    reasons : dict of int to str
        For every category *not* satisfied, the condition that fails.
    """

    category: int
    reasons: dict[int, str]

    def satisfies(self, category: int) -> bool:
        """True if the trajectory is of category ``category`` (III implies II implies I)."""
        return self.category >= category


def _scale(values: np.ndarray) -> np.ndarray:
    """Per-channel magnitude used to make tolerances relative, shape (n,)."""
    return 1.0 + np.max(np.abs(values), axis=0)


def classify(trajectory: Trajectory, *, order: int, samples: int = 512, rtol: float = 1e-8) -> TrajectoryClass:
    """Classify a trajectory as category I, II or III (paper §2.2) for a system of order ``order``.

    Parameters
    ----------
    trajectory : Trajectory
    order : int
        System order m (2 for a manipulator): derivatives up to m must exist, ``x̄_d`` holds orders 0..m-1.
    samples : int
        Grid points per period used by the numerical checks.
    rtol : float
        Relative tolerance of the equality checks (relative to 1 + the derivative's magnitude).
    """
    period = trajectory.duration
    grid = np.linspace(0.0, period, samples + 1)
    values = trajectory.derivatives(grid, order)  # (m+1, T, n)
    reasons: dict[int, str] = {}
    if not np.all(np.isfinite(values)):
        reasons[1] = f"derivatives up to order {order} are not finite on [0, T_f]"
        return TrajectoryClass(0, {1: reasons[1], 2: reasons[1], 3: reasons[1]})

    category = 1
    ends = trajectory.derivatives(np.array([0.0, period]), order - 1)  # (m, 2, n)
    for j in range(order):
        scale = _scale(values[j])
        gap = np.abs(ends[j, 0] - ends[j, 1]) / scale
        if np.any(gap > rtol):
            channel = int(np.argmax(gap)) + 1
            name = "x_d" if j == 0 else "x_d" + "'" * j
            reasons[2] = (
                f"alignment fails: {name}(0) != {name}(T_f) for channel {channel} "
                f"({ends[j, 0, channel - 1]:.6g} vs {ends[j, 1, channel - 1]:.6g})"
            )
            break
    else:
        category = 2

    shifted = trajectory.derivatives(grid + period, order)
    periodic_gap = np.max(np.abs(shifted - values), axis=1) / np.stack([_scale(v) for v in values])  # (m+1, n)
    h = 1e-7 * period
    across = trajectory.derivatives(np.array([period - h, period + h]), order)
    jump = np.abs(across[:, 0] - across[:, 1]) / np.stack([_scale(v) for v in values])
    if np.any(periodic_gap > 1e-6):
        j = int(np.argmax(np.any(periodic_gap > 1e-6, axis=1)))
        channel = int(np.argmax(periodic_gap[j]))
        reasons[3] = (
            f"not periodic with period T_f = {period:g} s: derivative {j} of channel {channel + 1} differs between "
            f"t and t + T_f (for example the literal sin³(πt/T_f) has period 2 T_f; use its periodic extension)"
        )
    elif np.any(jump > 1e-4):
        j = int(np.argmax(np.any(jump > 1e-4, axis=1)))
        channel = int(np.argmax(jump[j]))
        reasons[3] = (
            f"periodic but not C^{order}: derivative {j} of channel {channel + 1} jumps at t = T_f "
            f"(category III needs the {order}-th derivative continuous)"
        )
    elif category == 2:
        category = 3
    else:
        reasons[3] = reasons[2]
    return TrajectoryClass(category, reasons)


def require_category(trajectory: Trajectory, *, mode: str, order: int) -> TrajectoryClass:
    """Raise :class:`TrajectoryCategoryError` unless ``trajectory`` fits ``mode``.

    Parameters
    ----------
    mode : {"reset", "align", "repetitive"}
    order : int
        System order m.
    """
    if mode not in MODE_CATEGORY:
        raise InvalidParameterError(f"unknown mode {mode!r}; choose one of {sorted(MODE_CATEGORY)}")
    needed = MODE_CATEGORY[mode]
    result = _cached_classify(trajectory, order)
    if not result.satisfies(needed):
        roman = {1: "I", 2: "II", 3: "III"}[needed]
        raise TrajectoryCategoryError(
            f"mode {mode!r} needs a category {roman} trajectory: {result.reasons[needed]}"
        )
    return result


@by_value(maxsize=64)
def _cached_classify(trajectory: Trajectory, order: int) -> TrajectoryClass:
    """:func:`classify` once per (trajectory, order) for trajectories that are values (frozen dataclasses)."""
    return classify(trajectory, order=order)


def reference_samples(trajectory: Trajectory, times: np.ndarray, order: int) -> np.ndarray:
    """``[x̄_d, x_d^{(m)}]`` at ``times``: the controller's reference, shape (T, (m + 1) n)."""
    return np.ascontiguousarray(np.concatenate(list(trajectory.derivatives(times, order)), axis=-1))


def fingerprint(reference: np.ndarray, sample_period: float, n_learned: int) -> str:
    """Hash of one period's reference samples, the sampling period and the memory width: a learning memory
    continues only a task with the same fingerprint."""
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(np.round(reference, 12)).tobytes())
    digest.update(np.array([sample_period, n_learned], dtype=float).tobytes())
    return digest.hexdigest()[:16]


def check_channels(trajectory: Trajectory, n_channels: int) -> None:
    """Raise :class:`ShapeError` unless the trajectory has ``n_channels`` channels."""
    if trajectory.n_channels != n_channels:
        raise ShapeError(f"trajectory has {trajectory.n_channels} channels, the plant has {n_channels}")
