"""Where a campaign keeps its files under ``OUT/``, and how each is written whole or not at all.

    OUT/flights/NAME.wind.mcap   the flight's estimate, as ``factorwind estimate`` writes it
    OUT/flights/NAME.wind.json   its record: content key, wall time, real-time factor, worker
    OUT/flights/NAME.map-part.npz its part of the map (:mod:`factorwind.campaign.parts`)
    OUT/map.npz, OUT/map.mcap    the fused map, as ``factorwind map -o OUT/map`` writes it
    OUT/map.json                 the map's record (its key)
    OUT/campaign.json            the report: every flight's status, error, timing; the map

A result counts only when its record exists and carries the current key.
The record is deleted before a result is replaced and written after it is
in place, so an interruption at any point leaves either a complete result
with its record or something the next run redoes.  Temporaries are hidden
files beside their target with ``partial`` in the name.
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path

from factorwind.errors import FactorwindError

RESULT_SUFFIX = ".wind.mcap"
RECORD_SUFFIX = ".wind.json"
MAP_PREFIX = "map"
REPORT = "campaign.json"


def flight_name(flight: str | Path) -> str:
    """NAME of a flight's result: its file name without ``.mcap``."""
    name = Path(flight).name
    return name[: -len(".mcap")] if name.lower().endswith(".mcap") else name


def result_path(out: Path, name: str) -> Path:
    return out / "flights" / f"{name}{RESULT_SUFFIX}"


def record_path(out: Path, name: str) -> Path:
    return out / "flights" / f"{name}{RECORD_SUFFIX}"


def partial_path(target: Path) -> Path:
    """A unique hidden temporary beside ``target`` (same folder, so ``os.replace`` is atomic)."""
    return target.with_name(f".{target.name}.{secrets.token_hex(4)}.partial{target.suffix}")


def write_json(path: Path, data: object) -> None:
    """Write ``data`` as JSON to ``path`` through a temporary and a rename."""
    tmp = partial_path(path)
    try:
        tmp.write_text(json.dumps(data, indent=1, sort_keys=False) + "\n")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_record(path: Path) -> dict | None:
    """The record at ``path``, or None when it is missing or unreadable (the result is then redone)."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def remove_partials(out: Path, names: list[str]) -> int:
    """Delete the temporaries an interrupted run left for these flights; returns how many."""
    folder = out / "flights"
    if not folder.is_dir():
        return 0
    heads = tuple(h for n in names for h in (f".{n}.wind.", f"..{n}.wind.", f".{n}.map-part."))
    removed = 0
    for f in folder.iterdir():
        if f.name.startswith(heads) and ".partial" in f.name:
            f.unlink(missing_ok=True)
            removed += 1
    return removed


def prepare_output(out: Path) -> None:
    """Create ``OUT/flights``; one-line error when OUT is a file or cannot be created."""
    if out.exists() and not out.is_dir():
        raise FactorwindError(f"{out}: -o must name a folder, and this is a file")
    try:
        (out / "flights").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FactorwindError(f"{out}: cannot create the campaign folder: {exc.strerror}") from None
