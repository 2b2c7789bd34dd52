"""``factorwind estimate`` loads what it runs: no plotting, baselines, scipy.signal/stats or importers' libraries."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
SAMPLE = ROOT / "factorwind" / "data" / "sample-flight.mcap"
HEAVY = ("matplotlib", "dask", "pymavlink", "pandas", "scipy.signal", "scipy.stats", "scipy.spatial",
         "scipy.optimize", "factorwind.baselines", "factorwind.calibration.fit")


@pytest.mark.parametrize("method", ["online", "smooth"])
def test_estimate_imports_no_heavy_module(method, tmp_path):
    code = (
        "import sys; from factorwind.cli import main; "
        f"assert main(['estimate', {str(SAMPLE)!r}, '--method', {method!r}, '--quiet', "
        f"'-o', {str(tmp_path / 'w.mcap')!r}]) == 0; "
        f"print(' '.join(m for m in {HEAVY!r} if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "", f"estimate --method {method} imported {done.stdout.strip()}"
