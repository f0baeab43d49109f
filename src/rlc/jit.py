"""Numba for the whole package, imported from here (``from rlc.jit import nb``) so that it starts lighter.

Numba refreshes its whole typing and lowering registries — it imports and installs its implementations of
Python and NumPy, some 250 modules' worth, 0.1–0.15 s of every ``rlc run`` — before it loads any kernel from its
cache, though a cached kernel is compiled machine code that needs only Numba's runtime (NRT) and code generator:
the registries serve the typing and lowering of a compilation, and Numba's compiler refreshes them itself
before each one. So the plain jitted functions decorated after rlc is imported (``@nb.njit(cache=True)``, rlc's
kernels among them) load from the cache with the runtime initialised and without that refresh; the first kernel
that must be compiled (a new shape, an edited source) refreshes as before, and so does Numba's own loading,
which everything else that caches keeps (``@vectorize`` lowers its wrapper after the load). Where this Numba's
cache lacks the functions this relies on, its own loading is kept everywhere.

Numba's NumPy implementations (``numba.np.arraymath``, imported by that refresh, or by loading a kernel whose code
uses them) import ``scipy.linalg`` (0.1–0.2 s here) only to ask whether BLAS is there for one choice: whether
``np.convolve`` and ``np.correlate`` in compiled code call BLAS or a plain loop. rlc's kernels call neither, nor
any BLAS function (and none of those the paper's experiment loads uses that module at all). So, unless SciPy's
linear algebra is already loaded, the refresh and the loading of a cached kernel run with that probe failing:
those two functions take the plain loop (the same results up to rounding), and every other function (``np.dot``,
``np.linalg`` in a user's kernel) still finds BLAS, as Numba imports SciPy when it compiles them. While the probe
fails, another thread importing ``scipy.linalg.cython_blas`` would see it fail too (import SciPy's linear algebra
before starting such threads, or before rlc's first kernel).
"""

from __future__ import annotations

import contextlib
import functools
import sys
from collections.abc import Callable, Iterator

import numba as nb
from numba.core import caching, cpu, dispatcher
from numba.core.runtime import rtsys

__all__ = ["nb"]


@contextlib.contextmanager
def _blas_probe_failing() -> Iterator[None]:
    """While the block runs, an import of ``numba.np.arraymath`` finds its BLAS probe failing at once, without
    importing ``scipy.linalg`` (nothing is changed if it or SciPy's linear algebra is loaded already)."""
    probe = "scipy.linalg.cython_blas"
    if "numba.np.arraymath" in sys.modules or "scipy.linalg" in sys.modules or probe in sys.modules:
        yield  # nothing to avoid, or someone else's setting of the probe to keep
        return
    sys.modules[probe] = None  # the probe's import fails at once
    try:
        yield
    finally:
        if sys.modules.get(probe, 0) is None:
            del sys.modules[probe]


def _refresh_without_scipy(refresh: Callable[[object], None]) -> Callable[[object], None]:
    """``refresh`` of Numba's CPU target context with :func:`_blas_probe_failing`."""

    @functools.wraps(refresh)
    def refresh_registries(context: object) -> None:
        with _blas_probe_failing():
            refresh(context)

    return refresh_registries


class _RuntimeOnlyCache(caching.FunctionCache):
    """The disk cache of a plain jitted function (``@nb.njit(cache=True)``), loading a kernel without Numba's
    refresh of its registries. Other users of Numba's cache (``@vectorize``, whose wrapper is lowered after the
    load) keep Numba's own loading."""

    def load_overload(self, sig, target_context):
        """The cached kernel for ``sig`` with only the runtime initialised (a cached kernel may allocate), or
        None if it is not cached."""
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors(), _blas_probe_failing():  # its environment may import it
            return self._load_overload(sig, target_context)
        return None  # the guard swallowed an I/O error (Windows): not cached, as Numba's own loader says


def _with_runtime_only_cache(enable_caching: Callable[[object], None]) -> Callable[[object], None]:
    """``Dispatcher.enable_caching`` giving the dispatcher a :class:`_RuntimeOnlyCache`."""

    @functools.wraps(enable_caching)
    def enable(dispatcher: object) -> None:
        enable_caching(dispatcher)
        if type(getattr(dispatcher, "_cache", None)) is caching.FunctionCache:
            dispatcher._cache.__class__ = _RuntimeOnlyCache  # the same object, loading the lighter way

    return enable


def _patch_numba() -> None:
    """Refresh Numba's registries without SciPy, and for a plain jitted function only to compile (see the module's
    docstring)."""
    cpu.CPUContext.refresh = _refresh_without_scipy(cpu.CPUContext.refresh)
    relied_on = ("_load_overload", "_guard_against_spurious_io_errors")
    if all(hasattr(caching.Cache, name) for name in relied_on) and hasattr(rtsys, "initialize"):
        dispatcher.Dispatcher.enable_caching = _with_runtime_only_cache(dispatcher.Dispatcher.enable_caching)


_patch_numba()
