"""Settings held once: unit, valid range and meaning of every estimator field, for validation and docs.

A settings group is a frozen dataclass whose fields are declared with
:func:`setting`; :func:`validate` checks every field of a group against its
declared range and raises one :class:`~factorwind.errors.EstimationError`
naming the field, :func:`settings_table` renders the declarations as the
markdown table in ``docs/estimator.md``.  (PX4 keeps its parameters the same
way: description, unit, min, max and default in one place.)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from factorwind.errors import EstimationError


@dataclass(frozen=True)
class Check:
    """A valid range: ``kind`` is one of ``positive``, ``nonnegative``, ``fraction`` (0 ≤ x ≤ 1),
    ``integer>=1``, ``bool``, ``choice`` (one of ``choices``), ``subset`` (a tuple of ``choices``,
    non-empty if ``nonempty``); ``optional`` admits None; ``size`` > 0: a tuple of that many numbers,
    each checked."""

    kind: str
    optional: bool = False
    choices: tuple[str, ...] = ()
    nonempty: bool = False
    size: int = 0

    def describe(self) -> str:
        text = {
            "positive": "> 0",
            "nonnegative": ">= 0",
            "fraction": "0 to 1",
            "integer>=1": "integer >= 1",
            "bool": "true or false",
            "choice": "one of " + ", ".join(self.choices),
            "subset": ("some of " if not self.nonempty else "one or more of ") + ", ".join(self.choices),
        }[self.kind]
        if self.size:
            text = f"{self.size} numbers, each {text}"
        return text + (", or none" if self.optional else "")

    def ok(self, value: Any) -> bool:
        if value is None:
            return self.optional
        if self.size:
            return (isinstance(value, tuple) and len(value) == self.size
                    and all(_number_ok(self.kind, v) for v in value))
        if self.kind == "bool":
            return isinstance(value, bool)
        if self.kind == "choice":
            return value in self.choices
        if self.kind == "subset":
            return (isinstance(value, tuple) and all(v in self.choices for v in value)
                    and (bool(value) or not self.nonempty))
        if self.kind == "integer>=1":
            return isinstance(value, int) and not isinstance(value, bool) and value >= 1
        return _number_ok(self.kind, value)


def _number_ok(kind: str, value: Any) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return False
    return {"positive": value > 0, "nonnegative": value >= 0, "fraction": 0 <= value <= 1}[kind]


def setting(default: Any, *, unit: str, meaning: str, check: Check) -> Any:
    """A dataclass field with its unit, meaning and valid range held in the field's metadata."""
    meta = {"unit": unit, "meaning": meaning, "check": check}
    if isinstance(default, list | dict | set):
        raise TypeError("settings take immutable defaults (use a tuple)")
    return dataclasses.field(default=default, metadata=meta)


def declared(group: Any) -> Iterator[dataclasses.Field]:
    """The fields of a settings group (class or instance) declared with :func:`setting`."""
    for f in dataclasses.fields(group):
        if "check" in f.metadata:
            yield f


def validate(group: Any, prefix: str = "") -> None:
    """Check every declared field of ``group``; one line naming the first field out of range."""
    for f in declared(group):
        value = getattr(group, f.name)
        check: Check = f.metadata["check"]
        if not check.ok(value):
            unit = f" ({f.metadata['unit']})" if f.metadata["unit"] not in ("", "1") else ""
            raise EstimationError(f"{prefix}{f.name}: expected {check.describe()}{unit}, got {value!r}")


def settings_table(groups: dict[str, Any]) -> str:
    """A markdown table of every setting: dotted name, default, unit, valid range, meaning."""
    rows = ["| setting | default | unit | valid | meaning |", "|---|---|---|---|---|"]
    for prefix, group in groups.items():
        for f in declared(group):
            name = f"{prefix}.{f.name}" if prefix else f.name
            default = f.default
            text = ", ".join(str(v) for v in default) if isinstance(default, tuple) else str(default)
            text = "none" if default is None else text
            rows.append(f"| `{name}` | {text or '(none)'} | {f.metadata['unit']} | "
                        f"{f.metadata['check'].describe()} | {f.metadata['meaning']} |")
    return "\n".join(rows)
