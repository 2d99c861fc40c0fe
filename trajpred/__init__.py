"""trajpred: multi-agent trajectory prediction via control inference and state-space dynamics."""
import os
from pathlib import Path

#: The repository (source checkout) root: conf/, run.py and the git metadata live here.
REPO_ROOT = Path(__file__).resolve().parents[1]

# OpenMP threads that spin-wait collapse (an H8 step took 2.8x longer at 2 threads than at 1 beside one busy
# process) when another process holds a core; sleeping waiters keep torch's default thread count fast on a
# loaded machine too (python -m trajpred.bench.threads). Read when OpenMP loads, so before torch is imported.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
