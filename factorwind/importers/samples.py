"""Cleaning imported samples: times to integer ns, order, finiteness, unit plausibility.

Every importer passes each source stream through :class:`Stream`, which keeps
the samples flight-log v1 can hold (finite, strictly increasing time) and
writes one report note for every sample it had to drop, so nothing is lost
silently.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from factorwind.errors import FlightLogError
from factorwind.flightlog.reader import GAP_FACTOR, GAP_MIN_S
from factorwind.signals.interpolation import gap_mask
from factorwind.vehicle import STANDARD_GRAVITY


class Stream:
    """N samples of one source stream: ``t_ns`` (N,) int64 and named (N, ...) float arrays.

    ``name`` is how the report names the stream (``"sensor_combined"``,
    ``"/odom"``); ``where`` prefixes error messages (the file and stream).
    """

    def __init__(self, name: str, where: str, t_ns, **arrays):
        self.name, self.where = name, where
        self.t_ns = np.asarray(t_ns, dtype=np.int64)
        self.arrays = {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()}
        self.notes: list[str] = []

    def __len__(self) -> int:
        return len(self.t_ns)

    def __getitem__(self, key: str) -> np.ndarray:
        return self.arrays[key]

    def keep(self, mask, why: str) -> Stream:
        """Keep the samples where ``mask`` is True; note how many were dropped and why."""
        mask = np.asarray(mask, dtype=bool)
        dropped = int(np.count_nonzero(~mask))
        if dropped:
            self.notes.append(f"{self.name}: dropped {dropped} of {len(mask)} samples ({why})")
            self.t_ns = self.t_ns[mask]
            self.arrays = {k: v[mask] for k, v in self.arrays.items()}
        return self

    def clean(self) -> Stream:
        """Drop samples with non-finite values, then those whose time does not increase.

        Raises :class:`FlightLogError` when no sample is left.
        """
        if len(self):
            finite = np.ones(len(self), dtype=bool)
            for v in self.arrays.values():
                finite &= np.isfinite(v.reshape(len(v), -1)).all(axis=1)
            self.keep(finite, "NaN or inf values")
            self.keep(increasing(self.t_ns), "time stamp not after the previous sample's")
        if not len(self):
            # the drops that emptied the stream are the reason, so they go into the one line
            why = "; ".join(self.notes) if self.notes else "the stream holds no sample"
            raise FlightLogError(f"{self.where}: no usable samples ({why})")
        return self

    @property
    def t(self) -> np.ndarray:
        """(N,) float64 seconds on the stream's own clock (``t_ns / 1e9``)."""
        return self.t_ns / 1e9

    @property
    def max_gap(self) -> float:
        """Longest step (s) that is not a gap in the sense of flight-log v1."""
        steps = np.diff(self.t)
        median = float(np.median(steps)) if len(steps) else 0.0
        return max(GAP_MIN_S, GAP_FACTOR * median)


def increasing(t_ns) -> np.ndarray:
    """(N,) bool: True where ``t_ns`` is later than every earlier sample's (keeps the first)."""
    t = np.asarray(t_ns, dtype=np.int64)
    if not len(t):
        return np.zeros(0, dtype=bool)
    running = np.maximum.accumulate(t)
    keep = np.ones(len(t), dtype=bool)
    keep[1:] = t[1:] > running[:-1]
    return keep


def seconds_to_ns(t_s) -> np.ndarray:
    """(N,) float seconds → int64 nanoseconds, rounded (float64 Unix time is good to ~0.5 µs)."""
    return np.round(np.asarray(t_s, dtype=np.float64) * 1e9).astype(np.int64)


def check_specific_force(where: str, accel: np.ndarray) -> None:
    """Refuse an accelerometer series that is not specific force in m/s².

    In flight and at rest alike the median magnitude of the specific force is
    close to g; a median outside [g/2, 2g] means another unit (g, mg, ft/s²)
    or a wrong field, and raises :class:`FlightLogError` naming ``where``.
    """
    median = float(np.median(np.linalg.norm(accel, axis=1)))
    if not 0.5 * STANDARD_GRAVITY <= median <= 2.0 * STANDARD_GRAVITY:
        hint = " (it looks like units of g)" if 0.5 <= median <= 2.0 else ""
        raise FlightLogError(
            f"{where}: median specific-force magnitude {median:.4g}: expected about "
            f"{STANDARD_GRAVITY:.2f} m/s²{hint}"
        )


def resample(stream: Stream, key: str, t_ns, *, quaternion: bool = False):
    """``stream[key]`` at times ``t_ns`` (same clock): (values (M, ...), valid (M,) bool).

    Vectors interpolate linearly; ``quaternion=True`` slerps (M, 4) ``[w, x, y, z]``
    rotations.  ``valid`` is False outside the stream's time span and inside
    its gaps (steps longer than :attr:`Stream.max_gap`), so interpolation
    never bridges missing data.
    """
    t_src, t = stream.t, np.asarray(t_ns, dtype=np.int64) / 1e9
    values = stream[key]
    valid = gap_mask(t_src, t, stream.max_gap) if len(t_src) > 1 else t == t_src[0]
    tc = np.clip(t, t_src[0], t_src[-1])
    if len(t_src) == 1:
        return np.repeat(values[:1], len(t), axis=0), valid
    if quaternion:
        rot = Slerp(t_src, Rotation.from_quat(values, scalar_first=True))(tc)
        return rot.as_quat(scalar_first=True), valid
    flat = values.reshape(len(values), -1)
    out = np.stack([np.interp(tc, t_src, flat[:, j]) for j in range(flat.shape[1])], axis=1)
    return out.reshape((len(t), *values.shape[1:])), valid
