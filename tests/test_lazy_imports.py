"""What a newcomer runs first loads only what it needs: ``rlc --version`` and ``rlc config show`` import none of
the compiled kernels, NumPy, SciPy, matplotlib or h5py (their time is measured in ``make bench``), and the
schema's defaults read from the library's sources equal the library's own dataclass defaults."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

HEAVY = ("numba", "numpy", "scipy", "matplotlib", "h5py")
PROBE = """
import atexit, sys
sys.argv = ["rlc", *{args!r}]
atexit.register(lambda: print(sorted(name for name in {heavy!r} if name in sys.modules), file=sys.stderr))
from rlc.__main__ import main
main()
"""


@pytest.mark.parametrize("args", [["--version"], ["config", "show"], ["config", "schema"], ["config", "show",
                                                                                            "examples/minimal.toml"]])
def test_first_commands_import_nothing_heavy(args):
    done = subprocess.run([sys.executable, "-c", PROBE.format(args=args, heavy=HEAVY)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr.strip().splitlines()[-1] == "[]", f"{args} imported {done.stderr}"


def test_import_rlc_is_lazy_and_complete():
    done = subprocess.run([sys.executable, "-c", "import sys, rlc; print(sorted(m for m in %r if m in sys.modules)); "
                           "print(all(getattr(rlc, name) is not None for name in rlc.__all__))" % (HEAVY,)],
                          capture_output=True, text=True)
    lines = done.stdout.splitlines()
    assert lines[0] == "[]" and lines[1] == "True", done.stderr


def test_schema_defaults_are_the_library_defaults():
    from rlc.control.baselines import ILCGains, TwoLinkAdaptive, TwoLinkComputedTorque
    from rlc.control.rlc import RLCGains
    from rlc.experiments import schema
    from rlc.models.two_link import TwoLinkParameters

    pairs = [(schema.RLC_GAINS, RLCGains), (schema.ILC_GAINS, ILCGains), (schema.COMPUTED_TORQUE, TwoLinkComputedTorque),
             (schema.ADAPTIVE, TwoLinkAdaptive), (schema.ARM, TwoLinkParameters)]
    for where, cls in pairs:
        read = schema._source_defaults(*where)
        assert read, where
        for field in dataclasses.fields(cls):
            if field.name in read:
                assert read[field.name] == field.default, (cls.__name__, field.name)
    assert schema.RLCConfig().beta_ff == RLCGains().beta_ff and schema.ILCConfig().kp == ILCGains().kp
    assert schema.TwoLinkParametersConfig().m2 == TwoLinkParameters().m2


def test_kernels_load_without_scipys_linear_algebra_and_blas_still_works():
    """rlc's kernels load without SciPy's linear algebra (:mod:`rlc.jit`); a user's compiled ``np.dot`` and
    ``np.linalg.solve`` still find BLAS and LAPACK, and ``np.convolve`` gives NumPy's numbers."""
    probe = """
import sys
import numpy as np
from rlc import TwoLinkPartition
inertia = TwoLinkPartition.paper().nominal_inertia(np.zeros(4))  # a compiled kernel, loaded or compiled
loaded = "scipy.linalg" in sys.modules
import numba
@numba.njit
def user(a, b):
    return np.dot(a, b), np.linalg.solve(a, b), np.convolve(b, b)
a, b = np.array([[2.0, 1.0], [1.0, 3.0]]), np.array([1.0, 2.0])
dot, solved, convolved = user(a, b)
assert np.allclose(dot, a @ b) and np.allclose(solved, np.linalg.solve(a, b))
assert np.allclose(convolved, np.convolve(b, b))
print(loaded, inertia.shape)
"""
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "(2,", "2)"]
