# @package _global_
# Model study, step 33 (e, f): s32 (the history skip) with the NLL off the mean (s26's system.nll_trains_mean=false).
# Validated on a new place, s32's error still jumped at the first NLL epoch (ETH fold 0.36 -> 0.39) and its kept
# checkpoints were warm-up ones; this step tells whether, with the skip, a model trained past the warm-up transfers.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
# Every study knob is set here, so a step does not change with the defaults.
model:
  relative_state: true
  comoving: false
  context_dim: 48
  control_dim: 64
  n_modes: 1
  agent_frame: false
  infer_start_velocity: false
encoder:
  neighbours: false
  read_heading: true
  relative: true
  zero_head: false
  expand: 4
  history_skip: 8
  feature_dropout: 0.0
dynamics:
  structure: kinematic
  integrator: euler
  damping_init: null
  max_turn_rate: null
decoder:
  stable: true
system:
  point_weight: 1.0
  nll_trains_mean: false
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s33_history_skip_nll_cov_only
label: s32 with the NLL training the covariance only
