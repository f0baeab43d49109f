"""Specialising compiled kernels: one template, many families, each cached on disk by Numba.

A template is a plain Python function whose free names (``dynamics``, ``user_f``, ...) are bound per family.
:func:`specialise` copies the template with those globals under a name that carries a hash of every source it
depends on — the template's module, the bound functions' modules, the text of user functions — so Numba's
``cache=True`` (which checks only the template's own file) never loads stale machine code. If a bound function
is plain Python (not a Numba dispatcher), the copy stays plain Python: slower, but it runs.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
import types
from collections.abc import Callable, Iterable

from rlc.jit import nb

_DIGESTS: dict[int, str] = {}
"""Digest of the sources behind each specialised kernel, by ``id`` of the kernel."""
ERROR_MODEL = "numpy"
"""Numba's error model of the specialised kernels: a division by zero gives inf or NaN (no check per division);
the loops' bounds on state and input catch a non-finite value and report it as a divergence. Part of the kernels'
names, so machine code cached under another model is never loaded."""


def is_compiled(function: Callable[..., object]) -> bool:
    """True if ``function`` is a Numba dispatcher (callable from compiled code)."""
    return hasattr(function, "py_func") and hasattr(function, "signatures")


def _digest_of(function: Callable[..., object]) -> str:
    known = _DIGESTS.get(id(function))
    if known is not None:
        return known
    digest = hashlib.sha256()
    python = getattr(function, "py_func", function)
    module = sys.modules.get(getattr(python, "__module__", ""), None)
    files: set[str] = set()
    if module is not None and getattr(module, "__file__", None):
        files.add(module.__file__)
        files.update(
            inspect.getsourcefile(value.py_func) or ""
            for value in vars(module).values()
            if getattr(value, "py_func", None) is not None
        )
    for path in sorted(f for f in files if f):
        with open(path, "rb") as stream:
            digest.update(stream.read())
    try:
        digest.update(inspect.getsource(python).encode())
    except (OSError, TypeError):
        digest.update(repr(python).encode())
    return digest.hexdigest()


def source_fingerprint(functions: Iterable[Callable[..., object]]) -> str:
    """Short hash of the sources behind ``functions`` (their modules, their text, what they were built from)."""
    digest = hashlib.sha256()
    for function in functions:
        digest.update(_digest_of(function).encode())
    return digest.hexdigest()[:12]


def specialise(template: Callable[..., object], label: str, bindings: dict[str, Callable[..., object]], *,
               constants: dict[str, bool | int | float] | None = None, inline: bool = False):
    """A copy of ``template`` with ``bindings`` (and ``constants``) as globals, compiled with ``cache=True`` if every
    binding is.

    Parameters
    ----------
    template : function
        Plain Python function; its free global names are looked up in ``bindings`` first.
    label : str
        Family label, part of the compiled function's name (letters, digits, underscores).
    bindings : dict of str to callable
        Global name → function.
    constants : dict of str to scalar, optional
        Global name → compile-time constant (Numba freezes globals); their values are part of the cache key.
    inline : bool
        Compile with ``inline="always"``, so that compiled callers inline it (a kernel called every sample).

    Returns
    -------
    callable
        A Numba dispatcher, or a plain Python function if any binding is plain Python.
    """
    constants = dict(constants or {})
    fingerprint = source_fingerprint([template, *bindings.values()])
    fingerprint = hashlib.sha256((fingerprint + ERROR_MODEL + repr(sorted(constants.items()))).encode()).hexdigest()[:12]
    name = f"{template.__name__.strip('_')}__{label}__{fingerprint}"
    code = template.__code__.replace(co_name=name, co_qualname=name)
    namespace = dict(template.__globals__)
    namespace.update(bindings)
    namespace.update(constants)
    function = types.FunctionType(code, namespace, name)
    if all(is_compiled(binding) for binding in bindings.values()):
        options = {"cache": True, "error_model": ERROR_MODEL, **({"inline": "always"} if inline else {})}
        function = nb.njit(**options)(function)
    digest = hashlib.sha256(fingerprint.encode())
    _DIGESTS[id(function)] = digest.hexdigest()
    return function


_SHAPED: dict[tuple, Callable[..., object]] = {}


def shaped(template: Callable[..., object], label: str, **constants: int) -> Callable[..., object]:
    """``template`` compiled (inlinable) with shape constants such as ``N_CHANNELS`` as globals, once per shape.

    Kernels called every sample loop over the channels and states; with the sizes as compile-time constants those
    loops unroll, which makes a generic kernel as fast as one written for its shape.
    """
    key = (template, label, tuple(sorted(constants.items())))
    if key not in _SHAPED:
        suffix = "x".join(str(value) for _, value in sorted(constants.items()))
        _SHAPED[key] = specialise(template, f"{label}_{suffix}", {}, constants=dict(constants), inline=True)
    return _SHAPED[key]


class FixedSignature:
    """Calls a compiled kernel from Python without the dispatcher's type resolution after the first call.

    Numba's dispatcher types every argument on every call (microseconds for NamedTuples of arrays). A loop that
    calls one kernel with arguments of one fixed type (an online controller at 1 kHz, the reference loop) can
    call the compiled entry point directly: the first call goes through the dispatcher (compiling or loading the
    cache), later calls skip it. The caller guarantees fixed argument types (same dtypes, ranks and layouts);
    plain Python functions are called as they are.
    """

    def __init__(self, function: Callable[..., object]) -> None:
        self.function = function
        self._entry: Callable[..., object] | None = None

    def __call__(self, *args: object) -> object:
        if self._entry is not None:
            return self._entry(*args)
        result = self.function(*args)
        if is_compiled(self.function):
            signature = tuple(self.function.typeof_pyval(arg) for arg in args)
            overload = self.function.overloads.get(signature)
            if overload is not None:
                self._entry = overload.entry_point
        return result
