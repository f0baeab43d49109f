"""Numba for the whole package, imported from here (``from rlc.jit import nb``) so that it starts lighter.

Numba loads its NumPy implementations (``numba.np.arraymath``) the first time it compiles or loads a kernel,
and that module imports ``scipy.linalg`` (0.1–0.2 s here, a tenth of ``rlc run`` of the paper experiment) only
to ask whether BLAS is there for one choice: whether ``np.convolve`` and ``np.correlate`` in compiled code call
BLAS or a plain loop. rlc's kernels call neither, nor any BLAS function. So, unless SciPy's linear algebra is
already loaded, that module is imported here with the probe failing: those two functions take the plain loop
(the same results up to rounding), and every other function (``np.dot``, ``np.linalg`` in a user's kernel) still
finds BLAS, as Numba imports SciPy when it compiles them. The probe's failure lasts for that one import: another
thread importing ``scipy.linalg.cython_blas`` at that very moment would see it fail too (import rlc before
starting such threads).
"""

from __future__ import annotations

import sys

import numba as nb

__all__ = ["nb"]


def _load_numpy_support_without_scipy() -> None:
    """Import ``numba.np.arraymath`` with its BLAS probe failing, unless it or SciPy's linear algebra is loaded."""
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules:
        return
    probe = "scipy.linalg.cython_blas"
    sys.modules[probe] = None  # the probe's import fails at once, without importing scipy.linalg
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        del sys.modules[probe]


_load_numpy_support_without_scipy()

