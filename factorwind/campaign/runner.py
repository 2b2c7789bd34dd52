"""Run a campaign: every flight a Dask task, progress and the report on the client, then the map.

The client (this process) only plans, submits and collects records; the
workers read and estimate the flights and make their map parts
(:mod:`factorwind.campaign.worker`, :mod:`factorwind.campaign.parts`), and
with two or more workers solve the map's two halves
(:mod:`factorwind.campaign.mapsolve`) while the client joins them.
A local cluster of N worker processes (one thread each: a flight's
smoothing is one GTSAM solve) is started unless a scheduler address is
given.  Dask reschedules a task whose worker died (up to its
``distributed.scheduler.allowed-failures``, then the flight is reported
failed); Ctrl-C cancels what is left and keeps every finished flight.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import signal
import sys
import threading
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from factorwind import __version__
from factorwind.campaign.hashing import settings_digest
from factorwind.campaign.layout import (
    REPORT,
    flight_name,
    prepare_output,
    record_path,
    remove_partials,
    write_json,
)
from factorwind.campaign.worker import FlightTask, estimate_flight, make_map_part
from factorwind.errors import FactorwindError

INSTALL_HINT = 'the campaign verb runs on Dask: pip install "factorwind[campaign]"'


@dataclass
class Campaign:
    """What to run: flights, output folder, the estimate and map options, and where.

    ``estimate``: {dest: value} of ``factorwind estimate``'s options;
    ``files``: the dests among them that may name files (hashed by content when they do);
    ``map_options``: {dest: value} of ``factorwind map``'s options, or None
    for no map; ``workers``: local worker processes (ignored with
    ``scheduler``, a ``tcp://HOST:PORT`` address); ``memory_limit`` per local
    worker (Dask's syntax, e.g. ``"4GiB"``; None: Dask's share of the RAM).
    """

    flights: list[Path]
    out: Path
    estimate: dict[str, object] = field(default_factory=dict)
    files: tuple[str, ...] = ()
    map_options: dict[str, object] | None = field(default_factory=dict)
    workers: int = 1
    scheduler: str | None = None
    memory_limit: str | None = None
    progress: bool = False
    quiet: bool = True


def _dask():
    try:
        import distributed
    except ImportError:
        raise FactorwindError(INSTALL_HINT) from None
    return distributed


def plan_tasks(campaign: Campaign) -> list[FlightTask]:
    """One task per flight, paths absolute; one-line errors for missing flights and clashing names."""
    names: dict[str, Path] = {}
    for f in campaign.flights:
        if not f.is_file():
            raise FactorwindError(f"{f}: no such flight file")
        name = flight_name(f)
        if name in names:
            if names[name].resolve() == f.resolve():
                raise FactorwindError(f"{f}: given twice")
            raise FactorwindError(f"{names[name]} and {f}: both would write flights/{name}.wind.mcap; rename one")
        names[name] = f
    named = {d: campaign.estimate.get(d) for d in campaign.files}
    files = {d: str(v) for d, v in named.items() if v is not None and Path(str(v)).is_file()}
    digest = settings_digest(campaign.estimate, files)
    out = str(campaign.out.resolve())
    return [FlightTask(str(f.resolve()), n, out, digest, dict(campaign.estimate)) for n, f in names.items()]


@contextmanager
def _client(campaign: Campaign):
    distributed = _dask()
    if campaign.scheduler:
        try:
            client = distributed.Client(campaign.scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise FactorwindError(f"--scheduler {campaign.scheduler}: cannot connect: {exc}") from None
        with client:
            yield client
        return
    if campaign.workers < 1:
        raise FactorwindError(f"--workers: expected at least 1, got {campaign.workers}")
    import dask

    dashboard = ":0" if importlib.util.find_spec("bokeh") else None
    # Dask's statistical profiler samples the running task's stack every 10 ms; it costs CPU per flight
    # (docs/campaigns.md, "Benchmark") and only feeds the dashboard's profile page.  The nanny's
    # MALLOC_TRIM_THRESHOLD_ fixes glibc's mmap threshold at 128 KiB, so every large array is mapped and
    # unmapped afresh: the map's halves then cost 1.5-1.9x the CPU they cost in one process.
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    environ.pop("MALLOC_TRIM_THRESHOLD_", None)
    with dask.config.set({"distributed.worker.profile.enabled": False, "distributed.nanny.pre-spawn-environ": environ}):
        cluster = distributed.LocalCluster(
            n_workers=campaign.workers, threads_per_worker=1, processes=True, dashboard_address=dashboard,
            memory_limit=campaign.memory_limit or "auto", silence_logs=logging.ERROR,
            preload=["factorwind.campaign.preload"])
    with cluster, distributed.Client(cluster) as client:
        yield client


def _dashboard(client, local: bool) -> str | None:
    """The dashboard's address; None for a local cluster without bokeh (which serves no dashboard)."""
    if local and not importlib.util.find_spec("bokeh"):
        return None
    return client.dashboard_link


def _report(campaign: Campaign, records: dict[str, dict], tasks: list[FlightTask], cluster: dict,
            started: float, map_record: dict | None) -> dict:
    flights = [records.get(t.name, {"name": t.name, "flight": t.flight, "status": "pending"}) for t in tasks]
    counts: dict[str, int] = {}
    for r in flights:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    report = {"factorwind": __version__, "finished": datetime.now(UTC).isoformat(timespec="seconds"),
              "wall_seconds": round(time.perf_counter() - started, 3), "cluster": cluster,
              "estimate": campaign.estimate, "counts": counts, "flights": flights, "map": map_record}
    write_json(campaign.out / REPORT, report)
    return report


def _failure(task: FlightTask, exc: BaseException) -> dict:
    text = str(exc).splitlines()[0] if str(exc) else ""
    return {"name": task.name, "flight": task.flight, "status": "failed",
            "error": f"dask: {type(exc).__name__}" + (f": {text}" if text else "")}


def run_campaign(campaign: Campaign) -> dict:
    """Estimate every flight on the cluster, then fuse the results into the map; returns the report.

    The report (also ``OUT/campaign.json``, rewritten after every flight) has
    per flight ``status`` (done, skipped, failed with ``error``), wall time,
    real-time factor, worker and its peak memory; ``counts``; ``map``.
    """
    from tqdm import tqdm

    started = time.perf_counter()
    _dask()  # without Dask, say so before anything else
    tasks = plan_tasks(campaign)
    if campaign.map_options is not None:
        from factorwind.commands.map import config_from_args

        config_from_args(_namespace(campaign.map_options))  # a bad grid option fails now, not after the flights
    records: dict[str, dict] = {}
    with _client(campaign) as client:
        prepare_output(campaign.out)  # only once the cluster is there: a bad --scheduler leaves nothing behind
        remove_partials(campaign.out, [t.name for t in tasks])
        link = _dashboard(client, local=not campaign.scheduler)
        n_workers = len(client.scheduler_info().get("workers", {}))
        cluster = {"scheduler": client.scheduler.address, "workers": n_workers, "dashboard": link}
        if not campaign.quiet:
            where = campaign.scheduler or f"a local cluster of {n_workers} worker process(es)"
            print(f"campaign: {len(tasks)} flight(s) on {where}; dask dashboard: "
                  f"{link or 'off (pip install bokeh to serve it)'}", file=sys.stderr)
        run_id = uuid.uuid4().hex[:8]
        futures = {client.submit(estimate_flight, t, key=f"estimate-{t.name}-{run_id}", pure=False): t
                   for t in tasks}
        bar = tqdm(total=len(tasks), unit="flight", disable=not campaign.progress, file=sys.stderr)
        parts = _MapParts(client, tasks, n_workers, run_id) if campaign.map_options is not None else None
        try:
            with _interrupt_flag() as stop:
                for future in _completed(futures, stop):
                    task = futures[future]
                    try:
                        records[task.name] = future.result()
                    except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: this flight fails, the rest go on
                        records[task.name] = _failure(task, exc)
                    future.release()
                    if parts is not None:
                        parts.submit_when_idle(records)
                    bar.update(1)
                    bar.set_postfix(failed=sum(r["status"] == "failed" for r in records.values()), refresh=False)
                    _report(campaign, records, tasks, cluster, started, None)
                if parts is not None:
                    parts.collect(records)
                if stop.is_set():  # Ctrl-C while the last parts were made: no map
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            client.cancel(list(futures) + (parts.futures() if parts is not None else []))
            for t in tasks:
                records.setdefault(t.name, {"name": t.name, "flight": t.flight, "status": "interrupted"})
            _report(campaign, records, tasks, cluster, started, None)
            if not campaign.quiet:
                done = sum(record_path(campaign.out, t.name).is_file() for t in tasks)
                print(f"campaign: stopping; {done} finished flight(s) stay in {campaign.out / 'flights'}, "
                      "the same command finishes the rest", file=sys.stderr)
            raise
        finally:
            bar.close()
        return _finish(campaign, records, tasks, cluster, started, _map_solver(client))


class _MapParts:
    """The flights' map parts (:mod:`factorwind.campaign.parts`) as Dask tasks, once a worker has no flight left.

    Made while the last flights are still running, the parts fill the time
    the first idle workers would otherwise wait, instead of adding to every
    flight; the ones left are shared by all workers after the last flight.
    """

    def __init__(self, client, tasks: list[FlightTask], n_workers: int, run_id: str):
        self.client, self.tasks, self.n_workers, self.run_id = client, tasks, max(1, n_workers), run_id
        self.pending: dict[str, object] = {}

    def submit_when_idle(self, records: dict[str, dict]) -> None:
        if len(self.tasks) - len(records) >= self.n_workers:  # every worker still has a flight
            return
        for t in self.tasks:
            r = records.get(t.name)
            if r is not None and r["status"] in ("done", "skipped") and t.name not in self.pending:
                key = f"map-part-{t.name}-{self.run_id}"
                self.pending[t.name] = self.client.submit(make_map_part, t.out, r, key=key, pure=False)

    def collect(self, records: dict[str, dict]) -> None:
        """Wait for every part; a part that failed is made by the map itself (which then reports its error)."""
        for name, future in self.pending.items():
            try:
                records[name]["map_part_seconds"] = future.result()
            except Exception:  # noqa: BLE001 - e.g. KilledWorker: the client makes this part when it maps
                records[name]["map_part_seconds"] = None

    def futures(self) -> list:
        return list(self.pending.values())


@contextmanager
def _interrupt_flag():
    """Ctrl-C sets an event instead of raising inside Dask's client calls (which can then hang on close).

    The loop over results checks the event and stops cleanly; a second
    Ctrl-C raises at once.  Outside the main thread, signals stay as they are.
    """
    stop = threading.Event()

    def handler(signum, frame):
        stop.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    try:
        old = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        yield stop
        return
    try:
        yield stop
    finally:
        signal.signal(signal.SIGINT, old)


def _completed(futures, stop: threading.Event, poll: float = 0.2):
    """The futures as they finish; raises KeyboardInterrupt once ``stop`` is set."""
    pending = _dask().as_completed(futures)
    while not pending.is_empty():
        if stop.is_set():
            raise KeyboardInterrupt
        ready = pending.next_batch(block=False)
        if not ready:
            time.sleep(poll)
        yield from ready
    if stop.is_set():
        raise KeyboardInterrupt


def _namespace(options: dict[str, object]):
    from argparse import Namespace

    return Namespace(**options)


def _map_solver(client):
    """The map's halves on two of the cluster's workers (:mod:`factorwind.campaign.mapsolve`); None with one."""
    from factorwind.campaign.mapsolve import two_worker_solver

    workers = sorted(client.scheduler_info().get("workers", {}))
    return two_worker_solver(client, workers) if len(workers) >= 2 else None


def _finish(campaign: Campaign, records: dict[str, dict], tasks: list[FlightTask], cluster: dict,
            started: float, solver=None) -> dict:
    from factorwind.campaign.fusion import fuse

    good = [records[t.name] for t in tasks if records[t.name]["status"] in ("done", "skipped")]
    map_record = None
    if campaign.map_options is not None and good:
        try:
            map_record = fuse(campaign.out, good, campaign.map_options, solver=solver)
        except FactorwindError as exc:
            _report(campaign, records, tasks, cluster, started, {"status": "failed", "error": str(exc)})
            raise
    return _report(campaign, records, tasks, cluster, started, map_record)


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)
