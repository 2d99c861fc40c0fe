# Lightning DDP: `trainer=ddp` (2 CPU processes, gloo), or `trainer=ddp trainer.accelerator=gpu trainer.devices=4`,
# `trainer.num_nodes=N` across nodes (e.g. under SLURM). Metric states are summed over ranks; evaluation splits
# are sharded without repeats (EvalShardSampler), so test metrics equal a one-process run of the same checkpoint.
_target_: lightning.pytorch.Trainer
accelerator: cpu
devices: 2
num_nodes: 1
strategy: ddp
max_epochs: 8
gradient_clip_val: 5.0
deterministic: false
log_every_n_steps: 10
enable_model_summary: false
enable_progress_bar: true
