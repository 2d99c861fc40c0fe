# @package _global_
# Model study, step 35 (regularisation, beyond the paper): s34 with twice the drop rate (encoder.feature_dropout=0.5)
# on the Mamba model's last-step features before the head: the second point of the grid on the rate.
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
  feature_dropout: 0.5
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
row: s35_feature_dropout_half
label: + dropout 0.5 on the Mamba model's last-step features before the head (on s32)
