"""The map's data: wind estimates with covariance, placed at the vehicle's positions.

Each input is either an estimate file (``/wind/smoothed`` or
``/wind/estimate``, written by ``factorwind estimate``) or a raw flight (then
estimated here with ``method="smooth"``).  An estimate file without
``/pose`` takes the positions from its flight: the one paired with it by
the caller, else the file named by its metadata key ``source_flight``
(absolute, relative to the working folder, or relative to the estimate
file's folder).  Positions are the pose interpolated linearly to the
estimates' absolute times (MCAP ``log_time``).

Estimates are thinned to one per ``thin`` seconds: the smoothed estimator's
error is correlated over about two wind states (measured lag-1 correlation
0.48 at 10 Hz, 0.09 at 0.2 s; ``docs/mapping.md``), so keeping every
estimate would count the same information about twice.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from factorwind.errors import FactorwindError

ESTIMATE_TOPICS = ("/wind/smoothed", "/wind/estimate")
"""Preferred first: the smoothed estimate uses the whole flight."""


@dataclass
class MapSamples:
    """N wind estimates with positions, from one or more flights.

    ``t`` (N,) s since ``t0_ns`` (the earliest input's first sample, shared
    by all flights); ``position`` (N, 3) NED m; ``wind`` (N, 3) NED m/s;
    ``covariance`` (N, 3, 3) (m/s)²; ``flight`` (N,) int index into
    ``sources`` (one name per flight).
    """

    t: np.ndarray
    position: np.ndarray
    wind: np.ndarray
    covariance: np.ndarray
    flight: np.ndarray
    sources: list[str]
    t0_ns: int = 0

    def __len__(self) -> int:
        return len(self.t)

    def thinned(self, step: float | None = None) -> MapSamples:
        """One estimate per ``step`` s per flight (None: twice each flight's median spacing)."""
        if step is not None and not step >= 0:
            raise FactorwindError(f"--thin: expected a non-negative interval in s, got {step!r}")
        keep = np.zeros(len(self), dtype=bool)
        for f in np.unique(self.flight):
            idx = np.flatnonzero(self.flight == f)
            t = self.t[idx]
            dt = step if step is not None else 2.0 * float(np.median(np.diff(t))) if len(t) > 1 else 0
            if dt > 0:
                bins = np.floor((t - t[0]) / dt + 1e-9).astype(np.int64)
                keep[idx] = np.r_[True, bins[1:] != bins[:-1]]
            else:
                keep[idx] = True
        return self.select(keep)

    def select(self, keep: np.ndarray) -> MapSamples:
        """The samples where ``keep`` (N,) bool is True."""
        return MapSamples(
            self.t[keep],
            self.position[keep],
            self.wind[keep],
            self.covariance[keep],
            self.flight[keep],
            self.sources,
            self.t0_ns,
        )


@dataclass
class Track:
    """One input's usable estimates, placed: ``t_ns`` (N,) absolute ns, ``position`` (N, 3) NED m,
    ``wind`` (N, 3) NED m/s, ``covariance`` (N, 3, 3) (m/s)², all finite and inside the pose's time span."""

    source: str
    t_ns: np.ndarray
    position: np.ndarray
    wind: np.ndarray
    covariance: np.ndarray


def _estimate_series(flight):
    for topic in ESTIMATE_TOPICS:
        if topic in flight.estimates:
            return flight.estimates[topic]
    return None


def _source_flight(path: Path, named: str | None) -> Path | None:
    if not named:
        return None
    candidate = Path(named)
    for p in (candidate, path.parent / candidate, path.parent / candidate.name):
        if p.is_file():
            return p
    return None


def positions_at(source: str, t_ns: np.ndarray, pose) -> tuple[np.ndarray, np.ndarray]:
    """(keep (N,) bool, position (M, 3)) of estimate times inside the pose's time span."""
    if pose is None or len(pose.t) < 2:
        raise FactorwindError(f"{source}: the flight has fewer than two /pose samples to place the estimates")
    ref = int(pose.t_ns[0])
    tp = (pose.t_ns - ref) * 1e-9
    te = (t_ns - ref) * 1e-9
    keep = (te >= tp[0]) & (te <= tp[-1])
    pos = np.stack([np.interp(te[keep], tp, pose.position[:, j]) for j in range(3)], axis=1)
    return keep, pos


def load_track(path: Path, pose_flight: Path | None = None, vehicle=None, progress: bool = False) -> Track:
    """The estimates of one input with their positions (see :func:`load_samples` for the arguments)."""
    from factorwind.flightlog import read_flight

    flight = read_flight(path, required=())
    series = _estimate_series(flight)
    source = str(path)
    if series is None:
        if flight.pose is None or flight.imu is None or flight.esc is None:
            raise FactorwindError(
                f"{path}: neither a wind estimate ({' or '.join(ESTIMATE_TOPICS)}) "
                "nor a flight with "
                "/pose, /imu and /esc to estimate the wind from"
            )
        from factorwind.estimation import EstimatorConfig, SensorNoise, estimate

        config = EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise")))
        if vehicle is not None:  # --vehicle replaces the attachment (an invalid one is then a warning)
            flight.use_vehicle(vehicle)
        veh = flight.vehicle
        if veh is None:
            raise FactorwindError(f"{path}: no vehicle.toml attachment; pass --vehicle FILE")
        if progress:
            print(f"estimating the wind of {path} (smooth)", file=sys.stderr)
        ws = estimate(flight, method="smooth", config=config, vehicle=veh, progress=progress)
        t_ns = flight.t0_ns + np.round(ws.t * 1e9).astype(np.int64)
        wind, cov, pose = ws.wind, ws.covariance, flight.pose
    else:
        t_ns, wind, cov = series.t_ns, series.wind, series.covariance
        pose = flight.pose
        if pose is None:
            other = pose_flight or _source_flight(path, flight.metadata.get("source_flight"))
            if other is None:
                named = flight.metadata.get("source_flight")
                hint = f" (its source_flight {named!r} is not found)" if named else ""
                raise FactorwindError(
                    f"{path}: the estimate has no /pose and no flight to take positions "
                    f"from{hint}; "
                    f"pass --flight {path}=FLIGHT.mcap"
                )
            pose = read_flight(other, required=("/pose",), topics=("/pose",)).pose  # its positions only
            source = f"{path} (positions from {other})"
    ok = np.all(np.isfinite(wind), axis=1) & np.all(np.isfinite(cov.reshape(len(cov), -1)), axis=1)
    keep, pos = positions_at(source, t_ns[ok], pose)
    if not keep.any():
        raise FactorwindError(f"{source}: no estimate falls within the time span of the flight's /pose")
    return Track(source, t_ns[ok][keep], pos, wind[ok][keep], cov[ok][keep])


def load_samples(paths, pairs=None, vehicle=None, thin: float | None = None, progress: bool = False) -> MapSamples:
    """Read every input and return all their estimates with positions.

    ``paths``: estimate files or raw flights; ``pairs``: {estimate path:
    flight path} for estimate files without /pose; ``vehicle``: a
    :class:`~factorwind.vehicle.Vehicle` for raw flights, in place of their
    attachment; ``thin`` s: keep one estimate per interval (None: twice the
    median estimate spacing of each input).
    """
    if not paths:
        raise FactorwindError("no input files")
    pairs = {Path(k).resolve(): Path(v) for k, v in (pairs or {}).items()}
    tracks = [load_track(Path(p), pairs.get(Path(p).resolve()), vehicle, progress) for p in paths]
    return samples_from_tracks(tracks, thin)


def samples_from_tracks(tracks: list[Track], thin: float | None = None) -> MapSamples:
    """The tracks' estimates as one input, in the given order (flight index = position in ``tracks``), thinned."""
    if not tracks:
        raise FactorwindError("no input files")
    t0 = min(int(tr.t_ns[0]) for tr in tracks)
    parts = [
        ((tr.t_ns - t0) * 1e-9, tr.position, tr.wind, tr.covariance, np.full(len(tr.t_ns), i))
        for i, tr in enumerate(tracks)
    ]
    cat = [np.concatenate(x) for x in zip(*parts, strict=True)]
    return MapSamples(*cat, sources=[tr.source for tr in tracks], t0_ns=t0).thinned(thin)
