"""Issue 17's figures: contacts and sensor faults against the same flight without them, and false flags.

    python scripts/bench_faults.py                          # judge seeds 3 and 5, online and smooth
    python scripts/bench_faults.py --seeds 3 --methods online
    python scripts/bench_faults.py --clean-seeds 2-22       # the false-flag check on all validation seeds
    python scripts/bench_faults.py --no-contact-state       # a contact's drag down-weighted instead of the state
    python scripts/bench_faults.py --state-cost --clean-seeds 2,3   # the state on contact-free flights: effect, cost
    python scripts/bench_faults.py --judge-cost --clean-seeds 2,3   # the tests' cost on contact-free flights

Calibrates as the demo does (``paper-training`` seed 7, 180 s), then per seed flies the ``contact``
scenario (a 15 N push for 3 s, a 5 N tether for 20 s, a 50 N collision for 50 ms, rotor 2's
current stuck for 20 s, over the ``gusts`` flight) and its twin without the faults, and estimates
both (power + drag, the calibration's settings), with the consistency tests on.  Per fault it
prints: the largest wind error in the fault's window (+2 s) minus the twin's (m/s, horizontal
and vertical), when the first flag came after the fault's start (s), the 2σ coverage in the
window; for the stuck ESC the vertical RMSE over the window against the twin's; for a contact the vertical
2σ coverage in the window, the twin's, and that of the extra vertical error (the error minus the twin's: what
the contact added).  Then drag only:
the push window's 2σ coverage and its flag.  Then false flags: on the twin, on ``steps`` and on
``paper-validation`` flights (``--clean-seeds``, default 2-4), and the real-time factor with the
tests on and off.  With the contact-force state (``consistency.contact_state``, on unless
``--no-contact-state``) every contact row also gives
/contact's mean force over the fault (body FRD N), its mean σ, the fraction of its intervals whose force
is within 2σ of the true one, and when its probability first exceeded 0.5 after the fault's start; and a
push of 15 N for 3 s in forward flight (``calibration-legs``, where the ground speed stays at 3–5 m/s for
3 s) against its twin.  Seed 11 was used to choose the settings; do not judge on it.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_estimator_seeds import seed_list  # noqa: E402

MARGIN = 2.0  # s after a fault's end still counted as its window (the estimate recovers)


def calibrated():
    from factorwind.calibration import calibrate
    from factorwind.demo import TRAINING
    from factorwind.sim import simulate

    with tempfile.TemporaryDirectory() as tmp:
        simulate(TRAINING["scenario"], seed=TRAINING["seed"], duration=TRAINING["duration"]).write(f"{tmp}/t.mcap")
        from factorwind.flightlog import read_flight

        cal, _ = calibrate([read_flight(f"{tmp}/t.mcap", required=("/imu", "/pose", "/esc", "/wind/truth"))])
    return cal


def _config(flight, cal, **settings):
    from factorwind.estimation import EstimatorConfig, SensorNoise

    return EstimatorConfig(noise=SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))).with_settings(
        {**cal.config_changes(), "consistency.enabled": True, **settings})


def run(flight, cal, method, **settings):
    from factorwind.estimation import estimate

    cfg = _config(flight, cal, **settings)
    tic = time.perf_counter()
    s = estimate(flight, method=method, config=cfg, calibration=cal)
    return s, time.perf_counter() - tic


def errors(s, flight):
    tr = flight.wind_truth
    truth = np.column_stack([np.interp(s.t, tr.t, tr.wind[:, i]) for i in range(3)])
    return s.wind - truth


def contact_figures(s, f):
    """/contact over fault ``f``: mean force, mean σ, coverage of the true mean force, first probable (s)."""
    c = s.contact
    if c is None:
        return ""
    win = (c.t >= f["start"]) & (c.t < max(f["end"], f["start"] + 0.2))
    truth = np.asarray(f["mean_force_body"])
    if f["kind"] == "collision":  # the interval holding the impulse: its mean force
        truth = np.asarray(f["impulse"]) / (c.t[1] - c.t[0])
    sig = np.sqrt(np.einsum("kii->ki", c.covariance))
    held = win & (sig[:, 0] > 0)
    inside = np.mean(np.all(np.abs(c.force[held] - truth) < 2 * sig[held], axis=1)) if held.any() else float("nan")
    probable = c.t[(c.probability > 0.5) & (c.t >= f["start"] - 1.0) & (c.t <= f["end"] + 1.0)]
    first = f"{probable[0] - f['start']:+.2f} s" if len(probable) else "never"
    force = np.round(c.force[held].mean(axis=0), 1).tolist() if held.any() else None
    sigma = np.round(sig[held].mean(axis=0), 2).tolist() if held.any() else None
    return f"; /contact force {force} N (true {np.round(truth, 1).tolist()}), σ {sigma}, 2σ coverage {inside:.2f}, " \
           f"probable {first}"


def forward_push(cal, method, seed, contact_state):
    """A 15 N body-x push for 3 s on a 3 m/s leg (calibration-legs: ground speed 2.8-5 m/s for 3 s), against its
    twin."""
    from factorwind.sim import simulate
    from factorwind.sim.faults import Push

    twin = simulate("calibration-legs", seed=seed, duration=120.0, faults=()).flight()
    speed = np.linalg.norm(twin.pose.velocity[:, :2], axis=1)
    fast = (speed >= 2.8) & (speed <= 5.0)  # the legs' 3 m/s, as flown (2.9-3.2 m/s)
    dt = np.median(np.diff(twin.pose.t))
    steady = np.convolve(fast.astype(float), np.ones(int(round(3.0 / dt))), "valid") >= int(round(3.0 / dt))
    start = float(twin.pose.t[np.flatnonzero(steady & (twin.pose.t[:len(steady)] > 10.0))[0]])
    flight = simulate("calibration-legs", seed=seed, duration=120.0,
                      faults=(Push(start=start, duration=3.0, force=(15.0, 0.0, 0.0)),)).flight()
    extra = {"consistency.contact_state": contact_state}
    s, s0 = run(flight, cal, method, **extra)[0], run(twin, cal, method, **extra)[0]
    return fault_rows(s, s0, flight, twin)


def fault_rows(s, twin_s, flight, twin):
    e, e0 = np.abs(errors(s, flight)), np.abs(errors(twin_s, twin))
    rows = []
    for f in json.loads(flight.metadata["faults"]):
        win = (s.t >= f["start"]) & (s.t < f["end"] + MARGIN)
        later = [ep.start - f["start"] for ep in s.summary.flag_episodes if f["start"] - 1.0 <= ep.start <= f["end"]]
        dh = np.max(np.hypot(e[win, 0], e[win, 1])) - np.max(np.hypot(e0[win, 0], e0[win, 1]))
        dv = np.max(e[win, 2]) - np.max(e0[win, 2])
        cover = np.mean(e[win] < 2 * s.sigma[win])
        first = f"{min(later):+.2f} s" if later else "not flagged"
        flags = sorted({ep.flag for ep in s.summary.flag_episodes if f["start"] - 1.0 <= ep.start <= f["end"]})
        row = f"  {f['kind']:<10} {f['start']:6.2f}-{f['end']:6.2f} s: extra error h {dh:+.2f} v {dv:+.2f} m/s, " \
              f"first flag {first}, 2σ coverage {cover:.2f}; {flags}"
        if f["kind"] == "stuck-esc":
            rmse = np.sqrt(np.mean(e[win, 2] ** 2)) / np.sqrt(np.mean(e0[win, 2] ** 2))
            row += f"; vertical RMSE {rmse:.2f}x the twin's"
        elif f["kind"] in ("push", "tether", "collision"):
            e_z, e0_z = errors(s, flight)[win, 2], errors(twin_s, twin)[win, 2]
            bound = 2 * s.sigma[win, 2]
            row += f"; vertical 2σ coverage {np.mean(np.abs(e_z) < bound):.2f} (twin " \
                   f"{np.mean(np.abs(e0_z) < 2 * twin_s.sigma[win, 2]):.2f}), of the extra vertical error " \
                   f"{np.mean(np.abs(e_z - e0_z) < bound):.2f}"
            row += contact_figures(s, f)
        rows.append(row)
    return rows


def false_flags(cal, methods, clean_seeds, contact_seeds, contact_state=True):
    from factorwind.sim import simulate

    flights = [(f"contact twin seed {s}", simulate("contact", seed=s, faults=()).flight()) for s in contact_seeds]
    flights += [(f"steps seed {s}", simulate("steps", seed=s).flight()) for s in contact_seeds[:1]]
    flights += [(f"paper-validation seed {s}", simulate("paper-validation", seed=s).flight()) for s in clean_seeds]
    for name, flight in flights:
        for method in methods:
            on, t_on = run(flight, cal, method, **{"consistency.contact_state": contact_state})
            off, t_off = run(flight, cal, method, **{"consistency.enabled": False})
            e_on, e_off = errors(on, flight), errors(off, flight)
            r_on, r_off = np.sqrt(np.mean(e_on**2, 0)), np.sqrt(np.mean(e_off**2, 0))
            probable = "" if on.contact is None else f"; /contact probable {np.mean(on.contact.probability > 0.5):.3f}"
            print(f"  {name} {method}: {len(on.summary.flag_episodes)} flagged{probable} "
                  f"{[(e.flag, round(e.start, 1)) for e in on.summary.flag_episodes][:4]}; RMSE N/E/D on "
                  f"{np.round(r_on, 3).tolist()} off {np.round(r_off, 3).tolist()}; "
                  f"real-time factor on {on.summary.real_time_factor:.0f}x off {off.summary.real_time_factor:.0f}x")


def state_cost(cal, clean_seeds):
    """The contact state on contact-free flights: the wind with and without it (bit for bit), and the time of its
    /contact series against the online solve on the bundled sample flight (three runs)."""
    from importlib.resources import files

    from factorwind.estimation.contact import contact_series
    from factorwind.estimation.graph import GraphBuilder
    from factorwind.estimation.measurements import build_inputs
    from factorwind.estimation.online import run_online
    from factorwind.flightlog import read_flight
    from factorwind.sim import simulate

    sample = read_flight(str(files("factorwind") / "data" / "sample-flight.mcap"))
    flights = [("sample flight", sample)]
    flights += [(f"paper-validation seed {s}", simulate("paper-validation", seed=s).flight()) for s in clean_seeds]
    for name, flight in flights:
        for method in ("online", "smooth"):
            on, _ = run(flight, cal, method)
            off, _ = run(flight, cal, method, **{"consistency.contact_state": False})
            same = np.array_equal(on.wind, off.wind) and np.array_equal(on.covariance, off.covariance)
            print(f"  {name} {method}: wind and covariance identical with and without the state: {same}")
    cfg = _config(sample, cal)
    vehicle = cal.apply(sample.vehicle)
    builder = GraphBuilder(build_inputs(sample, vehicle, cfg, causal=True, calibration=cal), cfg, vehicle)
    for _ in range(3):
        tic = time.perf_counter()
        r = run_online(builder, want=("now",))
        solve = time.perf_counter() - tic
        tic = time.perf_counter()
        contact_series(builder, r.now, r.now_cov, r.calibration_now, {}, cfg)
        series = time.perf_counter() - tic
        print(f"  sample flight: online solve {solve:.3f} s, /contact series {series:.4f} s "
              f"({100 * series / solve:.1f} %)")


def judge_cost(cal, clean_seeds, repeats=3):
    """The tests' cost on contact-free flights: estimate() with them off, and the judge's own work at that
    solution (the frozen-telemetry test, the judge, the /contact series), online and smoothed, each the fastest of
    ``repeats`` runs so that a machine shared with other jobs disturbs the ratio less than the totals."""
    from importlib.resources import files

    from factorwind.estimation.contact import contact_series
    from factorwind.estimation.graph import GraphBuilder
    from factorwind.estimation.measurements import build_inputs
    from factorwind.estimation.monitor import frozen_rotors, judge
    from factorwind.estimation.online import run_online
    from factorwind.flightlog import read_flight
    from factorwind.sim import simulate

    flights = [("sample flight", read_flight(str(files("factorwind") / "data" / "sample-flight.mcap")))]
    flights += [(f"paper-validation seed {s}", simulate("paper-validation", seed=s).flight()) for s in clean_seeds]
    for method in ("online", "smooth"):
        causal, total = method == "online", [0.0, 0.0]
        for name, flight in flights:
            cfg = _config(flight, cal)
            vehicle = cal.apply(flight.vehicle)
            builder = GraphBuilder(build_inputs(flight, vehicle, cfg, causal=causal, calibration=cal), cfg, vehicle)
            off, tests = np.inf, np.inf
            for _ in range(repeats):
                s, seconds = run(flight, cal, method, **{"consistency.enabled": False})
                off = min(off, seconds)
                track = run_online(builder, want=()).calibration_now if causal else {}
                tic = time.perf_counter()
                frozen = frozen_rotors(flight, builder.inputs, cfg.consistency.frozen_seconds, causal)
                judge(builder, s.wind, track, cfg, causal, frozen)
                contact_series(builder, s.wind, s.covariance, track, {}, cfg)
                tests = min(tests, time.perf_counter() - tic)
            total = [total[0] + off, total[1] + tests]
            print(f"  {name} {method}: estimate with the tests off {off:.3f} s; the tests {tests:.4f} s "
                  f"({100 * tests / off:.1f} %)")
        print(f"  all {method}: the tests {100 * total[1] / total[0]:.1f} % of the estimates")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=seed_list, default=[3, 5], help="contact-scenario seeds (default 3,5)")
    p.add_argument("--clean-seeds", type=seed_list, default=[2, 3, 4], help="paper-validation seeds (default 2-4)")
    p.add_argument("--methods", default="online,smooth")
    p.add_argument("--no-contact-state", action="store_true", help="consistency.contact_state off (no /contact)")
    p.add_argument("--no-false-flags", action="store_true", help="skip the fault-free flights")
    p.add_argument("--only-false-flags", action="store_true", help="only the fault-free flights")
    p.add_argument("--state-cost", action="store_true",
                   help="only the contact state's cost and effect on contact-free flights (sample, --clean-seeds)")
    p.add_argument("--judge-cost", action="store_true",
                   help="only the tests' cost on contact-free flights (sample, --clean-seeds), fastest of 3 runs, "
                   "online and smoothed")
    args = p.parse_args(argv)
    contact_state = not args.no_contact_state
    extra = {"consistency.contact_state": contact_state}
    from factorwind.sim import simulate

    methods = args.methods.split(",")
    cal = calibrated()
    if args.state_cost:
        state_cost(cal, args.clean_seeds)
        return 0
    if args.judge_cost:
        judge_cost(cal, args.clean_seeds)
        return 0
    for seed in [] if args.only_false_flags else args.seeds:
        flight = simulate("contact", seed=seed).flight()
        twin = simulate("contact", seed=seed, faults=()).flight()
        for method in methods:
            s, _ = run(flight, cal, method, **extra)
            s0, _ = run(twin, cal, method, **extra)
            print(f"contact seed {seed}, {method}, power + drag:")
            print("\n".join(fault_rows(s, s0, flight, twin)))
            if contact_state:
                print(f"calibration-legs seed {seed}, {method}, power + drag, push in forward flight:")
                print("\n".join(forward_push(cal, method, seed, True)))
        d, _ = run(flight, cal, "online", sources=("drag",))
        push = next(f for f in json.loads(flight.metadata["faults"]) if f["kind"] == "push")
        win = (d.t >= push["start"]) & (d.t < push["end"])
        cover = np.mean(np.abs(errors(d, flight))[win, :2] < 2 * d.sigma[win, :2])
        flags = sorted({f for k in np.flatnonzero(win) for f in d.flags[k]})
        print(f"contact seed {seed}, online, drag only: push window horizontal 2σ coverage {cover:.2f}, flags {flags}")
    if not args.no_false_flags:
        print("false flags (fault-free flights):")
        false_flags(cal, methods, args.clean_seeds, args.seeds, contact_state)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
