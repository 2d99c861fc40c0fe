"""One command-line entry: ``trajpred <command> [args]``.

Each command is the module that already does the work (``python -m ...``);
this only dispatches, so the two ways of calling stay the same program.
``trajpred train ...`` is ``python run.py ...`` exactly (same Hydra app,
same run directories).
"""
from __future__ import annotations

import importlib
import runpy
import sys
from collections.abc import Sequence

from trajpred import REPO_ROOT

#: command -> (module whose ``main(argv)`` runs it, one line of help).
COMMANDS: dict[str, tuple[str, str]] = {
    "train": ("run.py", "train and test one configuration (Hydra overrides, --multirun), as python run.py"),
    "sweep": ("trajpred.sweep", "a whole table's runs, restartable (table1, table2, ethucy, study)"),
    "report": ("trajpred.report.__main__", "print / write a table from finished runs"),
    "rescore": ("trajpred.runs.rescore", "score finished runs again from their checkpoints"),
    "export": ("trajpred.runs.export", "write a run's test predictions to a file"),
    "plot": ("trajpred.runs.plot", "figures of a run, or compare runs"),
    "horizon": ("trajpred.runs.horizon", "runs' test error at each predicted step (where in the horizon one wins)"),
    "bench": ("trajpred.bench.{}", "benchmarks: trajpred bench data|model|threads [args]"),
}
BENCHES = ("data", "model", "threads")


def usage() -> str:
    lines = ["usage: trajpred <command> [args]", "", "commands:"]
    lines += [f"  {name:<8} {help_}" for name, (_, help_) in COMMANDS.items()]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0
    command, rest = argv[0], argv[1:]
    if command not in COMMANDS:
        print(f"trajpred: unknown command {command!r}\n\n{usage()}", file=sys.stderr)
        return 2
    target = COMMANDS[command][0]
    if command == "train":
        script = REPO_ROOT / target
        sys.argv = [str(script), *rest]
        runpy.run_path(str(script), run_name="__main__")
        return 0
    if command == "bench":
        if not rest or rest[0] not in BENCHES:
            print(f"trajpred bench: expected one of {', '.join(BENCHES)}", file=sys.stderr)
            return 2
        target, rest = target.format(rest[0]), rest[1:]
    result = importlib.import_module(target).main(rest)
    return result if isinstance(result, int) else 0


if __name__ == "__main__":
    sys.exit(main())
