"""The graph's variable chains and their GTSAM symbols, by name.

Every variable is one element of a chain indexed by a state or an epoch:
the wind W(k) per wind-state interval, and per calibration epoch j the
force bias B(j), the drag parameters G(j) and the power gains S(j).  Code
names the chain (``WIND.key(k)``, ``chain_of(key) is POWER_GAIN``) instead of
comparing symbol characters.
"""

from __future__ import annotations

from dataclasses import dataclass

import gtsam


@dataclass(frozen=True)
class Chain:
    """A chain of vector variables: its GTSAM symbol character, a name for messages, and its unit."""

    char: str
    name: str
    unit: str

    def key(self, index: int) -> int:
        """The GTSAM key of element ``index``."""
        return gtsam.symbol(self.char, index)


WIND = Chain("w", "wind", "m/s, NED")
FORCE_BIAS = Chain("b", "force bias", "N, body FRD")
DRAG_PARAMETERS = Chain("g", "drag scale / quadratic drag", "1 per body axis, then N s^2/m^2 per body axis")
POWER_GAIN = Chain("s", "power gains", "1 per rotor")
CONTACT = Chain("c", "contact force", "N, body FRD")  # per wind-state interval, only where a contact was found

CHAINS = (WIND, FORCE_BIAS, DRAG_PARAMETERS, POWER_GAIN, CONTACT)
CALIBRATION_CHAINS = (FORCE_BIAS, DRAG_PARAMETERS, POWER_GAIN)
_BY_CHAR = {c.char: c for c in CHAINS}


def chain_of(key: int) -> Chain:
    """The chain a GTSAM key of the wind graph belongs to."""
    chain = _BY_CHAR.get(chr(gtsam.Symbol(key).chr()))
    if chain is None:
        raise ValueError(f"key {gtsam.Symbol(key).string()} belongs to no chain of the wind graph")
    return chain


def index_of(key: int) -> int:
    """The element index of a GTSAM key."""
    return int(gtsam.Symbol(key).index())


def chain_by_char(char: str) -> Chain | None:
    """The chain whose symbol character is ``char`` (case-insensitive), for GTSAM's messages."""
    return _BY_CHAR.get(char.lower())
