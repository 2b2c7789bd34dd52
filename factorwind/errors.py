"""The project's exception hierarchy.

Every bad input (file, vehicle description, option, flight log) raises a
:class:`FactorwindError` whose message names the place (file, topic, field,
sample) and what was expected.  The CLI prints that message as one line and
exits non-zero; nothing else in the library lets a traceback from numpy or
GTSAM reach the user.
"""

from __future__ import annotations


class FactorwindError(Exception):
    """Base class of every error factorwind raises on purpose."""


class VehicleError(FactorwindError):
    """A vehicle description file is missing, malformed or out of range."""


class FlightLogError(FactorwindError):
    """A flight log cannot be read or written as flight-log format v1."""


class EstimationError(FactorwindError):
    """The requested estimation cannot run on the given data."""


class CalibrationError(FactorwindError):
    """A calibration file or calibration fit is unusable."""


class FlightLogWarning(UserWarning):
    """A flight log is usable but imperfect (for example a gap in a topic)."""


class OutputError(FactorwindError):
    """An output file cannot be written where the user asked (missing folder, read-only, immutable...)."""
