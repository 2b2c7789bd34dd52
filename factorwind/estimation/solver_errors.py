"""GTSAM's solver failures as one-line :class:`~factorwind.errors.EstimationError` messages."""

from __future__ import annotations

import re

from factorwind.errors import EstimationError
from factorwind.estimation.symbols import chain_by_char


def graph_error(exc: RuntimeError) -> EstimationError:
    """One-line :class:`EstimationError` for a RuntimeError GTSAM raised while solving.

    GTSAM's IndeterminateLinearSystemException names the key where elimination broke down
    (``Symbol: g0``), which is near the cause, not necessarily at it: a power-gain walk 1e-9
    against a prior σ of 0.2 broke down at a drag-scale variable.  The message says so and
    names the settings that cause it.
    """
    text = str(exc)
    m = re.search(r"Symbol: ([a-zA-Z])(\d+)", text)
    if "Indeterminate" in text:
        where = ""
        if m:
            chain = chain_by_char(m.group(1))
            name = chain.name if chain is not None else "variable " + m.group(1).lower()
            where = f" near the {name} (state {int(m.group(2))})"
        return EstimationError(
            f"the graph is indeterminate{where}: a state the data and priors do not determine, or a random walk "
            "so small against its prior (a σ ratio of ~1e4 or more) that the system cannot be factored; check the "
            "walks and priors (wind.*, calibration.*: accel_bias_*, drag_scale_*, drag_quadratic_*, power_gain_*) "
            "and calibration.states")
    first = next((line.strip() for line in text.splitlines() if line.strip()), type(exc).__name__)
    return EstimationError(f"the factor graph could not be solved: {first}")
