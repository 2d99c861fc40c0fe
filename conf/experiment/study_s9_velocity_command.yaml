# @package _global_
# Model study, step 9 (a): the control commands the velocity in the frame moving with the last observed velocity,
# v_k = v_0 + Bv u_k, p_k = p_{k-1} + v_k dt (dynamics.structure=velocity), the parameterisation Seq2Seq's
# decoder has; on top of step 5.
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
  structure: velocity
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
row: s9_velocity_command
label: + velocity command in the co-moving frame (the control sets the velocity deviation, as Seq2Seq's decoder)
