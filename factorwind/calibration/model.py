"""The calibration file (``factorwind.calibration/1``): identified coefficients in SI units.

A human-readable TOML file::

    format = "factorwind.calibration/1"
    vehicle = "tomic2016-hexa"          # name of the vehicle it was fitted for
    rotors = 6
    [thrust]    c_t_scale = 1.0         # multiplies every rotor's C_T
    [drag]      linear = [[...]x3]      # D_l, N/(m/s·rad/s);  quadratic_area = [..] m² (C_D S)
                force_bias = [..]       # N, body FRD (accelerometer bias × mass)
                px4_bcoef = [bx, by]    # kg/m²;  px4_mcoef = m  (1/s)
                sigma = [..]            # N, residual σ of the interval-mean drag fit
    [drag.rbf]  centres, sigma, weights, residual_sigma   (eqs. 17–20; input f_e / Σϖ)
    [power]     figure_of_merit = [..]  # per rotor;  sigma = [..] W residual σ
                p0 = [..] (W), beta = [..]  # the coaxial form P_a = P_0 + β P_m, if fitted
                model = "fm" | "affine"
    [uncertainty]  force_bias_sigma = σ  # m/s², spread of the training flights' horizontal force bias / mass
                thrust_sigma_rel = σ     # of the weight, the vertical force fit's residual σ
                                         # (both optional; estimate uses them unless --set says otherwise)
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from factors.drag import RBFDragModel
from factorwind.errors import CalibrationError

FORMAT = "factorwind.calibration/1"


@dataclass
class Calibration:
    """Identified coefficients; ``None`` where a quantity was not fitted (the vehicle file's value stays)."""

    vehicle: str
    n_rotors: int
    c_t_scale: float = 1.0
    drag_linear: np.ndarray | None = None
    drag_quadratic_area: np.ndarray | None = None
    force_bias: np.ndarray | None = None
    px4_bcoef: np.ndarray | None = None
    px4_mcoef: float | None = None
    drag_sigma: np.ndarray | None = None
    rbf: RBFDragModel | None = None
    rbf_sigma: np.ndarray | None = None
    figure_of_merit: np.ndarray | None = None
    power_p0: np.ndarray | None = None
    power_beta: np.ndarray | None = None
    power_model: str = "fm"
    power_sigma: np.ndarray | None = None
    force_bias_sigma: float | None = None  # m/s², per-flight horizontal force bias / mass: spread over flights
    thrust_sigma_rel: float | None = None  # of the weight: the vertical force model's per-flight error
    notes: list[str] = field(default_factory=list)

    def check_vehicle(self, vehicle) -> None:
        if vehicle.n_rotors != self.n_rotors:
            raise CalibrationError(
                f"calibration for {self.n_rotors} rotors ({self.vehicle}) does not fit vehicle "
                f"{vehicle.name} with {vehicle.n_rotors} rotors")

    def apply(self, vehicle):
        """The vehicle with the identified coefficients in place of the file's."""
        self.check_vehicle(vehicle)
        rotors = []
        for k, r in enumerate(vehicle.rotors):
            changes = {"c_t": r.c_t * self.c_t_scale}
            if self.figure_of_merit is not None:
                changes["figure_of_merit"] = float(min(max(self.figure_of_merit[k], 1e-3), 1.0))
            rotors.append(replace(r, **changes))
        drag = vehicle.drag
        drag = replace(
            drag,
            linear=drag.linear if self.drag_linear is None else self.drag_linear,
            quadratic_area=drag.quadratic_area if self.drag_quadratic_area is None else self.drag_quadratic_area,
            px4_bcoef=drag.px4_bcoef if self.px4_bcoef is None else self.px4_bcoef,
            px4_mcoef=drag.px4_mcoef if self.px4_mcoef is None else self.px4_mcoef,
        )
        return replace(vehicle, rotors=tuple(rotors), drag=drag)

    def config_changes(self) -> dict:
        """Estimator settings implied by the fit, by dotted name (``EstimatorConfig.with_settings``): the noise
        floors from the residual σ, and the force-bias prior and vertical force error the fit measured."""
        out: dict = {}
        if self.drag_sigma is not None:
            out["drag.sigma"] = tuple(float(s) for s in self.drag_sigma)
            out["drag.sigma_rel"] = 0.0
        if self.power_sigma is not None:
            out["power.sigma_abs"] = float(np.median(self.power_sigma))
            out["power.sigma_rel"] = 0.0
        if self.force_bias_sigma is not None:
            out["calibration.accel_bias_sigma"] = float(self.force_bias_sigma)
        if self.thrust_sigma_rel is not None:
            out["drag.thrust_sigma_rel"] = float(self.thrust_sigma_rel)
        return out

    # ------------------------------------------------------------------ file

    def to_toml(self) -> str:
        lines = [f'format = "{FORMAT}"', f'vehicle = "{self.vehicle}"', f"rotors = {self.n_rotors}"]
        for note in self.notes:
            lines.insert(0, f"# {note}")
        lines += ["", "[thrust]", f"c_t_scale = {_num(self.c_t_scale)}   # multiplies every C_T"]
        lines += ["", "[drag]"]
        for name, value, comment in (
            ("linear", self.drag_linear, "D_l, N/(m/s rad/s), body FRD"),
            ("quadratic_area", self.drag_quadratic_area, "C_D S per body axis, m^2"),
            ("force_bias", self.force_bias, "N, body FRD"),
            ("px4_bcoef", self.px4_bcoef, "kg/m^2 (EKF2_BCOEF_X, _Y)"),
            ("px4_mcoef", self.px4_mcoef, "1/s (EKF2_MCOEF)"),
            ("sigma", self.drag_sigma, "N, residual sigma of the interval-mean force"),
        ):
            if value is not None:
                lines.append(f"{name} = {_num(value)}   # {comment}")
        lines += ["", "[power]", f'model = "{self.power_model}"']
        for name, value, comment in (
            ("figure_of_merit", self.figure_of_merit, "per rotor"),
            ("p0", self.power_p0, "W, P_a = p0 + beta P_m"),
            ("beta", self.power_beta, "1"),
            ("sigma", self.power_sigma, "W per rotor, residual sigma"),
        ):
            if value is not None:
                lines.append(f"{name} = {_num(value)}   # {comment}")
        spreads = (("force_bias_sigma", self.force_bias_sigma, "m/s^2, per-flight horizontal force bias / mass "
                    "(estimate: calibration.accel_bias_sigma)"),
                   ("thrust_sigma_rel", self.thrust_sigma_rel, "of the weight, vertical force error per flight "
                    "(estimate: drag.thrust_sigma_rel)"))
        if any(v is not None for _, v, _ in spreads):
            lines += ["", "[uncertainty]"] + [f"{n} = {_num(v)}   # {c}" for n, v, c in spreads if v is not None]
        if self.rbf is not None:
            lines += ["", "[drag.rbf]", '# v_r,B = W phi(f_e / sum(w)) / sum(phi), eqs. 17-20',
                      f"sigma = {_num(self.rbf.sigma)}", f"centres = {_num(self.rbf.centres)}",
                      f"weights = {_num(self.rbf.weights)}"]
            if self.rbf_sigma is not None:
                lines.append(f"residual_sigma = {_num(self.rbf_sigma)}   # m/s per body axis")
        return "\n".join(lines) + "\n"

    def write(self, path) -> None:
        """Write atomically (temporary file, then rename)."""
        path = Path(path)
        if not path.parent.is_dir():
            raise CalibrationError(f"{path}: cannot write: folder {path.parent} does not exist")
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            tmp.write_text(self.to_toml(), encoding="utf-8")
            os.replace(tmp, path)
        except OSError as exc:
            from factorwind.outputs import reason

            raise CalibrationError(f"{path}: cannot write: {reason(exc)}") from None
        finally:
            tmp.unlink(missing_ok=True)


def _num(value) -> str:
    if isinstance(value, np.ndarray):
        return _num(value.tolist())
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_num(v) for v in value) + "]"
    return repr(float(value))


def _array(source, table, key, shape, required=False):
    if key not in table:
        if required:
            raise CalibrationError(f"{source}: field '{key}': expected a value (the field is required)")
        return None
    try:
        arr = np.array(table[key], dtype=float)
    except (TypeError, ValueError):
        raise CalibrationError(f"{source}: field '{key}': expected numbers of shape {shape}") from None
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise CalibrationError(f"{source}: field '{key}': expected finite numbers of shape {shape}, "
                               f"got shape {arr.shape}")
    return arr


def _sigma(source, table, key) -> float | None:
    """An optional σ of the [uncertainty] table (absent in files written before it existed)."""
    if not isinstance(table, dict) or key not in table:
        return None
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not (math.isfinite(value) and value >= 0):
        raise CalibrationError(f"{source}: field 'uncertainty.{key}': expected a number >= 0, got {value!r}")
    return float(value)


def load_calibration(path) -> Calibration:
    """Read and validate a calibration file; a bad file raises CalibrationError naming the field."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CalibrationError(f"{path}: calibration file not found") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise CalibrationError(f"{path}: not a readable TOML calibration file: {exc}") from None
    src = str(path)
    if doc.get("format") != FORMAT:
        raise CalibrationError(f"{src}: field 'format': expected '{FORMAT}', got {doc.get('format')!r}")
    n = doc.get("rotors")
    if not isinstance(n, int) or n < 1:
        raise CalibrationError(f"{src}: field 'rotors': expected a positive integer, got {n!r}")
    thrust, drag, power, spread = (doc.get(k, {}) for k in ("thrust", "drag", "power", "uncertainty"))
    scale = thrust.get("c_t_scale", 1.0)
    if not isinstance(scale, int | float) or not (0.2 < scale < 5) or not math.isfinite(scale):
        raise CalibrationError(f"{src}: field 'thrust.c_t_scale': expected a number in (0.2, 5), got {scale!r}")
    cal = Calibration(
        vehicle=str(doc.get("vehicle", "")), n_rotors=n, c_t_scale=float(scale),
        drag_linear=_array(f"{src} [drag]", drag, "linear", (3, 3)),
        drag_quadratic_area=_array(f"{src} [drag]", drag, "quadratic_area", (3,)),
        force_bias=_array(f"{src} [drag]", drag, "force_bias", (3,)),
        px4_bcoef=_array(f"{src} [drag]", drag, "px4_bcoef", (2,)),
        px4_mcoef=None if "px4_mcoef" not in drag else float(drag["px4_mcoef"]),
        drag_sigma=_array(f"{src} [drag]", drag, "sigma", (3,)),
        figure_of_merit=_array(f"{src} [power]", power, "figure_of_merit", (n,)),
        power_p0=_array(f"{src} [power]", power, "p0", (n,)),
        power_beta=_array(f"{src} [power]", power, "beta", (n,)),
        power_sigma=_array(f"{src} [power]", power, "sigma", (n,)),
        power_model=str(power.get("model", "fm")),
        force_bias_sigma=_sigma(src, spread, "force_bias_sigma"),
        thrust_sigma_rel=_sigma(src, spread, "thrust_sigma_rel"),
    )
    if cal.power_model not in ("fm", "affine"):
        raise CalibrationError(f"{src}: field 'power.model': expected 'fm' or 'affine', got {cal.power_model!r}")
    if cal.power_model == "affine" and (cal.power_p0 is None or cal.power_beta is None):
        raise CalibrationError(f"{src}: field 'power.p0': the affine power model needs p0 and beta")
    if cal.figure_of_merit is not None and (np.any(cal.figure_of_merit <= 0) or np.any(cal.figure_of_merit > 1)):
        raise CalibrationError(f"{src}: field 'power.figure_of_merit': expected numbers in (0, 1]")
    rbf = drag.get("rbf")
    if isinstance(rbf, dict):
        centres = _array(f"{src} [drag.rbf]", rbf, "centres", (len(rbf.get("centres", [])), 3), required=True)
        weights = _array(f"{src} [drag.rbf]", rbf, "weights", (3, len(centres)), required=True)
        sigma = rbf.get("sigma")
        if not isinstance(sigma, int | float) or not sigma > 0:
            raise CalibrationError(f"{src}: field 'drag.rbf.sigma': expected a positive number, got {sigma!r}")
        cal.rbf = RBFDragModel(centres=centres, sigma=float(sigma), weights=weights)
        cal.rbf_sigma = _array(f"{src} [drag.rbf]", rbf, "residual_sigma", (3,))
    return cal
