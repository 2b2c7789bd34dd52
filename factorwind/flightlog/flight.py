"""A flight in memory: one typed, time-sorted series per flight-log topic.

Every series holds N samples with time on axis 0: ``t`` (N,) float64 seconds
since :attr:`Flight.t0_ns`, ``t_ns`` (N,) int64 absolute MCAP ``log_time`` in
nanoseconds, and float64 arrays whose names, shapes, frames and units are the
message fields of :data:`~factorwind.flightlog.schema.TOPICS` (a 9-number
covariance in a message is a (N, 3, 3) array here).

A series made by hand for :func:`~factorwind.flightlog.write_flight` may leave
``t_ns`` as None: the writer then uses ``t0_ns + round(t * 1e9)``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from factorwind.errors import FlightLogWarning, VehicleError
from factorwind.flightlog.schema import TOPICS, VEHICLE_ATTACHMENT
from factorwind.vehicle import Vehicle, vehicle_from_toml


@dataclass(eq=False)
class Series:
    """Samples of one topic: ``t`` (N,) s since the flight's ``t0_ns``; ``t_ns`` (N,) int64 ns."""

    t: np.ndarray
    t_ns: np.ndarray | None = field(default=None, kw_only=True)

    def __len__(self) -> int:
        return len(self.t)


@dataclass(eq=False)
class Imu(Series):
    """``/imu``: accel (N, 3) specific force, body FRD, m/s²; gyro (N, 3) body rates, rad/s."""

    accel: np.ndarray
    gyro: np.ndarray


@dataclass(eq=False)
class Pose(Series):
    """``/pose``: the navigation solution.

    position (N, 3) NED m and velocity (N, 3) NED m/s of the centre of gravity;
    orientation (N, 4) unit quaternions [w, x, y, z] rotating body FRD → NED;
    optional angular_velocity (N, 3) body FRD rad/s; optional
    position_covariance (N, 3, 3) m² and velocity_covariance (N, 3, 3) (m/s)², NED.
    """

    position: np.ndarray
    velocity: np.ndarray
    orientation: np.ndarray
    angular_velocity: np.ndarray | None = None
    position_covariance: np.ndarray | None = None
    velocity_covariance: np.ndarray | None = None


@dataclass(eq=False)
class Esc(Series):
    """``/esc``: rotor_speed (N, n) rad/s, current (N, n) A, optional voltage (N, n) V.

    Columns follow the rotor order of the vehicle file.
    """

    rotor_speed: np.ndarray
    current: np.ndarray
    voltage: np.ndarray | None = None


@dataclass(eq=False)
class Wrench(Series):
    """``/external_wrench``: force (N, 3) N and torque (N, 3) N m about the CoG, body FRD."""

    force: np.ndarray
    torque: np.ndarray


@dataclass(eq=False)
class Wind(Series):
    """``/wind/truth``: wind (N, 3), the air's velocity at the vehicle, NED, m/s."""

    wind: np.ndarray


@dataclass(eq=False)
class WindEstimate(Series):
    """A wind estimate: wind (N, 3) NED m/s and its covariance (N, 3, 3) (m/s)², or None if the log has none;
    ``flags`` (N,) object array of tuples of strings, what the consistency tests found at each estimate
    (empty tuples where a message holds none; None for a series made without them)."""

    wind: np.ndarray
    covariance: np.ndarray | None = None
    flags: np.ndarray | None = None


@dataclass(eq=False)
class Contact(Series):
    """``/contact``: force (N, 3) body FRD N, its covariance (N, 3, 3) N², probability (N,) 0–1 that a contact acts."""

    force: np.ndarray
    covariance: np.ndarray
    probability: np.ndarray


@dataclass(eq=False)
class CollectiveThrust(Series):
    """``/collective_thrust``: thrust (N, 3), the sum of the rotors' thrust forces, body FRD, N."""

    thrust: np.ndarray


SERIES_TYPES: dict[str, type[Series]] = {
    "factorwind.Imu": Imu,
    "factorwind.Pose": Pose,
    "factorwind.Esc": Esc,
    "factorwind.Wrench": Wrench,
    "factorwind.Wind": Wind,
    "factorwind.WindEstimate": WindEstimate,
    "factorwind.CollectiveThrust": CollectiveThrust,
    "factorwind.Contact": Contact,
}
"""Schema name -> the series class that holds its samples."""


@dataclass(eq=False)
class Flight:
    """One flight log: its series (None when a topic is absent), vehicle and metadata.

    ``gaps`` maps each topic read to its gaps, a list of ``(t_start, t_end)``
    in seconds since ``t0_ns`` (the samples either side of the gap).
    ``vehicle`` is parsed from ``vehicle_toml`` on first access.  ``span`` is
    set on the windows of :func:`~factorwind.flightlog.iter_chunks`: the
    window's ``(start, end)`` in s since ``t0_ns`` (None for a whole flight).
    """

    path: Path | None = None
    t0_ns: int = 0
    metadata: dict[str, str] = field(default_factory=dict)
    vehicle_toml: str | None = None
    gaps: dict[str, list[tuple[float, float]]] = field(default_factory=dict)
    imu: Imu | None = None
    pose: Pose | None = None
    esc: Esc | None = None
    external_wrench: Wrench | None = None
    wind_truth: Wind | None = None
    collective_thrust: CollectiveThrust | None = None
    estimates: dict[str, WindEstimate] = field(default_factory=dict)
    contacts: dict[str, Contact] = field(default_factory=dict)
    span: tuple[float, float] | None = None

    @cached_property
    def vehicle(self) -> Vehicle | None:
        """The attached vehicle description, or None (a bad one raises ``VehicleError`` here, when used)."""
        if self.vehicle_toml is None:
            return None
        return vehicle_from_toml(self.vehicle_toml, f"{self.path}:{VEHICLE_ATTACHMENT}")

    def use_vehicle(self, vehicle: Vehicle) -> None:
        """Use ``vehicle`` (``--vehicle``) in place of the attachment, in every later read and in copies written.

        An invalid attachment is then only a :class:`FlightLogWarning`; a vehicle
        whose rotor count differs from the flight's ``/esc`` columns raises
        ``VehicleError``.
        """
        if self.vehicle_toml is not None and "vehicle" not in self.__dict__:
            try:
                vehicle_from_toml(self.vehicle_toml, f"{self.path}:{VEHICLE_ATTACHMENT}")
            except VehicleError as exc:
                first = exc.summary() if hasattr(exc, "summary") else str(exc)
                warnings.warn(f"{first}; not used: --vehicle {vehicle.source} replaces it", FlightLogWarning,
                              stacklevel=2)
        if self.esc is not None and self.esc.rotor_speed.shape[1] != vehicle.n_rotors:
            raise VehicleError(f"{vehicle.source}: {vehicle.n_rotors} rotors, but {self.path} has "
                               f"{self.esc.rotor_speed.shape[1]} per /esc sample")
        self.__dict__["vehicle"] = vehicle  # what the cached property would hold
        self.vehicle_toml = vehicle.text or None

    def series(self, topic: str) -> Series | None:
        """The samples of ``topic`` (for example ``"/wind/smoothed"``), or None when absent."""
        return series_of(self, topic)

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics this flight holds, in :data:`TOPICS` order."""
        return tuple(name for name in TOPICS if self.series(name) is not None)


def series_of(flight: object, topic: str) -> Series | None:
    """The series of ``topic`` on any object shaped like a :class:`Flight`, or None."""
    holder = getattr(flight, TOPICS[topic].attribute, None)
    if isinstance(holder, dict):
        return holder.get(topic)
    return holder
