# @package _global_
# Model study, step 18b (beyond the paper): step 18's 3 modes, trained after the warm-up on the mixture NLL plus the
# winner-takes-all ADE (system.mode_point_weight=1), as the unimodal defaults add ADE to their NLL (s5). With the
# mixture NLL alone (s18) the most probable mode of HOTEL's standing pedestrians drifted (ADE 0.143 against CV's
# 0.103) and HOTEL lost 6 % to s14.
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
  n_modes: 3
  agent_frame: false
  infer_start_velocity: false
encoder:
  neighbours: false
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
  mode_point_weight: 1.0
table: study
row: s18b_modes_ade
label: + 3 modes, mixture NLL + winner-takes-all ADE
