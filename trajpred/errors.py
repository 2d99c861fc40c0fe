"""Errors that reach the user as one clear line."""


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
