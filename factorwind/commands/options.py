"""Options that several verbs share (this module is no verb: it has no NAME)."""

from __future__ import annotations


def add_encoding(p) -> None:
    """``--encoding compact|json``: how the high-rate topics of a written flight log are encoded."""
    p.add_argument(
        "--encoding",
        choices=("compact", "json"),
        default="compact",
        help="compact: /imu, /pose, /esc as protobuf (format v2, faster to read); "
        "json: every topic as JSON (format v1) (default compact; see docs/flight-log.md)",
    )
