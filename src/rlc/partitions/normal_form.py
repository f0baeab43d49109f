"""Partition of the normal form (22) from what the designer knows: eqs. (24)–(28).

The designer gives the known functions ``ξ_i(x̄, t)`` of ``h_i = θ_i(t)ᵀ ξ_i`` (Assumption 2), the known
functions ``η_ij(z, t)`` of ``(B⁻¹)_ij = φ_ij(t)ᵀ η_ij`` (Assumption 4), a Lipschitz constant ``l_f`` of f
(Assumption 1), bounds ``d_min ≤ d ≤ d_max`` (Assumption 3), ``λ_min`` and ``λ_l,max`` (Assumption 4).
rlc assembles, with ``π = −Σ_{j<m} c_j x_{j+1}`` and ``κ = Σ_j c_j x_d^{(j)} − f(x̄_d)``:

* ``A = diag(ζ_1ᵀ, ..., ζ_nᵀ)``, ``ζ_i = [η_i1 .. η_in ⋮ η_i1 π_1 .. η_in π_n ⋮ η_i1 ξ_1^1 .. η_in ξ_n^{l_n}]`` (25);
* ``γ_i = [φ_i1 κ_1 .. φ_in κ_n ⋮ φ_i1 .. φ_in ⋮ −φ_i1 θ_1^1 .. −φ_in θ_n^{l_n}]`` — the minus sign because h
  enters eq. (24) as ``−B⁻¹ h`` (the paper prints ``+φθ``);
* ``l_g = λ_min⁻¹ (l_f ‖x̄_d − x̄‖ + l_d)``, ``l_d = ‖max(|d_min|, |d_max|)‖`` (26);
* ``ρ_BB = λ_min⁻² Σ_l λ_l,max |ż_l|`` with ``ż = [x_2, ..., x_m]`` (28).

Designer functions: ``xi(x, t) -> (Σ l_i,)`` (channel 1's entries first) and ``eta(x, t) -> (Σ l_ij,)``
(row-major over (i, j)); sizes in ``xi_sizes`` (n,) and ``eta_sizes`` (n, n).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from rlc.errors import InvalidParameterError, ShapeError
from rlc.jit import nb
from rlc.kernels import is_compiled, source_fingerprint, specialise
from rlc.partitions.base import Partition
from rlc.surface import SlidingSurface
from rlc.validation import finite_array, nonnegative_scalar, positive_scalar

class NormalFormPartitionParams(NamedTuple):
    """Kernel parameters of a normal-form partition.

    Attributes
    ----------
    coefficients : ndarray, shape (m − 1,)
        ``c_1 .. c_{m−1}`` of σ.
    xi_sizes : ndarray, shape (n,), int64
        ``l_i``.
    eta_sizes : ndarray, shape (n n,), int64
        ``l_ij``, row-major.
    lambda_min, lipschitz, l_d : float
        ``λ_min``, ``l_f`` and the bound of ``‖d‖`` (eq. 26).
    lambda_max : ndarray, shape ((m − 1) n,)
        ``λ_l,max`` (eq. 28).
    """

    coefficients: np.ndarray
    xi_sizes: np.ndarray
    eta_sizes: np.ndarray
    lambda_min: float
    lipschitz: float
    l_d: float
    lambda_max: np.ndarray


def _normal_form_regressor(t, x, params, a):  # pragma: no cover - compiled per system
    """``A(x̄, t)`` of eq. (25) into ``a`` (n, p)."""
    n = params.xi_sizes.shape[0]
    m = params.coefficients.shape[0] + 1
    xi_sizes = params.xi_sizes
    eta_sizes = params.eta_sizes
    xi = user_xi(x, t)  # noqa: F821 - bound by specialise
    eta = user_eta(x, t)  # noqa: F821
    pi = np.zeros(n)
    for j in range(n):
        s = 0.0
        for k in range(m - 1):
            s -= params.coefficients[k] * x[(k + 1) * n + j]
        pi[j] = s
    xi_start = np.zeros(n + 1, dtype=np.int64)
    for j in range(n):
        xi_start[j + 1] = xi_start[j] + xi_sizes[j]
    a[:, :] = 0.0
    column = 0
    eta_offset = 0
    for i in range(n):
        row_eta = eta_offset
        for j in range(n):  # η_ij
            for r in range(eta_sizes[i * n + j]):
                a[i, column] = eta[row_eta + r]
                column += 1
            row_eta += eta_sizes[i * n + j]
        row_eta = eta_offset
        for j in range(n):  # η_ij π_j
            for r in range(eta_sizes[i * n + j]):
                a[i, column] = eta[row_eta + r] * pi[j]
                column += 1
            row_eta += eta_sizes[i * n + j]
        row_eta = eta_offset
        for j in range(n):  # η_ij ξ_j^l
            size = eta_sizes[i * n + j]
            for l in range(xi_sizes[j]):
                for r in range(size):
                    a[i, column] = eta[row_eta + r] * xi[xi_start[j] + l]
                    column += 1
            row_eta += size
        eta_offset = row_eta


@nb.njit(cache=True)
def normal_form_bounds(t, x, reference, params):  # pragma: no cover - compiled
    """``(l_g, ρ_BB)`` of eqs. (26) and (28)."""
    n = params.xi_sizes.shape[0]
    m = params.coefficients.shape[0] + 1
    lambda_min = params.lambda_min
    distance = 0.0
    for k in range(m * n):
        distance += (reference[k] - x[k]) ** 2
    l_g = (params.lipschitz * np.sqrt(distance) + params.l_d) / lambda_min
    rho = 0.0
    for l in range((m - 1) * n):
        rho += params.lambda_max[l] * abs(x[n + l])
    return l_g, rho / (lambda_min * lambda_min)


@dataclass(frozen=True, eq=False)
class NormalFormPartition(Partition):
    """What the designer knows of a system of the class (22).

    Parameters
    ----------
    surface : SlidingSurface
        σ of eq. (23), of the system's order.
    n_channels : int
    xi, eta : callable
        Known functions, see the module docstring.
    xi_sizes : tuple of int
        ``l_i`` per channel, shape (n,).
    eta_sizes : tuple of tuple of int
        ``l_ij``, shape (n, n); 0 where ``(B⁻¹)_ij ≡ 0``.
    lipschitz : float
        ``l_f`` (Assumption 1), in the unit of ẋ_m per unit of state.
    d_min, d_max : tuple of float
        Bounds of d per channel (Assumption 3).
    lambda_min : float
        ``λ_min ≤ λ(B)`` (Assumption 4).
    lambda_max : tuple of float
        ``λ_l,max ≥ ‖∂B/∂z_l‖``, shape ((m−1) n,).
    name : str
        Family name (a hash of xi and eta is appended).
    gain_max : float, optional
        Upper bound of the eigenvalues of B, for the sampled-data gain check.
    """

    surface: SlidingSurface
    n_channels: int
    xi: Callable
    eta: Callable
    xi_sizes: tuple[int, ...]
    eta_sizes: tuple[tuple[int, ...], ...]
    lipschitz: float
    d_min: tuple[float, ...]
    d_max: tuple[float, ...]
    lambda_min: float
    lambda_max: tuple[float, ...]
    name: str = "normal_form"
    kernel_regressor: Callable = field(init=False, repr=False)
    gain_max: float | None = None
    kernel_bounds = staticmethod(normal_form_bounds)

    def __post_init__(self) -> None:
        n, m = self.n_channels, self.surface.order
        if len(self.xi_sizes) != n:
            raise ShapeError(f"xi_sizes needs {n} entries (one per channel), got {len(self.xi_sizes)}")
        if len(self.eta_sizes) != n or any(len(row) != n for row in self.eta_sizes):
            raise ShapeError(f"eta_sizes must be {n}×{n}, got {self.eta_sizes}")
        if any(size < 0 for size in self.xi_sizes) or any(size < 0 for row in self.eta_sizes for size in row):
            raise InvalidParameterError("xi_sizes and eta_sizes must be >= 0")
        for i in range(n):
            if sum(self.eta_sizes[i]) == 0:
                raise InvalidParameterError(f"row {i + 1} of B⁻¹ has no known function: B would be singular")
        object.__setattr__(self, "lipschitz", nonnegative_scalar("lipschitz", self.lipschitz))
        object.__setattr__(self, "lambda_min", positive_scalar("lambda_min", self.lambda_min))
        if self.gain_max is not None:
            object.__setattr__(self, "gain_max", positive_scalar("gain_max", self.gain_max))
            if self.gain_max < self.lambda_min:
                raise InvalidParameterError(f"gain_max ({self.gain_max}) must be >= lambda_min ({self.lambda_min})")
        object.__setattr__(self, "d_min", tuple(finite_array("d_min", self.d_min, shape=(n,))))
        object.__setattr__(self, "d_max", tuple(finite_array("d_max", self.d_max, shape=(n,))))
        if any(lo > hi for lo, hi in zip(self.d_min, self.d_max)):
            raise InvalidParameterError(f"d_min {self.d_min} must be <= d_max {self.d_max}")
        lam = finite_array("lambda_max", self.lambda_max, shape=((m - 1) * n,))
        if np.any(lam < 0):
            raise InvalidParameterError("lambda_max entries must be >= 0")
        object.__setattr__(self, "lambda_max", tuple(lam))
        functions = {"user_xi": self.xi, "user_eta": self.eta}
        object.__setattr__(self, "name", f"{self.name}_{source_fingerprint(functions.values())}")
        object.__setattr__(self, "kernel_regressor", specialise(_normal_form_regressor, self.name, functions))

    def nominal_inertia(self, x: np.ndarray) -> np.ndarray | None:
        """``I / gain_max`` (below ``B⁻¹``) when the designer gave ``gain_max``."""
        return None if self.gain_max is None else np.eye(self.n_channels) / self.gain_max

    @property
    def compiled(self) -> bool:
        """True if xi and eta are Numba functions (the regressor runs in the compiled loop)."""
        return is_compiled(self.xi) and is_compiled(self.eta)

    def plain_functions(self) -> list[str]:
        """Names of the designer functions that are plain Python."""
        return [name for name, fn in (("xi", self.xi), ("eta", self.eta)) if not is_compiled(fn)]

    @property
    def n_learned(self) -> int:  # type: ignore[override]
        n = self.n_channels
        return sum(self.eta_sizes[i][j] * (2 + self.xi_sizes[j]) for i in range(n) for j in range(n))

    @property
    def l_d(self) -> float:
        """``‖max(|d_min|, |d_max|)‖`` (eq. 26)."""
        return float(np.linalg.norm(np.maximum(np.abs(self.d_min), np.abs(self.d_max))))

    def kernel_params(self) -> NormalFormPartitionParams:
        return NormalFormPartitionParams(
            np.array(self.surface.coefficients, dtype=float), np.array(self.xi_sizes, dtype=np.int64),
            np.array([s for row in self.eta_sizes for s in row], dtype=np.int64), float(self.lambda_min),
            float(self.lipschitz), self.l_d, np.array(self.lambda_max, dtype=float))

    def parameter_names(self) -> tuple[str, ...]:
        """A name for each entry of γ (eq. 25's layout), in order: ``γ1: φ11·κ1``, ``γ1: φ11``, ``γ1: −φ11·θ1[2]``
        (an index in brackets where a function has several entries)."""
        n = self.n_channels
        names = []
        for i in range(n):
            def phi(j: int, r: int) -> str:
                return f"φ{i + 1}{j + 1}" + (f"[{r + 1}]" if self.eta_sizes[i][j] > 1 else "")

            head = f"γ{i + 1}: "
            names += [head + f"{phi(j, r)}·κ{j + 1}" for j in range(n) for r in range(self.eta_sizes[i][j])]
            names += [head + phi(j, r) for j in range(n) for r in range(self.eta_sizes[i][j])]
            names += [head + f"−{phi(j, r)}·θ{j + 1}" + (f"[{l + 1}]" if self.xi_sizes[j] > 1 else "")
                      for j in range(n) for l in range(self.xi_sizes[j]) for r in range(self.eta_sizes[i][j])]
        return tuple(names)

    def true_gamma(self, kappa: np.ndarray, phi: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """γ at one time from κ (n,), the truth's φ (flat, eta layout) and θ (flat, xi layout); shape (p,)."""
        n = self.n_channels
        xi_start = np.concatenate([[0], np.cumsum(self.xi_sizes)])
        out = []
        offset = 0
        for i in range(n):
            blocks = []
            for j in range(n):
                size = self.eta_sizes[i][j]
                blocks.append(phi[offset:offset + size])
                offset += size
            out += [blocks[j] * kappa[j] for j in range(n)]
            out += [blocks[j] for j in range(n)]
            out += [-blocks[j] * theta[xi_start[j] + l] for j in range(n) for l in range(self.xi_sizes[j])]
        return np.concatenate(out)

