"""Dask worker preload: the estimator's and the map's imports happen when the worker starts.

``factorwind campaign`` passes it to its local workers; on a cluster, start
workers with ``dask worker --preload factorwind.campaign.preload ...``.
Without it the first flight on each worker also pays the imports (seconds
to tens of seconds), which then shows in that flight's wall time and
real-time factor.  It only moves that cost: a failed import is left for the
flight to report.
"""

from __future__ import annotations

import importlib


def dask_setup(worker=None) -> None:
    """Import the modules a flight's task will need (called by Dask on the worker)."""
    for name in ("factorwind.cli", "factorwind.estimation", "factorwind.mapping", "factorwind.flightlog"):
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    from factorwind.campaign.worker import parse_verb

    parse_verb(["estimate", "-", "-o", "-"])  # builds and caches the parser with every verb
