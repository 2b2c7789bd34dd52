"""A vehicle file from a PX4 parameter file (QGroundControl ``.params``), as far as PX4's parameters map.

The file holds one parameter a line, tab-separated
``vehicle-id  component-id  name  value  type`` (``#`` lines are comments).
What maps (PX4 ≥ 1.13, control allocation; PX4's body frame is FRD, like ours):

* ``CA_ROTOR_COUNT``: the number of rotors;
* ``CA_ROTORn_PX/PY/PZ`` (m, relative to the centre of gravity): ``rotor[n].position``
  (and ``center_of_gravity`` = 0);
* ``CA_ROTORn_AX/AY/AZ``: ``rotor[n].axis`` (normalised);
* ``CA_ROTORn_KM`` (m; torque = KM · thrust, positive for a ccw rotor): the spin from
  its sign, and c_q = |KM| c_t / D, since Q / T = ρD⁵c_qω² / (ρD⁴c_tω²) = D c_q / c_t;
* ``EKF2_BCOEF_X/Y`` (kg/m²), ``EKF2_MCOEF`` (1/s): ``drag.px4_bcoef``, ``drag.px4_mcoef``;
* ``MPC_THR_HOVER`` (hover thrust as a fraction of full thrust): ``rotor[n].max_speed`` =
  hover speed / sqrt(MPC_THR_HOVER), so that the thrust-to-weight ratio is 1 / MPC_THR_HOVER.

``CA_ROTORn_CT`` (PX4's thrust at full command, N) cannot give c_t without the
rotor speed at full command, so it is only quoted in the file's header.
Everything else (mass, inertia, diameters, c_t, motor constants, figure of
merit, drag.linear) comes from a template, and the file says so field by field.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from factorwind.errors import VehicleError
from factorwind.vehicle.bundled import template_path
from factorwind.vehicle.fields import DRAG, ROTOR, TOP
from factorwind.vehicle.hover import hover
from factorwind.vehicle.model import Vehicle
from factorwind.vehicle.parse import load_vehicle

_TEMPLATE_FOR_COUNT = {4: "quad-x", 6: "hexa", 8: "coaxial"}


def read_params(path: str | Path) -> dict[str, float]:
    """Parameter name → value from a QGroundControl ``.params`` file; a malformed line raises VehicleError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise VehicleError(f"{path}: PX4 parameter file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise VehicleError(f"{path}: cannot read PX4 parameter file: {exc}") from None
    params: dict[str, float] = {}
    bad = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        cols = line.split("\t") if "\t" in line else line.split()
        try:
            if len(cols) < 4:
                raise ValueError
            params[cols[2].strip()] = float(cols[3])
        except ValueError:
            bad.append(n)
    if bad:
        lines = ", ".join(map(str, bad[:5])) + (" ..." if len(bad) > 5 else "")
        raise VehicleError(f"{path}: line(s) {lines}: expected 'vehicle-id<TAB>component-id<TAB>NAME<TAB>VALUE"
                           "<TAB>type' (a QGroundControl .params file)")
    if not params:
        raise VehicleError(f"{path}: no parameters (expected a QGroundControl .params file)")
    return params


def _rotor_count(path: Path, params: dict[str, float]) -> int:
    if "CA_ROTOR_COUNT" in params:
        n = params["CA_ROTOR_COUNT"]
        if n != int(n) or not 1 <= n <= 12:
            raise VehicleError(f"{path}: CA_ROTOR_COUNT: expected an integer from 1 to 12, got {n:g}")
        return int(n)
    n = 0
    while f"CA_ROTOR{n}_PX" in params:
        n += 1
    if n == 0:
        raise VehicleError(f"{path}: neither CA_ROTOR_COUNT nor CA_ROTOR0_PX: not the parameters of a PX4 "
                           "multicopter with control allocation (PX4 1.13 or later)")
    return n


def vehicle_from_px4_params(path: str | Path, template: str | None = None,
                            name: str | None = None) -> tuple[Vehicle, list[str], dict[str, str]]:
    """(vehicle, header lines, field notes) for :func:`~factorwind.vehicle.render.render_vehicle`."""
    path = Path(path)
    params = read_params(path)
    n = _rotor_count(path, params)
    template = template or _default_template(params, n)
    base = load_vehicle(template_path(template))
    notes: dict[str, str] = {}
    mapped: set[str] = set()

    def note(field: str, text: str) -> None:
        notes[field] = text
        mapped.add(re.sub(r"^rotor\[\d+\]", "rotor", field))

    same_count = base.n_rotors == n
    rotors = []
    for k in range(n):
        r = base.rotors[k] if same_count else dataclasses.replace(base.rotors[0], name=str(k + 1), group="rotor",
                                                                    coaxial_partner=None)
        p = f"CA_ROTOR{k}_"
        changes: dict[str, object] = {}
        if all(p + a in params for a in ("PX", "PY", "PZ")):
            changes["position"] = np.array([params[p + "PX"], params[p + "PY"], params[p + "PZ"]])
            note(f"rotor[{k}].position", f"from {p}PX/PY/PZ")
        if all(p + a in params for a in ("AX", "AY", "AZ")):
            axis = np.array([params[p + "AX"], params[p + "AY"], params[p + "AZ"]])
            if np.linalg.norm(axis) < 1e-6:
                raise VehicleError(f"{path}: {p}AX/AY/AZ: expected a thrust direction, got the zero vector")
            changes["axis"] = axis / np.linalg.norm(axis)
            note(f"rotor[{k}].axis", f"from {p}AX/AY/AZ")
        km = params.get(p + "KM")
        if km is not None and km != 0:
            changes["spin"] = 1 if km > 0 else -1
            changes["c_q"] = float(f"{abs(km) * r.c_t / r.diameter:.5g}")
            note(f"rotor[{k}].spin", f"from the sign of {p}KM")
            note(f"rotor[{k}].c_q", f"|{p}KM| c_t / D = {abs(km):g} m x c_t / D: recompute if you change c_t or D")
        rotors.append(dataclasses.replace(r, **changes))
    rotors = _check_partners(rotors, notes)
    drag = base.drag
    if "EKF2_BCOEF_X" in params and "EKF2_BCOEF_Y" in params:
        drag = dataclasses.replace(drag, px4_bcoef=np.array([params["EKF2_BCOEF_X"], params["EKF2_BCOEF_Y"]]))
        note("drag.px4_bcoef", "from EKF2_BCOEF_X, EKF2_BCOEF_Y")
    if "EKF2_MCOEF" in params:
        drag = dataclasses.replace(drag, px4_mcoef=params["EKF2_MCOEF"])
        note("drag.px4_mcoef", "from EKF2_MCOEF")
    vehicle = dataclasses.replace(base, name=name or path.stem, rotors=tuple(rotors), drag=drag,
                                  source=str(path), text="")
    if any(f"CA_ROTOR{k}_PX" in params for k in range(n)):
        vehicle = dataclasses.replace(vehicle, center_of_gravity=np.zeros(3))
        note("center_of_gravity", "PX4 gives rotor positions relative to the centre of gravity")
    thr = params.get("MPC_THR_HOVER")
    if thr is not None and 0 < thr < 1:
        w_h = hover(vehicle).speed
        vehicle = dataclasses.replace(vehicle, rotors=tuple(
            dataclasses.replace(r, max_speed=round(float(w / np.sqrt(thr)), 1)) for r, w in zip(vehicle.rotors, w_h,
                                                                                         strict=True)))
        for k in range(n):
            note(f"rotor[{k}].max_speed", f"hover speed / sqrt(MPC_THR_HOVER = {thr:g}): recompute if you "
                 "change mass, c_t or D")
    header = _header(path, params, template, base.n_rotors, mapped, vehicle)
    return vehicle, header, notes


def _xy(params: dict[str, float], k: int) -> np.ndarray | None:
    p = f"CA_ROTOR{k}_"
    return np.array([params[p + "PX"], params[p + "PY"]]) if p + "PX" in params and p + "PY" in params else None


def _default_template(params: dict[str, float], n: int) -> str:
    """quad-x, hexa, or coaxial for 8 rotors whose hubs pair up in x-y; else quad-x (its rotor values)."""
    if n == 8:
        xy = [_xy(params, k) for k in range(n)]
        if all(p is not None for p in xy):
            near = [sum(np.linalg.norm(a - b) < 0.02 for b in xy) for a in xy]
            return "coaxial" if all(c == 2 for c in near) else "quad-x"
    return _TEMPLATE_FOR_COUNT.get(n, "quad-x")


def _check_partners(rotors: list, notes: dict[str, str]) -> list:
    """Drop the template's coaxial pairs whose hubs the parameters put apart (more than 2 cm in x-y)."""
    names = [r.name for r in rotors]
    out = []
    for k, r in enumerate(rotors):
        partner = r.coaxial_partner
        if partner is not None and partner in names:
            other = rotors[names.index(partner)]
            if np.linalg.norm(r.position[:2] - other.position[:2]) < 0.02:
                out.append(r)
                continue
            notes[f"rotor[{k}].coaxial_partner"] = f"the template's partner {partner!r} is not on this axis"
        out.append(dataclasses.replace(r, coaxial_partner=None))
    return out


def _header(path: Path, params: dict[str, float], template: str, template_rotors: int, mapped: set[str],
            vehicle: Vehicle) -> list[str]:
    n = vehicle.n_rotors
    fields = ([s.key for s in TOP if s.key not in ("format", "name")] + [f"drag.{s.key}" for s in DRAG]
              + [f"rotor.{s.key}" for s in ROTOR if s.key not in ("name", "group", "coaxial_partner")])
    kept = [f for f in fields if f not in mapped]
    out = [f"Made by 'factorwind vehicle new --px4-params {path.name}' from {len(params)} PX4 parameters:",
           f"{n} rotors (CA_ROTOR_COUNT); the rotor geometry and drag fields say which parameter they come from.",
           f"NOT in the PX4 parameters, left at the '{template}' template's value (replace them with yours):",
           "  " + ", ".join(kept)]
    if template_rotors != n:
        out.append(f"  (the template has {template_rotors} rotors, the parameters {n}: every rotor got the "
                   "template's first rotor's values)")
    ct = [params[f"CA_ROTOR{k}_CT"] for k in range(n) if f"CA_ROTOR{k}_CT" in params]
    if ct:
        t_w = sum(ct) / vehicle.weight
        out.append(f"CA_ROTORn_CT (PX4's thrust at full command): {', '.join(f'{c:g}' for c in ct)} N, "
                   f"thrust-to-weight {t_w:.2f} with this file's mass; it gives no c_t without the rotor speed")
        out.append("  at full command (PX4's default CT 6.5 N is often left unidentified).")
    if "MPC_THR_HOVER" not in params:
        out.append("MPC_THR_HOVER not in the parameters: max_speed is the template's.")
    return out
