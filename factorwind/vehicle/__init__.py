"""Vehicle descriptions: a validated, vectorised view of a TOML vehicle file.

A vehicle file (format ``factorwind.vehicle/1``, docs/vehicle.md) is
human-editable TOML with SI units throughout, body frame FRD.  Modules:

* :mod:`~factorwind.vehicle.fields`: every field, its unit, bounds and what needs it;
* :mod:`~factorwind.vehicle.model`: :class:`Vehicle`, :class:`Rotor`, :class:`Drag`, :class:`Uncertainty`;
* :mod:`~factorwind.vehicle.parse`: reading a file, every problem reported at once;
* :mod:`~factorwind.vehicle.bundled`: the shipped vehicles and templates, ``--vehicle`` resolution;
* :mod:`~factorwind.vehicle.hover`: what follows from a file (hover speed, power, current);
* :mod:`~factorwind.vehicle.render`: writing a complete commented file;
* :mod:`~factorwind.vehicle.px4`: a vehicle file from a PX4 parameter file.
"""

from factorwind.vehicle.bundled import (
    bundled_names,
    bundled_vehicle,
    bundled_vehicle_path,
    resolve_vehicle,
    template_names,
    template_path,
)
from factorwind.vehicle.fields import USES
from factorwind.vehicle.model import FORMAT, STANDARD_GRAVITY, Drag, Rotor, Uncertainty, Vehicle
from factorwind.vehicle.parse import VehicleProblems, load_vehicle, vehicle_from_toml

__all__ = [
    "FORMAT",
    "STANDARD_GRAVITY",
    "USES",
    "Drag",
    "Rotor",
    "Uncertainty",
    "Vehicle",
    "VehicleProblems",
    "bundled_names",
    "bundled_vehicle",
    "bundled_vehicle_path",
    "load_vehicle",
    "resolve_vehicle",
    "template_names",
    "template_path",
    "vehicle_from_toml",
]
