"""Checks of model constructor arguments: a bad config value stops with its ``<group>.<name>``
(``group``: the config group the argument is set in, ``model`` unless given)."""
from __future__ import annotations

from trajpred.errors import ConfigError


def require_positive_int(*, group: str = "model", **values: int) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not an integer >= 1."""
    for name, value in values.items():
        if isinstance(value, bool) or int(value) != value or value < 1:
            raise ConfigError(f"{group}.{name}={value}: expected a positive integer")


def require_positive(*, group: str = "model", **values: float) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not a number > 0."""
    for name, value in values.items():
        if not float(value) > 0:
            raise ConfigError(f"{group}.{name}={value}: expected a positive number")


def require_non_negative(*, group: str = "model", **values: float) -> None:
    """Raise :class:`ConfigError` naming the first argument that is not a number >= 0."""
    for name, value in values.items():
        if not float(value) >= 0:
            raise ConfigError(f"{group}.{name}={value}: expected a number >= 0")
