"""Benchmark ``factorwind campaign``: N simulated survey flights, serial against a local Dask cluster.

    python scripts/bench_campaign.py --flights 6 --duration 60 --workers 2
    python scripts/bench_campaign.py --flights 40 --duration 300 --workers 2   # the issue's configuration

Simulates N ``survey`` flights with seeds 0..N-1 (cached in ``--work``; the
simulation is not timed), then

* serial: ``factorwind estimate FLIGHT --method smooth`` for every flight,
  one after another in this process, then ``factorwind map`` over the
  results (imports are warm: the serial time is the estimation alone);
* campaign: ``factorwind campaign`` over the same flights on a local cluster
  of ``--workers`` processes (the time includes starting the cluster and
  the workers' imports),

and prints both wall times, the speed-up, the CPU seconds of the estimates
in both (a figure that does not depend on what else the machine runs), the peak memory of the serial
process and of every worker, and whether the estimates and the map are
identical (largest difference; bit for bit is 0).  ``--json FILE`` also
writes the figures.
"""

from __future__ import annotations

import argparse
import json
import resource
import shlex
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from factorwind.campaign.layout import result_path
from factorwind.cli import main
from factorwind.flightlog import read_flight


def _flights(work: Path, n: int, duration: float, scenario: str) -> list[Path]:
    folder = work / "flights"
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for seed in range(n):
        path = folder / f"{scenario}-{duration:g}s-seed{seed:03d}.mcap"
        if not path.is_file():
            print(f"simulating {path.name}", file=sys.stderr)
            rc = main(["simulate", scenario, "--duration", f"{duration:g}", "--seed", str(seed), "-o", str(path),
                       "--quiet"])
            if rc:
                raise SystemExit(rc)
        paths.append(path)
    return paths


def _serial(flights: list[Path], out: Path) -> tuple[float, float, float, list[Path]]:
    """(estimate wall s, estimate CPU s, map wall s, results) of the verbs one after another."""
    (out / "flights").mkdir(parents=True, exist_ok=True)
    results = [result_path(out, f.stem) for f in flights]
    start, cpu = time.perf_counter(), time.process_time()
    for flight, result in zip(flights, results, strict=True):
        if main(["estimate", str(flight), "--method", "smooth", "-o", str(result), "--quiet"]):
            raise SystemExit(f"estimate failed on {flight}")
    mid, cpu = time.perf_counter(), time.process_time() - cpu
    if main(["map", *map(str, results), "-o", str(out / "map"), "--quiet"]):
        raise SystemExit("map failed")
    return mid - start, cpu, time.perf_counter() - mid, results


def _largest_difference(a: Path, b: Path) -> float:
    x = read_flight(a, required=()).estimates["/wind/smoothed"]
    y = read_flight(b, required=()).estimates["/wind/smoothed"]
    if x.wind.shape != y.wind.shape or not np.array_equal(x.t_ns, y.t_ns):
        return float("inf")
    return float(max(np.max(np.abs(x.wind - y.wind)), np.max(np.abs(x.covariance - y.covariance))))


def _map_difference(a: Path, b: Path) -> float:
    """Largest difference over the maps' numeric arrays (``sources`` names differ: other folders)."""
    worst = 0.0
    with np.load(a) as x, np.load(b) as y:
        for k in x.files:
            if x[k].dtype.kind in "fiu":
                if x[k].shape != y[k].shape:
                    return float("inf")
                d = np.abs(x[k].astype(float) - y[k].astype(float))
                worst = max(worst, float(np.nanmax(d)) if d.size else 0.0)
                if not np.array_equal(np.isnan(x[k].astype(float)), np.isnan(y[k].astype(float))):
                    return float("inf")
    return worst


def main_bench(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--flights", type=int, default=6, help="number of simulated flights (default 6)")
    p.add_argument("--duration", type=float, default=60.0, help="flight length in s (default 60)")
    p.add_argument("--workers", type=int, default=2, help="local Dask workers (default 2)")
    p.add_argument("--scenario", default="survey", help="simulator scenario (default survey)")
    p.add_argument("--work", type=Path, help="folder for the flights and outputs (default: a temporary one)")
    p.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    command = "python scripts/bench_campaign.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        work = args.work or Path(tmp)
        flights = _flights(work, args.flights, args.duration, args.scenario)
        serial_out, campaign_out = work / "serial", work / "campaign"
        for folder in (serial_out, campaign_out):  # a rerun must not skip: start from empty folders
            if folder.exists():
                for f in sorted(folder.rglob("*"), reverse=True):
                    f.unlink() if f.is_file() else f.rmdir()
        est_s, est_cpu, map_s, serial_results = _serial(flights, serial_out)
        serial_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        start = time.perf_counter()
        rc = main(["campaign", *map(str, flights), "-o", str(campaign_out), "--workers", str(args.workers),
                   "--quiet"])
        campaign_s = time.perf_counter() - start
        if rc:
            raise SystemExit(f"campaign failed (exit {rc}); see {campaign_out / 'campaign.json'}")
        report = json.loads((campaign_out / "campaign.json").read_text())
        peaks: dict[str, float] = {}
        busy: dict[str, float] = {}
        for r in report["flights"]:
            peaks[r["worker"]] = max(peaks.get(r["worker"], 0.0), r["peak_rss_mib"] or 0.0)
            busy[r["worker"]] = busy.get(r["worker"], 0.0) + r["wall_seconds"]
        est_diff = max(_largest_difference(a, result_path(campaign_out, f.stem))
                       for a, f in zip(serial_results, flights, strict=True))
        map_diff = _map_difference(serial_out / "map.npz", campaign_out / "map.npz")
        map_campaign_s = report["map"]["wall_seconds"]
        serial_s = est_s + map_s
        flown = sum(r["flight_seconds"] or 0.0 for r in report["flights"])
        worker_cpu = sum(r["cpu_seconds"] for r in report["flights"])
        figures = {
            "command": command, "flights": args.flights, "duration_s": args.duration, "workers": args.workers,
            "flight_seconds_total": flown, "serial_estimate_s": est_s, "serial_map_s": map_s, "serial_s": serial_s,
            "campaign_s": campaign_s, "campaign_map_s": map_campaign_s,
            "campaign_map_phase_s": report["map"].get("phase_seconds"),
            "speedup": serial_s / campaign_s, "speedup_estimates": est_s / (campaign_s - map_campaign_s),
            "serial_estimate_cpu_s": est_cpu, "worker_estimate_cpu_s": worker_cpu,
            "serial_peak_rss_mib": serial_rss, "worker_peak_rss_mib": peaks, "worker_busy_s": busy,
            "campaign_start_and_overhead_s": campaign_s - map_campaign_s - max(busy.values()),
            "largest_estimate_difference": est_diff, "largest_map_difference": map_diff,
        }
    print(command)
    print(f"{args.flights} x {args.duration:g} s {args.scenario} flights ({flown:.0f} s flown)")
    print(f"serial:   {serial_s:7.1f} s (estimates {est_s:.1f} s, map {map_s:.1f} s), peak {serial_rss:.0f} MiB")
    print(f"campaign: {campaign_s:7.1f} s on {args.workers} workers (map {map_campaign_s:.1f} s, cluster start "
          f"included); speed-up {figures['speedup']:.2f}x (estimates alone {figures['speedup_estimates']:.2f}x)")
    phases = report["map"].get("phase_seconds") or {}
    print("  campaign map: " + ", ".join(f"{k} {v:.1f} s" for k, v in phases.items())
          + f" (read parts, write files: {map_campaign_s - sum(phases.values()):.1f} s)")
    print(f"CPU of the estimates: serial {est_cpu:.1f} s, summed over the workers {worker_cpu:.1f} s "
          "(the campaign's own cost per flight; wall times depend on what else the machine runs)")
    for worker, peak in sorted(peaks.items()):
        print(f"  worker {worker}: busy {busy[worker]:.1f} s on its flights, peak {peak:.0f} MiB")
    print(f"  cluster start, imports and scheduling: {figures['campaign_start_and_overhead_s']:.1f} s "
          "(campaign time - map - the busiest worker)")
    same = est_diff <= 1e-9 and map_diff <= 1e-9
    print(f"identical: {'yes' if same else 'NO'} (largest difference: estimates {est_diff:.3g}, map {map_diff:.3g})")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=1) + "\n")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main_bench())
