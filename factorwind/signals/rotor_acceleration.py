"""Rotor acceleration ϖ̇ from measured rotor speed, and the ESC low-pass.

ESC speed is noisy and a plain difference amplifies the noise by 1/Δt, so
the derivative is low-passed: online (``causal=True``) with a second-order
Butterworth filter applied forward only (it delays ϖ̇ by about
1/(2π f_c)·√2); offline with the same filter forward and backward
(zero phase).  Segments separated by a gap are filtered separately so a gap
never rings into its neighbours.  The filters are :mod:`.butterworth`'s (scipy.signal's, compiled).
"""

from __future__ import annotations

import functools

import numpy as np

from factorwind.signals.butterworth import causal_lowpass, zero_phase_lowpass


def _segments(t, max_gap) -> list[slice]:
    """The gap-free runs of ``t`` as slices (views of the signals, not copies)."""
    edges = [0, *(np.flatnonzero(np.diff(t) > max_gap) + 1).tolist(), len(t)]
    return [slice(a, b) for a, b in zip(edges[:-1], edges[1:], strict=True)]


def rotor_acceleration(t, omega, *, causal: bool, cutoff_hz: float = 8.0, max_gap: float = 0.1):
    """ϖ̇ (N, n) in rad/s² from speed ``omega`` (N, n) in rad/s at times ``t`` (N,) s."""
    t = np.asarray(t, dtype=float)
    omega = np.asarray(omega, dtype=float)
    out = np.zeros_like(omega)
    for idx in _segments(t, max_gap):
        if idx.stop - idx.start < 3:
            continue
        tt, w = t[idx], omega[idx]
        d = np.gradient(w, tt, axis=0) if not causal else np.vstack([np.zeros((1, w.shape[1])),
                                                                        np.diff(w, axis=0) / np.diff(tt)[:, None]])
        fs = 1.0 / np.median(np.diff(tt))
        wn = min(cutoff_hz / (fs / 2), 0.99)
        if causal:
            out[idx] = causal_lowpass(d, wn)
        elif idx.stop - idx.start > 15:
            out[idx] = zero_phase_lowpass(d, wn)
        else:
            out[idx] = d
    return out


@functools.lru_cache(maxsize=64)
def derivative_noise_gain(sample_rate_hz: float, cutoff_hz: float, *, causal: bool) -> float:
    """Standard deviation of ϖ̇ per unit white speed noise (1/s), for the filter above.

    Evaluated numerically on the filter's impulse response so that the noise
    model and the filter cannot drift apart (once per rate and cutoff: a flight read in windows asks again
    for every block).
    """
    rng = np.random.default_rng(0)
    n = 20000
    t = np.arange(n) / sample_rate_hz
    noise = rng.normal(size=(n, 1))
    d = rotor_acceleration(t, noise, causal=causal, cutoff_hz=cutoff_hz)
    return float(np.std(d[200:-200]))


def lowpass(t, x, *, causal: bool, cutoff_hz: float, max_gap: float = 0.1):
    """Second-order Butterworth low-pass of ``x`` (N, ...) sampled at ``t`` (N,) s, per gap-free segment.

    Causal (forward only, started at the first sample) online; zero phase
    (forward–backward) offline.  A cutoff at or above the Nyquist rate
    returns ``x`` unchanged.
    """
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    out = x.copy()
    for idx in _segments(t, max_gap):
        if idx.stop - idx.start < 16:
            continue
        fs = 1.0 / np.median(np.diff(t[idx]))
        wn = cutoff_hz / (fs / 2)
        if wn >= 1.0:
            continue
        out[idx] = causal_lowpass(x[idx], wn) if causal else zero_phase_lowpass(x[idx], wn)
    return out
