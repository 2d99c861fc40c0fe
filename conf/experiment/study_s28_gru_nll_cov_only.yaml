# @package _global_
# Model study, step 28 (e, f): s27 (the GRU encoder) with the NLL off the mean (s26's system.nll_trains_mean=false).
# Validated on a new place (data.val_location=auto), s27's first NLL epoch still raised the new-place error
# (ETH fold 0.324 -> 0.350) and 12 of 15 runs kept a warm-up checkpoint; with the Mamba encoder the NLL off the
# mean cut that rise (0.397 -> 0.357 on the ETH fold). This step tells whether the two together let a post-warm-up
# checkpoint, with a trained covariance, be the one kept.
defaults:
  - override /model: proposed
  - override /encoder: gru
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
  history_skip: 0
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
row: s28_gru_nll_cov_only
label: + the NLL trains the covariance only, on s27 (the GRU encoder)
