"""Registry sweeps: restart runs only missing/failed rows; the whole table2 sweep end to end (slow)."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from support.synthetic import write_round_recording
from trajpred.report.paper import TABLE2_ROWS
from trajpred.sweep import experiments, sweep_command

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def raw(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("raw_sweep")
    write_round_recording(path, name="00", seed=0)
    write_round_recording(path, name="01", seed=1)
    return path


def sweep(out: Path, raw: Path, cache: Path, *extra: str) -> subprocess.CompletedProcess:
    args = [sys.executable, "-m", "trajpred.sweep", "table2", "--datasets", "round", "--seeds", "0",
            "--preset", "tiny", "--out", str(out), "--jobs", "1",
            f"data.raw_dir={raw}", "data.recordings=null", "data.stride=25", f"cache_dir={cache}",
            "encoder.hidden=16", "data.preprocess_workers=1", *extra]
    return subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=1200)


def test_the_sweep_finds_the_finished_runs_whose_settings_changed(tmp_path):
    # The sweep's own check (the end-to-end run below is slow): a finished run's config.yaml as the sweep
    # composes it is up to date; the same run asked with another setting, or a config that does not compose, is not.
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from trajpred.sweep import stale_runs

    rows = experiments("table1")
    extra = ["data.stride=25"]
    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        for row in ("cv", "ca"):
            cfg = compose("train", overrides=[f"experiment={rows[row]}", "data=round", "seed=0", "preset=tiny", *extra])
            run_dir = tmp_path / "round" / row / "seed0"
            run_dir.mkdir(parents=True)
            OmegaConf.save(cfg, run_dir / "config.yaml")
    finished = [("round", "cv", 0), ("round", "ca", 0)]
    assert stale_runs(finished, rows=rows, out=tmp_path, preset="tiny", extra=extra) == set()
    assert stale_runs(finished, rows=rows, out=tmp_path, preset="tiny",
                      extra=[*extra, "system.miss_threshold=1.0"]) == set(finished)
    assert stale_runs(finished[:1], rows=rows, out=tmp_path, preset="quick", extra=extra) == set(finished[:1])
    assert stale_runs(finished[:1], rows=rows, out=tmp_path, preset="tiny", extra=["no_such_key=1"]) == set(finished[:1])


@pytest.mark.slow
def test_a_finished_sweep_trains_again_only_the_runs_whose_settings_changed(raw, tmp_path):
    out = tmp_path / "t1"
    args = [sys.executable, "-m", "trajpred.sweep", "table1", "--rows", "cv,ca", "--datasets", "round", "--seeds", "0",
            "--preset", "tiny", "--out", str(out), "--jobs", "1", f"data.raw_dir={raw}", "data.recordings=null",
            "data.stride=25", f"cache_dir={tmp_path / 'cache'}", "data.preprocess_workers=1"]
    first = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert first.returncode == 0 and "0 runs finished, 2 to run" in first.stdout, first.stderr[-2000:]
    stamp = {row: (out / "round" / row / "seed0" / "metrics.json").stat().st_mtime_ns for row in ("cv", "ca")}
    same = subprocess.run(args, cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "2 runs finished, 0 to run" in same.stdout, same.stdout[-2000:]
    other = subprocess.run([*args, "system.miss_threshold=1.0"], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert other.returncode == 0, other.stderr[-2000:]
    assert "0 runs finished, 2 to run (2 of them finished earlier under other settings)" in other.stdout
    assert all((out / "round" / row / "seed0" / "metrics.json").stat().st_mtime_ns != stamp[row] for row in stamp)
    for row in stamp:  # nothing lost: each earlier run, its own .hydra/ included, moved aside before its job started
        (aside,) = (out / "round" / row).glob("seed0.superseded-*")
        assert (aside / "metrics.json").stat().st_mtime_ns == stamp[row]
        assert "system.miss_threshold" not in (aside / ".hydra" / "overrides.yaml").read_text()
        assert "system.miss_threshold=1.0" in (out / "round" / row / "seed0" / ".hydra" / "overrides.yaml").read_text()
    again = subprocess.run([*args, "system.miss_threshold=1.0"], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert "2 runs finished, 0 to run" in again.stdout, again.stdout[-2000:]  # the superseded copies count for nothing


def test_registry_has_every_table2_row_and_table1_rows_with_configs():
    assert experiments("table2") == {row: row for row in TABLE2_ROWS}
    assert {"cv", "ca", "proposed"} <= set(experiments("table1"))


def test_sweep_command_is_one_multirun_into_fixed_subdirs(tmp_path):
    cmd = sweep_command(table="table2", datasets=["a", "b"], seeds=[0, 1], preset="quick", out=tmp_path, jobs=2,
                        extra=["trainer=gpu"])
    assert "--multirun" in cmd and "experiment=H1,H2,H3,H4,H5,H6,H7,H8" in cmd and "data=a,b" in cmd
    assert "seed=0,1" in cmd and "skip_if_done=true" in cmd and "hydra/launcher=joblib" in cmd
    assert "hydra.sweep.subdir=${data.name}/${row}/seed${seed}" in cmd and cmd[-1] == "trainer=gpu"


def test_restart_runs_only_missing_and_failed_rows(raw, tmp_path):
    out = tmp_path / "t2"
    stamps = {}
    for row in TABLE2_ROWS:
        if row in ("H3", "H5"):
            continue  # H3 missing
        d = out / "round" / row / "seed0"
        d.mkdir(parents=True)
        status = "failed" if row == "H4" else "ok"
        record = {"status": status, "error": "boom" if status == "failed" else None, "table": "table2", "row": row,
                  "label": row, "model": "proposed", "seed": 0, "scored": "all",
                  "choices": {"data": "round", **TABLE2_ROWS[row]},
                  "metrics": {"round": {"ADE": 1.0, "FDE": 2.0, "MR": 0.5, "APDE": 0.9, "ANLL": 3.0, "FNLL": 4.0}}}
        (d / "metrics.json").write_text(json.dumps(record))
        stamps[row] = (d / "metrics.json").stat().st_mtime_ns
    proc = sweep(out, raw, tmp_path / "cache")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "5 runs finished, 3 to run" in proc.stdout
    for row, stamp in stamps.items():
        path = out / "round" / row / "seed0" / "metrics.json"
        if row == "H4":
            assert json.loads(path.read_text())["status"] == "ok"  # the failed row was rerun
        else:
            assert path.stat().st_mtime_ns == stamp  # finished rows untouched
    for row in ("H3", "H5"):
        assert json.loads((out / "round" / row / "seed0" / "metrics.json").read_text())["status"] == "ok"
    table = (out / "table2.md").read_text()
    for row in TABLE2_ROWS:
        assert f"| {row} |" in table
    assert (out / "table2.tex").exists() and (out / "table2.csv").exists()


@pytest.mark.slow
def test_whole_table2_sweep_end_to_end(raw, tmp_path):
    out = tmp_path / "t2"
    proc = sweep(out, raw, tmp_path / "cache")
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "0 runs finished, 8 to run" in proc.stdout
    records = [json.loads(p.read_text()) for p in out.glob("round/H*/seed0/metrics.json")]
    assert len(records) == 8 and all(r["status"] == "ok" for r in records)
    csv = (out / "table2.csv").read_text()
    assert all(row in csv for row in TABLE2_ROWS)
    again = sweep(out, raw, tmp_path / "cache")
    assert "8 runs finished, 0 to run" in again.stdout


@pytest.mark.parametrize("argv, named", [
    (["study", "--datasets", "sim_highway,bogus"], "--datasets: unknown bogus; valid: eth_ucy, highd"),
    (["ethucy", "--scenes", "eth,mars"], "--scenes: unknown mars; valid: eth, hotel, univ, zara1, zara2"),
    (["study", "--seeds", "0,a"], "--seeds '0,a': expected integers from 0 to"),
    (["study", "--seeds", "-1"], "--seeds '-1': expected integers from 0 to 4294967295"),
    (["study", "--seeds", "4294967296"], "--seeds '4294967296': expected integers from 0 to 4294967295"),
    (["study", "--rows", "s99"], "--rows: unknown row(s) s99"),
    (["table1", "--rows", ","], "--rows ',': no row given; valid: ca, cv, seq2seq"),
    (["table1", "--rows", ""], "--rows '': no row given"),  # else every row would run
    (["table1", "--datasets", ","], "--datasets: none given"),  # else Hydra's default dataset would run
    (["ethucy", "--scenes", ","], "--scenes: none given"),
    (["ethucy", "--scenes", ""], "--scenes: none given"),  # else all five would run
    (["table2", "--preset", "fast"], "--preset: unknown fast; valid: paper, quick, sweep, tiny"),
    (["table2", "--jobs", "0"], "--jobs 0: expected a positive integer"),
])
def test_bad_sweep_arguments_stop_before_any_job(argv, named, tmp_path, capsys):
    from trajpred.sweep import main

    with pytest.raises(SystemExit) as stop:
        main([*argv, "--out", str(tmp_path / "out")])
    assert stop.value.code == 2
    assert named in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing was started or written


def test_an_out_that_is_a_file_stops_before_any_job(tmp_path, capsys):
    from trajpred.sweep import main

    out = tmp_path / "out"
    out.write_text("keep me")
    with pytest.raises(SystemExit) as stop:
        main(["table2", "--out", str(out)])
    assert stop.value.code == 2
    assert f"--out {out}: exists and is not a directory" in capsys.readouterr().err
    assert out.read_text() == "keep me"


def test_the_sweep_exits_1_naming_each_asked_run_without_an_ok_record(tmp_path, capsys):
    # A failed job lets the multirun go on and exit 0; the sweep's own status must still tell a script.
    # The ETH/UCY layout too: a failed scene run's record names only data=eth_ucy, not its scene.
    from trajpred.sweep import unfinished_exit

    def record(dataset: str, row: str, seed: int, status: str, data: str) -> None:
        d = tmp_path / dataset / row / f"seed{seed}"
        d.mkdir(parents=True)
        (d / "metrics.json").write_text(json.dumps({
            "status": status, "error": None if status == "ok" else f"boom {row}", "table": "table1", "row": row,
            "label": row, "model": row, "seed": seed, "scored": "all", "choices": {"data": data},
            "metrics": {dataset: {"ADE": 1.0}} if status == "ok" else {}}))

    record("eth_ucy_eth", "cv", 0, "ok", "eth_ucy")
    record("eth_ucy_eth", "cv", 1, "failed", "eth_ucy")
    record("eth_ucy_hotel", "seq2seq", 0, "failed", "eth_ucy")
    wanted = [("eth_ucy_eth", "cv", 0), ("eth_ucy_eth", "cv", 1), ("eth_ucy_hotel", "seq2seq", 0),
              ("eth_ucy_univ", "cv", 0)]
    assert unfinished_exit(tmp_path, wanted) == 1
    err = capsys.readouterr().err
    assert "3 of 4 runs did not finish" in err
    assert f"  failed: {tmp_path / 'eth_ucy_eth' / 'cv' / 'seed1'}: boom cv\n" in err
    assert f"  failed: {tmp_path / 'eth_ucy_hotel' / 'seq2seq' / 'seed0'}: boom seq2seq\n" in err
    assert f"  no record: {tmp_path / 'eth_ucy_univ' / 'cv' / 'seed0'} (the job never started" in err
    assert str(tmp_path / "eth_ucy_eth" / "cv" / "seed0") not in err  # the ok run is not named
    assert unfinished_exit(tmp_path, wanted[:1]) == 0
    assert unfinished_exit(tmp_path, []) == 0
    assert unfinished_exit(tmp_path / "absent", wanted[:1]) == 1