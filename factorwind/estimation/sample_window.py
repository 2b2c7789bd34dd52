"""The recent samples of a flight read in windows: what :mod:`factorwind.estimation.chunked` builds blocks from.

Windows (:func:`~factorwind.flightlog.iter_chunks`) are appended in time order; each series' pieces are
joined only when the series is asked for, so that a window's samples are not copied at every append.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np

from factorwind.errors import EstimationError
from factorwind.flightlog.flight import Flight

if TYPE_CHECKING:
    from pathlib import Path

SERIES = ("pose", "esc", "imu", "external_wrench", "collective_thrust")


class SampleWindow:
    """The recent samples of each series of a flight read in windows (``Flight`` windows appended in order)."""

    def __init__(self) -> None:
        self.parts: dict[str, list] = {}  # per series, its pieces in time order (joined when asked for)

    @property
    def series(self) -> dict[str, object]:
        """Each held series, its pieces joined (once: a window's pieces are not copied at every append)."""
        for parts in self.parts.values():
            if len(parts) > 1:
                parts[:] = [_join(parts)]
        return {name: parts[0] for name, parts in self.parts.items()}

    def add(self, chunk: Flight) -> None:
        """Append the samples of ``chunk`` (a window of :func:`~factorwind.flightlog.iter_chunks`)."""
        for name in SERIES:
            new = getattr(chunk, name, None)
            if new is not None and len(new.t):
                self.parts.setdefault(name, []).append(new)

    def end(self, name: str) -> float:
        """Time (s) of the newest sample of series ``name`` (−inf without one)."""
        parts = self.parts.get(name)
        return float(parts[-1].t[-1]) if parts else -np.inf

    def start(self, name: str) -> float:
        """Time (s) of the oldest held sample of series ``name`` (+inf without one)."""
        parts = self.parts.get(name)
        return float(parts[0].t[0]) if parts else np.inf

    def trim(self, since: float) -> None:
        """Drop samples before ``since`` (s), keeping two of each series for interpolation."""
        for name, s in self.series.items():
            keep = s.t >= since  # type: ignore[attr-defined]
            keep[-2:] = True
            if not keep.all():
                self.parts[name] = [_select(s, keep)]

    def flight(self, path: Path | None) -> Flight:
        """The held samples as a :class:`Flight` (the arrays are shared, not copied)."""
        f = Flight(path=path)
        for name, s in self.series.items():
            setattr(f, name, s)
        return f


def _arrays(s) -> dict[str, np.ndarray]:
    n = len(s.t)
    return {f.name: v for f in dataclasses.fields(s)
            if isinstance(v := getattr(s, f.name), np.ndarray) and v.shape[:1] == (n,)}


def _join(parts: list):
    arrays = [_arrays(p) for p in parts]
    for other in arrays[1:]:
        if set(other) != set(arrays[0]):
            raise EstimationError(f"{type(parts[0]).__name__}: fields {sorted(set(other) ^ set(arrays[0]))} are in "
                                  "some windows only")
    return dataclasses.replace(parts[0], **{k: np.concatenate([a[k] for a in arrays]) for k in arrays[0]})


def _select(s, keep: np.ndarray):
    return dataclasses.replace(s, **{k: v[keep] for k, v in _arrays(s).items()})
