"""The sample buffers of :class:`~factorwind.estimation.stream.OnlineEstimator`: checked on arrival, sliced
around an interval, trimmed to the history.

A buffer maps each stream (``imu``, ``esc``, ``pose``) to its arrays: ``t`` (N,) s and the fields of
:data:`FIELDS` (body FRD / NED, SI units, as the ``add_*`` methods state).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from factorwind.errors import EstimationError
from factorwind.flightlog.flight import Esc, Imu, Pose

if TYPE_CHECKING:
    from numpy.typing import ArrayLike



class Buffer(dict):
    """stream → its arrays.  Appended chunks wait in ``pending`` and are joined when the stream is read, so
    that pushing a few samples at a time costs what they cost, not the held window; ``first``, ``last`` (s)
    and ``count`` per stream are kept without joining."""

    def __init__(self) -> None:
        super().__init__()
        self.pending: dict[str, list[dict[str, np.ndarray]]] = {}
        self.first: dict[str, float] = {}
        self.last: dict[str, float] = {}
        self.count: dict[str, int] = {}

    def add(self, stream: str, arrays: dict[str, np.ndarray]) -> None:
        """Append checked arrays (``t`` first) of ``stream``."""
        t = arrays["t"]
        if stream not in self:
            super().__setitem__(stream, arrays)
            self.first[stream], self.count[stream] = float(t[0]), 0
        else:
            self.pending.setdefault(stream, []).append(arrays)
        self.last[stream] = float(t[-1])
        self.count[stream] += len(t)

    def __getitem__(self, stream: str) -> dict[str, np.ndarray]:
        chunks = self.pending.pop(stream, None)
        if chunks:
            old = super().__getitem__(stream)
            super().__setitem__(stream, {k: np.concatenate([old[k], *(c[k] for c in chunks)]) for k in old})
        return super().__getitem__(stream)

    def get(self, stream: str, default: dict[str, np.ndarray] | None = None  # type: ignore[override]
            ) -> dict[str, np.ndarray] | None:
        return self[stream] if stream in self else default

    def values(self) -> list[dict[str, np.ndarray]]:  # type: ignore[override]
        return [self[s] for s in list(self)]

    def items(self) -> list[tuple[str, dict[str, np.ndarray]]]:  # type: ignore[override]
        return [(s, self[s]) for s in list(self)]

    def replace(self, stream: str, arrays: dict[str, np.ndarray]) -> None:
        """Put ``arrays`` (the joined stream, trimmed) in place of the stream's."""
        super().__setitem__(stream, arrays)
        self.first[stream], self.count[stream] = float(arrays["t"][0]), len(arrays["t"])

# per stream, each field and its width (None: one column per rotor)
FIELDS = {
    "imu": (("accel", 3), ("gyro", 3)),
    "esc": (("rotor_speed", None), ("current", None)),
    "pose": (("position", 3), ("velocity", 3), ("orientation", 4)),
}


def append(buf: Buffer, stream: str, t: ArrayLike, n_rotors: int, **fields: ArrayLike) -> None:
    """Check samples of ``stream`` (one :class:`EstimationError` line naming the call and field) and append
    them to ``buf``."""
    where = f"OnlineEstimator.add_{stream}"
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1 or len(t) == 0:
        raise EstimationError(f"{where}: t: expected a non-empty (N,) array of seconds, got shape {t.shape}")
    spec = FIELDS[stream] + ((("angular_velocity", 3),) if "angular_velocity" in fields else ())
    old = super(Buffer, buf).get(stream)  # its first chunk: the fields only
    if old is not None and set(old) != {"t", *(name for name, _ in spec)}:
        raise EstimationError(f"{where}: angular_velocity: given in some calls and not in others")
    arrays = _shaped(where, spec, len(t), n_rotors, fields)
    for name, a in {"t": t[:, None], **arrays}.items():
        bad = ~np.all(np.isfinite(a), axis=1)
        if bad.any():
            raise EstimationError(f"{where}: {name}: sample {int(np.argmax(bad))} is not finite")
    if "orientation" in arrays:
        norm = np.linalg.norm(arrays["orientation"], axis=1)
        bad = np.abs(norm - 1.0) > 1e-3
        if bad.any():
            i = int(np.argmax(bad))
            raise EstimationError(f"{where}: orientation: sample {i} has norm {norm[i]:.4g}; expected a unit "
                                  "quaternion [w, x, y, z]")
    last = buf.last.get(stream, -np.inf)
    steps = np.diff(np.r_[last, t])
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise EstimationError(f"{where}: t: sample {i} ({t[i]:.6f} s) is not after the previous one "
                              f"({(last if i == 0 else t[i - 1]):.6f} s); samples must arrive in time order")
    buf.add(stream, {"t": t, **arrays})


def _shaped(where: str, spec, n: int, n_rotors: int, fields: dict) -> dict[str, np.ndarray]:
    arrays = {}
    for name, width in spec:
        width = n_rotors if width is None else width
        try:
            a = np.asarray(fields[name], dtype=float).reshape(n, -1)
        except ValueError:
            a = None
        if a is None or a.shape != (n, width):
            raise EstimationError(f"{where}: {name}: expected shape ({n}, {width}), got {np.shape(fields[name])}")
        arrays[name] = a
    return arrays


def bracketing(b: dict[str, np.ndarray], lo: float, hi: float) -> dict[str, np.ndarray]:
    """The samples of one stream's arrays ``b`` in [lo, hi] (s) and one on each side (at least two): what
    interpolation and gap checks inside [lo, hi] read, so that they give what the whole stream gives."""
    t = b["t"]
    i1 = min(int(np.searchsorted(t, hi, side="right")) + 1, len(t))
    i0 = max(min(int(np.searchsorted(t, lo, side="left")) - 1, i1 - 2), 0)
    return {name: v[i0:i1] for name, v in b.items()}


def trim(buf: Buffer, since: float) -> None:
    """Drop the samples before ``since`` (s), keeping the last two of each stream (interpolation brackets)."""
    for stream, b in buf.items():
        i = min(int(np.searchsorted(b["t"], since, side="left")), len(b["t"]) - 2)
        if i > 0:
            buf.replace(stream, {k: v[i:] for k, v in b.items()})


def as_pose(p: dict[str, np.ndarray]) -> Pose:
    """The arrays of the ``pose`` stream as a :class:`~factorwind.flightlog.flight.Pose`."""
    return Pose(p["t"], position=p["position"], velocity=p["velocity"], orientation=p["orientation"],
                angular_velocity=p.get("angular_velocity"))


def as_esc(e: dict[str, np.ndarray]) -> Esc:
    """The arrays of the ``esc`` stream as an :class:`~factorwind.flightlog.flight.Esc`."""
    return Esc(e["t"], rotor_speed=e["rotor_speed"], current=e["current"])


def as_imu(i: dict[str, np.ndarray]) -> Imu:
    """The arrays of the ``imu`` stream as an :class:`~factorwind.flightlog.flight.Imu`."""
    return Imu(i["t"], accel=i["accel"], gyro=i["gyro"])
