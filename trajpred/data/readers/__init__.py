"""Raw dataset readers: dataset files -> canonical :class:`~trajpred.data.recording.Recording`.

Sources: ``"highd"``, ``"round"``, ``"ind"`` (levelXdata, :mod:`.levelx`) and
``"interaction"`` (:mod:`.interaction`) and ``"eth_ucy"`` (:mod:`.eth_ucy`, one
held-out scene folder). Every problem with the files raises a
one-line :class:`~trajpred.errors.DataError` naming file, column and line.

Typical use::

    for name in list_recordings("round", raw_dir, ids=[f"{i:02d}" for i in range(9, 24)]):
        rec = read_recording("round", raw_dir, name)
"""
from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from trajpred.data.recording import Recording
from trajpred.errors import DataError

from . import eth_ucy, interaction, levelx
from .levelx import LEVELX_SOURCES, read_recording_meta, read_tracks_meta

#: Valid ``source`` arguments.
SOURCES: tuple[str, ...] = (*LEVELX_SOURCES, "interaction", "eth_ucy")

#: File each source's recordings are discovered by (for messages).
_PATTERNS: dict[str, str] = {
    **{s: "XX_tracks.csv (with XX_tracksMeta.csv and XX_recordingMeta.csv)" for s in LEVELX_SOURCES},
    "interaction": "vehicle_tracks_XXX.csv (searched recursively)",
    "eth_ucy": "train/*.txt, val/*.txt and test/*.txt ('frame ped x y' rows)",
}

__all__ = [
    "SOURCES",
    "list_recordings",
    "read_recording",
    "read_recording_meta",
    "read_tracks_meta",
]


def _source(source: str) -> str:
    """Normalised source name; raise listing the valid ones."""
    key = str(source).strip().lower()
    if key not in SOURCES:
        raise DataError(f"unknown data source {source!r}; valid sources: {', '.join(SOURCES)}")
    return key


def list_recordings(source: str, raw_dir: str | Path, ids: Sequence[str] | None = None) -> list[str]:
    """Names of the recordings of ``source`` in ``raw_dir``.

    Args:
        source: one of :data:`SOURCES`.
        raw_dir: levelX: the folder holding ``XX_*.csv``; INTERACTION: a root
            searched recursively for ``vehicle_tracks_XXX.csv``.
        ids: keep only these. An id matches a name equal to it, a name with
            the same integer value when both are digits (``9`` or ``"9"``
            selects ``"09"``), or, for INTERACTION, every recording in folder
            ``id`` (``"DR_USA_Roundabout_FT"``).

    Returns:
        Sorted names: levelX ``"01"``; INTERACTION ``"<folder>/000"`` or ``"000"``;
        ETH/UCY ``"test/biwi_eth"``.

    Raises:
        DataError: unknown source; the folder missing; no recordings there; a
            requested id matching none (all such ids are listed).
    """
    key = _source(source)
    raw = Path(raw_dir)
    pattern = _PATTERNS[key]
    if not raw.is_dir():
        raise DataError(f"{key} raw data directory {raw} does not exist; expected a folder with {pattern}")
    discover = {"interaction": interaction.discover, "eth_ucy": eth_ucy.discover}.get(key, levelx.discover)
    names = discover(raw)
    if not names:
        raise DataError(f"no {key} recordings in {raw}: expected files named {pattern}")
    if ids is None:
        return names
    if isinstance(ids, (str, int)):  # a lone id, not a sequence of characters
        ids = [ids]
    chosen: set[str] = set()
    unmatched = []
    for wanted in ids:
        hits = [n for n in names if _matches(n, str(wanted).strip())]
        if not hits:
            unmatched.append(str(wanted))
        chosen.update(hits)
    if unmatched:
        raise DataError(
            f"{key} recording(s) {', '.join(unmatched)} not found in {raw} "
            f"(files named {pattern}); available: {', '.join(names)}"
        )
    return [n for n in names if n in chosen]


def _matches(name: str, wanted: str) -> bool:
    """Whether recording ``name`` is selected by id ``wanted`` (see :func:`list_recordings`)."""
    if name == wanted or name.startswith(wanted.rstrip("/") + "/"):
        return True
    return name.isdigit() and wanted.isdigit() and int(name) == int(wanted)


def read_recording(source: str, raw_dir: str | Path, name: str) -> Recording:
    """Read one recording into canonical form.

    Args:
        source: one of :data:`SOURCES`.
        raw_dir: the folder given to :func:`list_recordings`.
        name: a name :func:`list_recordings` returned.

    Returns:
        :class:`Recording` with ``tracks`` exactly ``TRACK_COLUMNS`` (sorted by
        track, frame; consecutive frames per track) and ``agents`` exactly
        ``AGENT_COLUMNS`` (row ``i`` = track ``i``).

    Raises:
        DataError: unknown source, missing or malformed files.
    """
    key = _source(source)
    if key == "interaction":
        return interaction.read_interaction_recording(raw_dir, name)
    if key == "eth_ucy":
        return eth_ucy.read_eth_ucy_recording(raw_dir, name)
    return levelx.read_levelx_recording(key, raw_dir, name)
