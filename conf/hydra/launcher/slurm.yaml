# @package hydra.launcher
# SLURM through Hydra's submitit launcher: one job per sweep run, e.g. `make table2 LAUNCHER=slurm`
# or `python run.py -m experiment=H1,H8 hydra/launcher=slurm hydra.launcher.partition=gpu`.
# Needs `pip install -e '.[cluster]'`. Set the partition/account your cluster uses; the rest are per-job resources.
defaults:
  - submitit_slurm
partition: null
account: null
timeout_min: 240
nodes: 1
tasks_per_node: 1
cpus_per_task: 8
gpus_per_node: 1
mem_gb: 32
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
