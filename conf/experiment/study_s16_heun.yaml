# @package _global_
# Model study, step 16 (b, integrator): the defaults (step 14) with Heun's method instead of forward Euler
# (dynamics.integrator=heun; the EKF Jacobian is that of the same step). Westny et al. 2023 found Euler clearly worse
# than Heun for MTP-GO-style models on highD and rounD; s4 tested it on an earlier branch of the study (MSE loss,
# neighbours in the encoder), this step on the current model.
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
  neighbours: false
  read_heading: true
  relative: true
  zero_head: false
  history_skip: 0
  feature_dropout: 0.0
  expand: 4
dynamics:
  structure: kinematic
  integrator: heun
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
row: s16_heun
label: + Heun's integrator (on the defaults)
