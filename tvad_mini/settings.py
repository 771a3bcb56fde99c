"""Typed settings: frozen dataclasses that refuse a wrong key or value when they are made.

A field declares its rule in its metadata, e.g.
    steps: int = count(1000)              # an int >= 1
    lr: float = positive(1e-3)            # a finite float > 0
`Settings.make(**options)` builds one from keyword options with a ValueError naming any
unknown key; every construction checks each field against its rule, with the field's name
in the message.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


def _is_real(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def check_count(name: str, value, minimum: int = 1, optional: bool = False) -> None:
    """ValueError naming `name` unless value is an int >= minimum (or None when optional)."""
    if value is None and optional:
        return
    if not _is_int(value) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}{' or None' if optional else ''}, got {value!r}")


def check_real(name: str, value, minimum: float | None = None, strict: bool = False) -> None:
    """ValueError naming `name` unless value is a finite number >= minimum (> when strict)."""
    if not _is_real(value) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {minimum}, got {value!r}")


def check_flag(name: str, value) -> None:
    """ValueError naming `name` unless value is a bool."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")


def _rule(default, check):
    return dataclasses.field(default=default, metadata={"check": check})


def count(default: int | None, minimum: int = 1, optional: bool = False):
    """An int field >= minimum (None also allowed when optional)."""
    return _rule(default, lambda name, value: check_count(name, value, minimum, optional))


def real(default: float, minimum: float | None = None, strict: bool = False):
    """A finite number field, >= minimum (> minimum when strict) if a minimum is given."""
    return _rule(default, lambda name, value: check_real(name, value, minimum, strict))


def positive(default: float | None, optional: bool = False):
    """A finite number field > 0 (None also allowed when optional)."""
    return _rule(default, lambda name, value: None if value is None and optional
                 else check_real(name, value, 0.0, strict=True))


def flag(default: bool):
    """A bool field."""
    return _rule(default, check_flag)


@dataclasses.dataclass(frozen=True)
class Settings:
    """Base class: subclasses are frozen dataclasses whose fields use the rules above."""

    def __post_init__(self):
        for field in dataclasses.fields(self):
            check = field.metadata.get("check")
            if check is not None:
                check(field.name, getattr(self, field.name))

    @classmethod
    def check_keys(cls, options: dict) -> None:
        """ValueError listing the allowed keys when `options` holds an unknown one."""
        allowed = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(options) - set(allowed))
        if unknown:
            raise ValueError(f"unknown {cls.__name__} option(s) {unknown}; allowed: {allowed}")

    @classmethod
    def make(cls, **options: Any):
        """cls(**options), refusing an unknown key with a ValueError."""
        cls.check_keys(options)
        return cls(**options)

    def replace(self, **changes: Any):
        """A copy with some fields changed, checked like a new one."""
        self.check_keys(changes)
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)
