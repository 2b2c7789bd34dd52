"""The campaign's map: every current result fused by ``factorwind map``, redone only when an input changed."""

from __future__ import annotations

import os
import time
from pathlib import Path

from factorwind import __version__
from factorwind.campaign.hashing import map_key
from factorwind.campaign.layout import MAP_PREFIX, partial_path, read_record, write_json


def map_paths(out: Path) -> tuple[Path, Path, Path]:
    """(OUT/map.npz, OUT/map.mcap, OUT/map.json)."""
    return out / f"{MAP_PREFIX}.npz", out / f"{MAP_PREFIX}.mcap", out / f"{MAP_PREFIX}.json"


def fuse(out: Path, results: list[dict], options: dict[str, object], quiet: bool = True, solver=None) -> dict:
    """Make what ``factorwind map`` makes of ``results`` (records with ``name``, ``key``, ``result``, ``flight``).

    ``options``: {dest: value} of the map verb's own options (grid, prior,
    time windows, ...).  Each estimate takes its positions from its flight
    (``--flight RESULT=FLIGHT``), as the map verb would from the estimate's
    ``source_flight``; the estimates are read from the flights' parts
    (:mod:`factorwind.campaign.parts`), which hold what the map verb would
    read.  ``solver``: solves each time bin (:func:`~factorwind.mapping.build_map`;
    None: in this process).  The map is written through temporaries and renamed
    into place; returns the map's record with ``status`` ``done`` or
    ``skipped`` (same inputs and options as the map already there).
    Raises :class:`~factorwind.errors.FactorwindError` as ``factorwind map`` does.
    """
    from factorwind.campaign.parts import current_part
    from factorwind.campaign.worker import parse_verb
    from factorwind.commands.map import make_map
    from factorwind.mapping.samples import samples_from_tracks

    npz, mcap, record = map_paths(out)
    key = map_key([(r["name"], r["key"]) for r in results], options, __version__)
    old = read_record(record)
    if old is not None and old.get("key") == key and npz.is_file() and mcap.is_file():
        return {**old, "status": "skipped"}
    record.unlink(missing_ok=True)
    start = time.perf_counter()
    prefix = partial_path(out / MAP_PREFIX)
    argv = ["map", *(r["result"] for r in results), "-o", str(prefix), "--quiet"]
    for r in results:
        argv += ["--flight", f"{r['result']}={r['flight']}"]
    args = parse_verb(argv)
    for dest, value in options.items():
        setattr(args, dest, value)
    tmp_npz, tmp_mcap = prefix.with_name(prefix.name + ".npz"), prefix.with_name(prefix.name + ".mcap")
    try:
        tracks = [current_part(out, r) for r in results]  # made by the workers; a missing one is made here
        wmap, _ = make_map(args, lambda show: samples_from_tracks(tracks, args.thin), solver=solver)
        os.replace(tmp_npz, npz)
        os.replace(tmp_mcap, mcap)
    finally:
        tmp_npz.unlink(missing_ok=True)
        tmp_mcap.unlink(missing_ok=True)
    entry = {"key": key, "npz": str(npz), "mcap": str(mcap), "flights": [r["name"] for r in results],
             "options": options, "factorwind": __version__, "wall_seconds": round(time.perf_counter() - start, 3),
             "phase_seconds": {k: round(v, 3) for k, v in wmap.seconds.items()}}
    write_json(record, entry)
    return {**entry, "status": "done"}
