"""The horizontal wind walk's intensity learned from the flight: maximum marginal likelihood.

Each drag interval k alone fixes the wind: z_k solves its drag residual
(linear + the vehicle's quadratic drag, a few Gauss–Newton steps), with
covariance R_k = J⁻¹ diag(σ_k²) J⁻ᵀ (NED, (m/s)²).  Under the random walk
W_{k+1} = W_k + N(0, q² Δt I) the horizontal z_k are a linear-Gaussian state
space model, whose marginal likelihood p(z | q) a Kalman filter gives exactly
from its innovations.  It is evaluated on a grid of q (vectorised) over the
whole flight and maximised; the σ of ln q is the inverse square root of the
log-likelihood's curvature in ln q at the maximum (Fisher information).  The
fixes are interval means, whose steps are √(2/3) of the walk's over Δt.

What the drag model leaves out (an airframe drag the file lacks, a force bias)
varies with the airspeed and is seen as wind change: on an uncalibrated vehicle
the learned q is the walk the data need, not the air's alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from factors.drag_factor import drag_residual
from factorwind.estimation.inputs import GraphInputs

if TYPE_CHECKING:
    from factorwind.vehicle import Vehicle

Q_GRID = np.geomspace(0.01, 10.0, 121)
"""Candidate horizontal walk densities, m/s per √s."""
MEAN_FACTOR = np.sqrt(2.0 / 3.0)
"""Of a random walk, the σ of the step between means over adjacent equal intervals, per σ of the step."""


@dataclass
class LearnedIntensity:
    """The learned horizontal walk density ``q`` (m/s per √s), the σ of ln q, the intervals used, and
    ``bound``: "lower" or "upper" when the maximum is at that end of :data:`Q_GRID` (then ``q`` is a bound:
    at the lower end a wind steadier than the range resolves, used; at the upper end, not used)."""

    q: float
    sigma_log: float
    intervals: int
    bound: str | None = None

    def describe(self) -> str:
        lo, hi = self.q * np.exp(-2 * self.sigma_log), self.q * np.exp(2 * self.sigma_log)
        edge = {None: "", "lower": " (the searched range's lower end: at most this)",
                "upper": " (the searched range's upper end: not used)"}[self.bound]
        return (f"wind walk learned from {self.intervals} drag intervals: q_horizontal {self.q:.3g} m/s/√s "
                f"(2σ {lo:.3g} to {hi:.3g}){edge}")


def interval_winds(inputs: GraphInputs, vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (n,) s, z (n,3) NED m/s, R (n,3,3) (m/s)²): the wind each drag interval fixes alone."""
    d = inputs.drag
    if d is None:
        return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3))
    quad = vehicle.quadratic_drag_coefficient
    idx, z, R = [], [], []
    for k in np.flatnonzero(d.ok):
        w = np.zeros(3)
        try:
            for _ in range(4):
                r, J = drag_residual(w, np.zeros(3), d.A[k], d.b[k], d.R_bn[k], d.velocity[k], quad)
                w = w - np.linalg.solve(J, r)
            Jinv = np.linalg.inv(J)
        except np.linalg.LinAlgError:
            continue
        if np.all(np.isfinite(w)):
            idx.append(k)
            z.append(w)
            R.append(Jinv @ np.diag(d.sigma[k] ** 2) @ Jinv.T)
    if not idx:
        return np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3))
    return inputs.t_mid[np.array(idx)], np.array(z), np.array(R)


def step_log_likelihoods(t: np.ndarray, z: np.ndarray, R: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n, G) the log density of each horizontal fix z (n,2), R (n,2,2) at times t (n,) given the fixes before
    it, under a random walk of each density in ``q`` (G,) m/s/√s (the Kalman filter's innovations); the first
    fix starts the filter (row 0 is zero)."""
    q2 = np.asarray(q, dtype=float) ** 2
    G, eye = len(q2), np.eye(2)
    x = np.tile(z[0], (G, 1))
    P = np.tile(R[0], (G, 1, 1))
    out = np.zeros((len(t), G))
    for k in range(1, len(t)):
        P = P + (q2 * (t[k] - t[k - 1]))[:, None, None] * eye
        S = P + R[k]
        y = z[k] - x
        Sinv = np.linalg.inv(S)
        out[k] = -0.5 * (np.einsum("gi,gij,gj->g", y, Sinv, y) + np.log(np.linalg.det(S)) + 2 * np.log(2 * np.pi))
        K = P @ Sinv
        x = x + np.einsum("gij,gj->gi", K, y)
        P = P - K @ P
    return out


def log_likelihood(t: np.ndarray, z: np.ndarray, R: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(G,) log p(z | q) of the horizontal fixes z (n,2), R (n,2,2) at times t (n,) under a random walk of
    each density in ``q`` (G,) m/s/√s; the first fix starts the filter."""
    return step_log_likelihoods(t, z, R, q).sum(axis=0)


def windowed_horizontal(inputs: GraphInputs, vehicle: Vehicle, window: float, fallback: float,
                        grid: np.ndarray = Q_GRID, min_fixes: int = 25) -> np.ndarray:
    """(K,) m/s/√s per interval: the maximum-likelihood walk density over the drag fixes of the trailing
    ``window`` (s) up to and including the interval's own (causal: what an estimator in the air has).

    The window's log-likelihood is the sum of its fixes' innovation terms, each given every fix before it
    (the prediction-error decomposition, so one filter pass serves every window).  ``fallback`` where the
    window holds fewer than ``min_fixes`` fixes or its maximum is at the grid's upper end (not resolved).
    """
    K = len(inputs.t_mid)
    t, z, R = interval_winds(inputs, vehicle)
    if len(t) < min_fixes:
        return np.full(K, float(fallback))
    terms = step_log_likelihoods(t, z[:, :2], R[:, :2, :2], grid * MEAN_FACTOR)
    total = np.vstack([np.zeros(len(grid)), np.cumsum(terms, axis=0)])
    hi = np.searchsorted(t, inputs.t_mid, side="right")
    lo = np.searchsorted(t, inputs.t_mid - window, side="right")
    best = np.argmax(total[hi] - total[lo], axis=1)
    usable = (hi - lo >= min_fixes) & (best < len(grid) - 1)
    return np.where(usable, grid[best], float(fallback))


def learn_horizontal(inputs: GraphInputs, vehicle: Vehicle, grid: np.ndarray = Q_GRID) -> LearnedIntensity | None:
    """The maximum-likelihood horizontal walk density over the whole flight; None with fewer than 10 fixes."""
    t, z, R = interval_winds(inputs, vehicle)
    if len(t) < 10:
        return None
    # the fixes are interval means: of a walk of density q, consecutive means differ by q²Δt · 2/3
    ll = log_likelihood(t, z[:, :2], R[:, :2, :2], grid * MEAN_FACTOR)
    i = int(np.argmax(ll))
    bound = "lower" if i == 0 else "upper" if i == len(grid) - 1 else None
    j = min(max(i, 1), len(grid) - 2)
    h = np.diff(np.log(grid[j - 1:j + 2])).mean()
    curvature = (ll[j + 1] - 2 * ll[j] + ll[j - 1]) / h**2
    sigma_log = float(1 / np.sqrt(-curvature)) if curvature < 0 else float("inf")
    return LearnedIntensity(float(grid[i]), sigma_log, len(t), bound)
