"""A flight's part of the map, made on a worker: ``OUT/flights/NAME.map-part.npz``.

Reading a result and placing its estimates at the flight's positions
(:func:`~factorwind.mapping.samples.load_track`) is per flight, so the
workers do it (once a worker has no flight left, while the others finish
theirs: :mod:`factorwind.campaign.runner`) instead of the client doing it
for every flight after the last one.  The part holds that track (absolute
times in ns, NED positions, wind and covariance) exactly as the map verb
would read it; everything that depends on the map options (thinning, the
grid, the prior, the turbulence model) is done when the map is assembled,
so no map option can make a part stale.  A part is current when its key
matches: the flight's result key, the result's and the flight's paths (they
name the map's sources) and the part format.  A missing or stale part is
made again by whoever needs it; the npz is written beside its target and
renamed, like every campaign file.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from factorwind.campaign.hashing import canonical
from factorwind.campaign.layout import partial_path
from factorwind.mapping.samples import Track, load_track

PART_SUFFIX = ".map-part.npz"
PART_FORMAT = 1
"""Raised whenever the part's content changes meaning (old parts are then redone)."""


def part_path(out: Path, name: str) -> Path:
    return out / "flights" / f"{name}{PART_SUFFIX}"


def part_key(flight_key: str, result: str, flight: str) -> str:
    """The key of a part: the flight's result key, the result's and the flight's paths, the part format."""
    text = canonical({"result_key": flight_key, "result": result, "flight": flight, "format": PART_FORMAT})
    return hashlib.sha256(text.encode()).hexdigest()


def write_part(path: Path, key: str, result: str, flight: str) -> Track:
    """Read ``result`` (positions from ``flight``) into a track and write it to ``path``; returns the track.

    Raises :class:`~factorwind.errors.FactorwindError` as ``factorwind map`` would on this input.
    """
    track = load_track(Path(result), Path(flight))
    tmp = partial_path(path)
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, key=np.array(key), source=np.array(track.source), t_ns=track.t_ns,
                     position=track.position, wind=track.wind, covariance=track.covariance)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return track


def read_part(path: Path, key: str) -> Track | None:
    """The track stored at ``path`` when its key is ``key``; None when missing, unreadable or stale."""
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            return Track(str(z["source"]), z["t_ns"], z["position"], z["wind"], z["covariance"])
    except (OSError, ValueError, KeyError):
        return None


def current_part(out: Path, record: dict) -> Track:
    """The track of a finished flight (``record`` with ``name``, ``key``, ``result``, ``flight``): its part
    when current, else made now (and written for the next run)."""
    path = part_path(out, record["name"])
    key = part_key(record["key"], record["result"], record["flight"])
    track = read_part(path, key)
    return track if track is not None else write_part(path, key, record["result"], record["flight"])
