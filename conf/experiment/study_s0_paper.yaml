# @package _global_
# Model study, step 0: the paper's formulation as written (the proposed H8 defaults before the study).
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
# Every study knob is set here, so a step does not change with the defaults.
model:
  relative_state: false
  comoving: false
  context_dim: 0
  control_dim: 16
  n_modes: 1
  agent_frame: false
  infer_start_velocity: false
encoder:
  neighbours: true
  read_heading: true
  relative: false
  zero_head: false
  history_skip: 0
  feature_dropout: 0.0
  expand: 4
dynamics:
  structure: free
  integrator: euler
  damping_init: null
  max_turn_rate: null
decoder:
  stable: false
system:
  point_weight: 0.0
  nll_trains_mean: true
  nll_beta: 0.0
  warmup_trains_cov: false
  warmup_loss: mse
  mode_point_weight: 0.0
table: study
row: s0_paper
label: H8 as in the paper
