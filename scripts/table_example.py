"""Write an example CSV research log that docs/examples/table-map.toml describes, from a simulated flight.

    python scripts/table_example.py /tmp/log.csv [--duration 20]
    factorwind import table /tmp/log.csv --map docs/examples/table-map.toml -o /tmp/flight.mcap \
        --vehicle tomic2016-hexa

The CSV holds, at the pose's 100 Hz, motion-capture position, velocity and attitude (world ENU, body
FLU, quaternion x, y, z, w), body rates in deg/s, the IMU, the collective thrust (one column, N) and a
residual force (mass x specific force - thrust, body FLU, N).
"""

from __future__ import annotations

import argparse

import numpy as np

from factorwind.flightlog.flight import CollectiveThrust, Wrench
from factorwind.importers.table import write_example_table
from factorwind.signals.wrench import control_wrench
from factorwind.sim import simulate


def example_flight(seed: int, duration: float):
    """A simulated paper-validation flight with the topics the example table holds: the collective thrust
    from the rotor speeds and the residual (external) force M a − f at the IMU's rate, body FRD, N."""
    sim = simulate("paper-validation", seed=seed, duration=duration)
    f = sim.flight()
    force, _ = control_wrench(sim.vehicle, f.esc.rotor_speed)
    f.collective_thrust = CollectiveThrust(f.esc.t, t_ns=f.esc.t_ns, thrust=force)
    at_imu = np.stack([np.interp(f.imu.t, f.esc.t, force[:, j]) for j in range(3)], 1)
    f.external_wrench = Wrench(f.imu.t, t_ns=f.imu.t_ns, force=sim.vehicle.mass * f.imu.accel - at_imu,
                               torque=np.zeros_like(at_imu))
    return f


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("output", help="CSV file to write")
    p.add_argument("--duration", type=float, default=20.0, help="seconds of flight (default 20)")
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    print(f"wrote {write_example_table(example_flight(args.seed, args.duration), args.output)}")


if __name__ == "__main__":
    main()
