"""The live inputs and estimates as a flight-log v1 MCAP that ``estimate`` and ``evaluate`` read.

The samples exactly as they went into the estimator (``/imu``, ``/pose``, ``/esc``, SI, NED / FRD) and every
online estimate (``/wind/estimate`` with its covariance); ``t_ns`` is the autopilot's boot time in ns.  The
vehicle file is attached and the sensor noise the estimator used is in the metadata (``sensor_noise``), so
``factorwind estimate RECORDING`` builds the same graph.  Written through
:class:`~factorwind.flightlog.FlightWriter` to a temporary beside the target, renamed into place by
:meth:`Recorder.close` (on Ctrl-C / SIGTERM too; an unreadable partial file never exists).

With ``background`` (what ``live`` uses) the writing runs in a child process fed through a pipe: encoding the
samples costs ~35 µs each (JSON rows, MCAP records), ~0.3 of a core at 10× replay speed, which would otherwise
sit on the path from a datagram to its WIND_COV.  The child ignores Ctrl-C / SIGTERM (the live process closes
it), and closes the file if the live process goes away without doing so.
"""

from __future__ import annotations

import json
import multiprocessing
import queue as queue_module
import signal
from dataclasses import asdict
from pathlib import Path

import numpy as np

from factorwind.errors import FlightLogError
from factorwind.flightlog import FlightWriter

CLOSE_TIMEOUT = 120.0  # s the recording process may take to write its backlog and close the file


def _ns(t) -> np.ndarray:
    return np.round(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


class Recorder:
    def __init__(self, path: str | Path, vehicle, noise, metadata: dict | None = None, *, background: bool = False):
        meta = {"generator": "factorwind live", "sensor_noise": json.dumps(asdict(noise)), **(metadata or {})}
        self.path = Path(path)
        self.counts = {"/imu": 0, "/pose": 0, "/esc": 0, "/wind/estimate": 0}
        self.writer, self._pipe, self._child, self._error = None, None, None, None
        if not background:
            self.writer = FlightWriter(self.path, vehicle_toml=vehicle.text or None, metadata=meta)
            return
        ctx = multiprocessing.get_context("spawn")  # no fork of a process with the view's threads
        # samples go through a queue (its feeder thread writes the pipe: put never waits for the child);
        # the child's replies come back on a pipe
        self._queue, (self._pipe, theirs) = ctx.Queue(), ctx.Pipe(duplex=False)
        self._child = ctx.Process(target=write_in_child, args=(self._queue, theirs, str(self.path),
                                                               vehicle.text or None, meta),
                                  name="factorwind-recorder", daemon=False)
        self._child.start()
        theirs.close()
        kind, error = self._pipe.recv()
        if kind != "ready":
            self._child.join(10)
            raise FlightLogError(error)

    def _send(self, *message) -> None:
        if self.writer is not None:
            _apply(self.writer, message)
        elif self._error is None:
            if not self._child.is_alive():  # said once, at close
                self._error = f"{self.path}: the recording process stopped"
            else:
                self._queue.put(message)

    def samples(self, batch: dict[str, dict[str, np.ndarray]]) -> None:
        """Write one :meth:`~factorwind.live.receiver.Assembler.drain` batch."""
        self._send("samples", batch)
        for stream, arrays in batch.items():
            self.counts["/" + stream] += len(arrays["t"])

    def estimate(self, t: float, wind, covariance) -> None:
        self._send("estimate", float(t), np.asarray(wind), np.asarray(covariance))
        self.counts["/wind/estimate"] += 1

    def close(self) -> None:
        """Finish the file (renamed into place); :class:`FlightLogError` if writing failed."""
        self._finish("close")

    def abort(self) -> None:
        self._finish("abort")

    def _finish(self, how: str) -> None:
        if self.writer is not None:
            self.writer.close() if how == "close" else self.writer.abort()
            return
        if self._child is None:
            return
        child, self._child = self._child, None
        error = self._error
        try:
            self._queue.put((how,))
            # the child may still be writing a backlog
            if not self._pipe.poll(CLOSE_TIMEOUT):
                raise EOFError
            _, child_error = self._pipe.recv()
            error = error or child_error
        except (OSError, EOFError):
            error = error or f"{self.path}: the recording process stopped before closing the file"
        child.join(10)
        if child.is_alive():
            child.kill()
        self._queue.close()
        self._pipe.close()
        if error:
            raise FlightLogError(error)


def _apply(writer: FlightWriter, message: tuple) -> None:
    if message[0] == "samples":
        for stream, arrays in message[1].items():
            fields = {k: v for k, v in arrays.items() if k != "t"}
            writer.write_topic("/" + stream, _ns(arrays["t"]), **fields)
    elif message[0] == "estimate":
        _, t, wind, covariance = message
        writer.write_wind_estimate("/wind/estimate", int(_ns(t)), wind, covariance)


def write_in_child(queue, pipe, path: str, vehicle_toml: str | None, metadata: dict) -> None:
    """The recording process: one :class:`FlightWriter`, fed the parent's messages from ``queue`` until "close"
    or "abort" (or the parent's end: the file is then closed with what came); replies on ``pipe``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group: the parent closes us
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        writer = FlightWriter(path, vehicle_toml=vehicle_toml, metadata=metadata)
    except FlightLogError as exc:
        pipe.send(("error", str(exc)))
        return
    pipe.send(("ready", None))
    error = None
    parent = multiprocessing.parent_process()
    while True:
        try:
            message = queue.get(timeout=1.0)
        except queue_module.Empty:
            if parent is not None and not parent.is_alive():
                message = ("close",)
            else:
                continue
        except (EOFError, OSError):
            message = ("close",)
        if message[0] in ("close", "abort"):
            break
        if error is None:
            try:
                _apply(writer, message)
            except FlightLogError as exc:
                error = str(exc)
    try:
        writer.close() if message[0] == "close" else writer.abort()
    except FlightLogError as exc:
        error = error or str(exc)
    try:
        pipe.send(("closed", error))
    except OSError:
        pass
