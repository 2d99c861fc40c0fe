"""The canonical in-memory recording that every raw reader returns.

Readers (``trajpred.data.readers``) turn a dataset's own files into a
:class:`Recording`; preprocessing (``trajpred.data.preprocess``) only ever sees
this form, so simulated and real recordings go through the same code.

Coordinates stay in the recording's own frame (highD: image-aligned, y down;
rounD/inD: the recording's metric frame); frame normalisation happens in
preprocessing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

#: Canonical agent classes. Static features one-hot encode this order.
AGENT_CLASSES: tuple[str, ...] = ("car", "truck", "van", "motorcycle", "bicycle", "pedestrian")

#: Dataset class labels -> canonical class (lower-cased before lookup).
CLASS_ALIASES: dict[str, str] = {
    "car": "car",
    "truck": "truck",
    "bus": "truck",
    "truck_bus": "truck",
    "trailer": "truck",
    "van": "van",
    "motorcycle": "motorcycle",
    "motorbike": "motorcycle",
    "bicycle": "bicycle",
    "pedestrian": "pedestrian",
    "pedestrian/bicycle": "pedestrian",
}

#: Size given to pedestrians, whose files (INTERACTION, ETH/UCY) do not size them (m).
PEDESTRIAN_WIDTH = 0.5
PEDESTRIAN_LENGTH = 0.5

#: Columns of :attr:`Recording.tracks`, in order, with dtypes.
TRACK_COLUMNS: dict[str, str] = {
    "track": "int64",  # dense agent index 0..n_agents-1 (row of Recording.agents)
    "frame": "int64",  # frame number at the recording's frame rate
    "x": "float64",  # centre of the agent's bounding box, metres
    "y": "float64",
    "vx": "float64",  # m/s
    "vy": "float64",
    "ax": "float64",  # m/s^2
    "ay": "float64",
    "heading": "float64",  # radians, recording frame
    "lane": "int64",  # highD laneId, -1 where the source has none
}

#: Columns of :attr:`Recording.agents`, in order, with dtypes.
AGENT_COLUMNS: dict[str, str] = {
    "track_id": "object",  # the source's own id, as a string ("12", "P4")
    "cls": "object",  # one of AGENT_CLASSES
    "width": "float64",  # metres, across the direction of travel
    "length": "float64",  # metres, along the direction of travel
    "driving_direction": "int64",  # highD 1 (towards -x) / 2 (towards +x); 0 elsewhere
    # highD tracksMeta numLaneChanges (0 for other sources): preprocessing
    # picks lane-changing targets at a denser stride (DESIGN §2).
    "num_lane_changes": "int64",
}


@dataclass(frozen=True)
class Recording:
    """One recording in canonical form.

    Args:
        source: ``"highd"``, ``"round"``, ``"ind"``, ``"interaction"`` or ``"eth_ucy"``.
        name: recording name as in the file names (``"01"``, ``"DR_USA_Roundabout_FT/000"``).
        frame_rate: frames per second, as stated by the source (validated
            against the frame numbers / timestamps by the reader).
        location: location id (levelX ``locationId``; 0 where there is none).
        tracks: one row per (agent, frame) with :data:`TRACK_COLUMNS`, sorted
            by ``track`` then ``frame``; an agent's frames are consecutive
            (no gaps) from its first to its last frame.
        agents: one row per agent with :data:`AGENT_COLUMNS`; row ``i`` is
            agent ``track == i``.
        upper_lane_markings: highD only: y of the upper carriageway's lane
            markings (ascending), same frame as ``tracks``.
        lower_lane_markings: highD only: likewise for the lower carriageway.
        path: file the tracks were read from (for error messages).
        split: ``"train"``, ``"val"`` or ``"test"`` where the source fixes
            the split per file (ETH/UCY's leave-one-scene-out folders); None
            splits the recording by time (DESIGN §2).
    """

    source: str
    name: str
    frame_rate: float
    location: int
    tracks: pd.DataFrame
    agents: pd.DataFrame
    upper_lane_markings: np.ndarray | None = None
    lower_lane_markings: np.ndarray | None = None
    path: str = ""
    split: str | None = None

    @property
    def num_agents(self) -> int:
        return len(self.agents)
