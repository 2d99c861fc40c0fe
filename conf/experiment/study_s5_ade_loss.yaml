# @package _global_
# Model study, step 5 (f): ADE itself as the point loss (mean Euclidean error, whose minimiser is the
# spatial median, not MSE's mean), in the warm-up and beside the NLL after it; on top of step 2c.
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
  nll_trains_mean: true
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: l2
  mode_point_weight: 0.0
table: study
row: s5_ade_loss
label: + ADE as the point loss (warm-up, and beside the NLL)
