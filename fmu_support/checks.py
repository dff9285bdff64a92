"""The parameter checks the FMU cores' dataclasses share, with the messages the native cores mirror."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import fields
from typing import Any


def is_finite_number(value: object) -> bool:
    """True for a finite int or float (bool excluded)."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def require_finite_number(name: str, value: object) -> None:
    """Raise ``ValueError("<name> must be a finite number, got <repr>")`` unless ``value`` is one."""
    if not is_finite_number(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def check_finite_fields(obj: Any, skip: Iterable[str] = ()) -> None:
    """:func:`require_finite_number` for every field of the dataclass ``obj`` but those in ``skip``."""
    skipped = set(skip)
    for f in fields(obj):
        if f.name not in skipped:
            require_finite_number(f.name, getattr(obj, f.name))


def check_signs(
    obj: Any, positive: Iterable[str], non_negative: Iterable[str], units: Mapping[str, str]
) -> None:
    """Raise for the first field of ``positive`` that is <= 0, then of ``non_negative`` that is < 0.

    Messages: ``"<name> must be > 0 <unit>, got <repr>"`` (``>= 0``); an empty unit leaves one blank.
    """
    for name in positive:
        if getattr(obj, name) <= 0.0:
            raise ValueError(
                f"{name} must be > 0 {units[name]}, got {getattr(obj, name)!r}".replace("  ", " ")
            )
    for name in non_negative:
        if getattr(obj, name) < 0.0:
            raise ValueError(
                f"{name} must be >= 0 {units[name]}, got {getattr(obj, name)!r}".replace("  ", " ")
            )
