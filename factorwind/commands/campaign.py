"""``factorwind campaign``: many flights estimated on a Dask cluster and fused into one map."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "campaign"
HELP = "estimate many flights as Dask tasks (local workers or a cluster) and fuse them into one map"
DESCRIPTION = (
    "Every FLIGHT is estimated as `factorwind estimate` would, each as a task on dask.distributed (a local "
    "cluster of --workers processes, or the cluster behind --scheduler), into OUT/flights/NAME.wind.mcap; "
    "then all results are fused as `factorwind map` would into OUT/map.npz and OUT/map.mcap. A flight whose "
    "bytes, settings and factorwind version match an existing result is skipped; a failed flight is reported "
    "in OUT/campaign.json with its one-line error and the campaign goes on. Exit status 1 when some flight "
    'failed. Needs pip install "factorwind[campaign]". See docs/campaigns.md.'
)

ESTIMATE_SKIP = frozenset({"flight", "output", "csv", "quiet"})
"""Estimate options the campaign sets itself (one input and output per flight, always quiet)."""
MAP_SKIP = frozenset({"inputs", "output", "flight", "vehicle", "quiet"})
"""Map options the campaign sets itself (its inputs are the results, positions from their flights)."""
FILE_OPTIONS = ("vehicle", "calibration")
"""Estimate dests that may name a file: made absolute (workers elsewhere find the same file), hashed by content."""


def _dest(names: tuple[str, ...], kwargs: dict) -> str:
    if "dest" in kwargs:
        return kwargs["dest"]
    if not names[0].startswith("-"):
        return names[0]
    long = next((n for n in names if n.startswith("--")), names[0])
    return long.lstrip("-").replace("-", "_")


class _Forward:
    """Stands in for a parser in another verb's ``add_arguments``: adds its options to ``group``, minus ``skip``.

    Records the dests it added, so the campaign can hand exactly those values
    to that verb.  An option whose name the campaign already has is left out
    (kept by the verb that added it first) rather than breaking the CLI.
    """

    def __init__(self, group, skip: frozenset[str], overrides: dict[str, dict] | None = None):
        self.group, self.skip, self.overrides = group, skip, overrides or {}
        self.dests: list[str] = []

    def add_argument(self, *names, **kwargs):
        dest = _dest(names, kwargs)
        if dest in self.skip:
            return None
        kwargs |= self.overrides.get(dest, {})
        try:
            action = self.group.add_argument(*names, **kwargs)
        except argparse.ArgumentError:
            return None
        self.dests.append(action.dest)
        return action


def add_arguments(p):
    from factorwind.commands import estimate, map

    p.add_argument("flights", nargs="+", metavar="FLIGHT.mcap", help="flight logs (MCAP, flight-log format v1)")
    p.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="campaign folder: OUT/flights/NAME.wind.mcap, OUT/map.npz, OUT/map.mcap, OUT/campaign.json")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None,
                       help="local worker processes, one flight each at a time (default: one per core)")
    where.add_argument("--scheduler", metavar="tcp://HOST:8786",
                       help="address of a running Dask scheduler; its workers must see the flights and OUT "
                            "at the same paths")
    p.add_argument("--memory-limit", metavar="SIZE",
                   help="memory per local worker, Dask syntax such as 4GiB (default: RAM / workers); "
                        "a worker above it is restarted and its flight retried")
    p.add_argument("--no-map", action="store_true", help="estimate the flights only")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    est = _Forward(p.add_argument_group("estimate options (as for `factorwind estimate`)"), ESTIMATE_SKIP,
                   {"method": {"default": "smooth",
                               "help": "online, fixed-lag, smooth, a baseline, or several separated by commas "
                                       "(default: smooth, the estimate the map prefers)"}})
    estimate.add_arguments(est)
    grid = _Forward(p.add_argument_group("map options (as for `factorwind map`)"), MAP_SKIP)
    map.add_arguments(grid)
    p.set_defaults(_forwarded={"estimate": est.dests, "map": grid.dests})


def forwarded(args, verb: str) -> dict[str, object]:
    """{dest: value} of the options the campaign hands to ``verb`` (estimate or map), paths made absolute."""
    values = {}
    for dest in args._forwarded[verb]:
        value = getattr(args, dest)
        if value is not None and (dest == "plot" or (dest in FILE_OPTIONS and Path(value).is_file())):
            value = str(Path(value).resolve())
        values[dest] = value
    return values


def run(args) -> int:
    from factorwind.campaign import Campaign, run_campaign
    from factorwind.campaign.runner import default_workers
    from factorwind.errors import FactorwindError

    if getattr(args, "calibration", None) and not Path(args.calibration).is_file():
        raise FactorwindError(f"--calibration {args.calibration}: no such file")
    campaign = Campaign(
        flights=[Path(f) for f in args.flights],
        out=Path(args.output),
        estimate=forwarded(args, "estimate"),
        files=tuple(d for d in FILE_OPTIONS if d in args._forwarded["estimate"]),
        map_options=None if args.no_map else forwarded(args, "map"),
        workers=default_workers() if args.workers is None else args.workers,
        scheduler=args.scheduler,
        memory_limit=args.memory_limit,
        progress=not args.quiet and sys.stderr.isatty(),
        quiet=args.quiet,
    )
    report = run_campaign(campaign)
    if not args.quiet:
        for r in report["flights"]:
            if r["status"] == "failed":
                print(f"  failed: {r['name']}: {r['error']}", file=sys.stderr)
        counts = report["counts"]
        m = report["map"]
        where = f"map {m['npz']} ({m['status']})" if m else "no map"
        print(f"campaign: {counts.get('done', 0)} estimated, {counts.get('skipped', 0)} skipped (current), "
              f"{counts.get('failed', 0)} failed; {where}; report {Path(args.output) / 'campaign.json'}",
              file=sys.stderr)
    return 1 if report["counts"].get("failed") else 0
