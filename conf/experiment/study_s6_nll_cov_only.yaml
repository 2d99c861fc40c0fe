# @package _global_
# Model study, step 6 (f): as step 5, but the NLL trains the covariance only (the mean sees no NLL gradient),
# so the mean is fitted by ADE alone; on top of step 5.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
# Every study knob is set here, so a step does not change with the defaults.
model:
  relative_state: true
  comoving: false
  context_dim: 0
  control_dim: 16
  n_modes: 1
  agent_frame: false
  infer_start_velocity: false
encoder:
  neighbours: true
  read_heading: true
  relative: true
  zero_head: false
  history_skip: 0
  feature_dropout: 0.0
  expand: 4
dynamics:
  structure: kinematic
  integrator: euler
  damping_init: null
  max_turn_rate: null
decoder:
  stable: true
system:
  point_weight: 1.0
  warmup_loss: l2
  nll_trains_mean: false
  nll_beta: 0.0
  warmup_trains_cov: false
  mode_point_weight: 0.0
table: study
row: s6_nll_cov_only
label: + the NLL trains the covariance only (mean by ADE)
