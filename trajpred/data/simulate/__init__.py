"""The embedded default data: SUMO-simulated recordings in highD / rounD schemas.

``simulate_recordings("highway" | "roundabout", out_dir, num_recordings=...,
duration_s=..., seed=...)`` writes levelX files that the real-data readers and
the preprocessing consume unchanged; ``default_params(scene)`` gives the
default dataset's arguments. Needs the ``eclipse-sumo`` wheel (``sumo`` and
``netconvert`` binaries).
"""
from trajpred.data.simulate.api import GENERATOR_VERSION, MANIFEST_NAME, default_params, simulate_recordings
from trajpred.data.simulate.highway import HIGHWAY_DEFAULTS
from trajpred.data.simulate.roundabout import ROUNDABOUT_DEFAULTS, SCENE_CENTRE
from trajpred.data.simulate.sumo_tools import SimulationError

__all__ = [
    "GENERATOR_VERSION",
    "HIGHWAY_DEFAULTS",
    "MANIFEST_NAME",
    "ROUNDABOUT_DEFAULTS",
    "SCENE_CENTRE",
    "SimulationError",
    "default_params",
    "simulate_recordings",
]
