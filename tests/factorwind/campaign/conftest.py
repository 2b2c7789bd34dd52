"""Short simulated survey flights and a corrupt one, made once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

from factorwind.cli import main

DURATION = "10"


@pytest.fixture(scope="session")
def campaign_flights(tmp_path_factory) -> dict[str, Path]:
    """{"north": flight, "south": flight, "broken": truncated copy of one}: two 10 s surveys, seeds 1 and 2."""
    folder = tmp_path_factory.mktemp("campaign_flights")
    flights = {}
    for name, seed in (("north", 1), ("south", 2)):
        path = folder / f"{name}.mcap"
        assert main(["simulate", "survey", "--duration", DURATION, "--seed", str(seed), "-o", str(path),
                     "--quiet"]) == 0
        flights[name] = path
    broken = folder / "broken.mcap"
    broken.write_bytes(flights["south"].read_bytes()[:200_000])  # a copy that stopped early: no MCAP footer
    flights["broken"] = broken
    return flights
