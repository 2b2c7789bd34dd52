"""The live path: factorwind beside a flying (or simulated, or replayed) autopilot over MAVLink.

* :mod:`~factorwind.live.dialect`: factorwind's MAVLink dialect (ArduPilot's + PX4's ESC_INFO / ESC_STATUS),
  compiled by pymavlink's generator and cached; connections that speak it;
* :mod:`~factorwind.live.units`: every MAVLink ↔ factorwind unit and frame conversion, in one place;
* :mod:`~factorwind.live.receiver`: messages → time-ordered IMU, ESC and pose samples, with drop counters;
* :mod:`~factorwind.live.sender`: WIND_COV out;  :mod:`~factorwind.live.recorder`: a flight-log v1 recording;
* :mod:`~factorwind.live.view`: the live Foxglove WebSocket server;
* :mod:`~factorwind.live.session`: the loop of ``factorwind live``;
* :mod:`~factorwind.live.replay`: a flight log sent as MAVLink, with simulated link faults (``factorwind replay``).

Needs the ``live`` extra (pymavlink, foxglove-sdk); see ``docs/live.md``.
"""
