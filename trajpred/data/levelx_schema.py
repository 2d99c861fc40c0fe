"""The levelX file schemas (highD; rounD and inD, the "drone" datasets), in one place.

The column headers of the three CSV files of a recording ``XX``, in file
order, as the real datasets ship them. The reader checks them, the SUMO
writer of the default data writes them, the tests build files from them.
"""
from __future__ import annotations

#: File names of recording ``XX``.
TRACKS_FILE = "{name}_tracks.csv"
TRACKS_META_FILE = "{name}_tracksMeta.csv"
RECORDING_META_FILE = "{name}_recordingMeta.csv"

HIGHD_TRACKS: tuple[str, ...] = (
    "frame", "id", "x", "y", "width", "height", "xVelocity", "yVelocity", "xAcceleration",
    "yAcceleration", "frontSightDistance", "backSightDistance", "dhw", "thw", "ttc",
    "precedingXVelocity", "precedingId", "followingId", "leftPrecedingId", "leftAlongsideId",
    "leftFollowingId", "rightPrecedingId", "rightAlongsideId", "rightFollowingId", "laneId",
)  # fmt: skip
HIGHD_TRACKS_META: tuple[str, ...] = (
    "id", "width", "height", "initialFrame", "finalFrame", "numFrames", "class",
    "drivingDirection", "traveledDistance", "minXVelocity", "maxXVelocity", "meanXVelocity",
    "minDHW", "minTHW", "minTTC", "numLaneChanges",
)  # fmt: skip
HIGHD_RECORDING_META: tuple[str, ...] = (
    "id", "frameRate", "locationId", "speedLimit", "month", "weekDay", "startTime",
    "duration", "totalDrivenDistance", "totalDrivenTime", "numVehicles", "numCars",
    "numTrucks", "upperLaneMarkings", "lowerLaneMarkings",
)  # fmt: skip
#: The highD recordingMeta columns the reader needs (real files carry all of :data:`HIGHD_RECORDING_META`).
HIGHD_RECORDING_META_REQUIRED: tuple[str, ...] = (
    "id", "frameRate", "locationId", "duration", "upperLaneMarkings", "lowerLaneMarkings",
)  # fmt: skip
DRONE_TRACKS: tuple[str, ...] = (
    "recordingId", "trackId", "frame", "trackLifetime", "xCenter", "yCenter", "heading", "width",
    "length", "xVelocity", "yVelocity", "xAcceleration", "yAcceleration", "lonVelocity",
    "latVelocity", "lonAcceleration", "latAcceleration",
)  # fmt: skip
DRONE_TRACKS_META: tuple[str, ...] = (
    "recordingId", "trackId", "initialFrame", "finalFrame", "numFrames", "width", "length", "class",
)  # fmt: skip
DRONE_RECORDING_META: tuple[str, ...] = (
    "recordingId", "locationId", "frameRate", "speedLimit", "weekday", "startTime", "duration",
    "numTracks", "numVehicles", "numVRUs", "latLocation", "lonLocation", "xUtmOrigin",
    "yUtmOrigin", "orthoPxToMeter",
)  # fmt: skip
