"""The live inputs and estimates as a flight-log v1 MCAP that ``estimate`` and ``evaluate`` read.

The samples exactly as they went into the estimator (``/imu``, ``/pose``, ``/esc``, SI, NED / FRD) and every
online estimate (``/wind/estimate`` with its covariance); ``t_ns`` is the autopilot's boot time in ns.  The
vehicle file is attached and the sensor noise the estimator used is in the metadata (``sensor_noise``), so
``factorwind estimate RECORDING`` builds the same graph.  Written through
:class:`~factorwind.flightlog.FlightWriter` to a temporary beside the target, renamed into place by
:meth:`Recorder.close` (on Ctrl-C / SIGTERM too; an unreadable partial file never exists).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from factorwind.flightlog import FlightWriter


def _ns(t) -> np.ndarray:
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


class Recorder:
    def __init__(self, path: str | Path, vehicle, noise, metadata: dict | None = None):
        meta = {"generator": "factorwind live", "sensor_noise": json.dumps(asdict(noise)), **(metadata or {})}
        self.path = Path(path)
        self.writer = FlightWriter(self.path, vehicle_toml=vehicle.text or None, metadata=meta)
        self.counts = {"/imu": 0, "/pose": 0, "/esc": 0, "/wind/estimate": 0}

    def samples(self, batch: dict[str, dict[str, np.ndarray]]) -> None:
        """Write one :meth:`~factorwind.live.receiver.Assembler.drain` batch."""
        for stream, arrays in batch.items():
            fields = {k: v for k, v in arrays.items() if k != "t"}
            self.writer.write_topic("/" + stream, _ns(arrays["t"]), **fields)
            self.counts["/" + stream] += len(arrays["t"])

    def estimate(self, t: float, wind, covariance) -> None:
        self.writer.write_wind_estimate("/wind/estimate", int(_ns(t)), wind, covariance)
        self.counts["/wind/estimate"] += 1

    def close(self) -> None:
        self.writer.close()

    def abort(self) -> None:
        self.writer.abort()
