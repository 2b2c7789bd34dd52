"""A live Foxglove WebSocket server (the ``foxglove-sdk`` package) showing the estimate during the flight.

Channels (JSON, schemas below), stamped with the autopilot time the message stands for:

* ``/wind``: per estimate, the wind (NED m/s) ``north``/``east``/``down``, its σ, the ±2σ bounds
  (``north_lo``/``north_hi`` …) and the horizontal ``speed`` (m/s) and ``direction_from_deg`` (where the wind
  blows from, degrees clockwise from north);
* ``/rotor_power``: per estimate, each rotor's mean shaft power over the interval, W (motor torque from the
  current, (k_q0 − k_q1 I) I, times the rotor speed; the vehicle's rotor order and names);
* ``/input_rates``: once a second, messages per second per MAVLink type, and the drop counters.

Open Foxglove, "Open connection", ``ws://HOST:PORT``; plot ``/wind.north``, ``/wind.north_lo`` … .
"""

from __future__ import annotations

import math

import numpy as np

from factorwind.live.dialect import INSTALL_HINT, LiveError

_NUM = {"type": "number"}
WIND_SCHEMA = {
    "type": "object", "title": "factorwind.LiveWind",
    "properties": {"t": _NUM, **{f"{a}{s}": _NUM for a in ("north", "east", "down") for s in ("", "_sigma", "_lo",
                                                                                              "_hi")},
                   "speed": _NUM, "direction_from_deg": _NUM},
}
POWER_SCHEMA = {"type": "object", "title": "factorwind.RotorPower",
                "properties": {"t": _NUM, "power": {"type": "array", "items": _NUM},
                               "rotors": {"type": "array", "items": {"type": "string"}}}}
RATES_SCHEMA = {"type": "object", "title": "factorwind.InputRates",
                "properties": {"rates_hz": {"type": "object"}, "drops": {"type": "object"}}}


def wind_message(t: float, wind, covariance) -> dict:
    """The ``/wind`` message of one estimate."""
    sigma = np.sqrt(np.maximum(np.diag(np.asarray(covariance, dtype=float)), 0.0))
    out = {"t": float(t)}
    for i, axis in enumerate(("north", "east", "down")):
        out[axis] = float(wind[i])
        out[axis + "_sigma"] = float(sigma[i])
        out[axis + "_lo"] = float(wind[i] - 2 * sigma[i])
        out[axis + "_hi"] = float(wind[i] + 2 * sigma[i])
    out["speed"] = float(math.hypot(wind[0], wind[1]))
    out["direction_from_deg"] = float(math.degrees(math.atan2(-wind[1], -wind[0])) % 360.0)
    return out


class FoxgloveView:
    """A Foxglove WebSocket server on ``host:port`` (0: any free port; ``.port`` tells which)."""

    def __init__(self, vehicle, port: int = 8765, host: str = "127.0.0.1"):
        try:
            import foxglove
        except ImportError:
            raise LiveError(f"--foxglove needs foxglove-sdk: {INSTALL_HINT}") from None
        self.vehicle = vehicle
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="factorwind live", host=host, port=port, context=self.context)
        except Exception as exc:  # the SDK raises its own error types for a port in use
            raise LiveError(f"--foxglove {port}: cannot start the WebSocket server on {host}: {exc}") from None
        self.port = self.server.port
        ch = foxglove.Channel
        self.wind = ch("/wind", schema=WIND_SCHEMA, context=self.context)
        self.power = ch("/rotor_power", schema=POWER_SCHEMA, context=self.context)
        self.rates = ch("/input_rates", schema=RATES_SCHEMA, context=self.context)
        self._names = [r.name for r in vehicle.rotors]

    def estimate(self, t: float, wind, covariance, esc: dict | None = None) -> None:
        """Publish one estimate; ``esc``: the ESC samples of its interval (``rotor_speed``, ``current``)."""
        ns = max(int(round(t * 1e9)), 0)
        self.wind.log(wind_message(t, wind, covariance), log_time=ns)
        if esc is not None and len(esc["t"]):
            from factors.motor import motor_power

            p = motor_power(esc["current"], esc["rotor_speed"], self.vehicle.k_q0, self.vehicle.k_q1)
            self.power.log({"t": float(t), "power": np.mean(p, axis=0).tolist(), "rotors": self._names},
                           log_time=ns)

    def status(self, rates: dict, drops: dict, t: float | None) -> None:
        self.rates.log({"rates_hz": rates, "drops": drops},
                       log_time=None if t is None else max(int(round(t * 1e9)), 0))

    def close(self) -> None:
        self.server.stop()
