# @package _global_
# Model study, step 7 (a, c): the dynamics run in the frame moving with the last observed velocity, with a
# velocity damping starting at 2 1/s (0.5 s relaxation, the social-force model's): a control commands a
# velocity change that relaxes back to constant velocity; on top of step 5.
defaults:
  - override /model: proposed
  - override /encoder: mixed
  - override /decoder: graph
  - override /dynamics: ssm
# Every study knob is set here, so a step does not change with the defaults.
model:
  relative_state: true
  comoving: true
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
  damping_init: 2.0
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
row: s7_comoving
label: + co-moving frame, damping 2 1/s towards constant velocity
