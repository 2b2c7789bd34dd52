"""Campaigns: many flights estimated as Dask tasks, then fused into one wind map.

Each flight is estimated exactly as ``factorwind estimate`` would (the verb
runs inside the worker), the map as ``factorwind map`` would over the
results (on two or more workers in two halves, equal to 1e-9).  Results are keyed by content (flight bytes, settings,
factorwind version), so a campaign run again skips what is current and
finishes what an interruption left.  Needs the ``campaign`` extra
(``dask[distributed]``).  See docs/campaigns.md.
"""

from factorwind.campaign.runner import Campaign, run_campaign

__all__ = ["Campaign", "run_campaign"]
