"""Errors that reach the user as one clear line."""
from __future__ import annotations

from omegaconf.errors import MissingMandatoryValue


class TrajpredError(Exception):
    """Base class: a problem the user can fix (bad input file, bad setting).

    The CLI prints ``str(err)`` as a single line and exits with status 2, so the
    message must name the file / column / row or the setting, and what was
    expected.
    """


class DataError(TrajpredError):
    """A raw or preprocessed data file is missing, malformed or inconsistent."""


class ConfigError(TrajpredError):
    """A configuration value is out of range or inconsistent."""


def user_error(err: BaseException) -> TrajpredError | None:
    """The user-facing error behind ``err`` (Hydra wraps errors raised in ``instantiate``)."""
    seen: BaseException | None = err
    while seen is not None:
        if isinstance(seen, TrajpredError):
            return seen
        if isinstance(seen, MissingMandatoryValue):
            key = seen.full_key or "?"
            return TrajpredError(f"{key} is not set: pass {key}=... on the command line")
        seen = seen.__cause__ or seen.__context__
    return None
