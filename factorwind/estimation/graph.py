"""The wind graph: its variables, factors and initial values, built one wind state at a time.

Variables (:mod:`.symbols`): W(k) the wind (NED m/s) per interval; with
self-calibration, per calibration epoch j, B(j) force bias (body FRD, N),
G(j) drag parameters and S(j) power gains (one per rotor), each chain linked
by a random walk (:mod:`factors.calibration_process`).  Factors per state:
the wind process (or the first state's prior), the epoch's calibration
priors and walks when an epoch starts, the interval's rotor-power factor and
its drag factor (:mod:`.drag_models`).  The online step, the streaming
estimator and the smoother all build their graphs here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from factors import calibration_process as cp
from factors.contact import contact_prior, contact_walk
from factors.power_factor import AnchoredMerit, FactorHealth, OperatingPoint, freeze_states, power_factor
from factors.wind_process import gauss_markov_factor, random_walk_factor, robust_random_walk_factors, wind_prior
from factorwind.estimation.config import EstimatorConfig
from factorwind.estimation.drag_models import DRAG_MODELS, DragKeys
from factorwind.estimation.inputs import GraphInputs
from factorwind.estimation.process_intensity import windowed_horizontal
from factorwind.estimation.symbols import CONTACT, DRAG_PARAMETERS, FORCE_BIAS, POWER_GAIN, WIND, chain_of

if TYPE_CHECKING:
    import gtsam

    from factorwind.vehicle import Vehicle


@dataclass(frozen=True)
class Chains:
    """Which calibration chains the graph holds."""

    force_bias: bool = False
    power_gain: bool = False
    drag_parameters: bool = False

    @classmethod
    def for_config(cls, cfg: EstimatorConfig, *, has_power: bool, has_drag: bool) -> Chains:
        """The chains ``cfg`` asks for that the data can carry (force-model drag for the drag chains)."""
        states, force_model = cfg.calibration.states, DRAG_MODELS[cfg.drag.model].force_model
        return cls(force_bias="force_bias" in states and has_drag and force_model,
                   power_gain="power_gain" in states and has_power,
                   drag_parameters="drag" in states and has_drag and force_model)


@dataclass
class StateFactors:
    """What wind state k brings: its factors, the keys of its new variables, the index of its power
    factor in ``factors`` and the operating point it was built at (None without one)."""

    factors: list
    keys: list[int]
    power: int | None
    operating: OperatingPoint | None


class GraphBuilder:
    """Factors and initial values for the states of one :class:`GraphInputs`.

    ``k0``: the global index of the inputs' first state and ``t0`` (s) the time of global state 0
    (a streaming estimator builds one interval at a time); ``chains``: which calibration chains are
    on (default: what the config asks and these inputs carry); ``health`` counts failed factor
    evaluations; ``contact`` (K,) bool: the intervals that hold a contact force C(k) (body FRD, N) in
    their drag factor (:mod:`factors.contact`; force drag models only), None for none.
    """

    def __init__(self, inputs: GraphInputs, cfg: EstimatorConfig, vehicle: Vehicle, *, k0: int = 0,
                 t0: float | None = None, chains: Chains | None = None, health: FactorHealth | None = None,
                 contact: np.ndarray | None = None) -> None:
        self.inputs, self.cfg, self.vehicle, self.k0 = inputs, cfg, vehicle, k0
        self.contact = contact if contact is not None and DRAG_MODELS[cfg.drag.model].force_model else None
        self.chains = chains or Chains.for_config(cfg, has_power=inputs.has_power, has_drag=inputs.drag is not None)
        self.health = health or FactorHealth()
        self.n = vehicle.n_rotors
        self.quad = vehicle.quadratic_drag_coefficient
        self.drag_model = DRAG_MODELS[cfg.drag.model]
        c = cfg.calibration
        self.gain_walk_noise = cp.power_gain_walk_noise(self.n, c.power_gain_walk, c.power_gain_common_walk,
                                                        c.interval)
        t0 = inputs.t_start[0] if t0 is None else t0
        rel = (np.r_[inputs.t_start[0] - inputs.dt, inputs.t_start] - t0) / c.interval
        epoch = np.floor(rel + 1e-9).astype(int)
        self.epoch, self._epoch_before = epoch[1:], int(epoch[0])
        # the walk density per interval learned over a trailing window (wind.learn_window): only when these
        # inputs are the whole flight; a block or a streamed interval keeps the set density
        w = cfg.wind
        self.walk_q = (windowed_horizontal(inputs, vehicle, w.learn_window, w.q_horizontal)
                       if w.learn_window is not None and inputs.origin is None and k0 == 0
                       and inputs.drag is not None else None)

    def key(self, k: int) -> int:
        """The wind variable of local state k."""
        return WIND.key(self.k0 + k)

    def epoch_start(self, k: int) -> bool:
        """Whether local state k starts a calibration epoch."""
        if self.k0 + k == 0:
            return True
        return self.epoch[k] != (self.epoch[k - 1] if k > 0 else self._epoch_before)

    def calibration_variables(self, k: int) -> tuple[list, list[int]]:
        """Factors and keys of the calibration epoch starting at local state k."""
        c, j, out, keys = self.cfg.calibration, int(self.epoch[k]), [], []
        if self.chains.force_bias:
            mass = self.vehicle.mass
            out.append(cp.force_bias_prior(FORCE_BIAS.key(0), mass * c.accel_bias_sigma) if j == 0 else
                       cp.force_bias_walk(FORCE_BIAS.key(j - 1), FORCE_BIAS.key(j), mass * c.accel_bias_walk,
                                          c.interval))
            keys.append(FORCE_BIAS.key(j))
        if self.chains.drag_parameters:
            out.append(cp.drag_parameters_prior(DRAG_PARAMETERS.key(0), self.quad, c.drag_scale_sigma,
                                                c.drag_quadratic_sigma) if j == 0 else
                       cp.drag_parameters_walk(DRAG_PARAMETERS.key(j - 1), DRAG_PARAMETERS.key(j),
                                               c.drag_scale_walk, c.drag_quadratic_walk, c.interval))
            keys.append(DRAG_PARAMETERS.key(j))
        if self.chains.power_gain:
            out.append(cp.power_gain_prior(POWER_GAIN.key(0), self.n, c.power_gain_sigma) if j == 0 else
                       cp.power_gain_walk(POWER_GAIN.key(j - 1), POWER_GAIN.key(j), self.gain_walk_noise, self.n))
            keys.append(POWER_GAIN.key(j))
        return out, keys

    def initial(self, key: int, previous: np.ndarray | None = None) -> np.ndarray:
        """A variable's initial value: ``previous`` (the chain's newest estimate) or the chain's prior mean."""
        if previous is not None:
            return previous
        chain = chain_of(key)
        if chain is DRAG_PARAMETERS:
            return cp.drag_parameters_mean(self.quad)
        return np.ones(self.n) if chain is POWER_GAIN else np.zeros(3)

    def operating_point(self, k: int, reference_wind: np.ndarray | None) -> OperatingPoint | None:
        """Local state k's power operating point judged at ``reference_wind`` (zero if None)."""
        block = self.inputs.power[k]
        if block is None:
            return None
        return freeze_states(block, np.zeros(3) if reference_wind is None else reference_wind)

    def power_factor(self, k: int, operating: OperatingPoint, *,
                     anchored_error: AnchoredMerit | None = None) -> gtsam.CustomFactor:
        """The rotor-power factor of local state k at ``operating`` (``anchored_error``: see
        :func:`factors.power_factor.power_factor`)."""
        block = self.inputs.power[k]
        if self.chains.power_gain:
            return power_factor(self.key(k), block, operating, gain_key=POWER_GAIN.key(int(self.epoch[k])),
                                n_rotors=self.n, health=self.health, anchored_error=anchored_error)
        return power_factor(self.key(k), block, operating, health=self.health, anchored_error=anchored_error)

    def drag_factor(self, k: int) -> gtsam.NonlinearFactor | None:
        """The drag factor of local state k, or None where the interval has no drag data."""
        d = self.inputs.drag
        if d is None or not d.ok[k]:
            return None
        j = int(self.epoch[k])
        keys = DragKeys(self.key(k), FORCE_BIAS.key(j) if self.chains.force_bias else None,
                        DRAG_PARAMETERS.key(j) if self.chains.drag_parameters else None,
                        CONTACT.key(self.k0 + k) if self.has_contact(k) else None)
        return self.drag_model.factor(d, k, keys, self.vehicle)

    def has_contact(self, k: int) -> bool:
        """Whether local state k holds a contact force (its interval has drag data and was found in contact)."""
        d = self.inputs.drag
        return self.contact is not None and bool(self.contact[k]) and d is not None and bool(d.ok[k])

    def contact_factors(self, k: int) -> list:
        """The contact force's prior and, after a contact interval, its walk (none without a contact at k)."""
        if not self.has_contact(k):
            return []
        c = self.cfg.consistency
        out: list = [contact_prior(CONTACT.key(self.k0 + k), c.contact_sigma)]
        if k > 0 and self.has_contact(k - 1):
            out.append(contact_walk(CONTACT.key(self.k0 + k - 1), CONTACT.key(self.k0 + k), c.contact_walk,
                                    self.inputs.dt))
        return out

    def process_factors(self, k: int) -> list:
        """The wind process between local states k − 1 and k."""
        w, dt = self.cfg.wind, self.inputs.dt
        q_h = w.q_horizontal if self.walk_q is None else float(self.walk_q[k])
        if w.gauss_markov_tau is not None:
            return [gauss_markov_factor(self.key(k - 1), self.key(k), dt, w.gauss_markov_tau, w.stationary_sigma,
                                        w.stationary_sigma)]
        if w.huber_k is not None:
            return robust_random_walk_factors(self.key(k - 1), self.key(k), dt, q_h, w.q_vertical, w.huber_k)
        return [random_walk_factor(self.key(k - 1), self.key(k), dt, q_h, w.q_vertical)]

    def prior(self) -> gtsam.PriorFactorVector:
        """The prior of the first wind state."""
        return wind_prior(WIND.key(0), np.zeros(3), np.full(3, self.cfg.wind.prior_sigma))

    def state(self, k: int, reference_wind: np.ndarray | None = None, *,
              anchored_error: AnchoredMerit | None = None) -> StateFactors:
        """What local state k brings: process/prior, calibration epoch, measurements.

        ``reference_wind`` is where the power samples' operating states are judged; ``anchored_error`` is
        passed to the power factor (:meth:`power_factor`).
        """
        factors = [self.prior()] if self.k0 + k == 0 else self.process_factors(k)
        keys = [self.key(k)]
        if self.epoch_start(k):
            cf, ck = self.calibration_variables(k)
            factors += cf
            keys += ck
        power = None
        operating = self.operating_point(k, reference_wind)
        if operating is not None:
            power = len(factors)
            factors.append(self.power_factor(k, operating, anchored_error=anchored_error))
        drag = self.drag_factor(k)
        if drag is not None:
            factors.append(drag)
        if self.has_contact(k):
            factors += self.contact_factors(k)
            keys.append(CONTACT.key(self.k0 + k))
        return StateFactors(factors, keys, power, operating)
