_target_: lightning.pytorch.Trainer
accelerator: cpu
devices: 1
max_epochs: 8
gradient_clip_val: 5.0
deterministic: false
log_every_n_steps: 10
enable_model_summary: false
