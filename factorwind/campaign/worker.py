"""One flight of a campaign, as a Dask task: hash it, skip it if current, else run ``factorwind estimate``.

This runs inside a worker process.  Only the task (paths and option values)
crosses the scheduler; the worker reads the flight from the shared storage
itself, so a worker holds one flight at a time, never the campaign.  The
estimate runs through the CLI layer, exactly as ``factorwind estimate FLIGHT
-o RESULT --quiet OPTIONS`` would.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import time
import warnings
from dataclasses import dataclass, field
from datetime import UTC, datetime
from functools import lru_cache
from pathlib import Path

from factorwind import __version__
from factorwind.campaign.hashing import file_digest, flight_key
from factorwind.campaign.layout import partial_path, read_record, record_path, result_path, write_json
from factorwind.errors import FactorwindError, FlightLogWarning


@dataclass(frozen=True)
class FlightTask:
    """What a worker needs for one flight: paths (absolute, on storage the worker sees) and option values.

    ``estimate``: {dest: value} of the estimate verb's options (``method``,
    ``calibration``, ...); ``settings_sha256``: their digest from
    :func:`~factorwind.campaign.hashing.settings_digest`.
    """

    flight: str
    name: str
    out: str
    settings_sha256: str
    estimate: dict[str, object] = field(default_factory=dict)


@lru_cache(maxsize=1)
def _parser():
    from factorwind.cli import build_parser

    return build_parser()


def parse_verb(argv: list[str]) -> argparse.Namespace:
    """The namespace ``factorwind ARGV`` would run (its verb's ``run`` is ``args._run``)."""
    return _parser().parse_args(argv)


def _run_estimate(task: FlightTask, output: Path) -> list[str]:
    """``factorwind estimate`` on the task's flight into ``output``; returns its flight-log warnings (gaps, ...)."""
    args = parse_verb(["estimate", task.flight, "-o", str(output), "--quiet"])
    for dest, value in task.estimate.items():
        setattr(args, dest, list(value) if isinstance(value, list) else value)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FlightLogWarning)  # as the CLI shows them: every one, on its own line
        args._run(args)
    return list(dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, FlightLogWarning)))


def _flight_seconds(result: Path) -> float | None:
    """Flight length in s from the result's run summary (None when no method reports it)."""
    from factorwind.flightlog import read_flight

    try:
        summary = json.loads(read_flight(result, required=()).metadata.get("summary", "{}"))
    except (FactorwindError, ValueError):
        return None
    seconds = [s["flight_seconds"] for s in summary.values() if isinstance(s, dict) and "flight_seconds" in s]
    return float(max(seconds)) if seconds else None


def _peak_rss_mib() -> float | None:
    """This process's peak resident memory in MiB (Linux reports KiB, macOS bytes)."""
    try:
        import resource
        import sys
    except ImportError:
        return None
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return round(peak / (2**20 if sys.platform == "darwin" else 2**10), 1)


def estimate_flight(task: FlightTask) -> dict:
    """Estimate one flight unless its current result exists; returns its record with ``status``.

    ``status`` is ``done`` (estimated now), ``skipped`` (the result's key
    matches) or ``failed`` (with ``error``, the one-line message
    ``factorwind estimate`` would print; a stale result is then removed).
    """
    start, cpu = time.perf_counter(), time.process_time()
    out = Path(task.out)
    result, record = result_path(out, task.name), record_path(out, task.name)
    base = {"name": task.name, "flight": task.flight, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        digest = file_digest(task.flight)
    except OSError as exc:
        return {**base, "status": "failed", "error": f"{task.flight}: cannot read: {exc.strerror}"}
    key = flight_key(digest, task.settings_sha256, __version__)
    old = read_record(record)
    if old is not None and old.get("key") == key and result.is_file():
        return {**old, "flight": task.flight, "result": str(result), "status": "skipped"}
    record.unlink(missing_ok=True)
    tmp = partial_path(result)
    try:
        caught = _run_estimate(task, tmp)
        os.replace(tmp, result)
    except Exception as exc:  # noqa: BLE001 - any failure of one flight is reported and the campaign goes on
        result.unlink(missing_ok=True)
        message = str(exc) if isinstance(exc, FactorwindError) else f"unexpected {type(exc).__name__}: {exc}"
        return {**base, "status": "failed", "error": message.splitlines()[0] if message else type(exc).__name__,
                "wall_seconds": round(time.perf_counter() - start, 3), "peak_rss_mib": _peak_rss_mib()}
    finally:
        tmp.unlink(missing_ok=True)
    flight_seconds = _flight_seconds(result)
    wall = time.perf_counter() - start
    entry = {**base, "result": str(result), "key": key, "flight_sha256": digest, "factorwind": __version__,
             "wall_seconds": round(wall, 3), "cpu_seconds": round(time.process_time() - cpu, 3),
             "flight_seconds": flight_seconds,
             "real_time_factor": round(flight_seconds / wall, 2) if flight_seconds else None,
             "peak_rss_mib": _peak_rss_mib(), "warnings": caught,
             "finished": datetime.now(UTC).isoformat(timespec="seconds")}
    write_json(record, entry)
    return {**entry, "status": "done"}


def make_map_part(out: str, record: dict) -> float | None:
    """A Dask task: make a finished flight's part of the map unless it is current; seconds it took.

    ``record``: the flight's record (``name``, ``key``, ``result``, ``flight``).
    A flight whose result cannot be placed (e.g. no /pose) gets no part
    (None): the map then reads it itself and reports the error as
    ``factorwind map`` would.
    """
    from factorwind.campaign.parts import current_part

    start = time.perf_counter()
    try:
        current_part(Path(out), record)
    except FactorwindError:
        return None
    return round(time.perf_counter() - start, 3)
