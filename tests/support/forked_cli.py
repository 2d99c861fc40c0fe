"""Many ``python run.py ...`` invocations from one interpreter that imported the project once.

Each invocation is a forked child of a fresh helper process (not of pytest): the
child points fds 1 and 2 at its own files, runs ``run.py`` as ``__main__`` with
its arguments, and exits with the script's status, so exit code, stdout and
stderr are what the CLI gives. Only the ~5 s of imports are shared, so
output printed while importing is not seen here: ``tests/framework/test_run.py``
keeps checking the one-line errors in truly fresh interpreters.

``run_many(commands, jobs=2)`` -> one ``subprocess.CompletedProcess`` per command.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def run_many(commands: list[list[str]], *, jobs: int = 2, timeout: int = 1200) -> list[subprocess.CompletedProcess]:
    """Run ``python run.py *args`` for each ``args`` in ``commands``, ``jobs`` at a time."""
    with tempfile.TemporaryDirectory(prefix="forked_cli_") as tmp:
        spec = [{"args": args, "out": f"{tmp}/{i}.out", "err": f"{tmp}/{i}.err"} for i, args in enumerate(commands)]
        proc = subprocess.run([sys.executable, __file__, str(jobs)], input=json.dumps(spec), cwd=REPO,
                              capture_output=True, text=True, timeout=timeout)
        if proc.returncode != 0:
            raise RuntimeError(f"forked_cli helper failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
        codes = json.loads(proc.stdout.strip().splitlines()[-1])
        return [subprocess.CompletedProcess([sys.executable, str(REPO / "run.py"), *job["args"]], code,
                                            Path(job["out"]).read_text(), Path(job["err"]).read_text())
                for job, code in zip(spec, codes)]


def _child(job: dict) -> None:
    """In the forked child: run run.py with the job's arguments, exit with its status (never returns)."""
    import io
    import runpy
    import traceback

    code = 1
    try:
        for fd, path in ((1, job["out"]), (2, job["err"])):
            os.dup2(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644), fd)
        sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), line_buffering=True)
        sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), line_buffering=True)
        sys.argv = [str(REPO / "run.py"), *job["args"]]
        try:
            runpy.run_path(str(REPO / "run.py"), run_name="__main__")
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            if exc.code is not None and not isinstance(exc.code, int):
                print(exc.code, file=sys.stderr)
        except BaseException:  # what the interpreter would print for an uncaught exception
            traceback.print_exc()
            code = 1
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


def _import_project() -> None:
    """Import every module of the package once, so that no child pays for an import (torch, lightning, PyG,
    Hydra, pandas and the project's own modules)."""
    import importlib
    import pkgutil

    import trajpred

    for mod in pkgutil.walk_packages(trajpred.__path__, "trajpred."):
        if not mod.name.endswith("__main__"):
            importlib.import_module(mod.name)


def _serve(jobs: int) -> None:
    _import_project()
    spec = json.load(sys.stdin)
    codes: list[int | None] = [None] * len(spec)
    running: dict[int, int] = {}
    pending = list(range(len(spec)))
    while pending or running:
        while pending and len(running) < jobs:
            i = pending.pop(0)
            pid = os.fork()
            if pid == 0:
                _child(spec[i])
            running[pid] = i
        pid, status = os.wait()
        codes[running.pop(pid)] = os.waitstatus_to_exitcode(status)
    print(json.dumps(codes))


if __name__ == "__main__":
    _serve(int(sys.argv[1]))
