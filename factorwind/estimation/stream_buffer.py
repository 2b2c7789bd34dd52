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

Buffer = dict[str, dict[str, np.ndarray]]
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
    old = buf.get(stream)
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
    last = old["t"][-1] if old is not None else -np.inf
    steps = np.diff(np.r_[last, t])
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0))
        raise EstimationError(f"{where}: t: sample {i} ({t[i]:.6f} s) is not after the previous one "
                              f"({(last if i == 0 else t[i - 1]):.6f} s); samples must arrive in time order")
    if old is None:
        buf[stream] = {"t": t, **arrays}
    else:
        buf[stream] = {k: np.concatenate([old[k], v]) for k, v in {"t": t, **arrays}.items()}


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
        keep = b["t"] >= since
        keep[-2:] = True
        if not keep.all():
            buf[stream] = {k: v[keep] for k, v in b.items()}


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
