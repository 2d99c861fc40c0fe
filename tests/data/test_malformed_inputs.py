"""Malformed inputs through the real CLI, across highD, rounD, inD, INTERACTION and ETH/UCY.

Each case breaks one thing in a valid recording and runs ``python run.py`` on
it. Three things must hold: exit status 2 with one ``error:`` line on stderr
that names the file (or setting) and what was expected; no traceback; nothing
in the cache that a later run would trust. Then the input is repaired and the
same cache must give the dataset a clean build gives.

The runs are started together, two at a time, by one module fixture; each
case's assertions are its own test. They run as forked children of one
interpreter that imported the project once (``support.forked_cli``); the
one-line errors of truly fresh interpreters are checked in
``tests/framework/test_run.py``.
"""
from __future__ import annotations

import shutil
import subprocess
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from support.forked_cli import run_many
from support.synthetic import (
    write_eth_ucy_scene,
    write_highd_recording,
    write_interaction_recording,
    write_round_recording,
)

REPO = Path(__file__).resolve().parents[2]

WRITERS: dict[str, Callable[[Path], object]] = {
    "highd": lambda raw: write_highd_recording(raw, name="01"),
    "round": lambda raw: write_round_recording(raw, name="00", n_frames=1500),
    "ind": lambda raw: write_round_recording(raw, name="00", n_frames=1500, seed=3),
    "interaction": lambda raw: write_interaction_recording(raw, stem="000"),
    "eth_ucy": lambda raw: write_eth_ucy_scene(raw / "toy"),
}


def data_overrides(source: str, raw: Path, cache: Path) -> list[str]:
    out = [f"data={source}", f"data.raw_dir={raw}", "data.recordings=null", "data.preprocess_workers=1",
           f"cache_dir={cache}"]
    return out + (["data.scene=toy"] if source == "eth_ucy" else [])


# ---------------------------------------------------------------- file edits


def _lines(path: Path) -> list[str]:
    return path.read_text().splitlines()


def _write(path: Path, lines: list[str]) -> None:
    path.write_text("\n".join(lines) + "\n")


def cell(name: str, line: int, column: str | int, value: str) -> Callable[[Path], None]:
    """Set one field: ``column`` by header name (CSV) or index (ETH/UCY), at 1-based file ``line``."""
    def edit(raw: Path) -> None:
        path = raw / name
        lines = _lines(path)
        sep = "\t" if path.suffix == ".txt" else ","
        index = column if isinstance(column, int) else lines[0].split(sep).index(column)
        fields = lines[line - 1].split(sep)
        fields[index] = value
        lines[line - 1] = sep.join(fields)
        _write(path, lines)
    return edit


def column_map(name: str, column: str, fn: Callable[[float], float]) -> Callable[[Path], None]:
    """Apply ``fn`` to every value of a CSV column."""
    def edit(raw: Path) -> None:
        path = raw / name
        lines = _lines(path)
        index = lines[0].split(",").index(column)
        for i in range(1, len(lines)):
            fields = lines[i].split(",")
            fields[index] = f"{fn(float(fields[index])):g}"
            lines[i] = ",".join(fields)
        _write(path, lines)
    return edit


def drop_column(name: str, column: str) -> Callable[[Path], None]:
    def edit(raw: Path) -> None:
        path = raw / name
        rows = [line.split(",") for line in _lines(path)]
        index = rows[0].index(column)
        _write(path, [",".join(r[:index] + r[index + 1:]) for r in rows])
    return edit


def rename_column(name: str, old: str, new: str) -> Callable[[Path], None]:
    def edit(raw: Path) -> None:
        path = raw / name
        lines = _lines(path)
        lines[0] = ",".join(new if c == old else c for c in lines[0].split(","))
        _write(path, lines)
    return edit


def lines_edit(name: str, fn: Callable[[list[str]], list[str]]) -> Callable[[Path], None]:
    def edit(raw: Path) -> None:
        _write(raw / name, fn(_lines(raw / name)))
    return edit


def remove(name: str) -> Callable[[Path], None]:
    return lambda raw: (raw / name).unlink()


def non_utf8(name: str, line: int = 3) -> Callable[[Path], None]:
    def edit(raw: Path) -> None:
        path = raw / name
        data = path.read_bytes().split(b"\n")
        data[line - 1] = data[line - 1] + b"\xff\xfe"
        path.write_bytes(b"\n".join(data))
    return edit


def both(*edits: Callable[[Path], None]) -> Callable[[Path], None]:
    def edit(raw: Path) -> None:
        for e in edits:
            e(raw)
    return edit


HD_T, HD_TM, HD_RM = "01_tracks.csv", "01_tracksMeta.csv", "01_recordingMeta.csv"
DR_T, DR_TM, DR_RM = "00_tracks.csv", "00_tracksMeta.csv", "00_recordingMeta.csv"
IX = "vehicle_tracks_000.csv"
ETH = "toy/test/test.txt"


@dataclass(frozen=True)
class Case:
    id: str
    source: str
    edit: Callable[[Path], None] = field(repr=False)
    expect: tuple[str, ...]  # substrings of the one error line
    overrides: tuple[str, ...] = ()


def _halve_duration(lines: list[str]) -> list[str]:
    header = lines[0].split(",")
    fields = lines[1].split(",")
    i = header.index("duration")
    fields[i] = f"{float(fields[i]) / 2:g}"
    return [lines[0], ",".join(fields)]


def _delete_line(k: int) -> Callable[[list[str]], list[str]]:
    return lambda lines: lines[: k - 1] + lines[k:]


def _duplicate_line(k: int) -> Callable[[list[str]], list[str]]:
    return lambda lines: lines[:k] + [lines[k - 1]] + lines[k:]


CASES = [
    # ---- highD
    Case("highd-missing-tracksMeta", "highd", remove(HD_TM), ("missing file 01_tracksMeta.csv",)),
    Case("highd-missing-column", "highd", drop_column(HD_T, "xVelocity"), (HD_T, "xVelocity")),
    Case("highd-not-a-number", "highd", cell(HD_T, 5, "x", "abc"), (HD_T, "column 'x', line 5", "'abc'")),
    Case("highd-infinite", "highd", cell(HD_T, 5, "y", "inf"), (HD_T, "column 'y', line 5")),
    Case("highd-position-beyond-bounds", "highd", cell(HD_T, 5, "x", "1e30"), (HD_T, "column 'x', line 5")),
    Case("highd-speed-beyond-bounds", "highd", cell(HD_T, 6, "xVelocity", "500"),
         (HD_T, "column 'xVelocity', line 6")),
    Case("highd-zero-size", "highd", cell(HD_TM, 2, "height", "0"), (HD_TM, "column 'height', line 2")),
    Case("highd-frame-rate-against-motion", "highd",
         both(cell(HD_RM, 2, "frameRate", "50"), lines_edit(HD_RM, _halve_duration)), (HD_RM, "50 Hz", "25 Hz")),
    Case("highd-lane-markings", "highd", cell(HD_RM, 2, "upperLaneMarkings", "1.0;x"),
         (HD_RM, "upperLaneMarkings")),
    Case("highd-driving-direction", "highd", cell(HD_TM, 3, "drivingDirection", "3"),
         (HD_TM, "column 'drivingDirection', line 3", "expected 1 or 2")),
    Case("highd-unknown-track-id", "highd", cell(HD_T, 2, "id", "999"), (HD_T, "999", "not listed")),
    Case("highd-numFrames-disagree", "highd", cell(HD_TM, 2, "numFrames", "7"), (HD_TM, "numFrames")),
    Case("highd-non-utf8", "highd", non_utf8(HD_T), (HD_T, "UTF-8")),
    # ---- rounD
    Case("round-missing-recordingMeta", "round", remove(DR_RM), ("missing file 00_recordingMeta.csv",)),
    Case("round-not-a-number", "round", cell(DR_T, 6, "xCenter", "abc"), (DR_T, "column 'xCenter', line 6")),
    Case("round-nan", "round", cell(DR_T, 7, "heading", "nan"), (DR_T, "column 'heading', line 7")),
    Case("round-position-beyond-bounds", "round", cell(DR_T, 8, "yCenter", "-1e30"),
         (DR_T, "column 'yCenter', line 8")),
    Case("round-acceleration-beyond-bounds", "round", cell(DR_T, 9, "xAcceleration", "1e4"),
         (DR_T, "column 'xAcceleration', line 9")),
    Case("round-frame-rate-against-motion", "round",
         both(cell(DR_RM, 2, "frameRate", "50"), lines_edit(DR_RM, _halve_duration)), (DR_RM, "50 Hz", "25 Hz")),
    Case("round-frame-rate-zero", "round", cell(DR_RM, 2, "frameRate", "0"), (DR_RM, "frameRate", "> 0")),
    Case("round-duration-disagrees", "round", cell(DR_RM, 2, "duration", "9999"), (DR_RM, "duration")),
    Case("round-unknown-class", "round", cell(DR_TM, 2, "class", "spaceship"), (DR_TM, "'spaceship'")),
    Case("round-negative-width", "round", cell(DR_TM, 3, "width", "-1"), (DR_TM, "column 'width', line 3")),
    Case("round-frame-gap", "round", lines_edit(DR_T, _delete_line(10)), (DR_T, "line")),
    Case("round-duplicate-row", "round", lines_edit(DR_T, _duplicate_line(10)), (DR_T, "appears twice (lines 10 and 11)")),
    Case("round-header-only", "round", lines_edit(DR_T, lambda lines: lines[:1]), (DR_T, "no data rows")),
    Case("round-short-row", "round", lines_edit(DR_T, lambda lines: lines[:4] + ["0,1,2"] + lines[5:]),
         (DR_T, "line 5")),
    Case("round-renamed-column", "round", rename_column(DR_T, "xCenter", "xCentre"), (DR_T, "xCenter")),
    Case("round-non-utf8-meta", "round", non_utf8(DR_TM, 2), (DR_TM, "UTF-8")),
    # ---- inD
    Case("ind-not-a-number", "ind", cell(DR_T, 4, "yVelocity", "fast"), (DR_T, "column 'yVelocity', line 4")),
    Case("ind-frame-rate-against-motion", "ind",
         both(cell(DR_RM, 2, "frameRate", "50"), lines_edit(DR_RM, _halve_duration)), (DR_RM, "50 Hz", "25 Hz")),
    Case("ind-no-recordings", "ind", both(remove(DR_T), remove(DR_TM), remove(DR_RM)), ("no ", "recordings")),
    Case("ind-zero-length", "ind", cell(DR_TM, 2, "length", "0"), (DR_TM, "column 'length', line 2")),
    # ---- INTERACTION
    Case("interaction-not-a-number", "interaction", cell(IX, 5, "x", "abc"), (IX, "column 'x', line 5")),
    Case("interaction-unknown-agent-type", "interaction", cell(IX, 3, "agent_type", "ufo"), (IX, "'ufo'")),
    Case("interaction-timestamp-off-grid", "interaction", cell(IX, 6, "timestamp_ms", "123457"),
         (IX, "timestamp_ms")),
    Case("interaction-timestamps-doubled", "interaction", column_map(IX, "timestamp_ms", lambda t: 2 * t),
         (IX, "5 Hz", "10 Hz")),
    Case("interaction-duplicate-row", "interaction", lines_edit(IX, _duplicate_line(8)), (IX, "line")),
    Case("interaction-frame-gap", "interaction", lines_edit(IX, _delete_line(8)), (IX, "line")),
    Case("interaction-zero-length", "interaction", cell(IX, 4, "length", "0"), (IX, "column 'length', line 4")),
    Case("interaction-speed-beyond-bounds", "interaction", cell(IX, 4, "vx", "1000"), (IX, "column 'vx', line 4")),
    Case("interaction-missing-column", "interaction", drop_column(IX, "psi_rad"), (IX, "psi_rad")),
    Case("interaction-no-vehicle-file", "interaction", remove(IX), ("no ", "recordings")),
    # ---- ETH/UCY
    Case("eth-field-count", "eth_ucy", lines_edit(ETH, lambda lines: lines[:2] + ["10\t1.0\t0.5"] + lines[2:]),
         ("test.txt", "line 3")),
    Case("eth-not-a-number", "eth_ucy", cell(ETH, 4, 2, "abc"), ("test.txt", "line 4", "'abc'")),
    Case("eth-fractional-frame", "eth_ucy", cell(ETH, 4, 0, "10.5"), ("test.txt", "line 4")),
    Case("eth-duplicate-row", "eth_ucy", lines_edit(ETH, _duplicate_line(5)), ("test.txt", "line")),
    Case("eth-off-grid-frame", "eth_ucy", cell(ETH, 4, 0, "3"), ("test.txt", "frame")),
    Case("eth-non-utf8", "eth_ucy", non_utf8(ETH), ("test.txt", "UTF-8")),
    Case("eth-position-beyond-bounds", "eth_ucy", cell(ETH, 6, 3, "1e30"), ("test.txt", "line 6")),
    Case("eth-empty-file", "eth_ucy", lines_edit(ETH, lambda lines: [""]), ("test.txt", "no data rows")),
    # ---- settings
    Case("eth-unknown-scene", "eth_ucy", lambda raw: None, ("data.scene=nope", "toy"), ("data.scene=nope",)),
    Case("raw-dir-missing", "round", lambda raw: shutil.rmtree(raw), ("data.raw_dir=", "no such directory")),
]


@dataclass
class Outcome:
    raw: Path
    cache: Path
    proc: subprocess.CompletedProcess


def _prepare_case(case: Case, root: Path) -> list[str]:
    """Write the case's broken input under ``root``; the ``run.py`` arguments that read it."""
    raw, cache = root / "raw", root / "cache"
    WRITERS[case.source](raw)
    case.edit(raw)
    return [*data_overrides(case.source, raw, cache), "model=cv", "preset=tiny", "threads=1",
            f"hydra.run.dir={root / 'run'}", *case.overrides]


@pytest.fixture(scope="module")
def outcomes(request, tmp_path_factory) -> dict[str, Outcome]:
    """Run the cases this session selected."""
    selected = {item.callspec.params["case"].id for item in request.session.items
                if hasattr(item, "callspec") and isinstance(item.callspec.params.get("case"), Case)}
    cases = [case for case in CASES if case.id in selected]
    roots = {case.id: tmp_path_factory.mktemp(case.id) for case in cases}
    commands = [_prepare_case(case, roots[case.id]) for case in cases]
    # one interpreter imports the project, each case is a forked `run.py` (two at a time: 2 cores)
    procs = run_many(commands, jobs=2)
    return {case.id: Outcome(roots[case.id] / "raw", roots[case.id] / "cache", proc) for case, proc in zip(cases, procs)}


def _build(source: str, raw: Path, cache: Path) -> dict:
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=[*data_overrides(source, raw, cache), "model=cv"])
    return instantiate(cfg.data).prepare_data()


@pytest.fixture(scope="module")
def clean_builds(tmp_path_factory) -> dict[str, dict]:
    """The manifest a clean build of each source's valid input gives."""
    out = {}
    for source, write in WRITERS.items():
        root = tmp_path_factory.mktemp(f"clean-{source}")
        write(root / "raw")
        out[source] = _build(source, root / "raw", root / "cache")
    return out


def test_there_are_at_least_40_cases_over_all_five_sources_in_the_fast_suite():
    assert len({c.id for c in CASES}) == len(CASES) >= 40 and {c.source for c in CASES} == set(WRITERS)


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id) for c in CASES])
def test_malformed_input_is_one_line_exit_2_and_nothing_trusted(case: Case, outcomes, clean_builds):
    result = outcomes[case.id]
    proc = result.proc
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout, proc.stderr[-3000:]
    assert proc.returncode == 2, proc.stderr[-3000:]
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    for part in case.expect:
        assert part in lines[0], f"{part!r} not in {lines[0]!r}"
    processed = result.cache / "processed"
    assert not list(processed.rglob("manifest.json")) and not list(processed.rglob("*.pt"))
    # Repaired: the same cache gives exactly what a clean build gives.
    shutil.rmtree(result.raw, ignore_errors=True)
    WRITERS[case.source](result.raw)
    manifest = _build(case.source, result.raw, result.cache)
    clean = clean_builds[case.source]
    assert manifest["counts"] == clean["counts"] and manifest["checksums"] == clean["checksums"]
