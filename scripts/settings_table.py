"""Rewrite the settings table of docs/estimator.md from the declarations in factorwind/estimation/config.py.

    python scripts/settings_table.py [--check]

With ``--check`` nothing is written; the exit status is 1 when the table is out of date.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from factorwind.estimation.config import settings_markdown

DOC = Path(__file__).resolve().parents[1] / "docs" / "estimator.md"
BEGIN, END = "<!-- BEGIN settings table -->", "<!-- END settings table -->"


def render(text: str) -> str:
    """``text`` with the part between the markers replaced by the current table."""
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    return f"{head}{BEGIN}\n{settings_markdown()}\n{END}{tail}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only check that the table is current")
    args = ap.parse_args()
    text = DOC.read_text()
    if BEGIN not in text or END not in text:
        print(f"{DOC}: the markers {BEGIN} / {END} are missing", file=sys.stderr)
        return 2
    new = render(text)
    if args.check:
        return 0 if new == text else 1
    DOC.write_text(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
