"""Content hashes that decide whether a campaign's result is still current.

A flight's result is current when its key matches: the SHA-256 of the
flight file's bytes, of every estimate setting that changes the result
(files such as ``--calibration`` by their content, not their path) and of
the factorwind version that computed it.  The flight's path is not part of
the key: moving the flights to other storage does not redo them.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

CHUNK = 1 << 20
"""Bytes read per step while hashing a file (bounded memory for large flights)."""


def file_digest(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes, read in 1 MiB chunks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while chunk := fh.read(CHUNK):
            h.update(chunk)
    return h.hexdigest()


def canonical(value: object) -> str:
    """A JSON text that is the same for equal settings (sorted keys, no whitespace)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=str)


def settings_digest(settings: dict[str, object], files: dict[str, str]) -> str:
    """SHA-256 of the estimate ``settings`` {option dest: value}, with the options in ``files`` hashed by content.

    ``files`` maps an option dest (e.g. ``"calibration"``) to the file it names;
    its value in the digest is the file's digest, so a calibration copied to
    another folder gives the same key and an edited one a new key.
    """
    body = dict(settings)
    for dest, path in files.items():
        body[dest] = {"sha256": file_digest(path)}
    return hashlib.sha256(canonical(body).encode()).hexdigest()


def flight_key(flight_sha256: str, settings_sha256: str, version: str) -> str:
    """The key of one flight's result: its bytes, the settings and the factorwind version."""
    text = canonical({"flight": flight_sha256, "settings": settings_sha256, "factorwind": version})
    return hashlib.sha256(text.encode()).hexdigest()


def map_key(results: list[tuple[str, str]], settings: dict[str, object], version: str) -> str:
    """The key of the fused map: the (name, flight key) of every result in order, the map settings, the version."""
    text = canonical({"results": results, "settings": settings, "factorwind": version})
    return hashlib.sha256(text.encode()).hexdigest()
