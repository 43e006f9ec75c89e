"""Range and choice checks of pass settings: one ValueError naming ``Class.field``, value and range."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any


def in_range(settings: Any, name: str, lo: float, hi: float) -> None:
    """ValueError unless ``lo <= settings.name <= hi``."""
    value = getattr(settings, name)
    if not lo <= value <= hi:
        raise ValueError(f"{type(settings).__name__}.{name} must be in [{lo}, {hi}]; got {value}")


def one_of(settings: Any, name: str, choices: Sequence[object]) -> None:
    """ValueError unless ``settings.name`` is one of `choices`."""
    value = getattr(settings, name)
    if value not in choices:
        listed = ", ".join(map(str, choices))
        raise ValueError(f"{type(settings).__name__}.{name} must be one of {listed}; got {value!r}")
