"""The second-order Butterworth low-pass of the ESC signals: design, causal and zero-phase filtering.

The same filters as ``scipy.signal``'s ``butter(2, wn)`` with ``lfilter`` (causal, direct form II
transposed, started in steady state at the first sample) and ``sosfiltfilt`` (zero phase: odd
extension of 3 (2 n_sections + 1) samples at each end, forward and backward passes each started in
steady state), written here with one compiled loop so that the estimator neither imports
scipy.signal (a second of start-up) nor loops in Python; ``tests/factorwind/signals`` holds them
to scipy's results.  Signals are (N, ...) arrays filtered along axis 0 (time).
"""

from __future__ import annotations

import functools

import numpy as np
from numba import njit


def butter2(wn: float) -> tuple[np.ndarray, np.ndarray]:
    """(b, a) of the digital second-order Butterworth low-pass with cutoff ``wn`` (0 < wn < 1, × Nyquist).

    Analog prototype poles, prewarped cutoff and the bilinear transform, as ``scipy.signal.butter``.
    """
    if not 0.0 < wn < 1.0:
        raise ValueError(f"cutoff {wn!r}: expected a fraction of the Nyquist rate in (0, 1)")
    fs = 2.0
    warped = 2 * fs * np.tan(np.pi * wn / fs)
    p = -np.exp(1j * np.pi * np.arange(-1, 2, 2) / 4) * warped  # the prototype's two poles, scaled
    k = warped**2
    fs2 = 2.0 * fs
    p_z = (fs2 + p) / (fs2 - p)
    k_z = k * np.real(1.0 / np.prod(fs2 - p))
    b = k_z * np.poly(np.array([-1.0, -1.0]))
    a = np.real(np.poly(p_z))
    return b, a


def steady_state(b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(2,) initial state of the direct form II transposed filter (b, a) for a unit step's steady state."""
    i_minus_a = np.eye(2) - np.array([[-a[1], -a[2]], [1.0, 0.0]]).T
    return np.linalg.solve(i_minus_a, b[1:] - a[1:] * b[0])


@functools.lru_cache(maxsize=64)
def _design(wn: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(b, a, steady state) of :func:`butter2` at ``wn``, designed once per cutoff (every lowpass of every block
    asks again); the arrays are shared between calls and not to be written."""
    b, a = butter2(wn)
    return b, a, steady_state(b, a)


@njit(cache=True)
def _causal_kernel(b, a, x, z0, z1, out):
    """Direct form II transposed along axis 0 of ``x`` (N, C); ``z0``, ``z1`` (C,) the state, updated."""
    for n in range(x.shape[0]):
        for c in range(x.shape[1]):
            xn = x[n, c]
            yn = z0[c] + b[0] * xn
            z0[c] = z1[c] + xn * b[1] - yn * a[1]
            z1[c] = xn * b[2] - yn * a[2]
            out[n, c] = yn


@njit(cache=True)
def _section_kernel(sos, x, z0, z1, reverse):
    """One second-order section over ``x`` (N, C) in place, forward or from the end (``reverse``)."""
    n_samples = x.shape[0]
    for i in range(n_samples):
        n = n_samples - 1 - i if reverse else i
        for c in range(x.shape[1]):
            x_cur = x[n, c]
            x_new = sos[0] * x_cur + z0[c]
            z0[c] = sos[1] * x_cur - sos[4] * x_new + z1[c]
            z1[c] = sos[2] * x_cur - sos[5] * x_new
            x[n, c] = x_new


def causal_lowpass(x: np.ndarray, wn: float) -> np.ndarray:
    """Forward-only filtering of ``x`` (N, ...) along axis 0, started in steady state at ``x[0]``."""
    b, a, zi = _design(wn)
    flat = np.ascontiguousarray(x, dtype=float).reshape(len(x), -1)
    out = np.empty_like(flat)
    _causal_kernel(b, a, flat, zi[0] * flat[0], zi[1] * flat[0], out)
    return out.reshape(np.shape(x))


def zero_phase_lowpass(x: np.ndarray, wn: float) -> np.ndarray:
    """Forward–backward filtering of ``x`` (N, ...) along axis 0 (N > 9), as ``sosfiltfilt``."""
    b, a, zi = _design(wn)
    sos = np.concatenate([b, a])
    flat = np.ascontiguousarray(x, dtype=float).reshape(len(x), -1)
    edge = 9  # 3 (2 n_sections + 1) with one section whose b2 and a2 are not zero
    if len(flat) <= edge:
        raise ValueError(f"zero-phase filtering needs more than {edge} samples, got {len(flat)}")
    ext = np.concatenate([2 * flat[:1] - flat[edge:0:-1], flat, 2 * flat[-1:] - flat[-2:-(edge + 2):-1]])
    _section_kernel(sos, ext, zi[0] * ext[0], zi[1] * ext[0], False)
    _section_kernel(sos, ext, zi[0] * ext[-1], zi[1] * ext[-1], True)
    return ext[edge:-edge].reshape(np.shape(x))
