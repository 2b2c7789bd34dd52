"""WIND_COV out: each online estimate, back to the system (and UDP address) the inputs came from.

``time_usec`` is the autopilot boot time the estimate stands for (its interval's middle), in µs; the wind
and accuracy fields are :func:`factorwind.live.units.wind_cov_fields`.  ``wind_alt`` is NaN: the estimator
knows the local position, not the altitude above mean sea level the field asks for.
"""

from __future__ import annotations

import math

from factorwind.live import units


class WindCovSender:
    """Packs WIND_COV with ``conn``'s MAVLink encoder and writes it to the target system's address."""

    def __init__(self, conn):
        self.conn = conn
        self.sent = 0

    def send(self, t: float, wind, covariance, address=None) -> bytes:
        """Send one estimate (``t`` s boot time, ``wind`` (3,) NED m/s, ``covariance`` (3, 3)); returns the packet.

        ``address``: the UDP address the target system's packets came from (a listening UDP connection
        answers there only, not to every peer it has heard), else the connection's own destination.
        """
        f = units.wind_cov_fields(wind, covariance)
        msg = self.conn.mav.wind_cov_encode(int(round(t * 1e6)), f["wind_x"], f["wind_y"], f["wind_z"],
                                            f["var_horiz"], f["var_vert"], math.nan, f["horiz_accuracy"],
                                            f["vert_accuracy"])
        buf = msg.pack(self.conn.mav)
        port = getattr(self.conn, "port", None)
        if address is not None and getattr(self.conn, "udp_server", False) and port is not None:
            try:
                port.sendto(buf, address)
            except OSError:
                return buf  # the link is down; the next estimate tries again
        else:
            self.conn.write(buf)
        self.sent += 1
        return buf
