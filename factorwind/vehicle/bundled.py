"""Vehicle files shipped with factorwind, and resolving ``--vehicle`` (a path or a bundled name)."""

from __future__ import annotations

from pathlib import Path

from factorwind.errors import VehicleError
from factorwind.vehicle.model import Vehicle
from factorwind.vehicle.parse import load_vehicle

# The vehicle files live in the repository's datasets/vehicles (data, not a
# package); an installed wheel carries the same files as package data.
_PACKAGE = Path(__file__).resolve().parent.parent
_VEHICLE_DIRS = (_PACKAGE / "vehicles", _PACKAGE.parent / "datasets" / "vehicles")
TEMPLATE_DIR = _PACKAGE / "vehicles" / "templates"
"""Templates for ``factorwind vehicle new --template NAME``."""


def bundled_names() -> list[str]:
    """Names of the bundled vehicles."""
    return sorted({p.stem for folder in _VEHICLE_DIRS for p in folder.glob("*.toml")})


def template_names() -> list[str]:
    """Names of the vehicle templates."""
    return sorted(p.stem for p in TEMPLATE_DIR.glob("*.toml"))


def bundled_vehicle_path(name: str) -> Path:
    """Path of a bundled vehicle file by name (``tomic2016-hexa``, ``generic-quad-x``)."""
    for folder in _VEHICLE_DIRS:
        path = folder / f"{name}.toml"
        if path.exists():
            return path
    raise VehicleError(f"unknown vehicle {name!r}: not a file and not a bundled vehicle (one of {bundled_names()})")


def template_path(name: str) -> Path:
    """Path of a vehicle template by name (``quad-x``, ``hexa``, ``coaxial``)."""
    path = TEMPLATE_DIR / f"{name}.toml"
    if not path.exists():
        raise VehicleError(f"--template {name!r}: unknown template (one of {', '.join(template_names())})")
    return path


def bundled_vehicle(name: str) -> Vehicle:
    """Load one of the vehicle files shipped with factorwind."""
    return load_vehicle(bundled_vehicle_path(name))


def resolve_vehicle(spec: str | Path) -> Vehicle:
    """A vehicle from a file path, or the name of a bundled vehicle."""
    p = Path(spec)
    if p.suffix == ".toml" or p.exists():
        return load_vehicle(p)
    return bundled_vehicle(str(spec))
