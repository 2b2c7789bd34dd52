"""RotorPy as a foreign simulator: fly its quadrotor and write what it flew as a flight log v1.

RotorPy (PyPI ``rotorpy``, MIT licence; the ``bench`` extra) simulates its own multirotor with
physics written by other people: rotor H-force drag linear in rotor speed × the rotor's airspeed,
translational lift (thrust ∝ in-plane airspeed²), parasitic drag ∝ |v| v, a first-order motor and
an SE(3) controller.  It has no motor model (no current, no momentum theory), so its flights serve
drag-only estimation.  This module holds the conversion; ``bench_foreign.py`` runs the benchmark.

Frames.  RotorPy's world is right-handed with z up; read here as ENU (x east, y north, z up).  Its
body frame is FLU (x forward, y left, z up), its quaternions ``[x, y, z, w]`` rotate body → world.
factorwind's world is NED and its body FRD (``physics.md``)::

    v_NED = P v_ENU,   P = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
    v_FRD = F v_FLU,   F = diag(1, -1, -1)
    R_NED←FRD = P R_ENU←FLU F

Both P and F are proper rotations, so quaternions map by composition and stay continuous.  A
RotorPy yaw ψ_ENU (from east, counter-clockwise) is a NED heading of 90° − ψ_ENU.  The
accelerometer's specific force is the body-frame non-gravitational force over the mass: in hover
RotorPy's reads (0, 0, +g) in FLU, factorwind's (0, 0, −g) in FRD.

Sensors.  The log's streams are RotorPy's true states plus noise drawn here (figures in
:class:`Noise`, stated in the flight's ``sensor_noise`` metadata); the same noisy samples, in
RotorPy's frames, feed RotorPy's own ``WindUKF``, so both estimators see the same data.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import types
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from factorwind.flightlog import Esc, Flight, Imu, Pose, Wind, write_flight

P_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
"""ENU → NED (x east → E, y north → N, z up → −D)."""
F_FRD_FLU = np.diag([1.0, -1.0, -1.0])
"""FLU → FRD (and back: F is its own inverse)."""
GRAVITY = 9.81  # m/s², RotorPy's (its Multirotor and Imu hard-code it)
AIR_DENSITY = 1.225  # kg/m³: RotorPy has none; it only converts k_eta, k_m and c_D into the file's C_T, C_Q, C_D S
GENERATOR = "rotorpy (scripts/foreign_rotorpy.py)"


# ---------------------------------------------------------------------------------------------- frames


def enu_to_ned(v: np.ndarray) -> np.ndarray:
    """World vectors (N, 3) ENU → NED (same units)."""
    return np.asarray(v, dtype=float) @ P_NED_ENU.T


def flu_to_frd(v: np.ndarray) -> np.ndarray:
    """Body vectors (N, 3) FLU → FRD (same units); also FRD → FLU."""
    return np.asarray(v, dtype=float) @ F_FRD_FLU.T


_P_ROT = Rotation.from_matrix(P_NED_ENU)
_F_ROT = Rotation.from_matrix(F_FRD_FLU)


def quat_ned_frd(q_xyzw: np.ndarray) -> np.ndarray:
    """RotorPy attitudes (N, 4) ``[x, y, z, w]`` body FLU → ENU as factorwind's (N, 4) ``[w, x, y, z]`` FRD → NED.

    Composition by fixed rotations keeps a continuous input continuous; the result's sign is
    then made continuous too (q and −q are one attitude) so that interpolation never takes the long way.
    """
    r = _P_ROT * Rotation.from_quat(np.atleast_2d(q_xyzw)) * _F_ROT
    q = r.as_quat(canonical=False, scalar_first=True)
    flips = np.einsum("ni,ni->n", q[1:], q[:-1]) < 0
    sign = np.concatenate([[1.0], np.where(np.cumprod(np.where(flips, -1.0, 1.0)) < 0, -1.0, 1.0)])
    return q * sign[:, None]


def heading_deg(q_wxyz: np.ndarray) -> np.ndarray:
    """NED heading (yaw about down, from north towards east), degrees, of FRD → NED quaternions (N, 4)."""
    q = np.atleast_2d(q_wxyz)
    return Rotation.from_quat(q, scalar_first=True).as_euler("ZYX", degrees=True)[:, 0]


# --------------------------------------------------------------------------------------------- vehicle


def vehicle_toml(params: dict, name: str = "rotorpy-hummingbird") -> str:
    """factorwind vehicle file (TOML text) for a RotorPy ``quad_params`` dict.

    Converted: mass; inertia (FLU → FRD: I_FRD = F I F); rotor positions (FLU → FRD), spins
    (RotorPy's ``rotor_directions`` +1 puts its reaction torque along body +z up, i.e. the rotor
    turns clockwise seen from above: ``"cw"``); C_T = k_eta / (ρ D⁴), C_Q = k_m / (ρ D⁵);
    linear drag D_l = −diag(k_d, k_d, k_z) (RotorPy's H-force −ϖ_k diag(k_d, k_d, k_z) v_k summed
    over rotors is D_l v Σϖ when the rotors' ω × r_k terms cancel); airframe drag areas
    C_D S = 2 c_D / ρ (RotorPy: −c_D |v| v per axis); PX4's ballistic and momentum coefficients
    from the same numbers at hover.  Not converted (RotorPy lacks it): translational lift, and the
    motor and power model — ``k_q0``, ``k_q1``, rotor inertia and figure of merit are generic
    values the drag-only estimator never reads.
    """
    m = float(params["mass"])
    inertia = np.array([[params["Ixx"], params["Ixy"], params["Ixz"]],
                        [params["Ixy"], params["Iyy"], params["Iyz"]],
                        [params["Ixz"], params["Iyz"], params["Izz"]]], dtype=float)
    inertia = F_FRD_FLU @ inertia @ F_FRD_FLU
    diameter = 2.0 * float(params["rotor_radius"])
    c_t = params["k_eta"] / (AIR_DENSITY * diameter**4)
    c_q = params["k_m"] / (AIR_DENSITY * diameter**5)
    k_d, k_z = float(params.get("k_d", 0.0)), float(params.get("k_z", 0.0))
    c_d = np.array([params.get("c_Dx", 0.0), params.get("c_Dy", 0.0), params.get("c_Dz", 0.0)], dtype=float)
    hover_speed = math.sqrt(m * GRAVITY / (params["num_rotors"] * params["k_eta"]))
    mcoef = k_d * params["num_rotors"] * hover_speed / m
    bcoef = [0.5 * AIR_DENSITY * m / c if c > 0 else 1000.0 for c in c_d[:2]]

    def num(x):
        return repr(float(x))

    def vec(v):
        return "[" + ", ".join(num(x) for x in v) + "]"

    lines = [
        "# RotorPy's quad_params converted by scripts/foreign_rotorpy.py (vehicle_toml): SI units, body FRD.",
        "# RotorPy models no motor and no momentum theory: k_q0, k_q1, rotor inertia and figure of merit",
        "# below are generic values that drag-only estimation (--sources drag) never reads.",
        "# Not representable here: RotorPy's translational lift (thrust + k_h * in-plane airspeed^2 per rotor).",
        'format = "factorwind.vehicle/1"',
        f'name = "{name}"',
        f"mass = {num(m)}   # kg",
        f"inertia = [{vec(inertia[0])}, {vec(inertia[1])}, {vec(inertia[2])}]   # kg m^2, body FRD",
        "center_of_gravity = [0.0, 0.0, 0.0]",
        f"air_density = {num(AIR_DENSITY)}",
        f"gravity = {num(GRAVITY)}",
        "",
        "[drag]",
        f"linear = {vec([-k_d, -k_d, -k_z])}   # N/(m/s rad/s): -diag(k_d, k_d, k_z)",
        f"quadratic_area = {vec(2.0 * c_d / AIR_DENSITY)}   # m^2: 2 c_D / rho",
        f"px4_bcoef = {vec(bcoef)}   # kg/m^2: rho m / (2 c_D)",
        f"px4_mcoef = {num(mcoef)}   # 1/s: k_d n w_hover / m",
    ]
    for k, (key, r) in enumerate(params["rotor_pos"].items()):
        spin = "cw" if params["rotor_directions"][k] > 0 else "ccw"
        lines += [
            "",
            "[[rotor]]",
            f'name = "{key}"',
            f"position = {vec(F_FRD_FLU @ np.asarray(r, dtype=float))}   # m, body FRD",
            "axis = [0.0, 0.0, -1.0]",
            f'spin = "{spin}"',
            f"diameter = {num(diameter)}",
            f"c_t = {num(c_t)}   # k_eta / (rho D^4)",
            f"c_q = {num(c_q)}   # k_m / (rho D^5)",
            "k_q0 = 0.01   # not modelled by RotorPy",
            "k_q1 = 0.0",
            "inertia = 0.0",
            "figure_of_merit = 0.6",
        ]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------------- wind and paths


def dryden_gust(dt: float, mean, sigma):
    """RotorPy's ``DrydenGust`` (numpy, world frame ENU), mean (3,) m/s, turbulence intensity (3,).

    ``rotorpy.wind.dryden_winds`` imports torch for its batched classes (a default argument is a
    torch tensor, evaluated at import); the numpy class never uses it.  Without torch installed,
    a placeholder module stands in for the import only.
    """
    try:
        import torch  # noqa: F401
        placeholder = False
    except ImportError:
        shim = types.ModuleType("torch")
        shim.tensor = lambda *args, **kwargs: None
        sys.modules["torch"] = shim
        placeholder = True
    try:
        from rotorpy.wind.dryden_winds import DrydenGust
    finally:
        if placeholder:
            del sys.modules["torch"]  # the imported modules keep their reference; nothing else sees it
    return DrydenGust(dt=dt, avg_wind=np.asarray(mean, float), sig_wind=np.asarray(sigma, float))


class SumWind:
    """The sum of RotorPy wind profiles (anything with ``update(t, position)``, world ENU, m/s)."""

    def __init__(self, *parts):
        self.parts = parts

    def update(self, t, position):
        return np.sum([p.update(t, position) for p in self.parts], axis=0)


class SteadyYawRate:
    """A yaw trajectory for RotorPy's trajectories (``yaw_traj``): ψ = ψ0 + rate t (rad, rad/s, ENU)."""

    def __init__(self, rate: float, start: float = 0.0):
        self.rate, self.start = float(rate), float(start)

    def update(self, t, x_dot=None):
        return {"yaw": self.start + self.rate * t, "yaw_dot": self.rate, "yaw_ddot": 0.0}


# -------------------------------------------------------------------------------------------- sensors


@dataclass(frozen=True)
class Noise:
    """Sensor noise added to RotorPy's true states; per-sample σ unless said.  SI units.

    The figures are the project simulator's defaults (``factorwind.sim.sensors.SensorNoise``),
    converted to this bench's sample rate for the white-noise densities.
    """

    accel_noise_density: float = 2.0e-3  # m/s²/√Hz
    accel_bias_initial: float = 0.02  # m/s², σ of a constant per-flight bias per axis
    gyro_noise_density: float = 2.0e-4  # rad/s/√Hz
    gyro_bias_initial: float = 2.0e-3  # rad/s
    rotor_speed_sigma: float = 2.0  # rad/s
    position_sigma: float = 1.0e-3  # m
    velocity_sigma: float = 0.01  # m/s
    attitude_sigma: float = 1.7e-3  # rad per body axis
    angular_velocity_sigma: float = 0.01  # rad/s

    def metadata(self, rate: float) -> str:
        """The flight's ``sensor_noise`` metadata (JSON): figures, per-sample σ and rates."""
        return json.dumps({
            **asdict(self),
            "accel_sigma": self.accel_noise_density * math.sqrt(rate),
            "gyro_sigma": self.gyro_noise_density * math.sqrt(rate),
            "current_sigma": 0.0,
            "rates_hz": {"imu": rate, "esc": rate, "pose": rate},
            "esc_current": "not measured (RotorPy has no motor model): written as 0 A",
        })


@dataclass
class RotorPyFlight:
    """One RotorPy flight: its true states and the noisy sensor samples, both in RotorPy's frames.

    Arrays over N samples at times ``t`` (s, from the log's start; uniform, 1/rate).  World ENU,
    body FLU.  ``state``: x, v (ENU), q ([x, y, z, w] FLU → ENU), w (FLU rad/s), wind (ENU, the
    wind acting from t_k to t_k+1), rotor_speeds (rad/s); ``specific_force`` (N, 3) FLU m/s², the
    noise-free accelerometer (RotorPy's body force over the mass at each sample's own wind);
    ``control``: RotorPy's controller output (``cmd_thrust`` N, ...); ``meas``: accel, gyro (FLU),
    x, v (ENU), q, w (the pose's), rotor_speeds.
    """

    name: str
    role: str
    rate: float
    params: dict
    t: np.ndarray
    state: dict
    specific_force: np.ndarray
    control: dict
    meas: dict = field(default_factory=dict)
    noise: Noise = field(default_factory=Noise)
    seed: int = 0
    description: str = ""

    @property
    def t_ns(self) -> np.ndarray:
        step_ns = int(round(1e9 / self.rate))
        return np.arange(len(self.t), dtype=np.int64) * step_ns

    def wind_ned(self) -> np.ndarray:
        """True wind (N, 3) NED m/s."""
        return enu_to_ned(self.state["wind"])


def _specific_force(vehicle, state: dict) -> np.ndarray:
    """RotorPy's body force (thrust, H-force, lift, parasitic drag) over the mass, (N, 3) FLU m/s².

    Evaluated with RotorPy's own ``compute_body_wrench`` at each sample's state and the wind that
    acts from that sample on (RotorPy's IMU in ``simulate`` sees the previous step's wind).
    """
    R = Rotation.from_quat(state["q"]).as_matrix()
    air = np.einsum("nji,nj->ni", R, state["v"] - state["wind"])
    out = np.empty_like(air)
    for k in range(len(air)):
        force, _ = vehicle.compute_body_wrench(state["w"][k], state["rotor_speeds"][k], air[k])
        out[k] = force / vehicle.mass
    return out


def fly(name: str, role: str, make_trajectory, make_wind, *, duration: float, rate: float = 100.0, seed: int = 0,
        settle: float = 3.0, params: dict | None = None, noise: Noise | None = None,
        description: str = "") -> RotorPyFlight:
    """Fly RotorPy's multirotor (default: the Hummingbird) along ``trajectory`` in ``wind``.

    ``make_trajectory()`` / ``make_wind(dt)``: build RotorPy objects (``update(t)`` /
    ``update(t, position)``, world ENU), called after seeding (some draw when they are built).
    The simulation starts in hover at the trajectory's start with zero rotor-speed error and runs
    ``settle + duration`` seconds at ``rate`` Hz (RotorPy's controller and integrator step); the
    first ``settle`` s (the controller catching the wind that starts at t = 0) are dropped.
    ``seed`` fixes RotorPy's draws (numpy's global generator: Dryden gusts, random ladders) and
    the sensor noise.
    """
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.estimators.nullestimator import NullEstimator
    from rotorpy.sensors.external_mocap import MotionCapture
    from rotorpy.sensors.imu import Imu
    from rotorpy.simulate import simulate
    from rotorpy.vehicles.hummingbird_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor
    from rotorpy.world import World

    params = copy.deepcopy(params or quad_params)
    noise = noise or Noise()
    np.random.seed(seed)  # noqa: NPY002 - RotorPy draws from numpy's global generator
    step = 1.0 / rate
    trajectory, wind = make_trajectory(), make_wind(step)
    vehicle = Multirotor(params)
    hover = math.sqrt(params["mass"] * GRAVITY / (params["num_rotors"] * params["k_eta"]))
    start = trajectory.update(0.0)
    initial = {"x": np.asarray(start["x"], float), "v": np.zeros(3),
               "q": Rotation.from_euler("z", float(start["yaw"])).as_quat(), "w": np.zeros(3),
               "wind": np.zeros(3), "rotor_speeds": np.full(params["num_rotors"], hover)}
    t, state, control, *_ = simulate(
        World.empty([-50, 50, -50, 50, -50, 50]), initial, vehicle, SE3Control(params), trajectory, wind,
        Imu(sampling_rate=rate), MotionCapture(rate), NullEstimator(), settle + duration, step, 0.25, False,
        terminate=False)
    keep = t >= settle - 0.5 * step
    state = {k: np.asarray(v, float)[keep] for k, v in state.items()}
    control = {k: np.asarray(v, float)[keep] for k, v in control.items()}
    n = int(keep.sum())
    flight = RotorPyFlight(name=name, role=role, rate=rate, params=params, t=np.arange(n) * step, state=state,
                           specific_force=_specific_force(vehicle, state), control=control, noise=noise, seed=seed,
                           description=description)
    flight.meas = measure(flight, np.random.default_rng([seed, 7]))
    return flight


def measure(flight: RotorPyFlight, rng: np.random.Generator) -> dict:
    """Noisy sensor samples (RotorPy's frames) of a flight's true states; see :class:`Noise`."""
    nz, s, n = flight.noise, flight.state, len(flight.t)
    sq = math.sqrt(flight.rate)

    def white(sigma, shape=(n, 3)):
        return sigma * rng.standard_normal(shape)

    accel = flight.specific_force + nz.accel_bias_initial * rng.standard_normal(3) + white(nz.accel_noise_density * sq)
    gyro = s["w"] + nz.gyro_bias_initial * rng.standard_normal(3) + white(nz.gyro_noise_density * sq)
    tilt = Rotation.from_rotvec(white(nz.attitude_sigma))
    q = (Rotation.from_quat(s["q"]) * tilt).as_quat(canonical=False)
    q *= np.where(np.einsum("ni,ni->n", q, s["q"]) < 0, -1.0, 1.0)[:, None]
    return {
        "accel": accel, "gyro": gyro,
        "x": s["x"] + white(nz.position_sigma), "v": s["v"] + white(nz.velocity_sigma), "q": q,
        "w": s["w"] + white(nz.angular_velocity_sigma),
        "rotor_speeds": s["rotor_speeds"] + white(nz.rotor_speed_sigma, s["rotor_speeds"].shape),
    }


def to_flight(flight: RotorPyFlight, vehicle_text: str, path: str | Path | None = None) -> Flight:
    """The flight's noisy streams as a factorwind :class:`~factorwind.flightlog.Flight` (NED / FRD).

    Topics, all at the flight's rate on one time grid from 0: /imu, /pose (with angular velocity),
    /esc (rotor speeds; current 0 A, RotorPy has none: see the metadata), /wind/truth; the vehicle
    file as the attachment.
    """
    m, t_ns = flight.meas, flight.t_ns
    t = t_ns * 1e-9
    metadata = {
        "generator": GENERATOR,
        "scenario": flight.name,
        "seed": str(int(flight.seed)),
        "role": flight.role,
        "description": flight.description,
        "sensor_noise": flight.noise.metadata(flight.rate),
        "esc_current": "unavailable: RotorPy has no motor model; /esc current is written as 0 A, "
                       "estimate with --sources drag",
    }
    return Flight(
        path=None if path is None else Path(path),
        metadata=metadata,
        vehicle_toml=vehicle_text,
        imu=Imu(t, t_ns=t_ns, accel=flu_to_frd(m["accel"]), gyro=flu_to_frd(m["gyro"])),
        pose=Pose(t, t_ns=t_ns, position=enu_to_ned(m["x"]), velocity=enu_to_ned(m["v"]),
                  orientation=quat_ned_frd(m["q"]), angular_velocity=flu_to_frd(m["w"])),
        esc=Esc(t, t_ns=t_ns, rotor_speed=m["rotor_speeds"], current=np.zeros_like(m["rotor_speeds"])),
        wind_truth=Wind(t, t_ns=t_ns, wind=flight.wind_ned()),
    )


def write_log(flight: RotorPyFlight, path: str | Path, vehicle_text: str) -> Path:
    """Write :func:`to_flight` as a flight log v1 (MCAP); the writer leaves no partial file on error."""
    path = Path(path)
    write_flight(path, to_flight(flight, vehicle_text, path))
    return path
