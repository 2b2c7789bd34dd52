"""What a run reports: typed summaries with named fields and units, for the MCAP metadata and the CLI.

:class:`RunSummary` is what every method (graph or baseline) has;
:class:`GraphSummary` adds the factor graph's counts, calibration states and
consider parameters.  ``to_dict`` gives the JSON written to an estimate
file's ``summary`` metadata; :func:`report_lines` the CLI's printed report.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from factorwind.estimation.calibration_report import CalibrationState
from factorwind.estimation.consider import ConsiderSigmas
from factorwind.estimation.inputs import InputCounts
from factorwind.estimation.model_uncertainty import ModelSigmas
from factorwind.estimation.process_intensity import LearnedIntensity


@dataclass
class RunSummary:
    """Every method's summary: ``states`` estimates over ``flight_seconds`` (s); ``prepare_seconds`` and
    ``solve_seconds`` of compute (s) and the ``real_time_factor`` they give; ``horizontal_only`` for
    methods that estimate no vertical wind (written as 0)."""

    method: str
    states: int
    flight_seconds: float
    prepare_seconds: float
    solve_seconds: float
    horizontal_only: bool = False

    @property
    def real_time_factor(self) -> float:
        return self.flight_seconds / max(self.prepare_seconds + self.solve_seconds, 1e-9)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (nested dataclasses as dicts), with the real-time factor."""
        return {**asdict(self), "real_time_factor": self.real_time_factor}


@dataclass
class PowerCounts:
    """Rotor-power samples: valid ones, and at the final estimate how many were used (normal working state),
    in the vortex ring state or windmilling (excluded); ``invalid``: in the flight's span but unusable."""

    samples: int
    invalid: int
    used: int
    vortex_ring: int
    windmill: int


@dataclass
class DragCounts:
    """Drag: force samples used, intervals with drag data, and where the thrust came from."""

    samples: int
    intervals: int
    thrust_source: str | None


@dataclass
class GainPass:
    """The whole-flight pass that estimated the power gains: its ESC low-pass (Hz) and iterations."""

    esc_cutoff: float
    iterations: int


@dataclass
class FlagEpisode:
    """A run of wind-state intervals the consistency tests flagged: the flag (``"contact"``, ``"rotor 3
    inconsistent"``, ...) from ``start`` to ``end`` (s since the flight's start)."""

    flag: str
    start: float
    end: float


@dataclass
class ContactEpisode:
    """A run of intervals where a contact probably acted (``/contact``): ``start``, ``end`` (s since the flight's
    start) and the ``mean_force`` (3,) body FRD N the graph estimated over them."""

    start: float
    end: float
    mean_force: list[float]


@dataclass
class GraphSummary(RunSummary):
    """The factor graph's summary: ``sources``; the online ``latency_seconds`` (s from an estimate's stamp
    to the data it needs) or the smoother's ``iterations``; sample counts; failed factor evaluations; the
    last epoch's calibration states; the consider parameters' σ; ``model``: the vehicle file's model σ
    considered when no calibration file was given (None: calibrated); ``learned_walk``: the walk density
    learned from the flight (``wind.learn_intensity``); notes; the consistency tests' flagged episodes and
    how many power samples of faulty rotors they excluded."""

    sources: tuple[str, ...] = ()
    latency_seconds: float | None = None
    iterations: int | None = None
    power: PowerCounts | None = None
    drag: DragCounts | None = None
    factor_failures: int = 0
    calibration: dict[str, CalibrationState] = field(default_factory=dict)
    gain_pass: GainPass | None = None
    considered: ConsiderSigmas = field(default_factory=ConsiderSigmas)
    model: ModelSigmas | None = None
    learned_walk: LearnedIntensity | None = None
    notes: list[str] = field(default_factory=list)
    flag_episodes: list[FlagEpisode] = field(default_factory=list)
    excluded_power_samples: int = 0
    contact_episodes: list[ContactEpisode] = field(default_factory=list)


def drag_counts(counts: InputCounts) -> DragCounts | None:
    if counts.drag_samples is None:
        return None
    return DragCounts(counts.drag_samples, counts.drag_intervals or 0, counts.thrust_source)


def _values(c: CalibrationState) -> str:
    return ", ".join(("pinned" if p == 0 else f"{v:.3g}±{e:.2g}" + ("" if d else "?")) for v, e, d, p in
                     zip(c.value, c.sigma, c.determined, c.prior_sigma, strict=True))


def report_lines(s: RunSummary) -> list[str]:
    """The CLI's report of one run."""
    lines = [f"{s.method}: {s.states} wind states over {s.flight_seconds:.1f} s, "
             f"compute {s.prepare_seconds + s.solve_seconds:.2f} s (real-time factor {s.real_time_factor:.0f}x)"]
    if not isinstance(s, GraphSummary):
        return lines
    if s.latency_seconds is not None:
        lines.append(f"  stamps: the time each state stands for; an estimate exists {s.latency_seconds:.2f} s "
                     "after its stamp (plus compute)")
    if s.power is not None:
        p = s.power
        lines.append(f"  power: {p.used} rotor samples used, {p.vortex_ring} in the vortex ring state and "
                     f"{p.windmill} windmilling (excluded), {p.invalid} invalid")
    if s.drag is not None:
        lines.append(f"  drag: {s.drag.samples} force samples in {s.drag.intervals} intervals")
    if s.calibration:
        lines.append("  self-calibration, last epoch (? = not determined by the data: σ above half its prior σ):")
    for name, c in s.calibration.items():
        lines.append(f"    {name}: {_values(c)}  ({c.unit})")
    if s.gain_pass is not None:
        lines.append(f"    (power gains from a whole-flight pass at an ESC low-pass of {s.gain_pass.esc_cutoff:g} Hz, "
                     "held there in the final smoothing)")
    if s.model is not None:
        lines.append(f"  {s.model.describe()}")
    if s.learned_walk is not None:
        lines.append(f"  {s.learned_walk.describe()}")
    for e in s.flag_episodes:
        lines.append(f"  flagged: {e.flag} from {e.start:.1f} to {e.end:.1f} s")
    for ep in s.contact_episodes:
        lines.append(f"  contact from {ep.start:.1f} to {ep.end:.1f} s, mean force "
                     f"{' / '.join(f'{x:.1f}' for x in ep.mean_force)} N (body x / y / z)")
    if s.excluded_power_samples:
        lines.append(f"  {s.excluded_power_samples} rotor-power samples of faulty rotors excluded")
    for note in s.notes:
        lines.append(f"  note: {note}")
    if s.factor_failures:
        lines.append(f"  warning: {s.factor_failures} factor evaluations failed and were zeroed")
    return lines
