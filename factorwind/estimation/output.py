"""Write wind estimates as flight-log MCAP (``/wind/estimate``, ``/wind/smoothed``) and CSV."""

from __future__ import annotations

import csv
import json
import os
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from factorwind import __version__
from factorwind.errors import FactorwindError
from factorwind.evaluation import IDENTITY_KEYS
from factorwind.flightlog import FlightWriter

CONTACT_TOPIC = {"/wind/estimate": "/contact", "/wind/smoothed": "/contact/smoothed"}
"""The contact-force topic written beside each graph method's wind topic (``consistency.contact_state``)."""

if TYPE_CHECKING:
    from collections.abc import Sequence

    from factorwind.estimation.config import EstimatorConfig
    from factorwind.estimation.series import WindSeries
    from factorwind.flightlog.flight import Flight


def write_estimates(path: str | Path, series_list: Sequence[WindSeries], flight: Flight,
                    config: EstimatorConfig | None = None) -> None:
    """One MCAP with a topic per series, the vehicle attachment and the run's metadata."""
    meta: dict[str, object] = {
        "generator": f"factorwind {__version__} estimate",
        "source_flight": str(flight.path),
        "methods": json.dumps([s.method for s in series_list]),
        "summary": json.dumps({s.method: s.summary.to_dict() for s in series_list}),
    }
    identity = {k: v for k, v in getattr(flight, "metadata", {}).items() if k in IDENTITY_KEYS}
    if identity:  # lets 'evaluate' tell when a truth file belongs to another flight
        meta["source_identity"] = json.dumps(identity)
    if config is not None:
        meta["config"] = json.dumps(asdict(config))
    t0 = int(getattr(flight, "t0_ns", 0))
    topics = [s.topic for s in series_list]
    if len(set(topics)) != len(topics):
        raise FactorwindError(f"methods {[s.method for s in series_list]} would write the same topic twice")
    with FlightWriter(path, vehicle_toml=getattr(flight, "vehicle_toml", None), metadata=meta) as w:
        for s in series_list:
            wind = s.wind.copy()
            if s.summary.horizontal_only:
                wind[:, 2] = np.where(np.isfinite(wind[:, 2]), wind[:, 2], 0.0)  # documented: vertical 0
            keep = np.all(np.isfinite(wind), axis=1)
            cov = s.covariance.reshape(len(s.t), -1)
            has_cov = bool(np.any(np.all(np.isfinite(cov), axis=1)))
            if has_cov:
                keep &= np.all(np.isfinite(cov), axis=1)
            t_ns = t0 + np.round(s.t[keep] * 1e9).astype(np.int64)
            fields: dict[str, object] = {"wind": wind[keep]}
            if has_cov:
                fields["covariance"] = cov[keep]
            if s.flags is not None:  # documented: a message carries "flags" only where a test found something
                fields["flags"] = [f for f, k in zip(s.flags, keep, strict=True) if k]
            w.write_topic(s.topic, t_ns, **fields)
            if s.contact is not None:
                c = s.contact
                w.write_topic(CONTACT_TOPIC[s.topic], t0 + np.round(c.t * 1e9).astype(np.int64), force=c.force,
                              covariance=c.covariance, probability=c.probability)


def write_csv(path: str | Path, series_list: Sequence[WindSeries]) -> None:
    """CSV: topic, t (s since the flight's start), wind N/E/D (m/s), σ N/E/D, covariance (9, row-major)."""
    path = Path(path)
    if not path.parent.is_dir():
        raise FactorwindError(f"{path}: cannot write: folder {path.parent} does not exist")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", newline="") as fh:
            out = csv.writer(fh)
            out.writerow(["topic", "t", "wind_n", "wind_e", "wind_d", "sigma_n", "sigma_e", "sigma_d"]
                         + [f"cov_{i}{j}" for i in range(3) for j in range(3)])
            for s in series_list:
                sig = s.sigma
                for k in range(len(s.t)):
                    if not np.all(np.isfinite(s.wind[k])):
                        continue
                    out.writerow([s.topic, f"{s.t[k]:.6f}", *(f"{x:.6g}" for x in s.wind[k]),
                                  *(f"{x:.6g}" for x in sig[k]), *(f"{x:.6g}" for x in s.covariance[k].ravel())])
        os.replace(tmp, path)
    except OSError as exc:
        from factorwind.outputs import reason

        raise FactorwindError(f"{path}: cannot write: {reason(exc)}") from None
    finally:
        tmp.unlink(missing_ok=True)
