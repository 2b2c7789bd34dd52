"""factorwind's simulator: a synthetic twin of the paper's wind-tunnel flights.

A 6-DoF multicopter (:mod:`~factorwind.sim.rigid_body`) with momentum-theory
rotors, an ESC speed loop and the BLDC motor model
(:mod:`~factorwind.sim.rotors`), airframe drag (:mod:`~factorwind.sim.drag`),
a cascaded position/yaw controller (:mod:`~factorwind.sim.controller`),
seeded wind fields (:mod:`~factorwind.sim.wind`), noisy sensors
(:mod:`~factorwind.sim.sensors`), deliberate model mismatch
(:mod:`~factorwind.sim.mismatch`) and faults — contacts, ESC and rotor
faults (:mod:`~factorwind.sim.faults`) — flown through named scenarios
(:mod:`~factorwind.sim.scenarios`).  ``docs/simulator.md`` documents every
model, formula and noise figure.

    from factorwind.sim import simulate
    result = simulate("paper-validation", seed=1, duration=60)
    result.write("flight.mcap")
"""

from factorwind.sim.faults import Collision, DroppedEsc, Push, RotorEfficiencyLoss, StuckEsc, Tether
from factorwind.sim.mismatch import Mismatch
from factorwind.sim.run import SimResult, simulate
from factorwind.sim.scenarios import SCENARIOS, Scenario, ScenarioSetup, get_scenario
from factorwind.sim.sensors import SensorNoise

__all__ = [
    "SCENARIOS",
    "Collision",
    "DroppedEsc",
    "Mismatch",
    "Push",
    "RotorEfficiencyLoss",
    "Scenario",
    "ScenarioSetup",
    "SensorNoise",
    "SimResult",
    "StuckEsc",
    "Tether",
    "get_scenario",
    "simulate",
]
