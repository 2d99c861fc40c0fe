#!/usr/bin/env bash
# GPU readiness, for a machine with an NVIDIA GPU (the device tool's `run` when `status` lends one):
#   bash scripts/gpu_check.sh
# 1. a CUDA build of torch 2.13.0 (kept if already installed) and, where it builds, mamba-ssm's fused scan;
# 2. the CUDA-marked tests: the scan against the float64 reference (forward and backward), H8 training
#    steps on CUDA, `trainer=gpu` fast_dev_run for all 10 models;
# 3. the time of one H8 epoch on sim_highway at batch 128.
# Without a GPU it says so and exits 0.
set -uo pipefail
cd "$(dirname "$0")/.."
if ! command -v nvidia-smi >/dev/null 2>&1 || ! nvidia-smi -L >/dev/null 2>&1; then
    echo "gpu_check: no NVIDIA GPU on this machine; skipped"
    exit 0
fi
nvidia-smi -L
PY=${PYTHON:-python3}
if ! "$PY" -c "import torch, sys; sys.exit(0 if torch.cuda.is_available() else 1)" 2>/dev/null; then
    "$PY" -m pip install -q "torch==2.13.0" --index-url https://download.pytorch.org/whl/cu128 \
        || { echo "gpu_check: no CUDA build of torch 2.13.0 could be installed"; exit 1; }
fi
"$PY" -m pip install -q -e '.[test]' || exit 1
"$PY" -m pip install -q --no-build-isolation mamba-ssm \
    || echo "gpu_check: mamba-ssm not installed; the scan test checks the framework's own scan on CUDA"
"$PY" -c "import torch; print('torch', torch.__version__, 'CUDA', torch.version.cuda, torch.cuda.get_device_name(0))"
"$PY" -c "import mamba_ssm; print('mamba_ssm', mamba_ssm.__version__)" 2>/dev/null || true
status=0
"$PY" -m pytest -q -m cuda tests/models/test_cuda.py || status=1
start=$(date +%s.%N)
"$PY" run.py trainer=gpu preset=quick trainer.max_epochs=1 data.batch_size=128 threads=null \
    hydra.run.dir=outputs/gpu_check/h8_epoch || status=1
echo "gpu_check: one H8 epoch on sim_highway at batch 128 (incl. data preparation and test): \
$(echo "$(date +%s.%N) - $start" | bc) s"
exit $status
