"""Benchmark flight-log writing and reading on a synthetic flight, per encoding.

Writes a flight of the given length with the paper's rates (IMU 500 Hz, pose
100 Hz with angular velocity and covariances, ESC 500/6 Hz with 6 rotors,
true wind 100 Hz) in each encoding asked for, reads it back whole
(``read_flight``), then in windows (``iter_chunks``), checks both are exact,
and prints the times (wall and CPU), the file size and the peak RSS each read
adds (each read runs in a fresh process so that its peak is its own).

    python scripts/bench_flightlog.py --minutes 18 --encoding json compact
    python scripts/bench_flightlog.py --read FLIGHT.mcap     # read an existing file only
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from factorwind.flightlog import FlightWriter, iter_chunks, read_flight

IMU_HZ, POSE_HZ, ESC_HZ, WIND_HZ = 500.0, 100.0, 500.0 / 6.0, 100.0
N_ROTORS = 6


def _times(rate_hz: float, seconds: float) -> np.ndarray:
    return np.round(np.arange(0.0, seconds, 1.0 / rate_hz) * 1e9).astype(np.int64) + 10**9


def synthetic_arrays(seconds: float, seed: int = 0) -> dict[str, tuple[np.ndarray, dict]]:
    """topic -> (t_ns, fields) for a flight of ``seconds`` with noisy, plausible values."""
    rng = np.random.default_rng(seed)

    def noise(n, *shape, scale=1.0):
        return rng.normal(scale=scale, size=(n, *shape))

    t_imu, t_pose, t_esc, t_wind = (_times(r, seconds) for r in (IMU_HZ, POSE_HZ, ESC_HZ, WIND_HZ))
    n = len(t_pose)
    q = np.column_stack([np.ones(n), noise(n, 3, scale=0.05)])
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    cov = np.broadcast_to(np.diag([0.01, 0.01, 0.04]), (n, 3, 3)) * (1.0 + noise(n, 1, 1) ** 2)
    return {
        "/imu": (
            t_imu,
            {
                "accel": noise(len(t_imu), 3, scale=0.3) + [0.0, 0.0, -9.81],
                "gyro": noise(len(t_imu), 3, scale=0.05),
            },
        ),
        "/pose": (
            t_pose,
            {
                "position": noise(n, 3, scale=5.0),
                "velocity": noise(n, 3),
                "orientation": q,
                "angular_velocity": noise(n, 3, scale=0.05),
                "position_covariance": cov,
                "velocity_covariance": cov / 10.0,
            },
        ),
        "/esc": (
            t_esc,
            {
                "rotor_speed": 400.0 + noise(len(t_esc), N_ROTORS, scale=10.0),
                "current": 5.0 + noise(len(t_esc), N_ROTORS, scale=0.3),
                "voltage": 15.0 + noise(len(t_esc), N_ROTORS, scale=0.1),
            },
        ),
        "/wind/truth": (t_wind, {"wind": noise(len(t_wind), 3, scale=3.0)}),
    }


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def read_once(path: Path, how: str, seconds: float) -> dict[str, float]:
    """Read ``path`` whole or in windows of ``seconds``: wall s, CPU s, peak RSS MB before and after."""
    before = _rss_mb()
    wall, cpu = time.perf_counter(), time.process_time()
    if how == "whole":
        read_flight(path, required=())
    else:
        for _ in iter_chunks(path, seconds=seconds, required=()):
            pass
    return {"wall": time.perf_counter() - wall, "cpu": time.process_time() - cpu, "rss_before": before,
            "rss": _rss_mb()}


def read_in_child(path: Path, how: str, seconds: float) -> dict[str, float]:
    """:func:`read_once` in a fresh process (its peak RSS is then that read's alone)."""
    code = (f"import json, sys; sys.path[:0] = {sys.path[:1]!r}; from scripts.bench_flightlog import read_once; "
            f"print(json.dumps(read_once(__import__('pathlib').Path({str(path)!r}), {how!r}, {seconds!r})))")
    root = Path(__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, "-c", code], cwd=root, check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def _report(label: str, path: Path, seconds: float) -> None:
    for how in ("whole", "windows"):
        r = read_in_child(path, how, seconds)
        what = "read_flight" if how == "whole" else f"iter_chunks({seconds:g} s)"
        print(f"  {label}{what}: wall {r['wall']:.2f} s, CPU {r['cpu']:.2f} s, peak RSS {r['rss']:.0f} MB "
              f"({r['rss'] - r['rss_before']:.0f} MB above the imported process)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=18.0, help="flight length (default 18)")
    parser.add_argument("--encoding", nargs="+", choices=("json", "compact"), default=["json", "compact"],
                        help="encodings to write and read (default both)")
    parser.add_argument("--seconds", type=float, default=1.0, help="window of iter_chunks in s (default 1)")
    parser.add_argument("--read", type=Path, metavar="FLIGHT", help="only read this existing flight log")
    args = parser.parse_args(argv)
    if args.read:
        print(f"{args.read} ({args.read.stat().st_size / 1e6:.1f} MB):")
        _report("", args.read, args.seconds)
        return 0
    arrays = synthetic_arrays(args.minutes * 60.0)
    messages = sum(len(t) for t, _ in arrays.values())
    with tempfile.TemporaryDirectory() as tmp:
        for encoding in args.encoding:
            path = Path(tmp) / f"bench-{encoding}.mcap"
            start = time.perf_counter()
            with FlightWriter(path, metadata={"generator": "scripts/bench_flightlog.py"}, encoding=encoding) as w:
                for topic, (t_ns, fields) in arrays.items():
                    w.write_topic(topic, t_ns, **fields)
            written = time.perf_counter() - start
            flight = read_flight(path, required=tuple(arrays))
            windows = list(iter_chunks(path, seconds=args.seconds, required=tuple(arrays)))
            for topic, (t_ns, fields) in arrays.items():
                assert np.array_equal(flight.series(topic).t_ns, t_ns), topic
                for name, value in fields.items():
                    assert np.array_equal(getattr(flight.series(topic), name), value), (topic, name)
                    chunked = np.concatenate([getattr(w.series(topic), name) for w in windows])
                    assert np.array_equal(chunked, value), (topic, name)
            del flight, windows
            print(f"{args.minutes:g} min, {messages} messages, {encoding}: write {written:.2f} s, "
                  f"{path.stat().st_size / 1e6:.1f} MB")
            _report(f"{encoding} ", path, args.seconds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
