# Lightning DDP: `trainer=ddp` (2 CPU processes, gloo), or `trainer=ddp trainer.accelerator=gpu trainer.devices=4`,
# `trainer.num_nodes=N` across nodes (e.g. under SLURM). Metric states are summed over ranks; evaluation splits
# are sharded without repeats (EvalShardSampler), so test metrics equal a one-process run of the same checkpoint.
defaults:
  - cpu
  - _self_
devices: 2
num_nodes: 1
strategy: ddp
