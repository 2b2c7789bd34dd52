"""Drag models: external force ↔ airspeed (Tomić et al. 2016, eqs. 15–20; PX4 EKF2).

Frames: body FRD.  ``airspeed_body`` is v_r,B = Rᵀ(ṙ − v_w), the vehicle's
velocity relative to the air (m/s); ``force`` is the external aerodynamic
force on the body (N); ``omega_sum`` is Σϖ_i over the rotors (rad/s).
Everything broadcasts over a leading sample axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SEA_LEVEL_DENSITY = 1.225  # kg/m³, PX4's reference density for its drag model


# --- linear induced-drag / blade-flapping model (eqs. 15, 16) -------------------


def linear_drag_force(D_l: np.ndarray, airspeed_body: np.ndarray, omega_sum: np.ndarray) -> np.ndarray:
    """f_e = D_l v_r,B Σϖ (eq. 15), N; D_l (3, 3) in N/(m/s · rad/s)."""
    return np.asarray(omega_sum)[..., None] * (np.asarray(airspeed_body) @ np.asarray(D_l).T)


def linear_drag_force_jacobian(D_l: np.ndarray, omega_sum: np.ndarray) -> np.ndarray:
    """∂f_e/∂v_r,B = D_l Σϖ, shape (..., 3, 3)."""
    return np.asarray(omega_sum)[..., None, None] * np.asarray(D_l)


def linear_drag_airspeed(D: np.ndarray, force: np.ndarray, omega_sum: np.ndarray) -> np.ndarray:
    """Inverse form v_r,B = D f_e / Σϖ (eq. 16), m/s; D (3, 3) in (m/s · rad/s)/N."""
    return (np.asarray(force) @ np.asarray(D).T) / np.asarray(omega_sum)[..., None]


def fit_linear_drag(airspeed_body: np.ndarray, omega_sum: np.ndarray, force: np.ndarray, *,
                    rcond: float | None = None) -> tuple[np.ndarray, int, np.ndarray]:
    """Least-squares D_l of eq. (15) from samples; returns (D_l (3,3), rank, singular values).

    Solves f_e ≈ D_l (v_r,B Σϖ) over N samples, each force component separately.
    """
    X = np.asarray(airspeed_body) * np.asarray(omega_sum)[:, None]
    coef, _, rank, sv = np.linalg.lstsq(X, np.asarray(force), rcond=rcond)
    return coef.T, int(rank), sv


def fit_linear_inverse(force: np.ndarray, omega_sum: np.ndarray, airspeed_body: np.ndarray, *,
                       rcond: float | None = None) -> tuple[np.ndarray, int, np.ndarray]:
    """Least-squares D of eq. (16): v_r,B Σϖ ≈ D f_e; returns (D (3,3), rank, singular values)."""
    Y = np.asarray(airspeed_body) * np.asarray(omega_sum)[:, None]
    coef, _, rank, sv = np.linalg.lstsq(np.asarray(force), Y, rcond=rcond)
    return coef.T, int(rank), sv


# --- PX4 EKF2 drag model ---------------------------------------------------------


def px4_drag_specific_force(airspeed_body: np.ndarray, bcoef: np.ndarray | float, mcoef: np.ndarray | float,
                            rho: float = SEA_LEVEL_DENSITY) -> np.ndarray:
    """Specific force (m/s², body x and y) of PX4 EKF2's multirotor drag model.

    a = −½ ρ v|v| / BCOEF − MCOEF √(ρ/ρ₀) v per horizontal body axis, as EKF2's
    drag fusion predicts the accelerometer: bluff-body drag with ballistic
    coefficients ``bcoef`` (2,) in kg/m² plus rotor momentum drag ``mcoef`` in 1/s.
    Returns shape (..., 2).
    """
    v = np.asarray(airspeed_body)[..., :2]
    m = mcoef * np.sqrt(rho / SEA_LEVEL_DENSITY)
    return -0.5 * rho * v * np.abs(v) / np.asarray(bcoef) - m * v


def px4_drag_specific_force_jacobian(airspeed_body: np.ndarray, bcoef: np.ndarray | float, mcoef: np.ndarray | float,
                                     rho: float = SEA_LEVEL_DENSITY) -> np.ndarray:
    """∂a/∂v_r,B of :func:`px4_drag_specific_force`, shape (..., 2, 3)."""
    v = np.asarray(airspeed_body)[..., :2]
    m = mcoef * np.sqrt(rho / SEA_LEVEL_DENSITY)
    diag = -rho * np.abs(v) / np.asarray(bcoef) - m
    J = np.zeros(v.shape[:-1] + (2, 3))
    J[..., 0, 0] = diag[..., 0]
    J[..., 1, 1] = diag[..., 1]
    return J


# --- normalised radial-basis-function inverse model (eqs. 17–20) -----------------


@dataclass(frozen=True)
class RBFDragModel:
    """v_r,B = W φ(f) / Σφ with φ_i = exp(−‖f − c_i‖² / σ²)  (eqs. 17–20).

    ``centres`` (K, d) in the input's units (N, or N per rad/s when the input is
    normalised); ``sigma`` the shape parameter in the same units; ``weights``
    (3, K) in m/s.  Inputs of dimension d (3 for the force alone).
    """

    centres: np.ndarray
    sigma: float
    weights: np.ndarray

    def basis(self, inputs: np.ndarray) -> np.ndarray:
        """Normalised basis φ/Σφ, shape (N, K); stable far from every centre."""
        x = np.atleast_2d(np.asarray(inputs, dtype=float))
        d2 = ((x[:, None, :] - self.centres[None, :, :]) ** 2).sum(-1) / self.sigma**2
        e = np.exp(-(d2 - d2.min(axis=1, keepdims=True)))
        return e / e.sum(axis=1, keepdims=True)

    def predict(self, inputs: np.ndarray) -> np.ndarray:
        """Airspeed v_r,B, shape (N, 3), m/s."""
        return self.basis(inputs) @ self.weights.T

    def jacobian(self, inputs: np.ndarray) -> np.ndarray:
        """∂v_r/∂input, shape (N, 3, d)."""
        x = np.atleast_2d(np.asarray(inputs, dtype=float))
        b = self.basis(x)  # (N, K)
        # ∂b_i/∂x = b_i (g_i − Σ_j b_j g_j), g_i = −2 (x − c_i) / σ²
        g = -2.0 * (x[:, None, :] - self.centres[None, :, :]) / self.sigma**2  # (N, K, d)
        gbar = np.einsum("nk,nkd->nd", b, g)
        db = b[:, :, None] * (g - gbar[:, None, :])  # (N, K, d)
        return np.einsum("ik,nkd->nid", self.weights, db)

    @classmethod
    def fit(cls, inputs: np.ndarray, airspeed_body: np.ndarray, *, n_centres: int = 64, sigma: float | None = None,
            ridge: float = 1e-8, seed: int = 0) -> RBFDragModel:
        """Batch least squares for the weights; centres by k-means++-style farthest sampling.

        ``sigma`` defaults to the median distance between neighbouring centres.
        Returns the model; raises ValueError with fewer samples than centres.
        """
        x = np.atleast_2d(np.asarray(inputs, dtype=float))
        y = np.asarray(airspeed_body, dtype=float)
        if len(x) < n_centres:
            raise ValueError(f"RBF fit needs at least {n_centres} samples, got {len(x)}")
        centres = _spread_centres(x, n_centres, np.random.default_rng(seed))
        if sigma is None:
            d = np.sqrt(((centres[:, None] - centres[None]) ** 2).sum(-1))
            np.fill_diagonal(d, np.inf)
            sigma = float(np.median(d.min(axis=1))) * 1.5
        model = cls(centres=centres, sigma=float(sigma), weights=np.zeros((y.shape[1], n_centres)))
        B = model.basis(x)
        A = B.T @ B + ridge * np.trace(B.T @ B) / n_centres * np.eye(n_centres)
        W = np.linalg.solve(A, B.T @ y).T
        return cls(centres=centres, sigma=float(sigma), weights=W)


def _spread_centres(x: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """k points of x spread over its support (greedy farthest-point sampling from a random start)."""
    idx = [int(rng.integers(len(x)))]
    d = ((x - x[idx[0]]) ** 2).sum(-1)
    for _ in range(k - 1):
        j = int(np.argmax(d))
        idx.append(j)
        d = np.minimum(d, ((x - x[j]) ** 2).sum(-1))
    return x[idx].copy()
