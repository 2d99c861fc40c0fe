_target_: lightning.pytorch.Trainer
accelerator: gpu
devices: 1
max_epochs: 200
gradient_clip_val: 5.0
log_every_n_steps: 50
enable_model_summary: false
enable_progress_bar: true
