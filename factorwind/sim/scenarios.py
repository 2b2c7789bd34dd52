"""Named, seeded flight scenarios: a wind field, a reference trajectory and a default vehicle.

A :class:`Scenario` builds its :class:`ScenarioSetup` from the simulation
time grid, a random generator (seeded by the run's seed and the scenario's
name) and the vehicle, so the same seed always gives the same flight, and
``--duration`` only changes its length: a shorter flight is the start of the
longer one (each random process draws from its own child generator).
:data:`SCENARIOS` is the registry that ``factorwind simulate --list`` prints.

The paper-like scenarios place the vehicle at 1.5 m height in a WindEEE-like
flow: the horizontal wind blows from the south wall's fans towards north
(+N), the vertical wind is a downdraft (+D) or an updraft (−D).  Updrafts
push the rotors into descent relative to the air, towards the vortex ring
state where momentum theory is invalid; they are therefore kept weak alone
and limited, when combined with horizontal wind, to 80 % of the largest
updraft outside the vortex-ring ellipse of ``physics.md`` at hover
(``u ≤ 0.8 (v_h − sqrt(v_h² − V²))`` for horizontal speed V < v_h).

``tunnel-sine`` swings the tunnel's wind along its axis while the vehicle
flies a figure-8 across it; ``steps`` passes wind fronts that change speed
and direction; ``contact`` adds a push, a tether, a collision and a stuck
ESC current (:mod:`factorwind.sim.faults`) to the ``gusts`` winds.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from factorwind.errors import FactorwindError
from factorwind.sim import trajectory
from factorwind.sim.controller import Controller
from factorwind.sim.faults import Collision, Push, StuckEsc, Tether
from factorwind.sim.mismatch import Mismatch
from factorwind.sim.sensors import SensorNoise
from factorwind.sim.wind import (
    CompositeWind,
    ConstantWind,
    Downburst,
    DrydenTurbulence,
    LambOseenVortex,
    ScheduledWind,
    ShearLayer,
    SineWind,
    dryden_low_altitude,
)

HOVER_POSITION = (0.0, 0.0, -1.5)  # m NED: 1.5 m above the tunnel floor


@dataclass(frozen=True)
class ScenarioSetup:
    """What a scenario gives the simulator: ``wind`` (a wind field), ``reference`` and ``faults``.

    ``faults``: :mod:`factorwind.sim.faults` objects (contacts, ESC faults).
    """

    wind: object
    reference: trajectory.Reference
    faults: tuple = ()


@dataclass(frozen=True)
class Scenario:
    """A named flight: ``build(t (N,) s, rng, vehicle) -> ScenarioSetup``; ``duration`` in s."""

    name: str
    description: str
    vehicle: str
    duration: float
    build: Callable[[np.ndarray, np.random.Generator, object], ScenarioSetup]
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)
    mismatch: Mismatch = field(default_factory=Mismatch)


def _hover_induced_velocity(vehicle):
    """Largest hover induced velocity v_h (m/s) over the rotors at the hover command.

    The largest, because the updraft limit v_h − sqrt(v_h² − V²) ≈ V²/2v_h is
    tightest for the rotor with the largest v_h.
    """
    speeds = Controller(vehicle, 0.002).hover_speed
    return float(np.max(speeds * vehicle.diameters * np.sqrt(2.0 * vehicle.c_t / np.pi)))


def updraft_limit(horizontal, v_h):
    """Largest updraft (m/s) allowed with horizontal wind ``horizontal`` (module docstring)."""
    if horizontal >= v_h:
        return 0.8 * v_h
    return 0.8 * (v_h - math.sqrt(v_h * v_h - horizontal * horizontal))


def windeee_sequence(
    rng, duration, v_h, *, hold, ramp, calm, horizontal_max=8.0, down_max=5.0, up_alone=1.5
):
    """A WindEEE-like schedule: (times, winds (K, 3) NED m/s, ramps, yaw rates (K,) rad/s).

    Starts calm for ``calm`` s; then segments held for U(``hold``) s, reached
    by smooth transitions of U(``ramp``) s, each drawn as one of horizontal
    only (U(1, ``horizontal_max``) m/s towards north), vertical only (a
    downdraft U(1, ``down_max``) or, one time in three, an updraft
    U(0.5, ``up_alone``)) or combined (both; the updraft limited as in the
    module docstring), cycling through the three kinds in shuffled order.
    Each segment also gets a yaw rate ±U(0.3, 0.6) rad/s.
    """
    times, winds, ramps, rates = (
        [0.0],
        [np.zeros(3)],
        [0.0],
        [rng.choice([-1, 1]) * rng.uniform(0.3, 0.6)],
    )
    t = calm
    kinds = []
    while t < duration:
        if not kinds:
            kinds = list(rng.permutation(["horizontal", "vertical", "combined"]))
        kind = kinds.pop()
        h = 0.0 if kind == "vertical" else rng.uniform(1.0, horizontal_max)
        up_max = up_alone if kind == "vertical" else updraft_limit(h, v_h)
        if kind == "horizontal":
            v = 0.0
        elif rng.uniform() < 1.0 / 3.0 and up_max > 0.5:
            v = -rng.uniform(0.5, up_max)
        else:
            v = rng.uniform(1.0, down_max)
        times.append(t)
        winds.append(np.array([h, 0.0, v]))
        r = rng.uniform(*ramp)
        ramps.append(r)
        rates.append(rng.choice([-1, 1]) * rng.uniform(0.3, 0.6))
        t += r + rng.uniform(*hold)
    return np.array(times), np.array(winds), np.array(ramps), np.array(rates)


def _tunnel_turbulence(t, rng):
    """Mild tunnel turbulence: Dryden σ = (0.15, 0.15, 0.1) m/s, L = (4, 4, 2) m, at 4 m/s."""
    return DrydenTurbulence((0.15, 0.15, 0.1), (4.0, 4.0, 2.0), 4.0, t[-1] + 1.0, seed=rng)


def _paper_flight(hold, ramp, calm):
    def build(t, rng, vehicle):
        rng_schedule, rng_turbulence = rng.spawn(2)
        v_h = _hover_induced_velocity(vehicle)
        times, winds, ramps, rates = windeee_sequence(
            rng_schedule, float(t[-1]), v_h, hold=hold, ramp=ramp, calm=calm
        )
        wind = CompositeWind(
            ScheduledWind(times, winds, ramps), _tunnel_turbulence(t, rng_turbulence)
        )
        ref = trajectory.hover(t, HOVER_POSITION, rate_times=times, rates=rates, rate_ramps=ramps)
        return ScenarioSetup(wind, ref)

    return build


def _gusts(t, rng, vehicle):
    """Sharp steps every U(8, 12) s between random horizontal (≤ 6 m/s) and vertical winds."""
    v_h = _hover_induced_velocity(vehicle)
    times, winds = [0.0], [np.zeros(3)]
    s = 5.0
    while s < t[-1]:
        h = rng.uniform(0.0, 6.0)
        v = rng.uniform(-min(1.0, updraft_limit(h, v_h)), 3.0)
        times.append(s)
        winds.append(np.array([h, 0.0, v]))
        s += rng.uniform(8.0, 12.0)
    wind = ScheduledWind(times, winds, 0.0)
    ref = trajectory.hover(t, HOVER_POSITION, rates=(0.4,))
    return ScenarioSetup(wind, ref)


TUNNEL_MEAN = 8.0  # m/s towards north, along the tunnel axis
TUNNEL_SWING = 2.4  # m/s, amplitude of the swing along the axis
TUNNEL_SWING_FREQUENCY = 1.0  # rad/s
TUNNEL_CENTRE = (0.0, 0.0, -2.0)  # m NED: centre of the figure-8
FIGURE8_ACROSS = 1.5  # m, half-width of the figure-8 across the tunnel
FIGURE8_VERTICAL = 0.75  # m, half-height
FIGURE8_PERIOD = 8.0  # s


def _tunnel_sine(t, rng, vehicle):
    """8 m/s + 2.4 m/s sin(1 rad/s t + φ) along the tunnel (+N), φ ~ U(0, 2π), mild turbulence;
    a figure-8 across the tunnel facing the fans (yaw π)."""
    rng_phase, rng_turbulence = rng.spawn(2)
    phase = rng_phase.uniform(0.0, 2.0 * math.pi)
    swing = SineWind([TUNNEL_MEAN, 0, 0], [TUNNEL_SWING, 0, 0], TUNNEL_SWING_FREQUENCY, phase)
    turbulence = DrydenTurbulence(
        (0.15, 0.15, 0.1), (4.0, 4.0, 2.0), TUNNEL_MEAN, t[-1] + 1.0, seed=rng_turbulence
    )
    ref = trajectory.figure_eight(
        t,
        TUNNEL_CENTRE,
        across=FIGURE8_ACROSS,
        vertical=FIGURE8_VERTICAL,
        period=FIGURE8_PERIOD,
        yaw=math.pi,
    )
    return ScenarioSetup(CompositeWind(swing, turbulence), ref)


STEPS_HOLD = (10.0, 15.0)  # s between wind fronts
STEPS_RAMP = (0.3, 1.0)  # s, how long a front takes to pass
STEPS_SPEED = (1.0, 8.0)  # m/s, horizontal speed behind a front
STEPS_TURN = (30.0, 150.0)  # degrees, change of direction at a front (either way)
STEPS_YAW_RATE = 0.3  # rad/s


def steps_sequence(rng, duration, v_h):
    """Wind fronts: (times, winds (K, 3) NED m/s, ramps (K,) s).

    From t = 0 a horizontal wind of U(``STEPS_SPEED``) towards a uniform
    direction; every U(``STEPS_HOLD``) s a front passes in U(``STEPS_RAMP``) s,
    after which the speed is drawn anew and the direction has turned by
    ±U(``STEPS_TURN``) degrees; the vertical wind behind each front is
    U(−min(0.5, updraft limit), 1) m/s (down positive).
    """
    def vertical(h):
        return rng.uniform(-min(0.5, updraft_limit(h, v_h)), 1.0)

    heading = rng.uniform(0.0, 2.0 * math.pi)
    h = rng.uniform(*STEPS_SPEED)
    times, winds, ramps = [0.0], [[h * math.cos(heading), h * math.sin(heading), vertical(h)]], [0.0]
    s = rng.uniform(*STEPS_HOLD)
    while s < duration:
        heading += rng.choice([-1, 1]) * math.radians(rng.uniform(*STEPS_TURN))
        h = rng.uniform(*STEPS_SPEED)
        times.append(s)
        winds.append([h * math.cos(heading), h * math.sin(heading), vertical(h)])
        ramps.append(rng.uniform(*STEPS_RAMP))
        s += ramps[-1] + rng.uniform(*STEPS_HOLD)
    return np.array(times), np.array(winds), np.array(ramps)


def _steps(t, rng, vehicle):
    """Yawing hover (0.3 rad/s) through wind fronts every 10–15 s, with mild turbulence."""
    rng_schedule, rng_turbulence = rng.spawn(2)
    times, winds, ramps = steps_sequence(rng_schedule, float(t[-1]), _hover_induced_velocity(vehicle))
    wind = CompositeWind(ScheduledWind(times, winds, ramps), _tunnel_turbulence(t, rng_turbulence))
    return ScenarioSetup(wind, trajectory.hover(t, HOVER_POSITION, rates=(STEPS_YAW_RATE,)))


CONTACT_FAULTS = (
    Push(start=20.0, duration=3.0, force=(15.0, 0.0, 0.0), frame="body"),
    Tether(start=40.0, duration=20.0, anchor=(-10.0, 0.0, 0.0), tension=5.0),
    Collision(start=75.0),  # 50 N along body x for 50 ms
    StuckEsc(start=90.0, duration=20.0, rotor=2, reading="current"),
)
"""The ``contact`` scenario's faults: times in s; a ground anchor 10 m south of the hover point."""


def _contact(t, rng, vehicle):
    """The ``gusts`` flight with :data:`CONTACT_FAULTS`."""
    return replace(_gusts(t, rng, vehicle), faults=CONTACT_FAULTS)


CALIBRATION_CENTRE = (0.0, 0.0, -6.0)  # m NED: room to climb and descend
CALIBRATION_LEG = 10.0  # m, half-length of the horizontal legs through the centre
CALIBRATION_SPEED = 3.0  # m/s along the horizontal legs
CALIBRATION_CLIMB = 3.0  # m, half-height of the vertical leg
CALIBRATION_CLIMB_SPEED = 1.0  # m/s, climb and descent rate (well clear of the vortex ring state)
CALIBRATION_YAW_RATE = 0.15  # rad/s
CALIBRATION_ACCEL = 1.5  # m/s²


def calibration_waypoints(duration):
    """(points (K, 3) NED m, speed per leg (K − 1,) m/s): legs through the centre, repeated.

    One cycle: back and forth along two horizontal directions at
    ``CALIBRATION_SPEED``, up and down at ``CALIBRATION_CLIMB_SPEED``, the
    other two directions, up and down again (headings 0°, 45°, 90°, 135°).
    """
    centre = np.asarray(CALIBRATION_CENTRE)
    points, speeds = [centre], []

    def add(offset, speed):
        points.extend([centre + offset, centre - offset, centre])
        speeds.extend([speed] * 3)

    while trajectory.duration_of_waypoints(points, speed=np.array(speeds), accel=CALIBRATION_ACCEL) < duration:
        for pair in ((0.0, 45.0), (90.0, 135.0)):
            for heading in np.radians(pair):
                add(CALIBRATION_LEG * np.array([math.cos(heading), math.sin(heading), 0.0]), CALIBRATION_SPEED)
            add(np.array([0.0, 0.0, -CALIBRATION_CLIMB]), CALIBRATION_CLIMB_SPEED)
    return np.array(points), np.array(speeds)


def _calibration_legs(t, rng, vehicle):
    """The paper-training wind sequence, flown as legs while yawing slowly.

    Ground motion is what makes the drag parameters and the figure of merit
    observable without wind truth: the wind cannot follow the vehicle's
    velocity changes.  Horizontal legs separate the drag scale from the
    horizontal wind; climbs and descents separate the rotors' common power
    gain from the vertical wind (in a hover flight both trade with the wind).
    """
    rng_schedule, rng_turbulence = rng.spawn(2)
    v_h = _hover_induced_velocity(vehicle)
    times, winds, ramps, _ = windeee_sequence(
        rng_schedule, float(t[-1]), v_h, hold=(20.0, 40.0), ramp=(3.0, 6.0), calm=10.0, horizontal_max=6.0
    )
    wind = CompositeWind(ScheduledWind(times, winds, ramps), _tunnel_turbulence(t, rng_turbulence))
    points, speeds = calibration_waypoints(float(t[-1]))
    ref = trajectory.waypoints(t, points, speed=speeds, accel=CALIBRATION_ACCEL)
    yaw_rate = np.full(len(t), CALIBRATION_YAW_RATE)
    ref = replace(ref, yaw=trajectory.yaw_from_rate(t, yaw_rate, 0.0), yaw_rate=yaw_rate)
    return ScenarioSetup(wind, ref)


def _hover_no_yaw(t, rng, vehicle):
    """Constant 5 m/s horizontal wind towards north, fixed heading."""
    return ScenarioSetup(ConstantWind([5.0, 0.0, 0.0]), trajectory.hover(t, HOVER_POSITION))


SURVEY_SPEED = 4.0  # m/s, cruise speed of the survey legs
SURVEY_ACCEL = 1.5  # m/s², acceleration at the start and end of every leg


def survey_waypoints():
    """Lawn-mower pattern (K, 3) NED m: 9 legs of 100 m north–south, 10 m apart, at 10 m,
    then back at 20 m height."""
    points = []
    lanes = [(lane, 10.0) for lane in range(9)] + [(lane, 20.0) for lane in reversed(range(9))]
    for i, (lane, height) in enumerate(lanes):
        ends = (0.0, 100.0) if i % 2 == 0 else (100.0, 0.0)
        points += [(ends[0], 10.0 * lane, -height), (ends[1], 10.0 * lane, -height)]
    return np.array(points)


def survey_wind(duration, rng):
    """The survey's spatially varying field (NED, over x 0–100 m, y 0–80 m, h 10–20 m).

    Shear layer: towards east, 2 m/s low to 5 m/s high, centred at 15 m,
    thickness 5 m.  Downburst at (60, 40) m, core radius 25 m, 2.5 m/s
    downdraft aloft, outflow depth 40 m, boundary layer 3 m.  Lamb–Oseen
    vortex at (25, 15) m, Γ = 150 m²/s, core 12 m (peak ≈ 1.3 m/s).  Dryden
    turbulence of the MIL-F-8785C low-altitude model at 15 m for a 2 m/s
    wind at 6 m, passing at 4 m/s (the survey speed).
    """
    sigma, length = dryden_low_altitude(15.0, 2.0)
    return CompositeWind(
        ShearLayer((0.0, 1.0), 2.0, 5.0, 15.0, 5.0),
        Downburst((60.0, 40.0), 25.0, 2.5, outflow_depth=40.0, boundary_depth=3.0),
        LambOseenVortex((25.0, 15.0), 150.0, 12.0),
        DrydenTurbulence(
            sigma, length, SURVEY_SPEED, duration + 1.0, direction=(0.0, 1.0), seed=rng
        ),
    )


def _survey(t, rng, vehicle):
    ref = trajectory.waypoints(t, survey_waypoints(), speed=SURVEY_SPEED, accel=SURVEY_ACCEL)
    return ScenarioSetup(survey_wind(float(t[-1]), rng), ref)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "paper-training",
            "18 min yawing hover in horizontal/vertical/combined winds (paper Fig. 10)",
            "tomic2016-hexa",
            1080.0,
            _paper_flight(hold=(20.0, 40.0), ramp=(3.0, 6.0), calm=20.0),
        ),
        Scenario(
            "paper-validation",
            "160 s yawing hover in another seeded wind sequence (paper Fig. 11)",
            "tomic2016-hexa",
            160.0,
            _paper_flight(hold=(12.0, 25.0), ramp=(2.0, 5.0), calm=10.0),
        ),
        Scenario(
            "gusts",
            "yawing hover (0.4 rad/s) through sharp wind steps every 8-12 s",
            "tomic2016-hexa",
            120.0,
            _gusts,
        ),
        Scenario(
            "hover-no-yaw",
            "fixed-heading hover in constant 5 m/s wind (power-only unobservable)",
            "tomic2016-hexa",
            120.0,
            _hover_no_yaw,
        ),
        Scenario(
            "calibration-legs",
            "legs at 3 m/s in four directions and 1 m/s climbs, yawing, paper-like winds",
            "tomic2016-hexa",
            300.0,
            _calibration_legs,
        ),
        Scenario(
            "survey",
            "lawn-mower survey at 4 m/s through shear, downburst, vortex, turbulence",
            "generic-quad-x",
            600.0,
            _survey,
        ),
        Scenario(
            "tunnel-sine",
            "figure-8 across the tunnel in 8 m/s + 2.4 m/s at 1 rad/s along it",
            "tomic2016-hexa",
            120.0,
            _tunnel_sine,
        ),
        Scenario(
            "steps",
            "yawing hover (0.3 rad/s) through wind fronts every 10-15 s (speed, direction)",
            "tomic2016-hexa",
            120.0,
            _steps,
        ),
        Scenario(
            "contact",
            "gusts + push 15 N 3 s, tether 5 N 20 s, collision 50 N 50 ms, stuck current",
            "tomic2016-hexa",
            120.0,
            _contact,
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    """The registered scenario ``name``; an unknown one raises FactorwindError naming the known."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise FactorwindError(
            f"unknown scenario {name!r} (known: {', '.join(SCENARIOS)})"
        ) from None
