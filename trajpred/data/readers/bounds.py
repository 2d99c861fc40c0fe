"""Physical bounds every reader enforces on what it reads (README, "Real data").

A value outside them is not a measurement of road users: a unit error, a
corrupt file or a placeholder. Left in, one track at 1e30 m wipes out float32
precision for its whole recording. Each bound is ``(low, high)``, inclusive.
"""
from __future__ import annotations

#: |x|, |y| in metres: recording frames span at most a few km.
POSITION_M = (-1e5, 1e5)
#: |vx|, |vy| in m/s (360 km/h).
SPEED_MPS = (-100.0, 100.0)
#: |ax|, |ay| in m/s^2 (5 g).
ACCELERATION_MPS2 = (-50.0, 50.0)
#: width, length in metres: positive, at most a long truck.
SIZE_M = (1e-3, 30.0)


def bounds(*, position=(), speed=(), acceleration=(), size=()) -> dict[str, tuple[float, float]]:
    """Column -> bound, for :func:`~trajpred.data.readers.csvio.read_table`'s ``bounds``."""
    out: dict[str, tuple[float, float]] = {}
    for columns, bound in ((position, POSITION_M), (speed, SPEED_MPS), (acceleration, ACCELERATION_MPS2),
                           (size, SIZE_M)):
        out.update({c: bound for c in columns})
    return out
