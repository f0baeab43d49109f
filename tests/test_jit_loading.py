"""Cached kernels load without Numba's refresh of its registries and without SciPy (:mod:`rlc.jit`), and give the
same numbers; a kernel compiled afterwards in the same process still gets the whole of Numba, BLAS included."""

from __future__ import annotations

import os
import subprocess
import sys

PROBE = """
import sys
import numpy as np
from rlc.models.two_link import TwoLinkParameters
from rlc.sim.runner import period_metrics

arm = TwoLinkParameters()  # the paper's arm
inertia = arm.mass_matrix(np.array([0.3, -0.7]))  # a compiled kernel
rng = np.random.default_rng(4)
reference, x = rng.normal(size=(9, 4)), rng.normal(size=(9, 4))
sigma, u, memory = rng.normal(size=(8, 2)), rng.normal(size=(8, 2)), rng.normal(size=11)
max_abs_e = np.zeros(2)
rms_sigma, peak, variation, memory_rms = period_metrics(reference, x, sigma, u, memory, max_abs_e)  # allocates
refreshed = "numba.cpython.heapq" in sys.modules  # imported by Numba's refresh of its registries alone
scipy_loaded = "scipy.linalg" in sys.modules

c2 = np.cos(-0.7)  # a two-link arm's textbook inertia matrix from its masses, lengths and inertias
m22 = arm.m2 * arm.lc2 ** 2 + arm.inertia2
m12 = m22 + arm.m2 * arm.l1 * arm.lc2 * c2
m11 = arm.m1 * arm.lc1 ** 2 + arm.inertia1 + arm.m2 * (arm.l1 ** 2 + 2 * arm.l1 * arm.lc2 * c2) + m22
assert np.allclose(inertia, [[m11, m12], [m12, m22]]), inertia
assert np.allclose(max_abs_e, np.abs(reference - x)[:, :2].max(axis=0))
assert np.isclose(rms_sigma, np.sqrt(np.mean(np.sum(sigma ** 2, axis=1))))
assert np.isclose(peak, np.abs(u).max()) and np.isclose(variation, np.abs(np.diff(u, axis=0)).sum())
assert np.isclose(memory_rms, np.sqrt(np.mean(memory ** 2)))

import numba
@numba.njit
def user(values):
    out = np.zeros(2)
    period_metrics(values, values, values[1:, :2], values[1:, :2], values.reshape(-1), out)
    return np.dot(values.T, values)[0, 0], out
square, out = user(reference)
assert np.isclose(square, reference[:, 0] @ reference[:, 0]) and np.all(out == 0.0)
print(refreshed, scipy_loaded, "numba.cpython.heapq" in sys.modules)
"""


def run_probe() -> list[str]:
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_cached_kernels_load_without_the_registries_and_compiling_still_works():
    run_probe()  # compiles and caches the kernels if this checkout has not yet
    before_compiling, scipy_loaded, after_compiling = run_probe()  # loads them from the cache
    assert before_compiling == "False", "loading cached kernels refreshed Numba's registries"
    assert scipy_loaded == "False", "loading cached kernels imported SciPy's linear algebra"
    assert after_compiling == "True", "compiling a kernel did not refresh Numba's registries"


USER_KERNELS = '''
import numpy as np
import rlc.jit  # noqa: F401 - rlc first, as a user's script that imports rlc would
import numba

@numba.vectorize(["float64(float64)"], cache=True)
def eager(x):
    return 2.0 * x + 1.0

@numba.vectorize(cache=True)
def dynamic(x):
    return x * x

@numba.njit(cache=True)
def blas(a):
    return np.dot(a, a)

a = np.array([[1.0, 2.0], [3.0, 4.0]])
assert np.array_equal(eager(np.arange(3.0)), [1.0, 3.0, 5.0])
assert np.array_equal(dynamic(np.arange(3)), [0, 1, 4])
assert np.array_equal(blas(a), a @ a)
print(blas.stats.cache_hits.total() if hasattr(blas.stats.cache_hits, "total") else sum(blas.stats.cache_hits.values()))
'''


def test_a_users_cached_ufuncs_and_blas_kernels_load_again(tmp_path):
    """``@vectorize(cache=True)`` lowers its wrapper after the load, which needs the registries: it keeps Numba's
    own loading; a plain kernel that calls BLAS loads the lighter way and still finds BLAS."""
    (tmp_path / "user_kernels.py").write_text(USER_KERNELS)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    hits = []
    for _ in range(2):  # compiled and cached, then loaded
        done = subprocess.run([sys.executable, "user_kernels.py"], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        hits.append(int(done.stdout.split()[-1]))
    assert hits == [0, 1]
