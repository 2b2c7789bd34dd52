"""Run a scenario: the step loop, its true states, and the flight log it writes.

The loop runs at :data:`STEP` (500 Hz, the paper's autopilot rate).  Per
step: the wind at the vehicle, the controller's rotor-speed command, the ESC
speed loop, rotor thrusts and reaction torques, airframe drag, and one
semi-implicit Euler step of the rigid body.

Rotor aerodynamics (momentum theory at each rotor's true airspeed, from
:mod:`factors`) is solved in vectorised blocks of :data:`AERO_BLOCK` steps
once a block's states are known: a per-step solve costs more than the rest
of the step together.  The recorded v_i, P_a, motor torque and current are
the exact values at every step.  The one approximation is in the body's
reaction torque ``−spin (I_r ϖ̇ + q ϖ²) a`` inside a block: its drag-torque
coefficient ``q = P_a / (FM ϖ³)`` of each rotor is predicted at the block's
start from the block's known wind with the vehicle state held (50 ms), while
ϖ and ϖ̇ enter exactly.  ``docs/simulator.md`` gives the resulting error.
With a thrust-law knob on (:class:`~factorwind.sim.mismatch.Mismatch`), the
thrust ratio τ = T / T_h of each step is predicted the same way (held state,
the block's known wind); the recorded v_i and P_a are momentum theory at the
applied thrust.

Contact faults (:mod:`factorwind.sim.faults`) add their force at the centre
of gravity in every step; ESC faults change the recorded ``/esc`` stream.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from factorwind.errors import FactorwindError
from factorwind.flightlog import Esc, Flight, Imu, Pose, Wind, write_flight
from factorwind.sim.controller import Controller
from factorwind.sim.drag import BodyDrag
from factorwind.sim.faults import (
    ContactForces,
    RotorEfficiencyLoss,
    apply_esc_faults,
    check_faults,
    contact_series_json,
    episodes_json,
)
from factorwind.sim.mismatch import Mismatch
from factorwind.sim.rigid_body import RigidBody, matrix_to_quat, quat_from_yaw, quat_to_matrix
from factorwind.sim.rotors import RotorSet
from factorwind.sim.scenarios import Scenario, get_scenario
from factorwind.sim.sensors import IMU_RATE, POSE_DECIMATION, SensorNoise, measure
from factorwind.sim.wind import CompositeWind, split_uniform
from factorwind.vehicle import Vehicle, bundled_vehicle, resolve_vehicle

STEP = 1.0 / IMU_RATE  # s
STEP_NS = 2_000_000  # the step in integer nanoseconds (exact)
AERO_BLOCK = 25  # steps per vectorised rotor-aerodynamics solve (50 ms)
GENERATOR = "factorwind simulate"


@dataclass
class SimResult:
    """A simulated flight: true states on the step grid, and the sensor streams.

    Arrays over N steps (time on axis 0), n rotors.  Frames: NED world, FRD body.

    time (N,) s; position, velocity (N, 3) NED m, m/s; orientation (N, 4)
    ``[w, x, y, z]`` body → NED; omega (N, 3) body rad/s; specific_force
    (N, 3) body m/s², the noise-free accelerometer (f + f_e + f_c)/M; wind
    (N, 3) NED m/s, the true wind at the vehicle; external_force (N, 3) body
    N, the true aerodynamic force besides thrust f_e (airframe drag, plus the
    rotors' H-force when that knob is on); contact_force (N, 3) body N, the
    true contact force f_c of the faults (zero without); rotor_speed (N, n)
    rad/s; rotor_acceleration
    (N, n) rad/s²; thrust (N, n) N; induced_velocity (N, n) m/s; aero_power
    (N, n) W (momentum theory at the true airspeed, with the coaxial wake
    coupling if on); figure_of_merit (N, n), the true (drifting) FM;
    motor_torque (N, n) N m; rotor_current (N, n) A (noise-free);
    reference_position (N, 3) NED m and reference_yaw (N,) rad, what the
    controller tracked.

    ``sensors``: {topic: {"t_ns": int64 (M,), field: (M, ...)}} for ``/imu``,
    ``/esc``, ``/pose``, ``/wind/truth`` (see :func:`factorwind.sim.sensors.measure`;
    ``/esc`` with the ESC faults applied).  ``faults``: the faults flown;
    ``fault_episodes``: their truth records (:func:`factorwind.sim.faults.episodes_json`).
    """

    scenario: str
    seed: int
    vehicle: Vehicle
    sensor_noise: SensorNoise
    mismatch: Mismatch
    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    orientation: np.ndarray
    omega: np.ndarray
    specific_force: np.ndarray
    wind: np.ndarray
    external_force: np.ndarray
    contact_force: np.ndarray
    rotor_speed: np.ndarray
    rotor_acceleration: np.ndarray
    thrust: np.ndarray
    induced_velocity: np.ndarray
    aero_power: np.ndarray
    figure_of_merit: np.ndarray
    motor_torque: np.ndarray
    rotor_current: np.ndarray
    reference_position: np.ndarray
    reference_yaw: np.ndarray
    sensors: dict = field(default_factory=dict, repr=False)
    faults: tuple = ()
    fault_episodes: list = field(default_factory=list, repr=False)

    @property
    def time_ns(self) -> np.ndarray:
        """Step times (N,) in integer nanoseconds."""
        return np.arange(len(self.time), dtype=np.int64) * STEP_NS

    @property
    def airspeed_body(self) -> np.ndarray:
        """v_r,B = Rᵀ(ṙ − v_w), (N, 3) body m/s."""
        return np.einsum("nji,nj->ni", quat_to_matrix(self.orientation), self.velocity - self.wind)

    def metadata(self) -> dict[str, object]:
        """The flight log's metadata: generator, scenario, seed, sensor_noise, mismatch, faults (JSON).

        ``faults`` is the list of :attr:`fault_episodes` (``[]`` without);
        ``contact_force``, present only when a contact acts, the true contact
        force in body FRD N at the pose rate while it acts
        (:func:`factorwind.sim.faults.contact_series_json`).
        """
        meta = {
            "generator": GENERATOR,
            "scenario": self.scenario,
            "seed": int(self.seed),
            "sensor_noise": json.dumps(self.sensor_noise.to_json()),
            "mismatch": json.dumps(self.mismatch.to_json()),
            "faults": json.dumps(self.fault_episodes),
        }
        series = contact_series_json(self.contact_force, self.time_ns, POSE_DECIMATION)
        if series is not None:
            meta["contact_force"] = json.dumps(series, separators=(",", ":"))
        return meta

    def flight(self):
        """The sensor streams as a :class:`~factorwind.flightlog.Flight` (vehicle, metadata)."""

        def series(cls, topic):
            data = dict(self.sensors[topic])
            t_ns = data.pop("t_ns")
            return cls(t_ns * 1e-9, t_ns=t_ns, **data)

        return Flight(
            metadata=self.metadata(),
            vehicle_toml=self.vehicle.text,
            imu=series(Imu, "/imu"),
            pose=series(Pose, "/pose"),
            esc=series(Esc, "/esc"),
            wind_truth=series(Wind, "/wind/truth"),
        )

    def write(self, path: str | Path) -> Path:
        """Write the sensor streams as a flight log (MCAP, all topics in one time order).

        The vehicle file is attached as ``vehicle.toml``; the metadata record
        holds :meth:`metadata`.  Raises FlightLogError if the file cannot be
        written (no partial file is left behind).
        """
        path = Path(path)
        write_flight(path, self.flight())
        return path


def _rng(seed: int, purpose: str) -> np.random.Generator:
    """A generator for one purpose of one run: stable across processes and Python versions."""
    return np.random.default_rng([int(seed), zlib.crc32(purpose.encode())])


def _vehicle(scenario: Scenario, vehicle) -> Vehicle:
    if vehicle is None:
        return bundled_vehicle(scenario.vehicle)
    if isinstance(vehicle, Vehicle):
        return vehicle
    return resolve_vehicle(vehicle)


def simulate(
    scenario,
    *,
    vehicle=None,
    seed: int = 0,
    duration: float | None = None,
    progress: bool = False,
    sensor_noise: SensorNoise | None = None,
    mismatch: Mismatch | None = None,
    faults=None,
) -> SimResult:
    """Simulate a scenario and return its :class:`SimResult`.

    ``scenario``: a name in :data:`~factorwind.sim.SCENARIOS` or a
    :class:`~factorwind.sim.scenarios.Scenario`.  ``vehicle``: None (the
    scenario's), a :class:`~factorwind.vehicle.Vehicle`, a vehicle file path
    or a bundled vehicle name.  ``seed`` fixes every random draw (wind,
    figure-of-merit drift, sensor noise).  ``duration`` (s) overrides the
    scenario's length.  ``sensor_noise`` / ``mismatch`` override the
    scenario's; ``faults`` (a sequence of :mod:`factorwind.sim.faults`
    objects) replaces the scenario's faults (``()``: the same flight without
    them).  ``progress`` shows a tqdm bar on stderr.
    """
    if isinstance(scenario, str):
        scenario = get_scenario(scenario)
    veh = _vehicle(scenario, vehicle)
    if sensor_noise is not None or mismatch is not None:
        scenario = replace(
            scenario,
            sensor_noise=sensor_noise or scenario.sensor_noise,
            mismatch=mismatch or scenario.mismatch,
        )
    length = scenario.duration if duration is None else float(duration)
    if not length >= 2 * STEP:
        raise FactorwindError(f"simulation duration must be at least {2 * STEP} s, got {length}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise FactorwindError(f"simulation seed must be an integer >= 0, got {seed!r}")
    t = np.arange(int(round(length / STEP))) * STEP
    try:
        controller = Controller(veh, STEP)
    except ValueError as exc:
        raise FactorwindError(str(exc)) from None
    setup = scenario.build(t, _rng(seed, f"{scenario.name}/scenario"), veh)
    flown = check_faults(setup.faults if faults is None else faults, veh.n_rotors)
    rotors = RotorSet(veh)
    mm = scenario.mismatch
    fm = mm.figure_of_merit(veh.figure_of_merit, t, _rng(seed, "mismatch/fm"))
    for f in flown:
        if isinstance(f, RotorEfficiencyLoss):
            fm = f.apply(fm, t)
    plant = _Plant(
        vehicle=veh,
        rotors=rotors,
        controller=controller,
        drag=BodyDrag(veh, mm.drag_area, mm.linear_drag_scale),
        figure_of_merit=fm,
        coaxial_wake=mm.coaxial_wake,
        rotor_drag=mm.rotor_drag,
        thrust_law=(mm.inflow_thrust, mm.translational_lift) if mm.thrust_law else None,
        contacts=ContactForces.build(flown, t),
    )
    states = _fly(plant, setup, t, progress)
    fm, speed = plant.figure_of_merit, states["rotor_speed"]
    thrust = rotors.thrust_coeff * speed**2
    ratio = states.pop("thrust_ratio", None)
    if ratio is not None:
        thrust = thrust * ratio
    torque = rotors.motor_torque(speed, states["rotor_acceleration"], states["aero_power"], fm)
    result = SimResult(
        scenario=scenario.name,
        seed=seed,
        vehicle=veh,
        sensor_noise=scenario.sensor_noise,
        mismatch=scenario.mismatch,
        time=t,
        figure_of_merit=fm,
        thrust=thrust,
        motor_torque=torque,
        rotor_current=rotors.current(torque, t),
        reference_position=setup.reference.position,
        reference_yaw=setup.reference.yaw,
        faults=flown,
        **states,
    )
    result.sensors = measure(result, scenario.sensor_noise, _rng(seed, "sensors"))
    notes = []
    if any(f.kind in ("stuck-esc", "dropped-esc") for f in flown):
        result.sensors["/esc"], notes = apply_esc_faults(result.sensors["/esc"], flown)
    names = [r.name for r in veh.rotors]
    R_bn = quat_to_matrix(result.orientation) if plant.contacts is not None else None
    result.fault_episodes = episodes_json(flown, result.contact_force, R_bn, t, names, notes)
    return result


@dataclass(frozen=True)
class _Plant:
    """The parts of one run: vehicle, rotors, controller, drag, true FM (N, n), mismatch, contacts.

    ``thrust_law`` is (inflow_thrust s, translational_lift k_h) or None (T = T_h);
    ``contacts`` a :class:`~factorwind.sim.faults.ContactForces` or None.
    """

    vehicle: Vehicle
    rotors: RotorSet
    controller: Controller
    drag: BodyDrag
    figure_of_merit: np.ndarray
    coaxial_wake: float
    rotor_drag: float = 0.0
    thrust_law: tuple[float, float] | None = None
    contacts: ContactForces | None = None


def _trim(plant, ref, wind0):
    """Initial rigid body and rotor speeds in equilibrium with the reference and the wind at t = 0.

    Fixed-point iteration on the attitude and rotor speeds that cancel the
    airframe drag; the controller's position integral is preset to hold it.
    """
    veh, ctrl = plant.vehicle, plant.controller
    p0, v0, yaw0, rate0 = ref.position[0], ref.velocity[0], ref.yaw[0], ref.yaw_rate[0]
    R = quat_to_matrix(quat_from_yaw(yaw0))
    speed = ctrl.hover_speed
    a_ext = np.zeros(3)
    for _ in range(12):
        f_ext = plant.drag.force((v0 - wind0) @ R, speed.sum())
        if plant.rotor_drag:
            f_ext = f_ext + plant.rotors.h_force(
                ((v0 - wind0) @ R)[None], (rate0 * R[2])[None], speed[None], plant.rotor_drag
            )[0][0]
        contact = plant.contacts.at(0, p0, R) if plant.contacts is not None else None
        if contact is not None:
            f_ext = f_ext + contact
        a_ext = R @ f_ext / veh.mass
        a = ctrl.desired_acceleration(p0, v0, p0, v0, ref.acceleration[0] - a_ext, integrate=False)
        R, F = ctrl.attitude_target(a, yaw0)
        speed = ctrl.rotor_speeds(ctrl.wrench(R, rate0 * R[2], R, F, rate0))
    ctrl.preset_integral(-a_ext)
    q = matrix_to_quat(R)
    body = RigidBody(veh.mass, veh.inertia, veh.gravity, STEP, p0, v0, q, rate0 * R[2])
    return body, speed


def _wind_parts(field, t, ref):
    """(uniform wind on the grid (N, 3), the spatially varying remainder or None)."""
    uniform, spatial = split_uniform(field)
    grid = np.zeros((len(t), 3))
    for f in uniform:
        grid += f.at(t, ref.position)
    if len(spatial) > 1:
        return grid, CompositeWind(*spatial)
    return grid, (spatial[0] if spatial else None)


def _fly(plant, setup, t, progress):
    """The step loop; returns the per-step true-state arrays (see :class:`SimResult`)."""
    n, rotors, ctrl, drag = len(t), plant.rotors, plant.controller, plant.drag
    fm, wake, ref = plant.figure_of_merit, plant.coaxial_wake, setup.reference
    wind_grid, spatial = _wind_parts(setup.wind, t, ref)
    wind0 = wind_grid[0] + (spatial.at(t[:1], ref.position[:1])[0] if spatial else 0.0)
    body, speed = _trim(plant, ref, wind0)

    shapes = {"position": 3, "velocity": 3, "orientation": 4, "omega": 3, "specific_force": 3}
    shapes |= {"wind": 3, "external_force": 3}
    shapes |= dict.fromkeys(
        ("rotor_speed", "rotor_acceleration", "induced_velocity", "aero_power"), rotors.n
    )
    law, k_d, contacts = plant.thrust_law, plant.rotor_drag, plant.contacts
    if law is not None:
        shapes["thrust_ratio"] = rotors.n
    out = {name: np.empty((n, width)) for name, width in shapes.items()}
    out["contact_force"] = np.zeros((n, 3))
    fcon, ratio = out["contact_force"], out.get("thrust_ratio")
    pos, vel, quat, omg = (out[k] for k in ("position", "velocity", "orientation", "omega"))
    sfo, wnd, fext = out["specific_force"], out["wind"], out["external_force"]
    spd, acc = out["rotor_speed"], out["rotor_acceleration"]
    R_block = np.empty((AERO_BLOCK, 3, 3))

    k_t, inertia = rotors.thrust_coeff, rotors.inertia
    F_T, M_T, M_Q = rotors.force_matrix, rotors.thrust_torque_matrix, rotors.reaction_matrix
    inv_mass, inv_tau = 1.0 / plant.vehicle.mass, 1.0 / rotors.esc_time_constant
    alpha = rotors.esc_alpha(STEP)
    ref_p, ref_v, ref_a, ref_yaw, ref_rate = (
        ref.position,
        ref.velocity,
        ref.acceleration,
        ref.yaw,
        ref.yaw_rate,
    )

    v_i = None  # warm start of the induced-velocity solves: the last solution
    bar = _progress(t, progress)
    for start in range(0, n, AERO_BLOCK):
        stop = min(start + AERO_BLOCK, n)
        b, m = slice(start, stop), stop - start
        # Drag-torque coefficients D_r / ϖ² for the block's reaction torques, predicted from
        # its known uniform wind (the spatial part at the current position) with the vehicle
        # state held: so a wind step reaches the yaw reaction without a block's delay.
        wind_ahead = wind_grid[b]
        if spatial is not None:
            wind_ahead = wind_ahead + spatial.at(t[start : start + 1], body.position[None])
        held = (np.broadcast_to(x, (m, *x.shape)) for x in (body.R, body.velocity))
        rates, speeds = np.broadcast_to(body.omega, (m, 3)), np.broadcast_to(speed, (m, rotors.n))
        held = tuple(held)
        ratio_block = None
        if law is not None:
            ratio_block = rotors.thrust_ratio(
                *held, wind_ahead, rates, speeds, inflow_thrust=law[0], translational_lift=law[1]
            )
            ratio[b] = ratio_block
        ahead = rotors.aerodynamics(
            *held, wind_ahead, rates, speeds, coaxial_wake=wake, initial=v_i, thrust_ratio=ratio_block
        )
        q_block = ahead.power / (fm[b] * speed**3)
        for j in range(start, stop):
            R, p, v, w = body.R, body.position, body.velocity, body.omega
            wind = wind_grid[j]
            if spatial is not None:
                wind = wind + spatial.at(t[j : j + 1], p[None])[0]
            cmd = ctrl.command(p, v, R, w, ref_p[j], ref_v[j], ref_a[j], ref_yaw[j], ref_rate[j])
            speed_dot = (cmd - speed) * inv_tau
            speed_sq = speed * speed
            thrust = k_t * speed_sq
            if ratio_block is not None:
                thrust = thrust * ratio_block[j - start]
            f_e = drag.force((v - wind) @ R, speed.sum())
            if k_d:
                wrench_h = rotors.h_wrench_step(np.concatenate(((v - wind) @ R, w)), speed, k_d)
                f_e = f_e + wrench_h[:3]
            contact = contacts.at(j, p, R) if contacts is not None else None
            if contact is None:
                specific_force = (F_T @ thrust + f_e) * inv_mass
            else:
                fcon[j] = contact
                specific_force = (F_T @ thrust + f_e + contact) * inv_mass
            reaction = inertia * speed_dot + q_block[j - start] * speed_sq
            torque = M_T @ thrust + M_Q @ reaction
            if k_d:
                torque = torque + wrench_h[3:]
            pos[j], vel[j], quat[j], omg[j] = p, v, body.orientation, w
            R_block[j - start] = R
            wnd[j], sfo[j], fext[j], spd[j], acc[j] = wind, specific_force, f_e, speed, speed_dot
            body.step(specific_force, torque)
            speed = cmd + (speed - cmd) * alpha
        block = (R_block[:m], vel[b], wnd[b], omg[b], spd[b])
        aero = rotors.aerodynamics(*block, coaxial_wake=wake, initial=v_i, thrust_ratio=ratio_block)
        out["induced_velocity"][b], out["aero_power"][b] = aero.induced_velocity, aero.power
        v_i = aero.induced_velocity[-1]
        if bar is not None:
            bar.update(m * STEP)
    if bar is not None:
        bar.close()
    return out


def _progress(t, enabled):
    """A tqdm bar on stderr counting simulated seconds, or None."""
    if not enabled:
        return None
    return tqdm(
        total=round(len(t) * STEP, 3),
        desc="simulate",
        leave=False,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.0f}/{total:.0f} s [{remaining} left]",
    )
