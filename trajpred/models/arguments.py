"""Checks of config values: a bad one stops with its ``<group>.<name>``
(``group``: the config group the value is set in, ``model`` unless given; ``""`` for a top-level setting)."""
from __future__ import annotations

import numbers

from trajpred.errors import ConfigError


def _key(group: str, name: str) -> str:
    return f"{group}.{name}" if group else name  # group "": a top-level setting (seed, threads)


def _is_int(value) -> bool:
    # A YAML/CLI value: 3 (and a numpy integer) is one; 3.0, True, "3" and "abc" are not (torch's
    # DataLoader and layer sizes refuse a float further on, with no setting named).
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def require_positive_int(*, group: str = "model", **values: int) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not an integer >= 1."""
    for name, value in values.items():
        if not _is_int(value) or value < 1:
            raise ConfigError(f"{_key(group, name)}={value}: expected a positive integer")


def require_int_in(low: int, high: int, *, group: str = "model", **values: int) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not an integer in ``[low, high]``."""
    for name, value in values.items():
        if not _is_int(value) or not low <= value <= high:
            raise ConfigError(f"{_key(group, name)}={value}: expected an integer from {low} to {high}")


def require_optional_non_negative_int(*, group: str = "model", **values: int | None) -> None:
    """Raise :class:`ConfigError` naming the first argument that is neither None (unset) nor an integer >= 0."""
    for name, value in values.items():
        if value is not None and not (_is_int(value) and value >= 0):
            raise ConfigError(f"{_key(group, name)}={value}: expected null or an integer >= 0")


def _number(value) -> float:
    # The comparisons below then fail for anything that is not a number (nan included).
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return float("nan")
    return float(value)


def require_positive(*, group: str = "model", **values: float) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not a number > 0."""
    for name, value in values.items():
        if not _number(value) > 0:
            raise ConfigError(f"{_key(group, name)}={value}: expected a positive number")


def require_non_negative(*, group: str = "model", **values: float) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not a number >= 0."""
    for name, value in values.items():
        if not _number(value) >= 0:
            raise ConfigError(f"{_key(group, name)}={value}: expected a number >= 0")


def require_dropout(*, group: str = "model", **values: float) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not a number in ``[0, 1)`` (a drop probability)."""
    for name, value in values.items():
        if not 0 <= _number(value) < 1:
            raise ConfigError(f"{_key(group, name)}={value}: expected a number in [0, 1)")


def require_open_fraction(*, group: str = "model", **values: float) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not a number in ``(0, 1)`` (e.g. a decay)."""
    for name, value in values.items():
        if not 0 < _number(value) < 1:
            raise ConfigError(f"{_key(group, name)}={value}: expected a number in (0, 1)")
