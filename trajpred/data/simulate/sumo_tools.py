"""Locate and run the SUMO binaries shipped by the PyPI ``eclipse-sumo`` wheel.

Only two binaries are used: ``netconvert`` (plain XML -> ``.net.xml``) and
``sumo`` (the simulation, writing FCD output as CSV). Everything runs in a
subprocess with a fixed environment so that results do not depend on the
user's shell (``SUMO_HOME`` set to the wheel's data, one thread).
"""
from __future__ import annotations

import os
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

from trajpred.errors import DataError

#: How much of SUMO's stderr goes into an error message.
_STDERR_TAIL_CHARS = 2000


class SimulationError(DataError):
    """SUMO / netconvert is missing or a run failed."""


@lru_cache(maxsize=1)
def sumo_home() -> Path | None:
    """``SUMO_HOME`` of the ``eclipse-sumo`` wheel, else the environment's, else None."""
    try:
        import sumo  # the PyPI package; exposes its data directory as SUMO_HOME

        home = getattr(sumo, "SUMO_HOME", None)
        if home and Path(home).is_dir():
            return Path(home)
    except ImportError:
        pass
    env = os.environ.get("SUMO_HOME")
    return Path(env) if env and Path(env).is_dir() else None


def find_binary(name: str) -> Path:
    """Absolute path of the SUMO binary ``name`` (``"sumo"``, ``"netconvert"``).

    The wheel's own ``bin/`` is preferred over ``PATH`` because the venv's
    ``bin/sumo`` is a Python console-script wrapper (slower start, and a
    different interpreter could resolve a different SUMO).

    Raises:
        SimulationError: the binary is nowhere to be found.
    """
    home = sumo_home()
    if home is not None:
        candidate = home / "bin" / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    found = shutil.which(name)
    if found:
        return Path(found)
    raise SimulationError(
        f"SUMO binary {name!r} not found (looked in the 'sumo' package's SUMO_HOME/bin and on PATH); "
        "install it with `pip install eclipse-sumo`"
    )


def _env() -> dict[str, str]:
    """Environment for SUMO subprocesses: SUMO_HOME set (schemas, type maps), quiet locale."""
    env = dict(os.environ)
    home = sumo_home()
    if home is not None:
        env["SUMO_HOME"] = str(home)
    # Number formatting must not follow the user's locale (decimal comma).
    env["LC_ALL"] = "C"
    return env


def run_tool(name: str, args: list[str], *, cwd: Path, what: str, timeout_s: float = 1800.0) -> None:
    """Run SUMO binary ``name`` with ``args`` in ``cwd``; raise on failure.

    Args:
        name: binary name, resolved with :func:`find_binary`.
        args: command-line arguments.
        cwd: working directory (the scratch directory holding the XML inputs).
        what: short description for the error message (``"highway recording 01"``).
        timeout_s: wall-clock limit.

    Raises:
        SimulationError: non-zero exit status, timeout, or the binary cannot be
            started; the message carries the tail of stderr.
    """
    binary = find_binary(name)
    try:
        proc = subprocess.run(
            [str(binary), *args],
            cwd=cwd,
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            timeout=timeout_s,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as err:
        raise SimulationError(f"{name} failed for {what}: {err}") from err
    if proc.returncode != 0:
        tail = (proc.stderr or "").strip()[-_STDERR_TAIL_CHARS:].replace("\n", " | ")
        raise SimulationError(f"{name} failed for {what} (exit status {proc.returncode}): {tail}")


@lru_cache(maxsize=1)
def sumo_version() -> str:
    """Version string of the SUMO binary, e.g. ``"1.28.0"`` (part of the cache key)."""
    proc = subprocess.run(
        [str(find_binary("sumo")), "--version"],
        env=_env(),
        capture_output=True,
        text=True,
        check=False,
    )
    first = (proc.stdout or "").splitlines()[:1]
    # "Eclipse SUMO sumo 1.28.0" -> "1.28.0"
    return first[0].split()[-1] if first else "unknown"


def simulation_args(
    *,
    net_file: Path,
    route_file: Path,
    fcd_file: Path,
    step_length: float,
    end_s: float,
    record_from_s: float,
    seed: int,
    attributes: tuple[str, ...],
    extra: tuple[str, ...] = (),
) -> list[str]:
    """Command line of one deterministic ``sumo`` run writing FCD as CSV.

    The ``.csv`` extension makes SUMO write the FCD output as CSV (no XML to
    parse). One thread and a fixed ``--seed`` make the run reproducible;
    teleporting is off because a teleport would make a trajectory jump.
    """
    return [
        "-n", str(net_file), "-r", str(route_file),
        "--step-length", repr(step_length), "--begin", "0", "--end", repr(end_s),
        "--seed", str(seed), "--threads", "1", "--precision", "3",
        "--fcd-output", str(fcd_file), "--fcd-output.attributes", ",".join(attributes),
        "--device.fcd.begin", repr(record_from_s),
        "--time-to-teleport", "-1", "--collision.action", "warn",
        "--no-step-log", "true", "--no-warnings", "true", "--duration-log.disable", "true",
        *extra,
    ]  # fmt: skip
