"""Faults: a killed build leaves nothing a rerun trips on, workers die with their parent, one writer per folder."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from support.synthetic import write_round_recordings
from trajpred.data.datamodule import TrajectoryDataModule
from trajpred.errors import TrajpredError
from trajpred.ownership import exclusive, owned_name, owner_is_gone, owner_of

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not Path("/proc").is_dir(), reason="reads process states from /proc")


def alive(pid: int) -> bool:
    """Running or sleeping; a zombie or a vanished pid is dead."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


def wait_for(predicate, timeout: float = 60.0, proc: subprocess.Popen | None = None) -> bool:
    """Poll ``predicate`` until true, the timeout, or ``proc`` exiting early."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if proc is not None and proc.poll() is not None:
            return predicate()
        time.sleep(0.1)
    return False


def dm_kwargs(raw: Path, cache: Path) -> dict:
    return dict(name="round", source="round", raw_dir=str(raw), cache_dir=str(cache), obs_len=15, pred_len=25,
                radius=50.0, stride=25, batch_size=8, preprocess_workers=1)


@pytest.fixture
def raw(tmp_path: Path) -> Path:
    return write_round_recordings(tmp_path / "raw", n_frames=1500)


def test_owned_names_round_trip_and_a_dead_owner_is_known():
    name = owned_name(".stem.tmp")
    assert owner_of(name, ".stem.tmp") == (os.getpid(), name.split("@", 1)[1])
    assert owner_of(name, ".other") is None and owner_of(".stem.tmp_x@h", ".stem.tmp") is None
    assert not owner_is_gone(os.getpid(), name.split("@", 1)[1])
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    assert owner_is_gone(dead.pid, name.split("@", 1)[1])
    assert not owner_is_gone(dead.pid, "another-host")  # another machine's process: unknown, never removed


def test_kill_during_the_shard_write_then_a_rerun_cleans_up_and_builds(raw, tmp_path, capsys):
    """kill -9 after the first shard is written: the temp folder stays; the next build removes it."""
    written = tmp_path / "first_shard_written"
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(REPO / 'tests')!r})
        import torch
        from trajpred.data.datamodule import TrajectoryDataModule

        real_save = torch.save

        def save_then_hang(obj, path):
            real_save(obj, path)
            open({str(written)!r}, "w").close()
            time.sleep(600)

        torch.save = save_then_hang
        TrajectoryDataModule(**{dm_kwargs(raw, tmp_path / 'cache')!r}).prepare_data()
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=REPO)
    try:
        assert wait_for(written.exists, proc=proc), "the build never wrote a shard"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    dm = TrajectoryDataModule(**dm_kwargs(raw, tmp_path / "cache"))
    debris = [p for p in dm.processed_dir.parent.iterdir() if p.name.startswith(".") and p.suffix != ".lock"]
    assert [owner_of(p.name, f".{dm.processed_dir.name}.tmp") for p in debris] \
        == [(proc.pid, socket.gethostname())]  # the killed build's folder, tagged with its pid
    assert not dm.processed_dir.exists()  # nothing a later run would trust
    capsys.readouterr()
    manifest = dm.prepare_data()
    out = capsys.readouterr().out
    assert f"removed the temporary folder of a killed build (process {proc.pid})" in out
    assert [p.name for p in dm.processed_dir.parent.iterdir() if p.name.startswith(".") and p.suffix != ".lock"] == []
    assert manifest["counts"]["train"] > 0


def test_a_live_builds_temp_folder_is_left_alone(raw, tmp_path):
    dm = TrajectoryDataModule(**dm_kwargs(raw, tmp_path / "cache"))
    live = dm.processed_dir.parent / f".{dm.processed_dir.name}.tmp_1@another-host"
    live.mkdir(parents=True)
    dm.prepare_data()
    assert live.is_dir()


def test_preprocessing_workers_exit_when_the_parent_is_killed(raw, tmp_path):
    pids = tmp_path / "pids"
    pids.mkdir()
    script = textwrap.dedent(f"""
        import functools, os, time
        from pathlib import Path
        from trajpred.data.protocol import Protocol
        from trajpred.data.shards import build_dataset

        def slow_read(name):
            (Path({str(pids)!r}) / str(os.getpid())).touch()
            time.sleep(600)

        build_dataset(read=slow_read, recordings=["00", "01"], raw_dir=Path({str(raw)!r}),
                      protocol=Protocol(source="round", obs_len=15), out_dir=Path({str(tmp_path / 'out' / 'x')!r}),
                      workers=2)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], cwd=REPO)
    try:
        assert wait_for(lambda: len(list(pids.iterdir())) == 2, proc=proc), "the workers never started"
        workers = [int(p.name) for p in pids.iterdir()]
        assert all(alive(pid) for pid in workers)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert wait_for(lambda: not any(alive(pid) for pid in workers), timeout=10), "orphaned workers kept running"


def test_a_held_lock_refuses_with_its_holder_and_a_dead_holder_never_blocks(tmp_path):
    lock = tmp_path / "x.lock"
    with exclusive(lock, busy="busy"):
        holder = subprocess.run(
            [sys.executable, "-c", "from pathlib import Path; from trajpred.ownership import exclusive\n"
             f"with exclusive(Path({str(lock)!r}), busy='folder busy'): pass"],
            cwd=REPO, capture_output=True, text=True)
        assert holder.returncode != 0 and f"folder busy (held by pid {os.getpid()}" in holder.stderr
    killed = subprocess.Popen([sys.executable, "-c", "import time; from pathlib import Path; "
                               "from trajpred.ownership import exclusive\n"
                               f"with exclusive(Path({str(lock)!r}), busy='b'):\n  print('in', flush=True); time.sleep(600)"],
                              cwd=REPO, stdout=subprocess.PIPE, text=True)
    assert killed.stdout.readline().strip() == "in"
    with pytest.raises(TrajpredError, match="held by pid"):
        with exclusive(lock, busy="b"):
            pass
    killed.kill()
    killed.wait()
    with exclusive(lock, busy="b"):  # the kernel dropped the dead holder's lock
        pass


def test_a_second_sweep_into_the_same_out_refuses_in_one_line(tmp_path):
    out = tmp_path / "sweep"
    with exclusive(out / ".sweep.lock", busy="held by the test"):
        proc = subprocess.run([sys.executable, "-m", "trajpred.sweep", "table2", "--datasets", "round", "--seeds", "0",
                               "--preset", "tiny", "--out", str(out), "--jobs", "1", "data.raw_dir=/nowhere"],
                              cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    (line,) = proc.stderr.strip().splitlines()
    assert line.startswith(f"error: --out {out}: another sweep is writing there") and "Traceback" not in proc.stderr
    assert not list(out.rglob("metrics.json"))  # it started no job


def test_a_second_run_into_a_busy_run_directory_refuses_and_keeps_the_record(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    record = json.dumps({"status": "running", "pid": os.getpid()})
    (run_dir / "metrics.json").write_text(record)
    with exclusive(run_dir / ".run.lock", busy="held by the test"):
        proc = subprocess.run([sys.executable, str(REPO / "run.py"), "model=cv", "preset=tiny", "data=round",
                               "data.raw_dir=/nowhere", f"hydra.run.dir={run_dir}"],
                              cwd=REPO, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr[-2000:]
    (line,) = proc.stderr.strip().splitlines()
    assert "another process is running this configuration here" in line and "Traceback" not in proc.stderr
    assert (run_dir / "metrics.json").read_text() == record
