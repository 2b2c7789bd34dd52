"""``factorwind live``: wind with covariance from a live MAVLink link, WIND_COV back, a Foxglove view."""

from __future__ import annotations

import json
import os
import signal
import sys
from pathlib import Path

from factorwind.errors import FactorwindError

NAME = "live"
HELP = "estimate the wind live from an autopilot's MAVLink stream (WIND_COV out, Foxglove view, recording)"
DESCRIPTION = (
    "Listen to a PX4 or ArduPilot autopilot (or `factorwind replay`) on a MAVLink link: HIGHRES_IMU, "
    "ATTITUDE_QUATERNION + LOCAL_POSITION_NED (or ODOMETRY), ESC_STATUS (or ArduPilot's ESC_TELEMETRY_*), "
    "estimate the wind with the online estimator of `estimate --method online`, and optionally send WIND_COV "
    "back (--send-wind), serve a Foxglove WebSocket view (--foxglove) and record a flight log (--record). "
    "A status line once a second; Ctrl-C or SIGTERM ends it cleanly. See docs/live.md."
)


def add_arguments(p):
    p.add_argument("--mavlink", required=True, metavar="URL",
                   help="pymavlink connection: udpin:0.0.0.0:14550, udpout:HOST:PORT, tcp:HOST:PORT, "
                        "/dev/ttyACM0,921600")
    p.add_argument("--vehicle", required=True,
                   help="vehicle file, bundled vehicle name, or a flight log whose attached vehicle to use; a "
                        "rotor's optional `esc = N` gives its ESC index (default: its position in the file)")
    p.add_argument("--calibration", help="calibration file from 'factorwind calibrate'")
    p.add_argument("--system", type=int, help="MAVLink system id of the vehicle (default: the first autopilot "
                                              "heartbeat)")
    p.add_argument("--send-wind", action="store_true", help="send WIND_COV for every estimate to the vehicle")
    p.add_argument("--foxglove", nargs="?", const=8765, type=int, metavar="PORT",
                   help="serve a Foxglove WebSocket view on PORT (default 8765; 0: a free port)")
    p.add_argument("--foxglove-host", default="127.0.0.1", help="address the Foxglove server binds (default "
                                                                "127.0.0.1; 0.0.0.0 for other machines)")
    p.add_argument("--record", metavar="OUT.mcap", help="record inputs and estimates as a flight log")
    p.add_argument("--sources", default="power,drag", help="power, drag or power,drag (default power,drag)")
    p.add_argument("--sensor-noise", metavar="FLIGHT.mcap",
                   help="take the sensor noise from a flight log's sensor_noise metadata (a recording of this "
                        "vehicle, or the log being replayed); default: factorwind.estimation.SensorNoise()")
    p.add_argument("--self-calibration", default=None,
                   help="states estimated with the wind, as for 'factorwind estimate' (default force_bias; 'none' for "
                        "a flight that will not turn: live cannot drop the force bias afterwards as estimate does)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="settings",
                   help="any estimator setting, as for 'factorwind estimate --set'")
    p.add_argument("--stats", metavar="FILE.json", help="write counts, latency and CPU use to FILE.json at the end")
    p.add_argument("--exit-after-idle", type=float, metavar="S",
                   help="stop when nothing has arrived for S seconds (after something did)")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S seconds")
    p.add_argument("--quiet", action="store_true", help="no status line")


def _vehicle(spec: str):
    from factorwind.vehicle import resolve_vehicle

    if spec.endswith(".mcap"):
        from factorwind.flightlog import read_flight

        vehicle = read_flight(spec, required=()).vehicle
        if vehicle is None:
            raise FactorwindError(f"--vehicle {spec}: the flight log has no vehicle.toml attachment")
        return vehicle
    return resolve_vehicle(spec)


def options_from_args(args):
    from factorwind.commands.estimate import parse_setting
    from factorwind.estimation import EstimatorConfig, SensorNoise
    from factorwind.live.session import LiveOptions

    vehicle = _vehicle(args.vehicle)
    calibration = None
    changes = {}
    if args.calibration:
        from factorwind.calibration import load_calibration

        calibration = load_calibration(args.calibration)
        changes |= calibration.config_changes()
    noise = SensorNoise()
    if args.sensor_noise:
        from factorwind.flightlog import read_flight

        noise = SensorNoise.from_metadata(read_flight(args.sensor_noise, required=()).metadata.get("sensor_noise"))
    changes |= {"sources": tuple(s.strip() for s in args.sources.split(",") if s.strip()), "noise": noise}
    if args.self_calibration is not None:
        value = args.self_calibration.strip()
        changes["calibration.states"] = () if value == "none" else tuple(
            x.strip() for x in value.split(",") if x.strip())
    for item in args.settings:
        name, value = parse_setting(item)
        changes[name] = value
    config = EstimatorConfig().with_settings(changes)
    if args.record and not Path(args.record).parent.resolve().is_dir():
        raise FactorwindError(f"--record {args.record}: folder {Path(args.record).parent} does not exist")
    for name in ("exit_after_idle", "duration"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise FactorwindError(f"--{name.replace('_', '-')}: expected a positive number of seconds, got {value}")
    return LiveOptions(url=args.mavlink, vehicle=vehicle, config=config, calibration=calibration,
                       system=args.system, send_wind=args.send_wind, foxglove_port=args.foxglove,
                       foxglove_host=args.foxglove_host, record=args.record,
                       status_interval=0.0 if args.quiet else 1.0, idle_exit=args.exit_after_idle,
                       max_seconds=args.duration, metadata={"vehicle": vehicle.name})


def run(args) -> int:
    from factorwind.live.dialect import import_pymavlink

    import_pymavlink()  # one line naming what to install when pymavlink is absent
    from factorwind.live.session import LiveSession

    session = LiveSession(options_from_args(args), out=sys.stderr)
    previous = {s: signal.signal(s, session.stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        stats = session.run()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    if args.stats:
        tmp = f"{args.stats}.{os.getpid()}.tmp"
        with open(tmp, "w") as fh:
            json.dump(stats, fh, indent=1)
        os.replace(tmp, args.stats)
    if not args.quiet:
        lat = stats["latency_ms"]
        line = f"live: {stats['estimates']} estimates, {stats['wind_cov_sent']} WIND_COV sent"
        if lat["n"]:
            line += f", latency p50 {lat['p50']:.1f} ms p99 {lat['p99']:.1f} ms"
        busy = stats["streaming"]["cpu_fraction"] if stats["streaming"] else stats["cpu_fraction"]
        line += f", CPU {100 * busy:.0f} % of one core while streaming"
        print(line + (f"; wrote {args.record}" if args.record else ""), file=sys.stderr)
    return 0
