"""``factorwind replay``: send a recorded flight log as an autopilot's MAVLink stream."""

from __future__ import annotations

import signal
import sys

from factorwind.errors import FactorwindError

NAME = "replay"
HELP = "send a flight log as MAVLink (HIGHRES_IMU, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, ESC_STATUS)"
DESCRIPTION = (
    "Send a flight log's /imu, /pose and /esc as HIGHRES_IMU, ATTITUDE_QUATERNION + LOCAL_POSITION_NED and "
    "ESC_STATUS (and/or ArduPilot's ESC_TELEMETRY_*) with a HEARTBEAT each second, at the recorded pace or "
    "--speed times it: the live path without an autopilot (`factorwind live`). Link faults can be simulated "
    "(--loss, --duplicate, --reorder, --drop), reproducibly (--seed). See docs/live.md."
)


def _drop(text: str):
    try:
        start, duration = (float(x) for x in text.split(","))
    except ValueError:
        raise FactorwindError(f"--drop: expected START,DURATION in s, got {text!r}") from None
    return start, duration


def add_arguments(p):
    p.add_argument("flight", help="flight log (MCAP, flight-log format v1) with /imu, /pose and /esc")
    p.add_argument("--mavlink", required=True, metavar="URL",
                   help="pymavlink connection to send on: udpout:127.0.0.1:14550, tcpin:0.0.0.0:5760, …")
    p.add_argument("--speed", type=float, default=1.0, help="times the recorded pace (default 1)")
    p.add_argument("--start", type=float, default=0.0, metavar="S", help="start S s into the log (default 0)")
    p.add_argument("--duration", type=float, metavar="S", help="send S s of the log (default: to its end)")
    p.add_argument("--system", type=int, default=1, help="MAVLink system id to send as (default 1)")
    p.add_argument("--esc", choices=["status", "telemetry", "both"], default="status",
                   help="ESC messages: PX4's ESC_STATUS, ArduPilot's ESC_TELEMETRY_*, or both (default status)")
    p.add_argument("--loss", type=float, default=0.0, metavar="F", help="lose a fraction F of the messages")
    p.add_argument("--duplicate", type=float, default=0.0, metavar="F", help="send a fraction F twice")
    p.add_argument("--reorder", type=float, default=0.0, metavar="F",
                   help="swap a fraction F of the messages with the next one")
    p.add_argument("--drop", type=_drop, metavar="START,DURATION",
                   help="send nothing for DURATION s from START s (log time from the replay's start)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated faults (default 0)")
    p.add_argument("--quiet", action="store_true", help="no summary line")


def run(args) -> int:
    from factorwind.flightlog import read_flight
    from factorwind.live.dialect import connect
    from factorwind.live.replay import LinkFaults, replay

    if not 1 <= args.system <= 255:
        raise FactorwindError(f"--system: expected 1..255, got {args.system}")
    faults = LinkFaults(loss=args.loss, duplicate=args.duplicate, reorder=args.reorder, drop=args.drop,
                        seed=args.seed)
    flight = read_flight(args.flight, required=("/imu", "/pose", "/esc"))
    conn = connect(args.mavlink, source_system=args.system, source_component=1, input=False)
    stopping = []
    previous = {s: signal.signal(s, lambda *_: stopping.append(1)) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        counts = replay(flight, conn, speed=args.speed, faults=faults, start=args.start, duration=args.duration,
                        esc_mode=args.esc, stop=lambda: bool(stopping))
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        conn.close()
    if not args.quiet:
        extra = ", ".join(f"{k} {counts[k]}" for k in ("lost", "duplicated", "reordered", "dropped") if counts[k])
        print(f"replay: {counts['sent']} messages in {counts['seconds']:.1f} s" + (f" ({extra})" if extra else ""),
              file=sys.stderr)
    return 0
