import sys
from pathlib import Path

# the scripts under test (and the modules they import beside them) import as plain modules
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "scripts"))
