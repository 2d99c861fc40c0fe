# @package _global_
# Model study, step 12 (a, dynamics): on top of step 5, the control also sets a turn rate that rotates the
# damped velocity (dynamics.max_turn_rate): a constant control is then a constant turn, the unicycle model's
# turn term added to the double integrator (Westny et al. 2023 found integrators more accurate than the unicycle
# and bicycle models themselves). Under the double integrator alone a sustained turn needs a control that keeps
# rotating, and H8 loses the roundabout's late horizon.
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
  max_turn_rate: 2.0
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
row: s12_turn_rate
label: + the control also turns the velocity (turn rate up to 2 rad/s)
