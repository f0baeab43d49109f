"""Robust learning between periods: a zero-phase low-pass (Q-filter) and a forgetting factor on the memory.

After each period the memory (one row per sample, one column per learned entry) can be replaced by
``(1 − λ) Q[v]``:

* ``Q`` — a zero-phase low-pass along time of cut-off ``f_c``: the magnitude response of a 2nd-order Butterworth
  filter applied forwards and backwards, ``|Q(f)| = 1 / (1 + (f/f_c)^4)``, no phase lag. On a memory that is
  periodic (repetitive mode) it acts circularly, by FFT, so the period's end joins its start; otherwise it is
  SciPy's ``filtfilt`` with odd extension at both ends.
* ``λ`` — forgetting: a fraction of the memory dropped every period.

What they cost. The filter stops learning above ``f_c``: whatever the task needs there (the sharp parts of
``κ(t)``, friction reversals) stays for the feedback to handle, and it attenuates what it passes a little
(``|Q| = 0.5`` at ``f_c``, 0.94 at ``f_c/2``), so it leaves an error floor; what it buys is that learning no
longer accumulates high-frequency content whose phase the loop cannot honour (noise, delay, the lag of a velocity
filter), which otherwise grows until the run diverges. Forgetting biases the memory towards zero: at a fixed
point ``v = (1 − λ)(v + Γ Aᵀ σ)``, so ``σ`` cannot vanish; it bounds the memory under non-repeatable effects.
"""

from __future__ import annotations

import numpy as np

from rlc.errors import InvalidParameterError


def zero_phase_lowpass(memory: np.ndarray, *, cutoff_hz: float, sample_period: float, periodic: bool) -> np.ndarray:
    """The memory low-passed along axis 0 without phase lag (see the module docstring).

    Parameters
    ----------
    memory : ndarray, shape (N, p)
        One row per sample.
    cutoff_hz : float
        ``f_c``, Hz, below Nyquist.
    sample_period : float
        ``T_s``, s.
    periodic : bool
        Treat the rows as one period of a periodic signal (circular filtering).

    Returns
    -------
    ndarray, shape (N, p)
    """
    nyquist = 0.5 / sample_period
    if not 0.0 < cutoff_hz < nyquist:
        raise InvalidParameterError(f"Q-filter cut-off ({cutoff_hz:g} Hz) must be in (0, Nyquist = {nyquist:g} Hz)")
    if memory.shape[0] < 2 or memory.size == 0:
        return memory.copy()
    if periodic:
        spectrum = np.fft.rfft(memory, axis=0)
        frequency = np.fft.rfftfreq(memory.shape[0], d=sample_period)
        gain = 1.0 / (1.0 + (frequency / cutoff_hz) ** 4)
        return np.fft.irfft(spectrum * gain[:, None], n=memory.shape[0], axis=0)
    from scipy.signal import butter, filtfilt

    b, a = butter(2, cutoff_hz / nyquist)
    pad = min(3 * max(len(a), len(b)), memory.shape[0] - 1)
    return filtfilt(b, a, memory, axis=0, padlen=pad)
