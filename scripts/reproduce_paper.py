"""Reproduce the analysis figures of Tomić et al. 2016 (Figs. 4–7) with factorwind's baselines.

    python scripts/reproduce_paper.py --out docs/figures
    python scripts/reproduce_paper.py --only fig5 fig6_7 --trials 20

Fig. 4: relative induced velocity v_i/v_h over angle of attack and v∞/v_h, vortex ring state
marked (:func:`factors.momentum.operating_state`).  Fig. 5: zero contours of F1–F3 of the
power NLS over (v_z, v_xy) at fixed v_i, with Levenberg–Marquardt paths from several initial
guesses, without and with power noise.  Figs. 6 and 7: how the NLS solution moves with power
error 0.3–8 W for measurement-angle spreads 4–16° (N = 12), without and with the horizontal
wind known; a Monte Carlo table of the errors is printed.

Figs. 10 and 11 use flights: a paper-training flight (``--training-flight FILE``, else simulated
with ``--seed`` for ``--training-duration`` s, default the paper's 18 min) and its calibration
(``--calibration FILE``, else ``calibrate`` on that flight with its true wind), and a
paper-validation flight (``--validation-flight FILE``, else simulated with
``--validation-seed``).  Fig. 10: aerodynamic power (momentum theory at the true airspeed)
against the motor's shaft power per rotor, with the fitted P_a = FM P_m and P_a = P_0 + β P_m
lines.  Fig. 11: every method's wind on the validation flight against the truth, ±2σ bands where
the method has a covariance.

Every figure is one function ``name(out_dir, options) -> list[Path]`` registered in
:data:`FIGURES`.  All randomness is seeded.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from factors import motor
from factors.kinematics import rotor_air_velocity, split_axial
from factors.momentum import (
    NORMAL,
    VORTEX_RING,
    WINDMILL,
    aero_power,
    hover_induced_velocity,
    induced_velocity,
    operating_state,
)
from factorwind.baselines import paper_wind, power_case, power_nls, power_residuals
from factorwind.baselines.flight import BASELINES, run_baseline
from factorwind.calibration import calibrate, load_calibration
from factorwind.estimation import METHODS, EstimatorConfig, SensorNoise, estimate
from factorwind.flightlog import read_flight
from factorwind.signals.interpolation import pose_at
from factorwind.signals.rotor_acceleration import lowpass, rotor_acceleration
from factorwind.sim import simulate

SPREADS_DEG = (4.0, 8.0, 12.0, 16.0)
FIGURE_NOISE_W = (0.3, 0.5, 0.7, 1.0, 2.0, 4.0, 8.0)
TABLE_NOISE_W = (0.3, 0.7, 2.0, 8.0)
FIG5_NOISE_W = 0.5
FIG5_GUESSES = ((0.0, 0.0), (6.0, 4.0), (7.0, -2.0), (1.0, -2.5), (2.0, 4.5), (8.0, -3.0))


def _solve(case, p_a, horizontal=None, **kwargs):
    return power_nls(
        case.world_to_rotor,
        case.rotor_motion,
        case.v_h,
        p_a,
        case.rho,
        case.area,
        horizontal=horizontal,
        **kwargs,
    )


def fig4(out: Path, options: argparse.Namespace) -> list[Path]:
    """v_i/v_h over the direction of the rotor's motion through the air and v∞/v_h."""
    alpha = np.radians(np.linspace(0.0, 360.0, 361))
    speed = np.linspace(0.0, 3.0, 151)
    A, S = np.meshgrid(alpha, speed)
    v_xy, v_c = S * np.abs(np.cos(A)), S * np.sin(A)  # v_h = 1: everything relative to v_h
    v_i = induced_velocity(1.0, v_xy, v_c)
    state = operating_state(1.0, v_xy, v_c, v_i)
    vrs = state == VORTEX_RING

    fig, ax = plt.subplots(subplot_kw={"projection": "polar"}, figsize=(6.0, 5.0))
    mesh = ax.pcolormesh(A, S, v_i, vmin=0.0, vmax=2.0, cmap="viridis", shading="auto")
    ax.contourf(A, S, vrs.astype(float), levels=[0.5, 1.5], colors="none", hatches=["///"])
    ax.contour(A, S, vrs.astype(float), levels=[0.5], colors="w", linewidths=1.5)
    windmill = (state == WINDMILL).astype(float)
    ax.contour(A, S, windmill, levels=[0.5], colors="r", linewidths=1.0, linestyles="--")
    ax.plot([0.0, np.pi], [3.0, 3.0], "w--", lw=1.0)
    ax.annotate("VRS", (np.radians(270.0), 1.0), color="w", ha="center", weight="bold")
    ax.annotate("windmill", (np.radians(238.0), 2.75), color="r", ha="center", fontsize=8)
    ax.annotate("propeller plane", (np.radians(176.0), 2.9), color="w", fontsize=8)
    ax.set_rlabel_position(112.0)
    ax.set_title(
        "v_i / v_h over v∞ / v_h (radius) and the direction of the rotor's motion\n"
        "through the air (90° climb, 270° descent); windmill state: red dashed",
        fontsize=10,
    )
    fig.colorbar(mesh, ax=ax, label="v_i / v_h", shrink=0.8)
    return [_save(fig, out / "fig4_induced_velocity_polar.png", options)]


def _grid_residuals(case, v_i, p_a, w_z, w_xy, direction):
    """F (K, G, 4) of each measurement k over a grid of winds, v_i held fixed.

    The grid's winds enter as rotor motions (world_to_rotor = 0, motion = −R_k w), which
    gives the same rotor velocity v = m − R w for every grid point at once.
    """
    winds = np.stack([w_xy * direction[0], w_xy * direction[1], w_z], axis=-1).reshape(-1, 3)
    p = p_a / (2.0 * case.rho * case.area)
    zeros = np.zeros((len(winds), 3, 3))
    out = []
    for k in range(len(case.v_h)):
        motion = -winds @ case.world_to_rotor[k].T
        ones = np.ones(len(winds))
        F, _, _ = power_residuals(
            zeros, motion, case.v_h[k] * ones, p[k] * ones, np.zeros(3), v_i[k] * ones
        )
        out.append(F)
    return np.array(out)


def fig5(out: Path, options: argparse.Namespace) -> list[Path]:
    """Zero contours of F1–F3 and LM paths, noise-free (a) and with power noise (b)."""
    rng = np.random.default_rng(options.seed)
    case = power_case(paper_wind(), 6, 10.0, rng)
    noisy = case.p_a + FIG5_NOISE_W * rng.standard_normal(len(case.v_h))
    heading = np.arctan2(case.wind[1], case.wind[0]) + np.radians(20.0)
    direction = np.array([np.cos(heading), np.sin(heading)])  # guesses: 20° off the true wind
    w_z, w_xy = np.meshgrid(np.linspace(-3.0, 5.0, 161), np.linspace(0.0, 8.0, 161))
    fig, axes = plt.subplots(1, 2, figsize=(11.0, 4.6), sharey=True)
    panels = (
        (axes[0], case.p_a, True, "(a) no noise in P_a, at the true v_i"),
        (axes[1], noisy, False, f"(b) P_a noise {FIG5_NOISE_W} W std, at the converged v_i"),
    )
    for ax, p_a, at_true_v_i, title in panels:
        results = [
            _solve(
                case,
                p_a,
                x0=np.concatenate([[g[0] * direction[0], g[0] * direction[1], g[1]], case.v_h]),
                record_path=True,
            )
            for g in FIG5_GUESSES
        ]
        v_i = case.v_i if at_true_v_i else results[0].v_i
        true_dir = case.wind[:2] / np.linalg.norm(case.wind[:2])
        F = _grid_residuals(case, v_i, p_a, w_z, w_xy, true_dir)  # (K, G, 4)
        cost = 0.5 * np.sum(F[:, :, :3] ** 2, axis=(0, 2)).reshape(w_z.shape)
        ax.pcolormesh(w_z, w_xy, np.log10(cost + 1e-12), cmap="Greys", shading="auto", alpha=0.6)
        for k in range(len(case.v_h)):
            for i, colour in enumerate(("tab:green", "tab:red", "k")):
                ax.contour(
                    w_z,
                    w_xy,
                    F[k, :, i].reshape(w_z.shape),
                    levels=[0.0],
                    colors=colour,
                    linewidths=0.8,
                )
        for r in results:
            ax.plot(
                r.path[:, 2],
                np.linalg.norm(r.path[:, :2], axis=1),
                "-o",
                color="tab:blue",
                ms=2.5,
                lw=1.0,
            )
        final = results[0].wind
        ax.plot(final[2], np.linalg.norm(final[:2]), "D", color="tab:orange", ms=8, zorder=5)
        ax.plot(case.wind[2], np.linalg.norm(case.wind[:2]), "+", color="m", ms=12, mew=2)
        ax.set_xlabel("v_z = wind up, m/s")
        ax.set_title(title, fontsize=10)
        ax.set_xlim(-3.0, 5.0)
        ax.set_ylim(0.0, 8.0)
    axes[0].set_ylabel("v_xy = |horizontal wind|, m/s")
    fig.suptitle(
        "Fig. 5: F1 (green), F2 (red), F3 (black) zero contours, N = 6; LM paths (blue), "
        "solution (diamond), truth (+)",
        fontsize=10,
    )
    return [_save(fig, out / "fig5_nls_contours_paths.png", options)]


def _sensitivity_curves(seed):
    """Per spread: solutions for growing power error along one seeded noise direction.

    The same seed for every spread gives the same tilt axes, the same relative tilt angles
    (scaled by the spread) and the same noise direction, so only the spread changes.
    """
    curves = {}
    for spread in SPREADS_DEG:
        rng = np.random.default_rng(seed + 100)
        case = power_case(paper_wind(), 12, spread, rng)
        unit = rng.standard_normal(12)
        full, known = [], []
        for amplitude in FIGURE_NOISE_W:
            p_a = case.p_a_exact + amplitude * unit
            full.append(_solve(case, p_a))
            known.append(_solve(case, p_a, horizontal=case.wind[:2]))
        curves[spread] = (case, full, known)
    return curves


def fig6_7(out: Path, options: argparse.Namespace) -> list[Path]:
    """Figs. 6 and 7: solutions against power error, and a Monte Carlo error table."""
    curves = _sensitivity_curves(options.seed)
    truth = paper_wind()
    fig6, (ax_zi, ax_xy) = plt.subplots(1, 2, figsize=(11.0, 4.6))
    fig7, ax7 = plt.subplots(figsize=(6.0, 4.6))
    for spread, (_, full, known) in curves.items():
        for ax, results in ((ax_zi, full), (ax7, known)):
            z = [r.wind[2] for r in results]
            vi = [r.v_i.mean() for r in results]
            ax.plot(z, vi, "-o", ms=3, label=f"{spread:.0f}°")
            ax.annotate(f"{FIGURE_NOISE_W[-1]} W", (z[-1], vi[-1]), fontsize=7)
        ax_xy.plot(
            [r.wind[0] for r in full], [r.wind[1] for r in full], "-o", ms=3, label=f"{spread:.0f}°"
        )
    mean_vi = np.mean([case.v_i.mean() for case, _, _ in curves.values()])
    for ax in (ax_zi, ax7):
        ax.plot(truth[2], mean_vi, "k*", ms=12, label="true value")
        ax.set_xlabel("v_z = wind up, m/s")
        ax.set_ylabel("mean v_i, m/s")
        ax.legend(fontsize=8, title="max. angle")
    ax_xy.plot(truth[0], truth[1], "k*", ms=12, label="true value")
    ax_xy.set_xlabel("v_x, m/s")
    ax_xy.set_ylabel("v_y, m/s")
    ax_xy.legend(fontsize=8, title="max. angle")
    noise = ", ".join(f"{a:g}" for a in FIGURE_NOISE_W)
    fig6.suptitle(
        f"Fig. 6: NLS solution for power error {noise} W along one seeded direction, N = 12",
        fontsize=10,
    )
    fig7.suptitle("Fig. 7: the same with the horizontal wind known", fontsize=10)
    paths = [
        _save(fig6, out / "fig6_sensitivity.png", options),
        _save(fig7, out / "fig7_sensitivity_known_horizontal.png", options),
    ]
    print(sensitivity_table(options.trials, options.seed))
    return paths


def sensitivity_table(trials: int, seed: int) -> str:
    """Median errors (m/s) over seeded trials of Gaussian power noise, N = 12, paper wind."""
    truth = paper_wind()
    lines = [
        f"Power-NLS sensitivity: median |error| in m/s over {trials} trials, N = 12, "
        f"wind {np.round(truth, 2).tolist()} m/s",
        "max angle | noise W | horizontal (full) | vertical (full) | vertical (known horiz.)",
    ]
    for spread in SPREADS_DEG:
        for noise in TABLE_NOISE_W:
            h, v, vk = [], [], []
            for trial in range(trials):
                rng = np.random.default_rng(seed + trial)
                case = power_case(truth, 12, spread, rng, power_noise=noise)
                full = _solve(case, case.p_a)
                known = _solve(case, case.p_a, horizontal=truth[:2])
                h.append(np.linalg.norm(full.wind[:2] - truth[:2]))
                v.append(abs(full.wind[2] - truth[2]))
                vk.append(abs(known.wind[2] - truth[2]))
            lines.append(
                f"{spread:8.0f}° | {noise:7.1f} | {np.median(h):17.3f} | "
                f"{np.median(v):15.3f} | {np.median(vk):23.3f}"
            )
    return "\n".join(lines)


FIG10_CUTOFF_HZ = 8.0  # ESC low-pass of the calibration's power fit (zero-phase)
FIG10_POINTS = 4000  # samples drawn per rotor
FIG11_MARGIN = 2.0  # m/s: the wind axes span the truth's range plus this


def _training(options: argparse.Namespace):
    """(training flight, calibration), made once per run and kept on ``options``."""
    if getattr(options, "_training", None) is None:
        required = ("/imu", "/pose", "/esc", "/wind/truth")
        if options.training_flight is not None:
            flight = read_flight(options.training_flight, required=required)
        else:
            flight = simulate(
                "paper-training", seed=options.seed, duration=options.training_duration
            ).flight()
        if options.calibration is not None:
            cal = load_calibration(options.calibration)
        else:
            cal = calibrate([flight])[0]
        options._training = (flight, cal)
    return options._training


def fig10(out: Path, options: argparse.Namespace) -> list[Path]:
    """Aerodynamic power against the motor's shaft power per rotor, with the fitted lines.

    Shaft power P_m = (τ_m(i_a) − I_r ϖ̇) ϖ (eqs. 10–13) from the ESC data; aerodynamic power
    P_a from momentum theory (eqs. 7–9) at each rotor's true airspeed (pose and ``/wind/truth``),
    with the calibrated C_T; normal working state only.  Lines: the calibration's
    P_a = FM P_m and, when fitted (coaxial vehicles), P_a = P_0 + β P_m.
    """
    flight, cal = _training(options)
    vehicle = cal.apply(flight.vehicle)
    esc, truth = flight.esc, flight.wind_truth
    t = esc.t
    speed = lowpass(t, esc.rotor_speed, causal=False, cutoff_hz=FIG10_CUTOFF_HZ)
    current = lowpass(t, esc.current, causal=False, cutoff_hz=FIG10_CUTOFF_HZ)
    accel = rotor_acceleration(t, esc.rotor_speed, causal=False)
    torque = motor.motor_torque(current, vehicle.k_q0, vehicle.k_q1)
    shaft = (torque - vehicle.rotor_inertia * accel) * speed
    pose = pose_at(flight.pose, t)
    wind = np.stack([np.interp(t, truth.t, truth.wind[:, j]) for j in range(3)], axis=1)
    v_xy, _, v_c = split_axial(
        rotor_air_velocity(
            pose.R_bn,
            pose.velocity,
            wind,
            pose.omega_body,
            vehicle.rotor_positions,
            vehicle.body_to_rotor,
        )
    )
    v_h = hover_induced_velocity(vehicle.diameters, vehicle.c_t, speed)
    v_i = induced_velocity(v_h, v_xy, v_c)
    p_a = aero_power(vehicle.air_density, vehicle.areas, v_h, v_xy, v_c, v_i)
    normal = (operating_state(v_h, v_xy, v_c, v_i) == NORMAL) & pose.valid[:, None]
    rng = np.random.default_rng(options.seed)
    groups = sorted(set(vehicle.groups))
    columns = max(vehicle.groups.count(g) for g in groups)
    fig, axes = plt.subplots(
        len(groups), columns, figsize=(3.6 * columns, 3.4 * len(groups)), squeeze=False
    )
    seen = [0] * len(groups)
    for k, rotor in enumerate(vehicle.rotors):
        row = groups.index(rotor.group)
        ax = axes[row, seen[row]]
        seen[row] += 1
        idx = np.flatnonzero(normal[:, k])
        idx = rng.choice(idx, size=min(FIG10_POINTS, len(idx)), replace=False)
        ax.plot(shaft[idx, k], p_a[idx, k], ".", ms=1.5, alpha=0.3, color="tab:blue")
        x = np.linspace(shaft[idx, k].min(), shaft[idx, k].max(), 2)
        fm = vehicle.figure_of_merit[k]
        ax.plot(x, fm * x, "k-", lw=1.2, label=f"FM P_m, FM = {fm:.3f}")
        if cal.power_p0 is not None and cal.power_beta is not None:
            p0, beta = cal.power_p0[k], cal.power_beta[k]
            ax.plot(
                x, p0 + beta * x, "r--", lw=1.2, label=f"P_0 + β P_m: {p0:.2f} W, β = {beta:.3f}"
            )
        ax.set_title(f"rotor {rotor.name} ({rotor.group})", fontsize=10)
        ax.set_xlabel("motor shaft power P_m, W")
        ax.set_ylabel("aerodynamic power P_a, W")
        ax.legend(fontsize=7, loc="upper left")
        ax.grid(alpha=0.3)
    for row, n in enumerate(seen):
        for ax in axes[row, n:]:
            ax.set_visible(False)
    fig.suptitle(
        f"Fig. 10: P_a (momentum theory at the true airspeed) against P_m, training flight "
        f"{flight.path or 'paper-training seed ' + str(options.seed)}",
        fontsize=10,
    )
    return [_save(fig, out / "fig10_power_fit.png", options)]


def fig11(out: Path, options: argparse.Namespace) -> list[Path]:
    """Every method's wind against the truth on the validation flight (±2σ where available).

    Left column: the factor graph (online, fixed-lag, smooth; power + drag) with the
    training calibration; right column: every baseline with the same calibration.
    """
    _, cal = _training(options)
    if options.validation_flight is not None:
        flight = read_flight(
            options.validation_flight, required=("/imu", "/pose", "/esc", "/wind/truth")
        )
    else:
        flight = simulate("paper-validation", seed=options.validation_seed).flight()
    noise = SensorNoise.from_metadata(flight.metadata.get("sensor_noise"))
    config = EstimatorConfig(noise=noise).with_settings(cal.config_changes())
    graph = [estimate(flight, method=m, config=config, calibration=cal) for m in METHODS]
    baselines = [run_baseline(flight, m, calibration=cal) for m in BASELINES]
    truth = flight.wind_truth
    fig, axes = plt.subplots(3, 2, figsize=(14.0, 9.0), sharex=True)
    for column, group in enumerate((graph, baselines)):
        for i, axis in enumerate("NED"):
            ax = axes[i, column]
            ax.plot(truth.t, truth.wind[:, i], "k", lw=1.4, label="truth")
            for series in group:
                label = f"graph {series.method}" if column == 0 else series.method
                (line,) = ax.plot(series.t, series.wind[:, i], lw=0.9, label=label)
                sigma = np.sqrt(np.clip(series.covariance[:, i, i], 0.0, None))
                if i < 2 or not series.summary.horizontal_only:
                    ax.fill_between(
                        series.t,
                        series.wind[:, i] - 2 * sigma,
                        series.wind[:, i] + 2 * sigma,
                        color=line.get_color(),
                        alpha=0.2,
                        lw=0,
                    )
            lo, hi = truth.wind[:, i].min(), truth.wind[:, i].max()
            ax.set_ylim(lo - FIG11_MARGIN, hi + FIG11_MARGIN)
            ax.set_ylabel(f"wind {axis}, m/s")
            ax.grid(alpha=0.3)
        axes[0, column].legend(fontsize=7, ncol=4, loc="upper left")
        axes[2, column].set_xlabel("time, s")
    axes[0, 0].set_title("factor graph (power + drag), bands ±2σ", fontsize=10)
    axes[0, 1].set_title(
        "baselines (only px4-ekf has a covariance; drag-linear and px4-ekf: no vertical)",
        fontsize=10,
    )
    fig.suptitle(
        f"Fig. 11: wind on the validation flight "
        f"{flight.path or 'paper-validation seed ' + str(options.validation_seed)}; axes span the "
        f"truth ± {FIG11_MARGIN:g} m/s",
        fontsize=10,
    )
    return [_save(fig, out / "fig11_validation_wind.png", options)]


def _save(fig, path: Path, options: argparse.Namespace) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=options.dpi)
    plt.close(fig)
    return path


FIGURES: dict[str, Callable[[Path, argparse.Namespace], list[Path]]] = {
    "fig4": fig4,
    "fig5": fig5,
    "fig6_7": fig6_7,
    "fig10": fig10,
    "fig11": fig11,
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("docs/figures"),
        help="output folder for the PNG files (default docs/figures)",
    )
    parser.add_argument(
        "--only",
        nargs="+",
        choices=sorted(FIGURES),
        default=sorted(FIGURES),
        help="figures to make (default all)",
    )
    parser.add_argument(
        "--trials",
        type=int,
        default=50,
        help="Monte Carlo trials per cell of the Fig. 6/7 table (default 50)",
    )
    parser.add_argument("--seed", type=int, default=0, help="base random seed (default 0)")
    parser.add_argument("--dpi", type=int, default=100, help="PNG resolution (default 100)")
    parser.add_argument(
        "--training-flight",
        type=Path,
        help="paper-training flight log with /wind/truth for Figs. 10-11 (default: simulated)",
    )
    parser.add_argument(
        "--training-duration",
        type=float,
        default=1080.0,
        help="length of the simulated training flight, s (default 1080, the paper's 18 min)",
    )
    parser.add_argument(
        "--calibration",
        type=Path,
        help="calibration file for Figs. 10-11 (default: fitted on the training flight)",
    )
    parser.add_argument(
        "--validation-flight",
        type=Path,
        help="validation flight log with /wind/truth for Fig. 11 (default: simulated)",
    )
    parser.add_argument(
        "--validation-seed",
        type=int,
        help="seed of the simulated paper-validation flight (default --seed + 1)",
    )
    options = parser.parse_args(argv)
    if options.validation_seed is None:
        options.validation_seed = options.seed + 1
    if options.trials < 1:
        parser.error("--trials must be at least 1")
    options.out.mkdir(parents=True, exist_ok=True)
    for name in options.only:
        for path in FIGURES[name](options.out, options):
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
