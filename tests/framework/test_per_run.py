"""runs.load.per_run: the run loop of the run commands (modes, speed, horizon)."""
import pytest

from trajpred.errors import TrajpredError
from trajpred.runs.load import per_run


def test_per_run_keeps_the_order_and_reports_each_failure_on_one_line(capsys):
    def compute(run_dir: str) -> int:
        if run_dir.startswith("bad"):
            raise TrajpredError(f"{run_dir}: not a run directory")
        return len(run_dir)

    results, failed = per_run(["bb", "bad1", "a", "bad2"], compute)
    assert list(results.items()) == [("bb", 2), ("a", 1)] and failed == 2
    assert capsys.readouterr().err.splitlines() == ["error: bad1: not a run directory",
                                                   "error: bad2: not a run directory"]


def test_other_errors_are_not_swallowed():
    def compute(run_dir: str) -> int:
        raise KeyError(run_dir)

    with pytest.raises(KeyError):  # a bug surfaces; it does not read as a failed run
        per_run(["x"], compute)
