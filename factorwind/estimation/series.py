"""Wind estimates over time, as the estimators and the baselines return them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from factorwind.estimation.contact import ContactSeries
from factorwind.estimation.summary import RunSummary

TOPIC = {"online": "/wind/estimate", "fixed-lag": "/wind/smoothed", "smooth": "/wind/smoothed"}
"""The flight-log topic each graph method writes."""


@dataclass
class WindSeries:
    """Wind estimates: ``t`` (K,) s since the flight's t0; ``wind`` (K,3) NED m/s; ``covariance`` (K,3,3)
    (m/s)²; the run's ``summary``; ``update_seconds`` (K,) per online update, where there is one; ``flags``
    (K lists of strings) the consistency tests' flags per estimate, or None where nothing was judged."""

    method: str
    t: np.ndarray
    wind: np.ndarray
    covariance: np.ndarray
    summary: RunSummary
    update_seconds: np.ndarray | None = None
    flags: list[list[str]] | None = None
    contact: ContactSeries | None = None  # /contact: with consistency.contact_state, else None

    @property
    def topic(self) -> str:
        return TOPIC[self.method]

    @property
    def sigma(self) -> np.ndarray:
        """(K,3) m/s: the per-axis standard deviations."""
        return np.sqrt(np.einsum("kii->ki", self.covariance))
